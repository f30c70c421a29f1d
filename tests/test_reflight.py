"""The report's re-flight (outputs/reflight.py): every table flies each path by the plan's own
rule, in time from its departure, on its own winds and earth.

The plan's times come from the numba sweep (float32, the coarse forecast Shepard-interpolated
to the whole planning grid, then in time); the re-flight is a second implementation in
float64 Python that walks one path. Their agreement to well under a second is the check;
the analytic cases below check the re-flight's rule on its own.
"""

import csv
import math
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from pyproj import Geod

from grey_quant import quantify
from interval_planner import PlannerConfig
from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.grid import ShepardWeights
from interval_planner.jobs import plan_request
from interval_planner.outputs import fly, plan_winds, rounding_costs, waypoint_rows, write_report
from interval_planner.outputs.reflight import WindTimeline, _shepard
from interval_planner.settings import MPS_PER_KT
from interval_planner.summary import M_PER_NM
from interval_planner.wire import PlanRequest, forecast_info, result_to_doc
from msgs_json import decode, encode
from wind_ingest import SyntheticJet, synthetic_series

PATHS = ('lower', 'upper', 'mean', 'no_wind')
DEPARTURE = datetime(2016, 1, 9, 1, 30, tzinfo=UTC)
#: The cases: `make demo`'s (the paper's route and model, 5 steps 3 h apart, departing at the
#: first) on the paper's grid; JFK-LHR on WGS-84 with the wind triangle, departing between
#: the first two of 6 steps, on a coarser grid; LHR-JFK (westbound) with links that skip
#: up to 2 columns.
CASES = {
    'demo': dict(steps=5, origin=(30.0, -90.0), destination=(60.0, 10.0), departure=None,
                 config=PlannerConfig(ground_speed='paper')),
    'jfk-lhr': dict(steps=6, origin=(40.64, -73.78), destination=(51.47, -0.45),
                    departure=DEPARTURE,
                    config=PlannerConfig(tas_mps=480 * MPS_PER_KT, ground_speed='triangle',
                                         earth='wgs84', dlat_deg=0.1, dlon_deg=0.25,
                                         fanout=10)),
    'lhr-jfk': dict(steps=6, origin=(51.47, -0.45), destination=(40.64, -73.78),
                    departure=DEPARTURE,
                    config=PlannerConfig(ground_speed='triangle', dlat_deg=0.1, dlon_deg=0.25,
                                         fanout=10, stencil_span=2)),
}


def _plan(case: str, in_time: bool, **changes):
    c = CASES[case]
    series = synthetic_series(SyntheticJet(n_members=8), n_steps=c['steps'], step_h=3.0)
    if not in_time:  # the step valid at (or next after) the departure, frozen
        series = series.step(0 if c['departure'] is None else 1)
    config = PlannerConfig(**{**c['config'].__dict__, **changes})
    request = PlanRequest(case, c['origin'], c['destination'], departure_time=c['departure'])
    result = plan_request(request, quantify(series), config)
    doc = decode(encode(result_to_doc(result, case, forecast_info(series))))
    return doc, series


@pytest.fixture(scope='module', params=[(case, t) for case in CASES for t in (True, False)],
                ids=[f'{case}-{"in-time" if t else "static"}' for case in CASES
                     for t in (True, False)])
def planned(request):
    doc, series = _plan(*request.param)
    return doc, series, rounding_costs(doc, plan_winds(doc, series))


def _seconds(hms: str) -> int:
    h, m, s = (int(v) for v in hms.split(':'))
    return 3600 * h + 60 * m + s


def test_tables_end_at_the_plans_times(planned):
    """The mean path's table ends at the plan's mean time, the lower and upper at T_lo and
    T_hi (each on its own bound), the no-wind one at its still-air time; every filed point's
    EET is the plan's time over that meridian."""
    doc, _, (plans, costs) = planned
    assert doc['settings']['time_model'] in ('in_time', 'frozen')
    for name in PATHS:
        plan_s = doc[name]['time_s']
        rows = waypoint_rows(plans[name])
        assert abs(_seconds(rows[-1]['eet']) - plan_s) <= 1.0, name
        assert plans[name].times.time_s == pytest.approx(plan_s, abs=0.05), name
        assert costs[name].path_time_s == pytest.approx(plan_s, abs=0.05), name
        nodes = np.asarray(doc[name]['path'])
        over = np.asarray(doc[name]['time_over_s'])
        for row, t in zip(rows[1:-1], plans[name].times.elapsed_s[1:-1], strict=True):
            at = np.flatnonzero(np.isclose(nodes[:, 1], row['lon_deg']))
            if at.size:  # the meridian is a node of the path (time over it to 0.1 s)
                assert t == pytest.approx(over[at[0]], abs=0.1), (name, row['point'])


