import json
import subprocess
import sys

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.cli import main
from tests.conftest import random_ensemble
from wind_ingest import write_netcdf

SMALL = ['--dlat', '0.25', '--dlon', '0.5', '--fanout', '3', '--tas-kt', '250']


@pytest.fixture
def forecast(tmp_path, rng):
    ens = random_ensemble(rng, n_members=4, scale_mps=8.0)
    path = tmp_path / 'ens.nc'
    write_netcdf(ens, path)
    return path


def test_plan_writes_the_documented_json(tmp_path, forecast):
    out = tmp_path / 'plan.json'
    rc = main(['plan', '--input', str(forecast), '--origin', '41,-10', '--destination',
               '43.5,-5', *SMALL, '--members', '--quantifier', 'hull', '--output', str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        assert set(doc[name]) >= {'time_s', 'path'}
        assert doc[name]['path'][0] == [41.0, -10.0]
        assert doc[name]['path'][-1] == [43.5, -5.0]
    assert len(doc['members']) == 4
    assert doc['coverage'] == {'members_inside': 4, 'members': 4}
    assert doc['settings']['fanout'] == 3 and doc['settings']['quantifier'] == 'hull'
    assert doc['settings']['tas_kt'] == pytest.approx(250.0)
    # The same plan through the library, from the file's float32 winds.
    from wind_ingest import read_netcdf
    ens = read_netcdf(forecast)
    config = PlannerConfig(tas_mps=250 * 1852 / 3600, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    ref = plan(quantify(ens, 'hull'), (41, -10), (43.5, -5), config, ensemble=ens)
    assert doc['lower']['time_s'] == ref.lower.time_s
    assert doc['upper']['time_s'] == ref.upper.time_s
    assert [m['time_s'] for m in doc['members']] == [m.time_s for m in ref.members]


def test_synthetic_summary_to_stdout(capsys):
    rc = main(['plan', '--synthetic', '--dlat', '0.5', '--dlon', '1', '--fanout', '4',
               '--summary'])
    assert rc == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc['forecast']['n_members'] == 34
    assert 'members' not in doc
    assert 'trajectory interval: T_lo =' in captured.err


@pytest.mark.parametrize(('args', 'message'), [
    (['plan', '--input', '/nonexistent.nc'], '/nonexistent.nc: cannot open (No such file'),
    (['plan', '--synthetic', '--origin', '30;-90'],
     "'30;-90': expected an airport code (IATA: 3 letters, e.g. JFK; ICAO: 4 letters or "
     "digits, e.g. KJFK) or lat,lon in degrees"),
    (['plan', '--synthetic', '--fanout', '0'], 'fanout=0, expected 1 .. 400'),
    (['plan', '--synthetic', '--tas-kt', '-5'], 'tas_mps=-2.57222 (-5 kt), expected 50 .. 770 kt'),
    (['plan', '--synthetic', '--tas', '236'], 'unrecognized arguments: --tas 236'),
    (['plan', '--synthetic', '--destination', '80,10'], 'destination (80, 10) lies outside'),
    (['plan', '--synthetic', '--quantifier', 'bayes'], "invalid choice: 'bayes'"),
    (['plan', '--synthetic', '--c', '-1'], 'grey coefficient c=-1.0'),
    (['plan'], 'one of the arguments --input --synthetic is required'),
], ids=['missing-file', 'bad-position', 'bad-fanout', 'bad-tas', 'abbreviated', 'outside',
        'bad-quantifier',
        'bad-c', 'no-source'])
def test_errors_are_one_line_exit_2(args, message):
    proc = subprocess.run([sys.executable, '-m', 'interval_planner', *args, '--dlat', '1',
                           '--dlon', '1'] if args != ['plan'] else
                          [sys.executable, '-m', 'interval_planner', *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ''
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]
    assert 'Traceback' not in proc.stderr


@pytest.mark.slow  # the whole demo: about 3 s
def test_demo_prints_interval_members_and_coverage(capsys, tmp_path):
    assert main(['demo', '--output', str(tmp_path / 'p.json')]) == 0
    out = capsys.readouterr().out
    assert 'trajectory interval: T_lo =' in out
    doc = json.loads((tmp_path / 'p.json').read_text())
    assert f"coverage {doc['coverage']['members_inside']} of 34 inside [T_lo, T_hi]" in out
    assert f"T_lo = {doc['lower']['time_s']:.0f} s, T_hi = {doc['upper']['time_s']:.0f} s" in out
    times = np.array([m['time_s'] for m in doc['members']])
    assert doc['lower']['time_s'] < doc['upper']['time_s']
    assert doc['coverage']['members_inside'] == int(
        ((times >= doc['lower']['time_s']) & (times <= doc['upper']['time_s'])).sum())
