"""The 3-D report's re-flight (issue #23's report): every link of a 3-D path flown at its own
flight level, TAS and winds, so the 3-D report has the rounding costs (in time and fuel) and
the tail- and crosswind columns of the 2-D one.

The expected values are worked out by hand (uniform winds on the equator: the tailwind is
the east component, the crosswind minus the north one, each leg's time its length over
TAS + tailwind), integrated by a second method (the fuel: a fine Euler integration of
dm/dt = -ff against the RK4 of the plan), or the 2-D re-flight itself (a 3-D plan of one
level gives the 2-D numbers to the bit).
"""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest

from grey_quant import quantify
from grey_quant.quantify import quantify_stack
from interval_planner import PlannerConfig, plan
from interval_planner.aircraft import fuel_table
from interval_planner.cli import main
from interval_planner.flight_cli import synthetic_stack
from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.outputs import write_report
from interval_planner.outputs.flightplan import waypoint_rows
from interval_planner.outputs.level_profile import LevelProfile, level_profile, level_tas_mps
from interval_planner.outputs.reflight import WindTimeline, cut_at, fly
from interval_planner.outputs.report import filed_routes, rounding_costs
from interval_planner.outputs.winds_of_plan import PlanWinds, plan_winds
from interval_planner.wire import forecast_info, result_to_doc
from msgs_json import decode, encode
from tests.plan3d_docs import plan_doc_3d
from wind_ingest import SyntheticJet, synthetic_ensemble

PATHS = ('lower', 'upper', 'mean', 'no_wind')
#: One degree of longitude on the equator of the planner's sphere [m].
DEG_M = EARTH_RADIUS_M * math.pi / 180.0
#: A uniform wind per level [m/s]: (east, north).
LEVEL_WINDS = {0: (20.0, 5.0), 1: (-10.0, 30.0)}


def _uniform(east: float, north: float) -> WindTimeline:
    lat, lon = np.arange(-10.0, 11.0, 1.0), np.arange(-50.0, 31.0, 1.0)
    shape = (lat.size, lon.size)
    return WindTimeline.exact(lat, lon, [0.0], np.full(shape, east), np.full(shape, north))


def _euler_burn_kg(table, legs, steps: int) -> np.ndarray:
    """Cumulative fuel [kg] after each leg ``(time_s, tas_mps, alt_m)`` from 238 t:
    explicit Euler, ``steps`` steps per leg."""
    mass, out = 238_000.0, []
    for time_s, tas, alt in legs:
        dt = time_s / steps
        for _ in range(steps):
            mass -= dt * float(table.fuel_flow_kgps(mass, tas, alt))
        out.append(238_000.0 - mass)
    return np.array(out)


def _fuel_kg(table, legs, steps: int = 2000) -> np.ndarray:
    """The same, a second method to the plan's RK4: Euler with Richardson's extrapolation
    (2 E(2n) - E(n): second order, within 1e-8 of the fuel here)."""
    return 2.0 * _euler_burn_kg(table, legs, 2 * steps) - _euler_burn_kg(table, legs, steps)