@pytest.mark.parametrize('planned', [(case, True) for case in ('demo', 'jfk-lhr')],
                         indirect=True, ids=['demo-in-time', 'jfk-lhr-in-time'])
def test_in_time_differs_from_a_frozen_re_flight(planned):
    """Flying an in-time plan frozen on its first step (what ``plan --report`` and ``make
    demo`` did before) misses its times by minutes; the report says it had one step only."""
    doc, series, (plans, _) = planned
    assert doc['settings']['time_model'] == 'in_time'
    frozen = plan_winds(doc, series.step(0))
    assert frozen.time_model == 'frozen' and 'ONE step only' in frozen.source
    off = rounding_costs(doc, frozen)[0]['mean'].times.time_s - doc['mean']['time_s']
    assert abs(off) > 60.0


def _haversine_m(lat_deg, lon_deg, radius_m=EARTH_RADIUS_M) -> float:
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    a = (np.sin(np.diff(lat) / 2) ** 2
         + np.cos(lat[:-1]) * np.cos(lat[1:]) * np.sin(np.diff(lon) / 2) ** 2)
    return float((2 * radius_m * np.arcsin(np.sqrt(a))).sum())


@pytest.mark.parametrize('earth', ['wgs84', 'sphere'])
def test_leg_distances_are_on_the_plans_earth(earth):
    doc, series = _plan('jfk-lhr', False, earth=earth, dlat_deg=0.25, dlon_deg=0.5, fanout=5)
    plans, costs = rounding_costs(doc, plan_winds(doc, series))
    geod = Geod(ellps='WGS84')

    def length_m(points, on):
        lat, lon = np.asarray(points, float).T
        return (geod.line_length(lon, lat) if on == 'wgs84' else _haversine_m(lat, lon))

    other = 'sphere' if earth == 'wgs84' else 'wgs84'
    for name in PATHS:
        path = doc[name]['path']
        rows = waypoint_rows(plans[name])
        leg_nm = sum(r['leg_nm'] for r in rows[1:])
        tol_nm = 0.05 * (len(rows) - 1) + 1e-6  # each leg rounded to 0.1 NM
        assert leg_nm == pytest.approx(length_m(path, earth) / M_PER_NM, abs=tol_nm), name
        # The other earth's length is further off than the rounding: the check can tell.
        assert abs(leg_nm - length_m(path, other) / M_PER_NM) > 3 * tol_nm, name
        assert plans[name].times.distance_m == pytest.approx(length_m(path, earth), rel=1e-9)
        assert doc[name]['distance_m'] == pytest.approx(length_m(path, earth), rel=1e-6)
        fixes = [(f.lat_deg, f.lon_deg) for f in plans[name].fixes]
        assert costs[name].whole_distance_m == pytest.approx(length_m(fixes, earth), rel=1e-9)


def test_report_names_time_model_departure_and_steps(tmp_path):
    doc, series = _plan('jfk-lhr', True, dlat_deg=0.25, dlon_deg=0.5, fanout=5)
    files = write_report(doc, tmp_path / 'in-time', forecast=series, dpi=30)
    text = files['summary'].read_text()
    assert 'Time model: in time (4-D)' in text
    assert 'departure 2016-01-09T01:30Z' in text
    assert '6 steps' in text
    for k, valid in enumerate(series.valid_times):
        offset = (valid - DEPARTURE).total_seconds()
        assert f'{valid:%Y-%m-%dT%H:%M}Z ({offset:+.0f} s)' in text, k
    with files['waypoints_mean'].open(newline='') as f:
        rows = list(csv.DictReader(f))
    assert rows[0]['eto_utc'] == '2016-01-09T01:30:00Z'
    eta = datetime.fromisoformat(rows[-1]['eto_utc'].replace('Z', '+00:00'))
    assert abs((eta - DEPARTURE - timedelta(seconds=doc['mean']['time_s'])).total_seconds()) \
        <= 1.0
    with pytest.raises(ValueError, match='made in time from 2016-01-09T01:30'):
        write_report(doc, tmp_path / 'x', forecast=series,
                     departure=datetime(2016, 1, 9, 3, tzinfo=UTC))
    with pytest.raises(ValueError, match='the plan was made on'):
        plan_winds(doc, type(series).concat(series.steps[2:]))
    frozen_doc, frozen = _plan('demo', False, dlat_deg=0.25, dlon_deg=0.5, fanout=5)
    text = write_report(frozen_doc, tmp_path / 'frozen', forecast=frozen,
                        dpi=30)['summary'].read_text()
    assert 'Time model: frozen (one step, valid 2016-01-09T00:00Z)' in text


# --- the rule on its own --------------------------------------------------------------------

LAT, LON = np.arange(-30.0, 31.0, 5.0), np.arange(-40.0, 41.0, 5.0)
TAS = 200.0


