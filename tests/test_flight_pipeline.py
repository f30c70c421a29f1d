"""The 3-D plan through the pipeline (issue #23, items 5 and 6): the request's fields and
their documents, the command line's flight options end to end, the outputs a dispatcher
files (Item 15 with level changes, waypoint tables with FL and fuel, the vertical profile,
block fuel), nav_msgs z."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest

from interval_planner.cli import main
from interval_planner.errors import ParameterError
from interval_planner.outputs.flightplan import round_route
from interval_planner.outputs.profile import (
    WAYPOINT_COLUMNS_3D,
    flight_plan_3d,
    item15_3d,
    speed_group,
    waypoint_rows_3d,
)
from interval_planner.settings import MPS_PER_KT
from interval_planner.wire import PlanRequest, request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode

#: A quick planning grid for the command line's plans.
QUICK = ['--dlat', '0.25', '--dlon', '0.5', '--fanout', '6', '--quiet']


def _path_doc(fl, mach=0.85, tas_mps=None, fuel_step=100.0, time_step=600.0):
    """A path due east along 50 N from 40 W to 0, a node every 2.5 deg (nodes 4, 8 and 12
    on the 30 W, 20 W and 10 W meridians), with the flight levels ``fl`` per node."""
    n = len(fl)
    lon = -40.0 + 2.5 * np.arange(n)
    doc = {'time_s': time_step * (n - 1), 'distance_m': 1.0,
           'path': [[50.0, float(x)] for x in lon],
           'time_over_s': [time_step * k for k in range(n)],
           'flight_level': list(fl), 'altitude_m': [100.0 * f * 0.3048 for f in fl],
           'fuel_kg': [fuel_step * k for k in range(n)]}
    if mach is not None:
        doc['mach'] = [mach] * n
    if tas_mps is not None:
        doc['tas_mps'] = [tas_mps] * n
    return doc


FL_STEPS = [350] * 5 + [370] * 8 + [390] * 4  # 17 nodes: 40 W .. 0


def test_item15_writes_each_level_change_at_the_point_it_applies_from():
    path = _path_doc(FL_STEPS)
    fixes = round_route(path['path'])
    assert item15_3d(fixes, path, {}) == (
        'M085F350 50N040W DCT 50N030W/M085F370 DCT 50N020W DCT 50N010W/M085F390 '
        'DCT 50N000E')


def test_item15_at_a_tas_and_a_change_between_points():
    # The climb is the link into node 6: it starts at node 5 (27.5 W), filed at the last
    # point at or before it, 30 W (ICAO Doc 4444 item 15 (c)(3): where it commences).
    fl = [350] * 6 + [370] * 11
    path = _path_doc(fl, mach=None, tas_mps=450.0 * MPS_PER_KT)
    fixes = round_route(path['path'])
    assert item15_3d(fixes, path, {}) == (
        'N0450F350 50N040W DCT 50N030W/N0450F370 DCT 50N020W DCT 50N010W DCT 50N000E')
    assert speed_group(0.78, None) == 'M078'
    assert speed_group(None, 480.4 * MPS_PER_KT) == 'N0480'
    with pytest.raises(ValueError, match='speed group needs'):
        speed_group(None, None)


def test_item15_files_a_descent_over_several_links_where_it_starts():
    # The reviewer's case in small: FL390 to node 5 (27.5 W), FL370 at node 6, FL350 from
    # node 7 (22.5 W): the descent starts at node 5, after 30 W and before 20 W, so it is
    # filed at 30 W with its final level (the old rule filed it at 20 W, holding FL390
    # 7.5 deg too long); a descent starting at node 3 (32.5 W) is in the first group.
    path = _path_doc([390] * 6 + [370] + [350] * 10)
    fixes = round_route(path['path'])
    assert item15_3d(fixes, path, {}) == (
        'M085F390 50N040W DCT 50N030W/M085F350 DCT 50N020W DCT 50N010W DCT 50N000E')
    path = _path_doc([390] * 4 + [370] * 13)
    assert item15_3d(fixes, path, {}) == (
        'M085F370 50N040W DCT 50N030W DCT 50N020W DCT 50N010W DCT 50N000E')


def test_waypoint_table_of_a_3d_path_against_its_arrays():
    path = _path_doc(FL_STEPS)
    plan = flight_plan_3d(path, {})
    rows = waypoint_rows_3d(plan, path, 2000.0)
    assert [r['point'] for r in rows] == ['50N040W', '50N030W', '50N020W', '50N010W',
                                         '50N000E']
    # Points on nodes 0, 4, 8, 12, 16: fuel 100 kg per node, 600 s per node.
    assert [r['fuel_used_kg'] for r in rows] == [0.0, 400.0, 800.0, 1200.0, 1600.0]
    assert [r['fuel_remaining_kg'] for r in rows] == [2000.0, 1600.0, 1200.0, 800.0, 400.0]
    assert [r['flight_level'] for r in rows] == [350, 370, 370, 390, 390]
    assert [r['leg_time_s'] for r in rows] == ['', 2400.0, 2400.0, 2400.0, 2400.0]
    assert rows[-1]['eet'] == '2:40:00'
    assert all(r['tailwind_kt'] == '' for r in rows)
    assert set(rows[0]) == set(WAYPOINT_COLUMNS_3D)


def test_fuel_remaining_is_never_negative_on_any_filed_path():
    # Four paths of 17 nodes burning 100, 110, 105 and 120 kg per node: trip fuel 1600,
    # 1760, 1680 and 1920 kg; the block fuel is the largest, 1920 kg, so the no-wind
    # path ends at 0 and the lower one at 320 kg.
    from interval_planner.outputs.profile import block_fuel_kg

    doc = {'settings': {}, **{name: _path_doc(FL_STEPS, fuel_step=step) for name, step in
                              (('lower', 100.0), ('upper', 110.0), ('mean', 105.0),
                               ('no_wind', 120.0))}}
    assert block_fuel_kg(doc) == 1920.0
    calm = doc['no_wind']
    rows = waypoint_rows_3d(flight_plan_3d(calm, {}), calm, block_fuel_kg(doc))
    assert [r['fuel_remaining_kg'] for r in rows] == [1920.0, 1440.0, 960.0, 480.0, 0.0]
    lower = doc['lower']
    rows = waypoint_rows_3d(flight_plan_3d(lower, {}), lower, block_fuel_kg(doc))
    assert rows[-1]['fuel_remaining_kg'] == 320.0
    # A document whose block fuel (1600 kg) is short of a path's: that path against its own.
    rows = waypoint_rows_3d(flight_plan_3d(calm, {}), calm, 1600.0)
    assert [r['fuel_remaining_kg'] for r in rows] == [1920.0, 1440.0, 960.0, 480.0, 0.0]


def test_a_3d_request_round_trips_through_its_document():
    request = PlanRequest('r1', (30.0, -90.0), (60.0, 10.0), aircraft='A359', mach=0.84,
                          mass_kg=230000.0, objective='cost', cost_index_kg_per_min=30.0,
                          fl_min=310, fl_max=390, fl_step=20, level_rule='semicircular')
    doc = request_to_doc(request, stamp_ns=1)
    assert doc['version'] == 3
    back = request_from_doc(decode(encode(doc), 'msgs_json/PlanRequest'))
    assert back.flight_fields == request.flight_fields == {
        'aircraft': 'A359', 'mach': 0.84, 'mass_kg': 230000.0, 'objective': 'cost',
        'cost_index_kg_per_min': 30.0, 'fl_min': 310, 'fl_max': 390, 'fl_step': 20,
        'level_rule': 'semicircular'}
    plain = request_to_doc(PlanRequest('r2', (30.0, -90.0), (60.0, 10.0)), stamp_ns=1)
    assert plain['version'] == 2 and 'aircraft' not in plain  # 2-D: read by older planners


def test_bad_3d_request_fields_are_one_line_each():
    with pytest.raises(ParameterError, match=r"^mach='fast', expected None or a finite number$"):
        PlanRequest('r', (30.0, -90.0), (60.0, 10.0), mach='fast')
    with pytest.raises(ParameterError, match=r'^fl_min=310.5, expected None or a whole'):
        PlanRequest('r', (30.0, -90.0), (60.0, 10.0), fl_min=310.5)
    old = {'schema': 'msgs_json/PlanRequest', 'version': 2, 'stamp_ns': 1, 'request_id': 'r',
           'origin_deg': [30.0, -90.0], 'destination_deg': [60.0, 10.0], 'aircraft': 'A359'}
    with pytest.raises(MessageError, match='aircraft'):
        decode(json.dumps(old), 'msgs_json/PlanRequest')
    bad = {**old, 'version': 3, 'objective': 'speed'}
    with pytest.raises(MessageError, match='objective'):
        decode(json.dumps(bad), 'msgs_json/PlanRequest')


def _run(argv, capsys):
    code = main(argv)
    return code, capsys.readouterr()


def test_cli_refuses_bad_flight_values_in_one_line(tmp_path, capsys):
    code, out = _run(['plan', '--synthetic', '--aircraft', 'XX99', '-o', str(tmp_path / 'p')],
                     capsys)
    assert code == 2
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "'XX99'" in lines[0] and ' A359 ' in lines[0]
    code, out = _run(['plan', '--synthetic', '--aircraft', 'A359', '--fl-min', '390',
                      '--fl-max', '310'], capsys)
    assert code == 2 and out.err.count('\n') == 1 and 'fl_min=390' in out.err
    code, out = _run(['plan', '--synthetic', '--objective', 'fuel'], capsys)
    assert code == 2 and out.err.count('\n') == 1 and 'without an aircraft' in out.err
    assert not (tmp_path / 'p').exists()


@pytest.fixture(scope='module')
def fuel_plan(tmp_path_factory):
    """A fuel-optimal 3-D plan of the synthetic forecast of three levels, with its report."""
    folder = tmp_path_factory.mktemp('plan3d')
    out, report = folder / 'plan.json', folder / 'report'
    code = main(['plan', '--synthetic', '--aircraft', 'A359', '--objective', 'fuel',
                 '--fl-step', '20', *QUICK, '-o', str(out), '--report', str(report)])
    assert code == 0
    return json.loads(out.read_text()), report


def test_cli_3d_plan_carries_the_profile_of_every_path(fuel_plan):
    doc, _ = fuel_plan
    assert doc['version'] == 2
    s = doc['settings']
    assert s['aircraft'] == 'A359' and s['objective'] == 'fuel' and s['mach'] == 0.85
    assert s['levels_pa'] == [30000.0, 25000.0, 20000.0]
    # A Mach flown: no config TAS in the settings (it was not flown), the flown one per level.
    assert 'tas_mps' not in s and 'tas_kt' not in s
    assert len(s['flight']['level_tas_mps']) == len(s['flight']['flight_levels'])
    flight_levels = s['flight']['flight_levels']
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        p = doc[name]
        n = len(p['path'])
        for key in ('flight_level', 'altitude_m', 'fuel_kg', 'tas_mps', 'mach', 'time_over_s'):
            assert len(p[key]) == n, (name, key)
        assert set(p['flight_level']) <= set(flight_levels)
        assert p['fuel_kg'][0] == 0.0 and np.all(np.diff(p['fuel_kg']) > 0)
        # ISA pressure altitude of each flight level: FL x 100 ft.
        np.testing.assert_allclose(p['altitude_m'], np.array(p['flight_level']) * 30.48,
                                   atol=0.06)
        assert p['time_over_s'][-1] == pytest.approx(p['time_s'], abs=0.1)
    trips = [doc[n]['fuel_kg'][-1] for n in ('lower', 'upper', 'mean', 'no_wind')]
    assert s['block_fuel_kg'] == pytest.approx(block_by_hand('A359', trips, s['mass_kg']),
                                               abs=0.2)


def block_by_hand(code, trips_kg, mass_kg):
    """The most of ``trips_kg`` (the paths' trips) + contingency (5 % of it, at least 5 min
    of holding) + final reserve (30 min of holding): holding at 1500 ft at the heaviest
    landing mass (the initial mass less the least trip), OpenAP's least fuel flow over
    150..230 kt IAS every 2 kt, TAS = IAS sqrt(rho0 / rho) with the ISA's density typed in
    (1500 ft: 285.178 K, 95 948 Pa)."""
    from interval_planner.aircraft import openap_fuel_flow_kgps

    t, p = 288.15 - 0.0065 * 457.2, 101325.0 * (1 - 0.0065 * 457.2 / 288.15) ** 5.25588
    assert abs(p - 95948.0) < 5.0
    ias = np.arange(150, 231, 2) * 1852.0 / 3600.0
    tas = ias * np.sqrt((101325.0 / 288.15) / (p / t))
    trip_kg, least_kg = max(trips_kg), min(trips_kg)
    ff = openap_fuel_flow_kgps(code, np.full(ias.size, mass_kg - least_kg), tas,
                               np.full(ias.size, 457.2)).min()
    return trip_kg + max(0.05 * trip_kg, 300.0 * ff) + 1800.0 * ff


def test_cli_3d_report_files_levels_and_fuel(fuel_plan):
    doc, report = fuel_plan
    assert (report / 'profile.png').stat().st_size > 10_000
    lines = dict(line.split(None, 1) for line in
                 (report / 'item15.txt').read_text().splitlines())
    assert lines['lower'].startswith('M085F')
    block = doc['settings']['block_fuel_kg']
    for name in ('lower', 'upper'):
        p = doc[name]
        lon = np.array(p['path'])[:, 1]
        with open(report / f'waypoints_{name}.csv', newline='') as f:
            rows = list(csv.DictReader(f))
        assert tuple(rows[0]) == WAYPOINT_COLUMNS_3D
        for row in rows[1:-1]:  # every 10 deg meridian is a column of the 0.5 deg grid
            k = int(np.flatnonzero(np.isclose(lon, float(row['lon_deg'])))[0])
            assert float(row['fuel_used_kg']) == pytest.approx(p['fuel_kg'][k], abs=0.06)
            assert float(row['fuel_remaining_kg']) == pytest.approx(
                block - p['fuel_kg'][k], abs=0.11)
            assert int(row['flight_level']) == p['flight_level'][k + 1]
        assert float(rows[-1]['fuel_used_kg']) == pytest.approx(p['fuel_kg'][-1], abs=0.06)
    md = (report / 'report.md').read_text()
    assert f'Block fuel: {block:.0f} kg' in md and 'profile.png' in md
    # The KML placemarks say each point's level and fuel as the table does.
    with open(report / 'waypoints_lower.csv', newline='') as f:
        second = list(csv.DictReader(f))[1]
    kml = (report / 'routes.kml').read_text()
    assert (f"FL{int(second['flight_level']):03d}, fuel used {second['fuel_used_kg']} kg, "
            f"remaining {second['fuel_remaining_kg']} kg") in kml


def test_cli_3d_report_re_flies_every_level_with_winds_and_rounding_costs(fuel_plan, tmp_path):
    """plan --report flies each link at its level on the forecast's levels: the waypoint
    tables have tail- and crosswinds, the report its rounding costs in time and fuel; the
    report command on the same forecast (--synthetic: the plan's levels_pa read again)
    writes the same tables; given no forecast, the plan's own times and no winds."""
    doc, report = fuel_plan
    md = (report / 'report.md').read_text()
    assert '### What the rounding costs' in md and 'rounding fuel (whole, half)' in md
    for name in ('lower', 'upper', 'mean'):
        with open(report / f'waypoints_{name}.csv', newline='') as f:
            rows = list(csv.DictReader(f))
        assert all(r['tailwind_kt'] != '' and r['crosswind_kt'] != '' for r in rows[1:])
        # The legs flown end at the plan's own time (float32 links in the sweep).
        assert float(rows[-1]['leg_time_s']) > 0
        total = sum(float(r['leg_time_s']) for r in rows[1:])
        assert total == pytest.approx(doc[name]['time_s'], abs=0.05 * len(rows))
    result = tmp_path / 'plan.json'
    result.write_text(json.dumps(doc))
    assert main(['report', str(result), '--synthetic', '-o', str(tmp_path / 'again'),
                 '--quiet']) == 0
    for name in ('report.md', 'item15.txt', 'waypoints_lower.csv', 'waypoints_no_wind.csv'):
        assert (tmp_path / 'again' / name).read_text() == (report / name).read_text(), name
    assert main(['report', str(result), '-o', str(tmp_path / 'bare'), '--quiet']) == 0
    with open(tmp_path / 'bare' / 'waypoints_lower.csv', newline='') as f:
        assert all(r['tailwind_kt'] == '' for r in csv.DictReader(f))
    assert '### What the rounding costs' not in (tmp_path / 'bare' / 'report.md').read_text()


def test_cli_2d_plan_is_unchanged_without_flight_options(tmp_path, capsys):
    out = tmp_path / 'plan.json'
    assert main(['plan', '--synthetic', *QUICK, '-o', str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc['version'] == 1 and 'flight_level' not in doc['lower']
    assert doc['settings']['tas_kt'] == 400.0 and 'plan_3d' not in doc['settings']


def test_nav_msgs_path_z_is_the_altitude():
    pytest.importorskip('nav_msgs')
    from builtin_interfaces.msg import Time

    from interval_planner.path_msg import path_message
    from interval_planner.paths import Path

    lat, lon = np.array([50.0, 50.5, 51.0]), np.array([-40.0, -39.75, -39.5])
    alt = np.array([10058.4, 10668.0, 10668.0])
    msg = path_message(Path(1.0, 1.0, lat, lon, np.arange(3), flight_level=np.array(
        [330, 350, 350]), altitude_m=alt), Time())
    assert [p.pose.position.z for p in msg.poses] == alt.tolist()
    flat = path_message(Path(1.0, 1.0, lat, lon, np.arange(3)), Time())
    assert [p.pose.position.z for p in flat.poses] == [0.0, 0.0, 0.0]
    assert math.isclose(msg.poses[0].pose.position.x, -40.0)


def test_fleet_with_flight_options_flies_each_aircraft_cell(tmp_path, capsys):
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt,aircraft\n'
                       'F1,"30,-90","60,10",,A359\n'
                       'F2,"30,-90","60,10",450,B77W\n'
                       'F3,"30,-90","60,10",,XX99\n'
                       'F4,"35,-80","55,0",,\n')
    out = tmp_path / 'results.jsonl'
    code = main(['fleet', '--synthetic', '--flights', str(flights), '--objective', 'time',
                 *QUICK, '-o', str(out), '--csv', str(tmp_path / 'summary.csv'),
                 '--flight-plans', str(tmp_path / 'plans')])
    assert code == 1  # F3 could not be planned
    docs = {d['request_id']: d for d in map(json.loads, out.read_text().splitlines())}
    f1, f2, f3, f4 = (docs[k] for k in ('F1', 'F2', 'F3', 'F4'))
    assert f1['settings']['aircraft'] == 'A359' and f1['lower']['mach'][0] == 0.85
    # A TAS cell with an aircraft flies that TAS at every level.
    assert f2['settings']['aircraft'] == 'B77W' and 'mach' not in f2['lower']
    np.testing.assert_allclose(f2['lower']['tas_mps'], 450.0 * MPS_PER_KT, atol=0.005)
    assert f2['settings']['tas_mps'] == pytest.approx(450.0 * MPS_PER_KT)
    assert 'tas_mps' not in f1['settings']  # F1 flew the type's Mach
    assert f2['settings']['block_fuel_kg'] == pytest.approx(block_by_hand(
        'B77W', [f2[n]['fuel_kg'][-1] for n in ('lower', 'upper', 'mean', 'no_wind')],
        f2['settings']['mass_kg']), abs=0.2)
    assert f3['status'] == 'error' and "'XX99' unknown" in f3['error'] and 'A359' in f3['error']
    # No aircraft: the 3-D time plan at the run's TAS, no fuel.
    assert f4['version'] == 2 and 'fuel_kg' not in f4['lower']
    assert 'block_fuel_kg' not in f4['settings']
    with open(tmp_path / 'summary.csv', newline='') as f:
        rows = {r['flight_id']: r for r in csv.DictReader(f)}
    assert float(rows['F2']['block_fuel_kg']) == pytest.approx(
        f2['settings']['block_fuel_kg'], abs=0.051)
    assert rows['F1']['aircraft'] == 'A359' and rows['F4']['block_fuel_kg'] == ''
    # Each flight's plans are the 3-D ones: Item 15 with its groups, FL and fuel columns.
    item15 = dict(line.split(None, 1) for line in
                  (tmp_path / 'plans' / 'F1' / 'item15.txt').read_text().splitlines())
    assert item15['lower'].startswith('M085F')
    with open(tmp_path / 'plans' / 'F2' / 'waypoints_upper.csv', newline='') as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == WAYPOINT_COLUMNS_3D
    assert float(table[-1]['fuel_used_kg']) == pytest.approx(f2['upper']['fuel_kg'][-1],
                                                             abs=0.06)
    # Re-flown level by level on the run's levels: tail- and crosswinds, the legs adding
    # up to each plan's own time (an aircraft's Mach, a TAS cell, no aircraft alike).
    for flight, doc in (('F1', f1), ('F2', f2), ('F4', f4)):
        with open(tmp_path / 'plans' / flight / 'waypoints_lower.csv', newline='') as f:
            table = list(csv.DictReader(f))
        assert all(r['tailwind_kt'] != '' and r['crosswind_kt'] != '' for r in table[1:])
        assert sum(float(r['leg_time_s']) for r in table[1:]) == pytest.approx(
            doc['lower']['time_s'], abs=0.05 * len(table))
    capsys.readouterr()


def _write_levels_nc(path, stack, cold_k):
    """The synthetic stack as one NetCDF file of three pressure levels: u, v and t (ISA
    less ``cold_k``) on (member, level, lat, lon)."""
    import netCDF4

    from interval_planner.outputs.isa import pressure_altitude_m, temperature_at_altitude_k

    first = stack[0]
    with netCDF4.Dataset(path, 'w') as ds:
        for d, n in (('member', first.n_members), ('level', len(stack)),
                     ('lat', first.lat_deg.size), ('lon', first.lon_deg.size)):
            ds.createDimension(d, n)
        ds.createVariable('level', 'f8', ('level',))[:] = [e.level_pa for e in stack]
        ds['level'].units = 'Pa'
        ds.createVariable('lat', 'f8', ('lat',))[:] = first.lat_deg
        ds.createVariable('lon', 'f8', ('lon',))[:] = first.lon_deg
        for name, field in (('u', 'east_mps'), ('v', 'north_mps')):
            var = ds.createVariable(name, 'f4', ('member', 'level', 'lat', 'lon'))
            var.units = 'm s-1'
            var[:] = np.stack([getattr(e, field)[0] for e in stack], axis=1)
        t = ds.createVariable('t', 'f4', ('member', 'level', 'lat', 'lon'))
        t.units = 'K'
        t[:] = np.stack([np.full(first.east_mps.shape[1:], temperature_at_altitude_k(
            pressure_altitude_m(e.level_pa)) - cold_k) for e in stack], axis=1)


def test_cli_3d_plan_on_a_file_of_levels_flies_its_temperatures(tmp_path):
    from interval_planner.aircraft import tas_from_mach
    from interval_planner.flight_cli import synthetic_stack
    from interval_planner.outputs.isa import (
        pressure_altitude_m,
        pressure_at_altitude_pa,
        temperature_at_altitude_k,
    )
    from wind_ingest import SyntheticJet

    path = tmp_path / 'levels.nc'
    stack = synthetic_stack(SyntheticJet(n_members=6))
    _write_levels_nc(path, stack, cold_k=10.0)
    out = tmp_path / 'plan.json'
    assert main(['plan', '--input', str(path), '--aircraft', 'A359', '--objective', 'fuel',
                 *QUICK, '-o', str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc['version'] == 2 and doc['forecast']['levels_pa'] == [30000.0, 25000.0, 20000.0]
    flight = doc['settings']['flight']
    assert set(flight['temperature_source']) == {'forecast'}
    # Each flight level's TAS: Mach 0.85 at the file's temperature (ISA - 10 K at each
    # level), linear in log-pressure between the levels.
    p_levels = np.array([30000.0, 25000.0, 20000.0])
    t_levels = np.array([temperature_at_altitude_k(pressure_altitude_m(p)) - 10.0
                         for p in p_levels])
    for fl, tas in zip(flight['flight_levels'], flight['level_tas_mps'], strict=True):
        p = pressure_at_altitude_pa(fl * 30.48)
        t = np.interp(np.log(p), np.log(p_levels[::-1]), t_levels[::-1])
        assert tas == pytest.approx(tas_from_mach(0.85, float(t), p), abs=0.05)
    for name in ('lower', 'upper'):
        np.testing.assert_allclose(
            doc[name]['tas_mps'], np.interp(doc[name]['flight_level'],
                                            flight['flight_levels'], flight['level_tas_mps']),
            atol=0.006)
    # --levels reads the levels asked for only.
    two = tmp_path / 'two.json'
    assert main(['plan', '--input', str(path), '--levels', '300,250', '--aircraft', 'A359',
                 *QUICK, '-o', str(two)]) == 0
    assert json.loads(two.read_text())['forecast']['levels_pa'] == [30000.0, 25000.0]
    # --level alone: a 3-D plan on that one level, at its own flight level and temperature.
    one = tmp_path / 'one.json'
    assert main(['plan', '--input', str(path), '--level', '250', '--aircraft', 'A359',
                 *QUICK, '-o', str(one)]) == 0
    doc = json.loads(one.read_text())
    assert doc['forecast']['level_pa'] == 25000.0 and set(doc['lower']['flight_level']) == {340}
    t_250 = temperature_at_altitude_k(pressure_altitude_m(25000.0)) - 10.0
    assert doc['settings']['flight']['level_tas_mps'] == [
        pytest.approx(tas_from_mach(0.85, t_250, 25000.0), abs=0.05)]
    assert main(['plan', '--input', str(path), '--level', '250', '--levels', '300,200',
                 '--aircraft', 'A359', *QUICK]) == 2


def test_report_refuses_a_profile_that_is_not_one_value_per_node(fuel_plan, tmp_path, capsys):
    doc, _ = fuel_plan
    bad = json.loads(json.dumps(doc))
    bad['upper']['fuel_kg'] = bad['upper']['fuel_kg'][:-1]
    path = tmp_path / 'bad.json'
    path.write_text(json.dumps(bad))
    code, out = _run(['report', str(path), '-o', str(tmp_path / 'r')], capsys)
    n = len(bad['upper']['path'])
    assert code == 2
    assert out.err == (f'interval_planner: error: upper/fuel_kg: {n - 1} values for {n} '
                       'nodes, expected one per node\n')


@pytest.mark.parametrize('fields, expected', [
    ({'aircraft': 'A359', 'mach': 0.99},
     r'^mach=0\.99, expected a Mach number in 0\.\.0\.89 \(the A359 MMO\)$'),
    ({'aircraft': 'A359', 'mass_kg': 10.0},
     r'^mass_kg=10, expected a mass in the A359 OEW\.\.MTOW'),
    ({'aircraft': 'A359', 'fl_max': 500}, r'^level at 15240 m \(FL500\), expected a level at '
     r'most the A359 ceiling'),
    ({'level_rule': 'odd'}, r"^allowed='odd', expected one of any, semicircular$"),
])
def test_a_bad_3d_request_is_refused_before_planning_in_one_line(fields, expected):
    from grey_quant import quantify
    from interval_planner.errors import PlannerError
    from interval_planner.jobs import plan_request
    from interval_planner.planner import PlannerConfig
    from tests.conftest import random_ensemble

    ens = random_ensemble(np.random.default_rng(3), n_members=3).replace(level_pa=25_000.0)
    request = PlanRequest('bad', (41.0, -10.0), (43.0, -5.0), **fields)
    with pytest.raises(PlannerError, match=expected) as info:
        plan_request(request, quantify(ens), PlannerConfig(dlat_deg=0.5, dlon_deg=0.5,
                                                           fanout=2))
    assert '\n' not in str(info.value)


def test_the_3d_result_is_the_flight_planners_plans(tmp_path):
    """plan_request's four 3-D paths are plan_flight's: the interval on the stack, the
    mean-wind and no-wind paths each on the stack of that one wind (the result plans those
    two as a two-member ensemble, one sweep each)."""
    from grey_quant.quantify import quantify_stack
    from interval_planner import flight, plan3d
    from interval_planner.flight_cli import synthetic_stack
    from interval_planner.jobs import plan_request
    from interval_planner.planner import PlannerConfig
    from wind_ingest import SyntheticJet

    levels = quantify_stack(synthetic_stack(SyntheticJet(n_members=8)))
    config = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=6)
    request = PlanRequest('same', (30.0, -90.0), (60.0, 10.0), aircraft='A359',
                          objective='fuel')
    result = plan_request(request, levels, config)
    spec = flight.FlightSpec('A359', objective='fuel')
    interval = flight.plan_flight(levels, spec, (30.0, -90.0), (60.0, 10.0), config)
    expected = {'lower': interval.lower, 'upper': interval.upper,
                'mean': flight.plan_flight(plan3d.mean_stack(levels), spec, (30.0, -90.0),
                                           (60.0, 10.0), config).lower,
                'no_wind': flight.plan_flight(plan3d.calm_stack(levels), spec, (30.0, -90.0),
                                              (60.0, 10.0), config).lower}
    for name, want in expected.items():
        got = getattr(result, name)
        assert got.time_s == want.time_s and got.fuel_total_kg == want.fuel_kg_total, name
        np.testing.assert_array_equal(got.rows, want.level_path.path.rows)
        np.testing.assert_array_equal(got.flight_level, want.flight_levels)
        np.testing.assert_array_equal(got.fuel_kg, want.fuel_kg)
        np.testing.assert_array_equal(got.node_time_s, want.node_time_s)
    trips = [want.fuel_kg_total for want in expected.values()]
    assert result.settings['fuel_breakdown']['trip_kg'] == max(trips)
    assert result.settings['block_fuel_kg'] == pytest.approx(
        block_by_hand('A359', trips, result.settings['mass_kg']), rel=1e-12)


def test_a_3d_job_is_sized_by_its_flight_levels_before_planning():
    from grey_quant.quantify import quantify_stack
    from interval_planner.errors import PlannerError
    from interval_planner.flight_cli import synthetic_stack
    from interval_planner.jobs import plan_request
    from interval_planner.planner import PlannerConfig
    from interval_planner.scheduler import Limits, job_size
    from wind_ingest import SyntheticJet

    levels = quantify_stack(synthetic_stack(SyntheticJet(n_members=4)))
    config = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=3)
    two_d = job_size(levels[0], config).memory_bytes
    # FL301 (300 hPa) .. FL386 (200 hPa): from FL310 (FL301 rounded up to FL10, above the
    # fuel table's FL197) every 20 to FL386: FL310, 330, 350, 370, 4 flight levels (the
    # forecast's span every 20 from FL301 would count 5).
    limits = Limits(max_job_bytes=7 * two_d // 2)
    request = PlanRequest('big', (30.0, -90.0), (60.0, 10.0), aircraft='A359')
    with pytest.raises(PlannerError, match=r'^refused before planning: estimated memory '
                       r'[0-9.]+ MiB \(4 flight levels\), expected at most [0-9.]+ MiB '
                       r'\(max_job_mb\)$'):
        plan_request(request, levels, config, limits=limits)
    # The same limits plan the 2-D request on one level, and the 3-D one on two levels
    # (FL301 .. FL340: 2 flight levels).
    plain = PlanRequest('small', (30.0, -90.0), (60.0, 10.0))
    assert plan_request(plain, levels[0], config, limits=limits).lower.flight_level is None
    two = plan_request(request, levels[:2], config, limits=limits)
    assert set(two.lower.flight_level) <= {310, 330}


def test_cost_index_reaches_the_plan_and_a_negative_one_is_refused(tmp_path, capsys):
    """--cost-index is the request's cost index (issue #23 review, 1): the plan's cost is
    fuel + CI x minutes, so at CI 30 the sweep's cost exceeds the trip fuel by about
    30 kg x the flight's minutes; at CI 0 it is the fuel."""
    costs = {}
    for ci in ('0', '30'):
        out = tmp_path / f'ci{ci}.json'
        assert main(['plan', '--synthetic', '--aircraft', 'A359', '--objective', 'cost',
                     '--cost-index', ci, *QUICK, '-o', str(out)]) == 0
        doc = json.loads(out.read_text())
        assert doc['settings']['cost_index_kg_per_min'] == float(ci)
        assert doc['settings']['flight']['cost_index_kg_per_min'] == float(ci)
        lower = doc['lower']
        costs[ci] = (doc['settings']['flight']['lower_sweep_cost'], lower['fuel_kg'][-1],
                     lower['time_s'] / 60.0)
    cost, fuel, minutes = costs['0']
    assert cost == pytest.approx(fuel, rel=0.01)
    cost, fuel, minutes = costs['30']
    assert cost == pytest.approx(fuel + 30.0 * minutes, rel=0.01)
    assert cost - fuel > 20.0 * minutes
    # A cost index alone asks for the 3-D plan (a profile per node).
    out = tmp_path / 'alone.json'
    assert main(['plan', '--synthetic', '--cost-index', '5', *QUICK, '-o', str(out)]) == 0
    assert 'flight_level' in json.loads(out.read_text())['lower']
    capsys.readouterr()
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt\nF1,"30,-90","60,10",\n')
    for argv in (['plan', '--synthetic'], ['fleet', '--synthetic', '--flights', str(flights)]):
        code, out = _run([*argv, '--aircraft', 'A359', '--objective', 'cost',
                          '--cost-index', '-1', *QUICK, '-o', str(tmp_path / 'neg')], capsys)
        assert code == 2, argv
        assert out.err.count('\n') == 1 and 'cost_index=-1' in out.err, argv
    assert not (tmp_path / 'neg').exists()


def test_fleet_carries_the_cost_index(tmp_path, capsys):
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt,aircraft\nF1,"30,-90","60,10",,A359\n')
    out = tmp_path / 'results.jsonl'
    assert main(['fleet', '--synthetic', '--flights', str(flights), '--objective', 'cost',
                 '--cost-index', '30', *QUICK, '-o', str(out)]) == 0
    doc = json.loads(out.read_text().splitlines()[0])
    assert doc['settings']['cost_index_kg_per_min'] == 30.0
    cost = doc['settings']['flight']['lower_sweep_cost']
    lower = doc['lower']
    assert cost == pytest.approx(lower['fuel_kg'][-1] + 30.0 * lower['time_s'] / 60.0,
                                 rel=0.01)
    capsys.readouterr()


def test_a_mach_and_a_tas_together_are_refused_in_one_line(tmp_path, capsys):
    from interval_planner.plan3d import flight_spec
    from interval_planner.planner import PlannerConfig

    request = PlanRequest('r', (30.0, -90.0), (60.0, 10.0), aircraft='A359', mach=0.8,
                          tas_mps=450.0 * MPS_PER_KT)
    with pytest.raises(ParameterError, match=r'^mach=0.8 and tas_mps=231.5[0-9]*, expected '
                                             r'exactly one speed rule'):
        flight_spec(request, PlannerConfig())
    # One of them alone is that speed rule.
    assert flight_spec(dataclasses.replace(request, tas_mps=None), PlannerConfig()).mach == 0.8
    spec = flight_spec(dataclasses.replace(request, mach=None), PlannerConfig())
    assert spec.mach is None and spec.tas_mps == pytest.approx(450.0 * MPS_PER_KT)
    code, out = _run(['plan', '--synthetic', '--aircraft', 'A359', '--mach', '0.8',
                      '--tas-kt', '450', *QUICK, '-o', str(tmp_path / 'p')], capsys)
    # The command line names the values as given (kt), not in SI.
    assert code == 2 and out.err.count('\n') == 1 and '--mach 0.8 and --tas-kt 450' in out.err
    assert not (tmp_path / 'p').exists()


def test_a_fleet_line_with_a_tas_flies_it_beside_the_run_mach(tmp_path):
    # --mach is the speed rule of lines without a TAS cell; a line with one flies its TAS
    # (the pair was refused for every such line).
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt,aircraft\n'
                       'M,"30,-90","60,10",,A359\n'
                       'T,"30,-90","60,10",450,A359\n')
    out = tmp_path / 'results.jsonl'
    assert main(['fleet', '--synthetic', '--flights', str(flights), '--mach', '0.82',
                 *QUICK, '-o', str(out)]) == 0
    docs = {d['request_id']: d for d in map(json.loads, out.read_text().splitlines())}
    assert docs['M']['status'] == docs['T']['status'] == 'ok'
    assert docs['M']['lower']['mach'][0] == 0.82
    assert 'mach' not in docs['T']['lower']
    np.testing.assert_allclose(docs['T']['lower']['tas_mps'], 450.0 * MPS_PER_KT, atol=0.005)


def test_one_n_group_rounding_for_2d_and_3d_item15():
    # Half knots round up in both (round() would give N0450 and N0002: half to even).
    from interval_planner.outputs.flightplan import speed_level_group

    for kt, group in ((450.5, 'N0451'), (2.5, 'N0003'), (451.5, 'N0452'), (450.49, 'N0450')):
        tas = kt * MPS_PER_KT
        assert speed_group(None, tas) == group, kt
        assert speed_level_group(tas, 30_000.0) == f'{group}F300', kt


def test_levels_option_reads_as_the_ingest_node_and_inspect_do(tmp_path, capsys):
    # ``all``: every level (the synthetic forecast's three); a level twice is refused.
    out = tmp_path / 'all.json'
    assert main(['plan', '--synthetic', '--levels', 'all', '--dlat', '0.5', '--dlon', '1',
                 '--fanout', '3', '--quiet', '-o', str(out)]) == 0
    assert json.loads(out.read_text())['settings']['levels_pa'] == [30000.0, 25000.0, 20000.0]
    capsys.readouterr()
    for levels, message in (('250,250', '250 hPa given twice'), ('x', "'x'"),
                            ('0', 'level 0.0, expected a pressure'), ('', 'or all')):
        with pytest.raises(SystemExit) as exit_:
            main(['plan', '--synthetic', '--levels', levels, '-o', str(tmp_path / 'bad')])
        code, err = exit_.value.code, capsys.readouterr()
        assert code == 2 and err.err.count('\n') == 1 and message in err.err, levels


def test_job_sizing_counts_the_flight_planners_levels():
    from grey_quant.quantify import quantify_stack
    from interval_planner.flight import FlightSpec
    from interval_planner.flight_cli import synthetic_stack
    from interval_planner.plan3d import flight_level_count
    from wind_ingest import SyntheticJet

    levels = quantify_stack(synthetic_stack(SyntheticJet(n_members=4),
                                            levels_hpa=(500.0, 300.0, 200.0)))
    # 500 hPa is FL183, below the fuel table's FL197: with an aircraft from FL200 (FL197
    # rounded up), every 20 to FL386: FL200 .. FL380, 10 levels; without one from FL190
    # (FL183 rounded up): FL190 .. FL370, 10 levels, every 40: FL190 .. FL350, 5.
    assert flight_level_count(levels, FlightSpec('A359')) == 10
    assert flight_level_count(levels, FlightSpec(None, tas_mps=230.0)) == 10
    assert flight_level_count(levels, FlightSpec(None, tas_mps=230.0, fl_step=40)) == 5
    assert flight_level_count(levels, FlightSpec('A359', fl_min=330, fl_max=370)) == 3


def test_summary_coverage_of_a_fuel_or_cost_plan_is_against_its_bracket():
    from interval_planner.summary import members_line

    def path(fuel, time_s):
        return {'fuel_kg': [0.0, fuel], 'time_s': time_s, 'flight_level': [350, 350]}

    # Lower: 1000 kg in 3600 s, upper 1200 kg in 4000 s; members (fuel, time) below.
    doc = {'lower': path(1000.0, 3600.0), 'upper': path(1200.0, 4000.0),
           'members': [path(1100.0, 3700.0), path(1250.0, 3500.0), path(900.0, 3600.0)],
           'coverage': {'members_inside': 1, 'members': 3},
           'settings': {'plan_3d': True, 'objective': 'fuel'}}
    # Fuel: only 1100 kg is in [1000, 1200].
    assert members_line(doc) == ('members: 3500 .. 3700 s; coverage 1 of 3 inside the fuel '
                                 'bracket [1000, 1200] kg (trip fuel, of the lower and upper '
                                 'paths)')
    # Cost at CI 60 kg/min (fuel + time_s kg): 4600 .. 5200; members 4800, 4750, 4500.
    doc['settings'].update(objective='cost', cost_index_kg_per_min=60.0)
    assert members_line(doc) == ('members: 3500 .. 3700 s; coverage 2 of 3 inside the cost '
                                 'bracket [4600, 5200] kg (fuel + 60 kg/min x time, of the '
                                 'lower and upper paths)')
    # Time: the document's own count against [T_lo, T_hi].
    doc['settings']['objective'] = 'time'
    assert members_line(doc).endswith('coverage 1 of 3 inside [T_lo, T_hi]')


def test_the_summary_says_the_thrust_warnings(fuel_plan):
    # The A359 at 0.85 MTOW and Mach 0.85: OpenAP's drag exceeds its maximum cruise thrust
    # (docs/aircraft.md); the plan says so in settings.flight.warnings, and the summary
    # prints each, one line, where an operator reads it.
    from interval_planner.summary import summary

    doc, _ = fuel_plan
    warnings = doc['settings']['flight']['warnings']
    assert warnings and all('thrust' in w for w in warnings)
    text = summary(doc).splitlines()
    assert [line for line in text if line.startswith('warning: ')] == [
        f'warning: {w}' for w in warnings]