def test_a_hand_worked_flight_at_two_levels():
    """Two 1-deg legs east along the equator, the first at level 0 (east 20, north 5 m/s,
    TAS 250), the second at level 1 (east -10, north 30, TAS 240) after a 60 s change."""
    winds = (_uniform(*LEVEL_WINDS[0]), _uniform(*LEVEL_WINDS[1]))
    profile = LevelProfile(np.array([0.0, 1.0, 2.0]), np.array([0, 0, 1]),
                           np.array([10668.0, 11277.6]), change_penalty_s=60.0)
    flown = fly([(0, 0), (0, 1), (0, 2)], winds, [250.0, 240.0], levels=profile)
    np.testing.assert_allclose(flown.leg_distance_m, [DEG_M, DEG_M], rtol=1e-12)
    np.testing.assert_allclose(flown.leg_time_s, [DEG_M / 270.0, 60.0 + DEG_M / 230.0],
                               rtol=1e-12)
    # Course 90 deg: tailwind = wind . (sin c, cos c) = east; crosswind (towards the right
    # of the track, south) = east cos c - north sin c = -north.
    np.testing.assert_allclose(flown.leg_tailwind_mps, [20.0, -10.0], atol=1e-9)
    np.testing.assert_allclose(flown.leg_crosswind_mps, [-5.0, -30.0], atol=1e-9)
    assert flown.leg_fuel_kg is None  # no aircraft
    # A filed route of the same ground cut into half-degree pieces: each piece at the level
    # under its middle (0.25, 0.75: level 0; 1.25, 1.75: level 1), one change.
    route = fly([(0, 0), (0, 2)], winds, [250.0, 240.0], split_deg=0.5, levels=profile)
    assert route.time_s == pytest.approx(DEG_M / 270.0 + 60.0 + DEG_M / 230.0, rel=1e-12)
    assert float(route.leg_tailwind_mps[0]) == pytest.approx(5.0, abs=1e-9)  # (20 - 10) / 2
    # Still air at both levels: length over each level's TAS, the penalty at the change.
    calm = fly([(0, 0), (0, 1), (0, 2)], None, [250.0, 240.0], levels=profile)
    np.testing.assert_allclose(calm.leg_time_s, [DEG_M / 250.0, 60.0 + DEG_M / 240.0],
                               rtol=1e-12)


def test_fuel_of_a_flight_at_two_levels_against_a_second_integration():
    table = fuel_table('A359')
    winds = (_uniform(*LEVEL_WINDS[0]), _uniform(*LEVEL_WINDS[1]))
    alt = np.array([10668.0, 11277.6])
    profile = LevelProfile(np.array([0.0, 10.0, 20.0]), np.array([0, 0, 1]), alt,
                           fuel_table=table, mass_kg=238_000.0)
    # Pieces of 1 deg (7 min, as a filed route is flown): RK4's 4 steps a piece are then
    # within 1e-8 of the fuel (on the two 68-min legs whole, 4e-7).
    flown = fly([(0, 0), (0, 10), (0, 20)], winds, [252.0, 251.0], split_deg=1.0,
                levels=profile)
    legs = [(10 * DEG_M / 272.0, 252.0, alt[0]), (10 * DEG_M / 241.0, 251.0, alt[1])]
    np.testing.assert_allclose(flown.leg_time_s, [t for t, _, _ in legs], rtol=1e-12)
    assert flown.fuel_kg == pytest.approx(_fuel_kg(table, legs)[-1], rel=1e-7)
    # Cut at 5 deg: the fuel is split linearly in longitude along the first link.
    cut = cut_at([(0, 0), (0, 10), (0, 20)], flown, [0.0, 5.0, 20.0])
    assert float(cut.leg_fuel_kg[0]) == pytest.approx(0.5 * float(flown.leg_fuel_kg[0]),
                                                      rel=1e-12)
    assert float(cut.leg_fuel_kg.sum()) == pytest.approx(flown.fuel_kg, rel=1e-12)


