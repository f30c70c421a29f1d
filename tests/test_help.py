"""``--help`` and ``-h`` on every executable: usage, exit 0, nothing started (issue 12, item 8).

Each run gets a fresh, empty working directory (a recorder or a demo that started would write
there) and ROS domain 250: no DDS participant can be created in it (Fast DDS refuses domains
above 232), so a program that started a node would fail instead of exiting 0.
"""

import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from ros_common.ros import local_ros_env

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NO_PARTICIPANT_DOMAIN = 250
TIMEOUT_S = 20


def console_scripts() -> list[str]:
    """Every console_scripts entry of src/*/setup.py."""
    names = []
    for setup in sorted(ROOT.glob('src/*/setup.py')):
        names += re.findall(r"'(\w+) = [\w.]+:\w+'", setup.read_text(encoding='utf-8'))
    return names


SCRIPTS = console_scripts()
#: The ``python -m`` entry points (``python -m ros_common.recorder`` and the node modules run
#: the same main() as their console scripts).
MODULES = ['wind_ingest', 'interval_planner', 'ros_common.bag']
NODES = {'wind_ingest_node': ['source', 'file', 'poll_period_s'],
         'grey_quant_node': ['method', 'c'],
         'interval_planner_node': ['tas_kt', 'fanout', 'members'],
         'recorder': ['topics', 'output', 'depth', 'chunk_size_bytes', 'flush_period_s'],
         'pipeline': ['source', 'method', 'tas_kt']}
CASES = [(name, [str(BIN / name)], flag) for name in SCRIPTS for flag in ('--help', '-h')] + [
    (f'-m {m}', [sys.executable, '-m', m], '--help') for m in MODULES]


def test_every_console_script_is_covered():
    assert set(SCRIPTS) >= {'wind_ingest_node', 'grey_quant_node', 'interval_planner_node',
                            'interval_planner', 'recorder', 'replay', 'pipeline', 'demo'}
    assert all((BIN / name).is_file() for name in SCRIPTS), 'reinstall: pip install -e ...'


def run_help(case, tmp_root: Path) -> dict:
    name, command, flag = case
    cwd = tmp_root / re.sub(r'\W+', '_', f'{name}{flag}')
    cwd.mkdir()
    start = time.monotonic()
    try:
        proc = subprocess.run([*command, flag], cwd=cwd, capture_output=True, text=True,
                              env=local_ros_env(NO_PARTICIPANT_DOMAIN), timeout=TIMEOUT_S)
        code, out = proc.returncode, proc.stdout + proc.stderr
    except subprocess.TimeoutExpired as exc:
        code, out = 'timeout', f'{exc.stdout or ""}{exc.stderr or ""}'
    return {'code': code, 'output': out, 'seconds': time.monotonic() - start,
            'left': sorted(p.name for p in cwd.iterdir())}


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    """All runs, three at a time (each imports the pipeline: seconds of CPU)."""
    root = tmp_path_factory.mktemp('help')
    with ThreadPoolExecutor(max_workers=3) as pool:
        done = pool.map(lambda case: run_help(case, root), CASES)
        return {(name, flag): r for (name, _, flag), r in zip(CASES, done, strict=True)}


@pytest.mark.parametrize('name,flag', [(c[0], c[2]) for c in CASES],
                         ids=[f'{c[0]} {c[2]}' for c in CASES])
def test_help_prints_usage_and_starts_nothing(results, name, flag):
    r = results[(name, flag)]
    assert r['code'] == 0, r['output']
    assert 'usage' in r['output'].lower()
    assert 'Traceback' not in r['output']
    assert r['left'] == [], f'{name} {flag} wrote {r["left"]}'
    assert r['seconds'] < TIMEOUT_S


@pytest.mark.parametrize('name', sorted(NODES))
def test_node_help_lists_the_ros_parameters(results, name):
    out = results[(name, '--help')]['output']
    assert '--ros-args -p NAME:=VALUE' in out and 'docs/ground-station.md' in out
    for parameter in NODES[name]:
        assert re.search(rf'^  {parameter} \(.*default ', out, re.M), (parameter, out)


def test_recorder_help_states_defaults_and_ranges(results):
    out = results[('recorder', '--help')]['output']
    assert re.search(r'^  depth \(integer, default 1000, range 1\.\.1000000\): ', out, re.M)
    assert re.search(r'^  chunk_size_bytes \(integer, default 262144, range 1024\.\.1073741824\)',
                     out, re.M)


def test_a_stray_argument_is_refused_before_anything_starts(tmp_path):
    proc = subprocess.run([str(BIN / 'recorder'), 'out.mcap'], cwd=tmp_path,
                          capture_output=True, text=True, timeout=TIMEOUT_S,
                          env=local_ros_env(NO_PARTICIPANT_DOMAIN))
    assert proc.returncode == 2
    assert proc.stderr.startswith('usage: recorder [-h] [--ros-args -p NAME:=VALUE ...]\n')
    assert 'unrecognized arguments: out.mcap' in proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('factory', ['wind_ingest.node:WindIngestNode',
                                     'grey_quant.node:GreyQuantNode',
                                     'interval_planner.node:IntervalPlannerNode'])
def test_every_node_parameter_is_in_the_readme(factory):
    """The parameter tables of docs/ground-station.md name every parameter a node declares
    (its PARAMETERS table, as --help lists them), so a new parameter cannot go undocumented."""
    import importlib

    module, cls = factory.split(':')
    params = [p.name for p in getattr(importlib.import_module(module), cls).PARAMETERS]
    assert params, factory
    readme = (Path(__file__).resolve().parents[1] / 'docs' / 'ground-station.md').read_text()
    common = {'signing_key', 'trusted_keys', 'max_age_s'}  # NodeTrust: "Signed documents"
    missing = [p for p in params if f'`{p}`' not in readme and p not in common]
    assert not missing, f'{factory}: not in docs/ground-station.md: {missing}'