def uniform(east, north=0.0, step_s=(0.0,), east_hi=None, fast=True):
    """A wind uniform in space, one value per step ([n_steps]); ``east_hi``: an interval."""
    shape = (len(step_s), LAT.size, LON.size)

    def field(v):
        return np.broadcast_to(np.asarray(v, float).reshape(-1, 1, 1), shape)

    lo, hi = field(east), field(east if east_hi is None else east_hi)
    n = field(north)
    return WindTimeline(LAT, LON, np.asarray(step_s, float), n, n, lo, hi, fast)


EQUATOR_M = EARTH_RADIUS_M * math.radians(20.0)


def test_still_air_and_uniform_winds():
    assert fly([(0, 0), (0, 20)], None, TAS).time_s == pytest.approx(EQUATOR_M / TAS, 1e-12)
    assert fly([(0, 0), (0, 20)], uniform(30.0), TAS).time_s == pytest.approx(
        EQUATOR_M / (TAS + 30.0), rel=1e-12)
    assert fly([(0, 20), (0, 0)], uniform(30.0), TAS, split_deg=1.0).time_s == \
        pytest.approx(EQUATOR_M / (TAS - 30.0), rel=1e-12)


@pytest.mark.parametrize(('fast', 'eastbound', 'speed'),
                         [(True, True, TAS + 30), (False, True, TAS + 10),
                          (True, False, TAS - 10), (False, False, TAS - 30)],
                         ids=['fast-east', 'slow-east', 'fast-west', 'slow-west'])
def test_bounds_pick_the_interval_ends(fast, eastbound, speed):
    points = [(0, 0), (0, 20)] if eastbound else [(0, 20), (0, 0)]
    wind = uniform(10.0, east_hi=30.0, fast=fast)
    assert fly(points, wind, TAS, split_deg=0.5).time_s == pytest.approx(
        EQUATOR_M / speed, rel=1e-12)


def test_wind_triangle_crosswind_and_its_bounds():
    north = [(-10, 10), (10, 10)]
    flown = fly(north, uniform(30.0), TAS, 'triangle', split_deg=0.5)
    assert flown.time_s == pytest.approx(EQUATOR_M / math.sqrt(TAS**2 - 900), rel=1e-12)
    assert flown.leg_crosswind_mps[0] == pytest.approx(30.0)  # from the left of a north track
    for fast, cross in ((True, 20.0), (False, 40.0)):
        wind = uniform(20.0, east_hi=40.0, fast=fast)
        assert fly(north, wind, TAS, 'triangle').time_s == pytest.approx(
            EQUATOR_M / math.sqrt(TAS**2 - cross**2), rel=1e-12)
    straddle = uniform(-10.0, east_hi=30.0, fast=True)  # the fast end: no crosswind
    assert fly(north, straddle, TAS, 'triangle').time_s == pytest.approx(EQUATOR_M / TAS)


def test_time_rule_linear_between_steps_and_held_after():
    # East wind 0 at -1 h, 40 m/s at +3 h: u(t) = 10 + t / 360 from the departure. Exact:
    # x(t) = (TAS + 10) t + t^2 / 720 = D. The rule takes each piece's wind at its start
    # (never later), so it is slower, by at most T (du/dt) dt / gs: 0.5 s at 0.01 deg.
    wind = uniform([0.0, 40.0], step_s=(-3600.0, 10800.0))
    exact = 360.0 * (-(TAS + 10) + math.sqrt((TAS + 10) ** 2 + 4 * EQUATOR_M / 720.0))
    assert exact < 10800.0
    flown = fly([(0, 0), (0, 20)], wind, TAS, split_deg=0.01).time_s
    assert exact <= flown <= exact + 1.0
    # Both steps before the departure: the last one held throughout.
    held = uniform([0.0, 40.0], step_s=(-7200.0, -3600.0))
    assert fly([(0, 0), (0, 20)], held, TAS, split_deg=1.0).time_s == pytest.approx(
        EQUATOR_M / (TAS + 40.0), rel=1e-12)


def test_shepard_at_points_equals_the_planning_grids():
    rng = np.random.default_rng(7)
    field = rng.normal(size=(LAT.size, LON.size))
    fine_lat, fine_lon = np.arange(-30.0, 30.01, 0.25), np.arange(-40.0, 40.01, 0.5)
    expected = ShepardWeights(LAT, LON, fine_lat, fine_lon).apply(field)  # [n_lon, n_lat]
    lon, lat = np.meshgrid(fine_lon, fine_lat, indexing='ij')
    rows, cols, w = _shepard(LAT, LON, lat.ravel(), lon.ravel(), EARTH_RADIUS_M)
    got = (field[rows, cols] * w).sum(-1).reshape(lat.shape)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