def _hand_doc() -> dict:
    """A 3-D plan's document flying the equator from 30 W to 0 on a node per degree, FL350
    up to 15 W and FL370 after (a 30 s change), with an A359's fuel: its routes cross the
    10 deg meridians at 0 N, whole degrees already."""
    lon = np.arange(-30.0, 0.5, 1.0)
    fl = np.where(lon <= -15.0, 350, 370)
    fl[0] = 350
    table = fuel_table('A359')
    tas = {350: 252.0, 370: 251.0}
    alt = {350: 10668.0, 370: 11277.6}
    wind = {350: LEVEL_WINDS[0], 370: LEVEL_WINDS[1]}
    leg_t = np.array([DEG_M / (tas[f] + wind[f][0]) + (30.0 if f != p else 0.0)
                      for p, f in zip(fl[:-1], fl[1:], strict=True)])
    burn = _fuel_kg(table, [(t, tas[f], alt[f]) for t, f in zip(leg_t, fl[1:], strict=True)],
                    steps=20)
    path = {'path': np.column_stack([np.zeros_like(lon), lon]).tolist(),
            'time_s': float(leg_t.sum()), 'distance_m': 30 * DEG_M,
            'flight_level': fl.tolist(), 'altitude_m': [alt[f] for f in fl],
            'fuel_kg': np.concatenate([[0.0], burn]).tolist(),
            'tas_mps': [tas[f] for f in fl], 'mach': [0.85] * lon.size,
            'time_over_s': np.concatenate([[0.0], np.cumsum(leg_t)]).tolist()}
    settings = {'dlon_deg': 1.0, 'ground_speed': 'paper', 'earth': 'sphere',
                'aircraft': 'A359', 'mach': 0.85, 'mass_kg': 238_000.0, 'plan_3d': True,
                'flight': {'flight_levels': [350, 370], 'level_pressure_hpa': [238.4, 216.6],
                           'level_tas_mps': [252.0, 251.0],
                           'level_altitude_m': [10668.0, 11277.6],
                           'change_penalty_s': 30.0}}
    return {'status': 'ok', 'request_id': 'hand', 'settings': settings,
            **{name: copy.deepcopy(path) for name in PATHS}}


def test_a_route_equal_to_its_exact_route_costs_nothing_to_round():
    doc = _hand_doc()
    level_winds = (_uniform(*LEVEL_WINDS[0]), _uniform(*LEVEL_WINDS[1]))
    winds = PlanWinds({'lower': level_winds, 'upper': level_winds, 'mean': level_winds,
                       'no_wind': (None, None)}, 'frozen', None, [None], np.zeros(1),
                      'uniform winds', (350, 370))
    plans, costs = rounding_costs(doc, winds)
    by_hand = doc['lower']['time_s']  # each link over TAS + the east wind of its level
    for name in PATHS:
        c = costs[name]
        # The meridian crossings are at 0 N: whole and half degrees are the exact route.
        assert c.whole_time_s == c.exact_time_s and c.half_time_s == c.exact_time_s
        assert c.whole_fuel_kg == c.exact_fuel_kg and c.half_fuel_kg == c.exact_fuel_kg
        assert c.whole_distance_m == pytest.approx(30 * DEG_M, rel=1e-12)
        if name != 'no_wind':
            assert c.path_time_s == pytest.approx(by_hand, rel=1e-12)
            # Pieces of one column: the exact route flies the path's own links.
            assert c.exact_time_s == pytest.approx(by_hand, rel=1e-9)
            assert c.path_fuel_kg == pytest.approx(c.planner_fuel_kg, rel=1e-7)
    calm = sum(DEG_M / (252.0 if f == 350 else 251.0) for f in doc['lower']['flight_level'][1:])
    assert costs['no_wind'].path_time_s == pytest.approx(calm + 30.0, rel=1e-12)
    # Item 15 files the climb at 20W, the last point before the node (15 W) it starts from.
    assert plans['lower'].item15 == ('M085F350 00N030W DCT 00N020W/M085F370 DCT 00N010W '
                                     'DCT 00N000E')
    # The waypoint table: each section's tailwind that of its levels, by distance.
    rows = waypoint_rows(plans['lower'])
    tail_kt = [r['tailwind_kt'] for r in rows[1:]]
    kt = 1852.0 / 3600.0
    assert tail_kt == [round(20.0 / kt, 1), round((5 * 20.0 + 5 * -10.0) / 10 / kt, 1),
                       round(-10.0 / kt, 1)]
    assert [r['crosswind_kt'] for r in rows[1:]] == [
        round(-5.0 / kt, 1), round((5 * -5.0 + 5 * -30.0) / 10 / kt, 1), round(-30.0 / kt, 1)]


@pytest.fixture(scope='module')
def plan_2d():
    ensemble = synthetic_ensemble(SyntheticJet(n_members=4))
    config = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
    result = plan(quantify(ensemble), (30, -90), (60, 10), config, ensemble=ensemble)
    return decode(encode(result_to_doc(result, 'one-level', forecast_info(ensemble)))), ensemble


