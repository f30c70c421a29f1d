"""What ROS users expect to find: parameter files rclpy reads, a launch file naming real
executables, and a colcon.meta that colcon reads."""

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.node import Node

from grey_quant.node import GreyQuantNode
from interval_planner.node import IntervalPlannerNode
from interval_planner.settings import SETTINGS

REPO = Path(__file__).resolve().parents[1]
BRINGUP = REPO / 'src/pipeline_bringup'
CONFIGS = sorted((BRINGUP / 'config').glob('*.yaml'))
PACKAGES = sorted(p.parent.name for p in (REPO / 'src').glob('*/package.xml'))


def console_scripts(package: str) -> set[str]:
    text = (REPO / 'src' / package / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = [\w.]+:main'", text))


@pytest.fixture
def context_with(request):
    """An rclpy context initialised with ``--ros-args --params-file PATH``."""
    from tests.ros_helpers import Domain

    contexts = []
    domain = Domain()

    def make(path):
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain.id,
                   args=['prog', '--ros-args', '--params-file', str(path)])
        contexts.append(ctx)
        return ctx

    yield make
    for ctx in contexts:
        rclpy.try_shutdown(context=ctx)
    domain.release()


def test_there_is_a_parameters_file_per_deployment():
    assert [p.name for p in CONFIGS] == ['demo.yaml', 'ground_station.yaml']


@pytest.mark.parametrize('path', CONFIGS, ids=[p.stem for p in CONFIGS])
def test_rclpy_reads_every_parameter_of_the_files(context_with, path):
    """Each node section, read by rclpy from the file, equals the YAML read independently."""
    ctx = context_with(path)
    sections = yaml.safe_load(path.read_text())
    for name, section in sections.items():
        node = Node(name, context=ctx, automatically_declare_parameters_from_overrides=True)
        try:
            for key, value in section['ros__parameters'].items():
                assert node.get_parameter(key).value == value, (path.name, name, key)
        finally:
            node.destroy_node()


@pytest.mark.parametrize('path', CONFIGS, ids=[p.stem for p in CONFIGS])
def test_the_real_nodes_accept_the_files(context_with, path):
    """The nodes' own declarations (types, ranges, choices) accept every value, and take it."""
    ctx = context_with(path)
    sections = yaml.safe_load(path.read_text())
    planner = IntervalPlannerNode(context=ctx)
    quant = GreyQuantNode(context=ctx)
    try:
        for node in (planner, quant):
            for key, value in sections[node.get_name()]['ros__parameters'].items():
                assert node.get_parameter(key).value == value
        assert {s.name for s in SETTINGS} <= set(planner._parameters)
    finally:
        planner.destroy_node()
        quant.destroy_node()


def test_launch_file_starts_real_executables_with_an_installed_parameters_file():
    path = BRINGUP / 'launch/pipeline.launch.py'
    tree = ast.parse(path.read_text())
    nodes = next(ast.literal_eval(n.value) for n in tree.body
                 if isinstance(n, ast.Assign) and n.targets[0].id == 'NODES')
    yaml_sections = yaml.safe_load((BRINGUP / 'config/ground_station.yaml').read_text())
    for package, executable, name in nodes:
        assert executable in console_scripts(package), (package, executable)
        assert name in yaml_sections, name
    assert {n[0] for n in nodes} == {'wind_ingest', 'grey_quant', 'interval_planner',
                                     'ros_common'}
    setup = (BRINGUP / 'setup.py').read_text()
    assert "glob('launch/*.launch.py')" in setup and "glob('config/*.yaml')" in setup


def test_colcon_reads_the_workspace_colcon_meta(tmp_path):
    colcon = Path(sys.executable).parent / 'colcon'
    # From the workspace root (colcon.meta is read there); its log goes to the test's own
    # directory, not into the tree.
    out = subprocess.run([str(colcon), '--log-base', str(tmp_path / 'log'), 'info',
                          '--base-paths', 'src'], cwd=REPO, capture_output=True, text=True,
                         timeout=120, check=True).stdout
    packages = re.split(r'^path: ', out, flags=re.M)[1:]
    assert sorted(re.search(r'name: (\w+)', p).group(1) for p in packages) == PACKAGES
    for text in packages:
        assert "pytest_args: ['-p', 'no:cacheprovider', '-W', 'error::RuntimeWarning']" in text