@pytest.mark.parametrize(('kwargs', 'match'), [
    (dict(earth='mars'), "earth='mars'"), (dict(ground_speed='straight'), 'straight'),
    (dict(split_deg=0.0), 'split_deg=0.0'), (dict(tas_mps=-1.0), 'tas_mps=-1.0')],
    ids=['earth', 'model', 'split', 'tas'])
def test_fly_refuses_bad_input(kwargs, match):
    args = {'tas_mps': TAS, **kwargs}
    with pytest.raises(ValueError, match=match):
        fly([(0, 0), (0, 20)], None, **args)


def test_cli_report_of_a_plan_in_time_re_flies_it(tmp_path, capsys):
    from interval_planner.cli import main

    result = tmp_path / 'plan.json'
    route = ['--synthetic', '--steps', '6', '--departure', '2016-01-09T01:30Z', '--origin',
             '40.64,-73.78', '--destination', '51.47,-0.45', '--earth', 'wgs84',
             '--dlat-deg', '0.25', '--dlon-deg', '0.5', '--fanout', '5', '--quiet']
    assert main(['plan', *route, '-o', str(result)]) == 0
    doc = decode(result.read_text(), 'msgs_json/TrajectoryInterval')
    for steps, model in (('6', 'Time model: in time (4-D)'), ('1', 'ONE step only')):
        out = tmp_path / f'report-{steps}'
        assert main(['report', str(result), '-o', str(out), '--synthetic', '--steps', steps,
                     '--dpi', '30', '--quiet']) == 0
        assert model in (out / 'report.md').read_text()
        with (out / 'waypoints_mean.csv').open(newline='') as f:
            end_s = _seconds(list(csv.DictReader(f))[-1]['eet'])
        off_s = abs(end_s - doc['mean']['time_s'])
        assert off_s <= 1.0 if steps == '6' else off_s > 60.0
    capsys.readouterr()


def test_a_library_plan_in_time_without_valid_times_is_re_flown_in_time():
    """``plan_in_time`` on its own records the steps' times from departure but no valid
    times or time model: its steps are taken in order, at the times it planned with."""
    from interval_planner.timed import plan_in_time

    series = quantify(synthetic_series(SyntheticJet(n_members=8), n_steps=3))
    step_s = [-3600.0, 7200.0, 18000.0]  # steps 3 h apart, the departure 1 h after the first
    config = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=5)
    result = plan_in_time(series, series.valid_times[0] + timedelta(hours=1), (30, -90),
                          (60, 10), config)
    doc = decode(encode(result_to_doc(result, 'library')))
    assert 'time_model' not in doc['settings']
    winds = plan_winds(doc, series)
    assert winds.time_model == 'in_time' and winds.step_s.tolist() == step_s
    plans, _ = rounding_costs(doc, winds)
    for name in PATHS:
        assert plans[name].times.time_s == pytest.approx(doc[name]['time_s'], abs=0.05), name
    with pytest.raises(ValueError, match='has 2 steps, the plan was made on 3'):
        plan_winds(doc, type(series).concat(series.steps[:2]))


def test_report_refuses_a_forecast_of_another_run(tmp_path, capsys):
    """A plan made on the 12 UTC run, reported with a file of the 18 UTC run holding the same
    valid times (as a watched directory's newest run would be after it arrived): refused in
    one line naming both runs, instead of re-flying the plan on winds it was not planned on."""
    import eccodes

    from interval_planner.cli import main

    source = Path(__file__).parent / 'data' / 'ecmwf_oper_uv250_20111215T12_4steps.grib'
    later = tmp_path / 'run18.grib'
    with open(source, 'rb') as f, open(later, 'wb') as out:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            step = eccodes.codes_get(h, 'step')
            eccodes.codes_set(h, 'dataTime', 1800)
            eccodes.codes_set(h, 'step', step - 6)  # the same valid time from the later run
            eccodes.codes_write(h, out)
            eccodes.codes_release(h)
    result = tmp_path / 'plan.json'
    route = ['--origin', '45,-50', '--destination', '55,0', '--departure',
             '2011-12-16T00:00Z', '--dlat-deg', '1', '--dlon-deg', '2', '--fanout', '4', '-q']
    assert main(['plan', '--input', str(source), *route, '-o', str(result)]) == 0
    capsys.readouterr()
    assert main(['report', str(result), '-o', str(tmp_path / 'r'), '--input', str(later),
                 '--dpi', '30', '-q']) == 2
    err = capsys.readouterr().err.strip()
    assert err == ('interval_planner: error: the plan was made on run 2011-12-15T12:00Z, the '
                   'forecast given is of run 2011-12-15T18:00Z: give the forecast the plan was '
                   'made on')
    assert main(['report', str(result), '-o', str(tmp_path / 'ok'), '--input', str(source),
                 '--dpi', '30', '-q']) == 0