def _as_one_level_3d(doc: dict, level_pa: float) -> dict:
    """A 2-D plan's document as a 3-D plan's of that one level (FL340 at 250 hPa)."""
    out = copy.deepcopy(doc)
    s = out['settings']
    s['flight'] = {'flight_levels': [340], 'level_pressure_hpa': [level_pa / 100.0],
                   'level_tas_mps': [s['tas_mps']], 'level_altitude_m': [10363.0],
                   'change_penalty_s': 0.0}
    for name in PATHS:
        n = len(out[name]['path'])
        out[name].update(flight_level=[340] * n, altitude_m=[10363.0] * n,
                         tas_mps=[s['tas_mps']] * n)
    return out


def test_a_3d_plan_of_one_level_gives_the_2d_numbers(plan_2d):
    doc, ensemble = plan_2d
    doc3 = _as_one_level_3d(doc, ensemble.level_pa)
    winds2, winds3 = plan_winds(doc, ensemble), plan_winds(doc3, [ensemble])
    assert winds2.flight_levels is None and winds3.flight_levels == (340,)
    plans2, costs2 = rounding_costs(doc, winds2)
    plans3, costs3 = rounding_costs(doc3, winds3)
    for name in PATHS:
        assert costs3[name] == costs2[name]  # every time and distance, to the bit
        t2, t3 = plans2[name].times, plans3[name].times
        for field in ('leg_time_s', 'leg_tailwind_mps', 'leg_crosswind_mps'):
            np.testing.assert_array_equal(getattr(t3, field), getattr(t2, field))
        assert [f.name for f in plans3[name].fixes] == [f.name for f in plans2[name].fixes]


@pytest.fixture(scope='module')
def plan_3d():
    """The A359's 3-D time plan on three levels (FL300..FL390; the lower path climbs), and
    its forecast's levels."""
    doc = plan_doc_3d((30, -90), (60, 10), request_id='report-3d')
    return doc, synthetic_stack(SyntheticJet(n_members=4))


def test_a_3d_plan_re_flown_level_by_level_gives_its_own_times_and_fuel(plan_3d):
    doc, stack = plan_3d
    winds = plan_winds(doc, stack)
    assert winds.flight_levels == tuple(doc['settings']['flight']['flight_levels'])
    _, costs = rounding_costs(doc, winds)
    assert len(set(doc['lower']['flight_level'])) > 1  # a climb on the way
    for name in PATHS:
        c = costs[name]
        # float32 link times in the sweep, float64 here.
        assert c.path_time_s == pytest.approx(doc[name]['time_s'], rel=2e-6), name
        assert c.path_fuel_kg == pytest.approx(doc[name]['fuel_kg'][-1], rel=1e-5), name
        assert c.planner_fuel_kg == doc[name]['fuel_kg'][-1]
        assert abs(c.whole_time_s - c.exact_time_s) < 300.0  # minutes, not hours


def test_a_3d_path_flies_each_link_on_its_levels_winds(plan_3d):
    """Each link of a 3-D path re-flown level by level has the time, tail- and crosswind of
    the 2-D re-flight of the same path on its level's winds alone (at that level's TAS);
    the waypoint tables are these links cut at the filed points."""
    doc, stack = plan_3d
    winds = plan_winds(doc, stack)
    plans = filed_routes(doc, winds)
    fls = doc['settings']['flight']['flight_levels']
    tas = level_tas_mps(doc)
    checked = set()
    for name in ('lower', 'upper', 'mean'):
        profile = level_profile(doc, name)
        points = np.asarray(doc[name]['path'], dtype=float)
        flown = fly(points, winds.paths[name], tas, levels=profile)
        link_level = profile.node_level[1:]
        for level in set(link_level.tolist()):
            one = fly(points, winds.paths[name][level], tas[level])  # 2-D, one level
            at = link_level == level
            for field in ('leg_time_s', 'leg_tailwind_mps', 'leg_crosswind_mps'):
                np.testing.assert_array_equal(getattr(flown, field)[at],
                                              getattr(one, field)[at])
            checked.add(fls[level])
        lon = points[:, 1]
        cuts = [lon[0], *(f.lon_deg for f in plans[name].fixes[1:-1]), lon[-1]]
        section = cut_at(points, flown, cuts)
        np.testing.assert_array_equal(plans[name].times.leg_tailwind_mps,
                                      section.leg_tailwind_mps)
        assert np.all(np.isfinite(section.leg_crosswind_mps))
    assert len(checked) >= 2  # links at two levels at least


def test_the_3d_report_has_rounding_costs_and_winds_with_its_levels(plan_3d, tmp_path):
    doc, stack = plan_3d
    files = write_report(doc, tmp_path / 'with', forecast=stack)
    md = files['summary'].read_text()
    assert '### What the rounding costs' in md and 'In fuel' in md and '## Re-flight' in md
    lower = md.split('### lower (T_lo)')[1].split('###')[0]
    row = [c.strip() for c in lower.strip().splitlines()[3].split('|')[1:-1]]
    assert len(row) == 13 and row[8] != '' and row[9] != ''  # tailwind, crosswind [kt]
    # Without the levels: the plan's own times, no winds, no rounding costs, and it says so.
    md = write_report(doc, tmp_path / 'without')['summary'].read_text()
    assert '### What the rounding costs' not in md and '## Re-flight' not in md
    assert 'no forecast of the plan\'s levels' in md


def test_a_forecast_without_the_plans_levels_is_one_line(plan_3d):
    doc, stack = plan_3d
    with pytest.raises(ValueError) as info:
        plan_winds(doc, stack[:1])  # 300 hPa only: FL300..FL390 is not in it
    text = str(info.value)
    assert '\n' not in text and 'the forecast given has levels 300 hPa' in text
    assert f"FL{min(doc['settings']['flight']['flight_levels'])}" in text


def test_bad_level_profiles_are_one_line():
    with pytest.raises(ValueError, match=r'^node levels \[0, 2\]\.\.\., expected indices '
                                         r'into the 2 levels$'):
        LevelProfile(np.array([0.0, 1.0]), np.array([0, 2]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match=r'^a level profile of 1 longitudes'):
        LevelProfile(np.array([0.0]), np.array([0]), np.array([1.0]))
    profile = LevelProfile(np.array([0.0, 1.0]), np.array([0, 1]), np.array([1.0, 2.0]))
    with pytest.raises(ValueError, match=r'^1 winds, expected a WindTimeline \(or None\) per '
                                         r'level \(2\)$'):
        fly([(0, 0), (0, 1)], [None], [250.0, 240.0], levels=profile)
    with pytest.raises(ValueError, match=r'at each of the 2 levels$'):
        fly([(0, 0), (0, 1)], None, [250.0, -1.0], levels=profile)
    doc = _hand_doc()
    doc['upper']['flight_level'][3] = 390
    with pytest.raises(ValueError, match=r"^upper: flight level\(s\) \[390\] not among the "
                                         r"plan's levels \[350, 370\]"):
        level_profile(doc, 'upper')


def test_the_3d_stack_quantified_as_planned(plan_3d):
    """Intervals given (the stack already quantified) and members given re-fly alike."""
    doc, stack = plan_3d
    a = plan_winds(doc, stack)
    b = plan_winds(doc, quantify_stack(stack))
    for name in ('lower', 'upper', 'mean'):
        for wa, wb in zip(a.paths[name], b.paths[name], strict=True):
            np.testing.assert_array_equal(wa.east_lo_mps, wb.east_lo_mps)
            np.testing.assert_array_equal(wa.north_hi_mps, wb.north_hi_mps)


def test_a_3d_plan_in_time_re_flown_gives_its_own_times(tmp_path):
    """A 3-D plan in time (4 valid times, from its departure): every link at its level on
    that level's winds at the time it is flown; the paths end at the plan's own times."""
    out = tmp_path / 'plan.json'
    assert main(['plan', '--synthetic', '--steps', '4', '--departure', '2016-01-09T01:30:00Z',
                 '--aircraft', 'A359', '--dlat', '0.5', '--dlon', '1', '--fanout', '4',
                 '--quiet', '-o', str(out)]) == 0
    doc = json.loads(out.read_text())
    winds = plan_winds(doc, synthetic_stack(SyntheticJet(), 4))
    assert winds.time_model == 'in_time' and winds.flight_levels is not None
    _, costs = rounding_costs(doc, winds)
    for name in PATHS:
        assert costs[name].path_time_s == pytest.approx(doc[name]['time_s'], rel=2e-6), name
        assert costs[name].path_fuel_kg == pytest.approx(doc[name]['fuel_kg'][-1], rel=1e-5)
    # Frozen on the first valid time instead, the lower path's time is another.
    frozen = rounding_costs(doc, plan_winds(doc, synthetic_stack(SyntheticJet(), 1)))[1]
    assert abs(frozen['lower'].path_time_s - doc['lower']['time_s']) > 1.0


def test_a_3d_report_from_a_recording_re_flies_the_recorded_levels(plan_3d, tmp_path):
    """``report RUN.mcap``: a 3-D result re-flown on the recorded /wind/ensemble's levels
    (all of them, not one level's winds), as ``write_report`` on the stack writes it."""
    pytest.importorskip('rclpy')
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    from msgs_json import encode
    from ros_common.bag import BagWriter, TopicQos
    from wind_ingest.wire import stack_to_doc

    doc, stack = plan_3d
    grid = stack_to_doc(stack)
    recorded = dict(doc, forecast_id=grid['forecast_id'])
    bag = tmp_path / 'run.mcap'
    writer = BagWriter(bag)
    for i, (topic, payload) in enumerate((('/wind/ensemble', grid),
                                          ('/plan/result', recorded))):
        writer.add_topic(topic, 'std_msgs/msg/String', TopicQos())
        writer.write(topic, serialize_message(String(data=encode(payload))), int(1e9 * (1 + i)))
    writer.close()
    assert main(['report', str(bag), '--request', doc['request_id'], '-o',
                 str(tmp_path / 'rep'), '--quiet']) == 0
    expected = write_report(recorded, tmp_path / 'lib', forecast=stack)
    for key in ('waypoints_lower', 'waypoints_mean', 'item15'):
        written = tmp_path / 'rep' / expected[key].name
        assert written.read_text() == expected[key].read_text(), key
    assert '### What the rounding costs' in (tmp_path / 'rep' / 'report.md').read_text()


@pytest.mark.parametrize('ends', [((35.76, 140.39), (47.45, -122.31)),
                                  ((47.45, -122.31), (35.76, 140.39))],
                         ids=['eastbound', 'westbound'])
def test_a_3d_plan_across_180_re_flown_level_by_level(ends):
    """Tokyo - Seattle both ways on the synthetic jet's three levels: the paths' continuous
    longitudes (past 180) find each piece's level; the paths end at their own times."""
    jet = SyntheticJet(n_members=4, lat_min_deg=25.0, lat_max_deg=65.0, lon_min_deg=130.0,
                       lon_max_deg=250.0)
    doc = plan_doc_3d(*ends, jet, PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4),
                      'pacific-3d')
    lon = [p[1] for p in doc['lower']['path']]
    assert max(lon) > 180 or min(lon) < -180
    _, costs = rounding_costs(doc, plan_winds(doc, synthetic_stack(jet)))
    for name in PATHS:
        assert costs[name].path_time_s == pytest.approx(doc[name]['time_s'], rel=2e-6), name
        assert costs[name].path_fuel_kg == pytest.approx(doc[name]['fuel_kg'][-1], rel=1e-5)
        assert abs(costs[name].whole_time_s - costs[name].exact_time_s) < 300.0
