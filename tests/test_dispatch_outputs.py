"""Dispatch outputs: ISA flight levels, Item 15 routes and their rounding cost, the route-time
evaluator, waypoint tables, KML, and the chart projection of the map."""

import csv
import json
import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from datetime import UTC, datetime, timedelta
from types import SimpleNamespace

import numpy as np
import pytest
import shapely
from matplotlib.image import imread

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.geodesy import great_circle_distance_m
from interval_planner.outputs import (
    MeanWind,
    arinc424_code,
    flight_level,
    flight_plan,
    icao_point,
    item15,
    pressure_altitude_m,
    round_route,
    rounding_costs,
    speed_level_group,
    to_kml,
    waypoint_rows,
    write_report,
)
from interval_planner.outputs.figures import ChartProjection, format_lat, format_lon, map_figure
from interval_planner.outputs.flightplan import WAYPOINT_COLUMNS, hours_minutes_seconds
from interval_planner.outputs.isa import pressure_at_altitude_pa
from interval_planner.outputs.kml import KML_NAMESPACE
from interval_planner.settings import MPS_PER_KT
from interval_planner.wire import forecast_info, result_to_doc
from msgs_json import decode, encode
from tests.plan3d_docs import ALTITUDE_ROUNDING_M, fl_altitude_m, plan_doc_3d
from tests.route_integral import evaluate_route
from wind_ingest import SyntheticJet, synthetic_ensemble

CONFIG = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=5)
TAS_MPS = 400 * MPS_PER_KT
PATHS = ('lower', 'upper', 'mean', 'no_wind')


@pytest.fixture(scope='module')
def ensemble():
    return synthetic_ensemble(SyntheticJet(n_members=8))


@pytest.fixture(scope='module')
def doc(ensemble):
    result = plan(quantify(ensemble), (30, -90), (60, 10), CONFIG, ensemble=ensemble)
    info = forecast_info(ensemble)
    return decode(encode(result_to_doc(result, 'dispatch', info)))


# --- ISA ----------------------------------------------------------------------------------

# Pressure [Pa] -> geopotential pressure altitude [m]: U.S. Standard Atmosphere 1976 / ICAO
# Doc 7488 tables (identical below 32 km), rounded to the metre.
ISA_TABLE = [(101_325.0, 0), (100_000.0, 111), (85_000.0, 1457), (70_000.0, 3012),
             (50_000.0, 5574), (30_000.0, 9164), (25_000.0, 10_363), (20_000.0, 11_784),
             (10_000.0, 16_180), (5_000.0, 20_576), (1_000.0, 31_055)]


@pytest.mark.parametrize(('pressure_pa', 'altitude_m'), ISA_TABLE,
                         ids=[f'{p / 100:g}hPa' for p, _ in ISA_TABLE])
def test_isa_pressure_altitude_matches_the_tables(pressure_pa, altitude_m):
    assert pressure_altitude_m(pressure_pa) == pytest.approx(altitude_m, abs=0.6)
    back = pressure_at_altitude_pa(pressure_altitude_m(pressure_pa))
    assert back == pytest.approx(pressure_pa, rel=1e-12)


def test_isa_layer_bases_and_flight_levels():
    assert pressure_at_altitude_pa(11_000.0) == pytest.approx(22_632.1, abs=0.1)
    assert pressure_at_altitude_pa(20_000.0) == pytest.approx(5_474.9, abs=0.1)
    # 250 hPa = 33 999 ft -> FL340; 300 hPa = 30 065 ft -> FL300 (nearest 10).
    assert [flight_level(p) for p in (25_000.0, 30_000.0, 20_000.0, 50_000.0)] == \
        [340, 300, 390, 180]
    assert flight_level(30_000.0, step=1) == 301


@pytest.mark.parametrize('pressure_pa', [0.0, -5.0, math.nan, 500.0],
                         ids=['zero', 'negative', 'nan', 'above-32km'])
def test_isa_refuses_pressures_outside_its_layers(pressure_pa):
    with pytest.raises(ValueError, match='pressure'):
        pressure_altitude_m(pressure_pa)


# --- Item 15 --------------------------------------------------------------------------------

@pytest.mark.parametrize(('lat', 'lon', 'icao', 'short'), [
    (55, -50, '55N050W', '5550N'), (55.5, -50, '5530N05000W', None),
    (55, -150, '55N150W', '55N50'), (55, 20, '55N020E', '5520E'), (-35, 20, '35S020E', '3520S'),
    (-35, -60, '35S060W', '3560W'), (30, -90, '30N090W', '3090N'),
    (47.25, -52.75, '4715N05245W', None)],
    ids=['whole', 'half', 'lon-over-100', 'north-east', 'south-east', 'south-west', 'paper',
         'minutes'])
def test_icao_point_forms_and_arinc424_shorthand(lat, lon, icao, short):
    assert icao_point(lat, lon) == icao
    assert arinc424_code(lat, lon) == short


def test_round_route_rounds_meridian_crossings_only():
    # A straight line in lat/lon from (30.3, -65) to (52.9, -5): crossings at -60..-10.
    lon = np.linspace(-65, -5, 121)
    lat = np.linspace(30.3, 52.9, lon.size)
    path = np.column_stack([lat, lon])
    exact = np.interp([-60, -50, -40, -30, -20, -10], lon, lat)
    whole = round_route(path)
    assert [f.kind for f in whole] == ['origin'] + ['meridian'] * 6 + ['destination']
    assert [f.lon_deg for f in whole[1:-1]] == [-60, -50, -40, -30, -20, -10]
    assert [f.lat_deg for f in whole[1:-1]] == [math.floor(a + 0.5) for a in exact]
    assert (whole[0].lat_deg, whole[0].lon_deg) == (pytest.approx(30.3), -65)
    half = round_route(path, lat_step_deg=0.5)
    assert [f.lat_deg for f in half[1:-1]] == [math.floor(2 * a + 0.5) / 2 for a in exact]
    none = round_route(path, lat_step_deg=None)
    assert [f.lat_deg for f in none[1:-1]] == pytest.approx(exact)
    with pytest.raises(ValueError, match='lat_step_deg=0.25'):
        round_route(path, lat_step_deg=0.25)
    # Ties go north: 45.5 -> 46, 45.25 -> 45.5.
    tie = np.array([[45.0, -55.0], [46.0, -45.0]])
    assert round_route(tie)[1].lat_deg == 46 and round_route(tie, 0.5)[1].lat_deg == 45.5


ITEM15 = re.compile(r'^N\d{4}F\d{3}( (\d{2}[NS]\d{3}[EW]|\d{4}[NS]\d{5}[EW]))'
                    r'( DCT (\d{2}[NS]\d{3}[EW]|\d{4}[NS]\d{5}[EW]))+$')


def test_item15_of_every_path(doc):
    for name in PATHS:
        fp = flight_plan(doc[name]['path'], TAS_MPS, doc['forecast']['level_pa'])
        assert ITEM15.match(fp.item15), fp.item15
        assert fp.item15.startswith('N0400F340 30N090W DCT ')
        assert fp.item15.endswith(' DCT 60N010E')
        assert fp.item15.count(' DCT ') == 10  # 80W .. 0E: nine meridians, and the ends
    fixes = round_route(doc['mean']['path'])
    assert speed_level_group(TAS_MPS, None) is None
    assert item15(fixes, TAS_MPS, None).startswith('30N090W DCT ')  # no level: no group
    assert speed_level_group(TAS_MPS, 500.0) is None  # beyond the ISA layers
    assert speed_level_group(480 * MPS_PER_KT, 30_000.0) == 'N0480F300'


# --- the evaluator --------------------------------------------------------------------------

def uniform_wind(east_mps, north_mps=0.0, members=None):
    lat, lon = np.arange(-80.0, 81.0, 2.0), np.arange(-180.0, 181.0, 2.0)
    shape = (lat.size, lon.size) if members is None else (members, lat.size, lon.size)
    return SimpleNamespace(lat_deg=lat, lon_deg=lon, east_mps=np.full(shape, east_mps),
                           north_mps=np.full(shape, north_mps))


@pytest.mark.parametrize('points', [
    [(30, -90), (45, -40), (60, 10)], [(0, 170), (5, -170)], [(10, 10), (10, 10), (20, 30)],
    [(-40, 100), (35, -100)]], ids=['paper', 'antimeridian', 'zero-leg', 'long'])
def test_no_wind_gives_great_circle_distance_over_tas(points):
    times = evaluate_route(points, None, TAS_MPS)
    lat, lon = np.array(points, float).T
    legs = great_circle_distance_m(lat[:-1], lon[:-1], lat[1:], lon[1:])
    assert times.leg_distance_m == pytest.approx(legs, rel=1e-12)
    assert times.time_s == pytest.approx(legs.sum() / TAS_MPS, rel=1e-12)
    assert times.elapsed_s[-1] == pytest.approx(times.time_s, rel=1e-12)
    assert np.all(times.leg_tailwind_mps == 0) and np.all(times.leg_crosswind_mps == 0)


@pytest.mark.parametrize('model', ['paper', 'triangle'])
def test_uniform_wind_along_the_equator_and_across_a_meridian(model):
    d = great_circle_distance_m(0, -40, 0, 40)
    east = evaluate_route([(0, -40), (0, 40)], uniform_wind(30.0), 200.0, model)
    assert east.time_s == pytest.approx(d / 230.0, rel=1e-12)
    assert east.leg_tailwind_mps == pytest.approx([30.0], abs=1e-9)
    west = evaluate_route([(0, 40), (0, -40)], uniform_wind(30.0), 200.0, model)
    assert west.time_s == pytest.approx(d / 170.0, rel=1e-12)
    # Northbound along a meridian in a west wind: all crosswind (from the left).
    d = great_circle_distance_m(-20, 10, 20, 10)
    north = evaluate_route([(-20, 10), (20, 10)], uniform_wind(30.0), 200.0, model)
    speed = 200.0 if model == 'paper' else math.sqrt(200.0**2 - 30.0**2)
    assert north.time_s == pytest.approx(d / speed, rel=1e-9)
    assert north.leg_crosswind_mps == pytest.approx([30.0], abs=1e-9)


def test_ensemble_gives_one_time_per_member_and_headwinds_above_tas_are_unflyable():
    east = np.array([10.0, -20.0, 40.0])
    wind = uniform_wind(0.0, members=3)
    wind.east_mps[:] = east[:, None, None]
    times = evaluate_route([(0, -40), (0, 40)], wind, 200.0)
    d = great_circle_distance_m(0, -40, 0, 40)
    assert times.time_s == pytest.approx(d / (200.0 + east), rel=1e-12)
    assert times.leg_time_s.shape == (3, 1) and times.elapsed_s.shape == (3, 2)
    assert evaluate_route([(0, 40), (0, -40)], uniform_wind(250.0), 200.0).time_s == math.inf
    with pytest.raises(ValueError, match='antipodal'):
        evaluate_route([(0, 0), (0, 180)], None, 200.0)
    with pytest.raises(ValueError, match='ground_speed'):
        evaluate_route([(0, 0), (1, 1)], None, 200.0, 'straight')


@pytest.mark.parametrize(('config', 'rel'), [(CONFIG, 2e-3), (PlannerConfig(), 5e-4)],
                         ids=['0.5deg-links', 'paper-grid'])
@pytest.mark.parametrize('model', ['paper', 'triangle'])
def test_plan_re_evaluated_on_its_own_mean_wind(ensemble, config, rel, model):
    """The planner's mean-wind time against the evaluator on the same mean wind.

    They differ by design: the planner takes a link's time from the wind averaged at its two
    end nodes (Shepard-interpolated onto the planning grid) and the course at its start, in
    float32; the evaluator integrates 1 / ground speed every 10 km along the great circle
    with bilinear winds. The gap shrinks with the link length: measured 2e-5 .. 1.5e-4 on the
    paper's grid (0.25 deg links), up to 1.1e-3 on 0.5 deg links. Without wind only the
    planner's float32 link lengths differ (4e-8).
    """
    config = PlannerConfig(**{**config.__dict__, 'ground_speed': model})
    intervals = quantify(ensemble)
    for origin, destination in (((30, -90), (60, 10)), ((55, 0), (40, -70))):
        result = plan(intervals, origin, destination, config)
        for path, wind, tol in ((result.mean, MeanWind.of(intervals), rel),
                                (result.no_wind, None, 1e-6)):
            points = np.column_stack([path.lat_deg, path.lon_deg])
            t = evaluate_route(points, wind, config.tas_mps, model).time_s
            assert t == pytest.approx(path.time_s, rel=tol)


# --- waypoint tables, rounding cost, report files -------------------------------------------

def test_waypoint_rows_add_up(doc, ensemble):
    fp = flight_plan(doc['mean']['path'], TAS_MPS, 25_000.0, MeanWind.of(ensemble), 'paper')
    departure = datetime(2016, 1, 9, 6, 30, tzinfo=UTC)
    rows = waypoint_rows(fp, departure)
    assert [r['point'] for r in rows] == [f.name for f in fp.fixes]
    assert rows[0]['leg_nm'] == '' and rows[0]['eto_utc'] == '2016-01-09T06:30:00Z'
    assert sum(r['leg_nm'] for r in rows[1:]) == pytest.approx(
        fp.times.distance_m / 1852.0, abs=0.1 * len(rows))
    total = fp.times.time_s
    assert rows[-1]['eet'] == hours_minutes_seconds(total)
    eto = datetime.fromisoformat(rows[-1]['eto_utc'].replace('Z', '+00:00'))
    assert abs((eto - departure - timedelta(seconds=total)).total_seconds()) <= 0.5
    assert all(r['tailwind_kt'] > 0 for r in rows[1:])  # eastbound in the jet
    assert hours_minutes_seconds(3725.6) == '1:02:06'


def test_rounding_cost_is_small_and_measured_on_one_wind(doc, ensemble):
    plans, costs = rounding_costs(doc, MeanWind.of(ensemble))
    assert set(plans) == set(costs) == set(PATHS)
    for name, c in costs.items():
        # Whole degrees move a point at most 30' of latitude: a few minutes at most.
        assert abs(c.whole_time_s - c.exact_time_s) < 300, name
        assert abs(c.half_time_s - c.exact_time_s) < abs(c.whole_time_s - c.exact_time_s) + 60
        # The table is the path itself, cut at the filed points.
        assert plans[name].times.time_s == pytest.approx(c.path_time_s, rel=1e-12)
    # The mean path on its own (ensemble-mean) wind, the no-wind path in still air: the
    # plan's times (the lower and upper fly on the mean here: a MeanWind has no intervals).
    assert costs['mean'].path_time_s == pytest.approx(doc['mean']['time_s'], abs=0.05)
    assert costs['no_wind'].path_time_s == pytest.approx(doc['no_wind']['time_s'], abs=0.05)
    assert costs['lower'].path_time_s > doc['lower']['time_s'] + 60
    still = rounding_costs(doc, None)[1]['mean']
    assert still.path_time_s == pytest.approx(
        doc['mean']['distance_m'] / doc['settings']['tas_mps'], rel=1e-6)


def test_report_writes_item15_waypoints_and_kml(tmp_path, doc, ensemble):
    files = write_report(doc, tmp_path, MeanWind.of(ensemble), dpi=50)
    assert imread(files['map']).shape[:2] == (360, 600)
    assert imread(files['times']).shape[:2] == (240, 450)
    lines = files['item15'].read_text().splitlines()
    assert [line.split()[0] for line in lines] == list(PATHS)
    assert all(ITEM15.match(line.split(maxsplit=1)[1]) for line in lines)
    for name in PATHS:
        with files[f'waypoints_{name}'].open(newline='') as f:
            rows = list(csv.DictReader(f))
        assert tuple(rows[0]) == WAYPOINT_COLUMNS
        assert rows[0]['eto_utc'] == '2016-01-09T00:00:00Z'  # the forecast's valid time
        assert rows[-1]['point'] == '60N010E'
    summary = files['summary'].read_text()
    assert 'N0400F340 30N090W DCT' in summary and 'rounding cost' in summary
    assert "Departure: the forecast's valid time" in summary
    assert '| point | ARINC 424 |' in summary and 'FL340' in summary
    assert files['kml'].read_text().startswith('<?xml')
    with pytest.raises(ValueError, match='dpi=0'):
        write_report(doc, tmp_path / 'x', dpi=0)
    with pytest.raises(ValueError, match='no timezone'):
        write_report(doc, tmp_path / 'x', departure=datetime(2016, 1, 9))  # noqa: DTZ001


def test_report_without_level_or_wind_says_so(tmp_path, doc):
    bare = {**doc, 'forecast': {**doc['forecast'], 'level_pa': None, 'valid_time': None}}
    files = write_report(bare, tmp_path)
    assert files['item15'].read_text().splitlines()[0].split()[1] == '30N090W'
    summary = files['summary'].read_text()
    assert 'no pressure level' in summary and 'still air' in summary and 'no ETO' in summary
    with files['waypoints_mean'].open(newline='') as f:
        assert all(r['eto_utc'] == '' for r in csv.DictReader(f))


def test_cli_report_dpi(tmp_path, doc):
    result = tmp_path / 'plan.json'
    result.write_text(json.dumps(doc))
    run = [sys.executable, '-m', 'interval_planner', 'report', str(result), '-o',
           str(tmp_path / 'rep'), '--quiet']
    proc = subprocess.run([*run, '--dpi', '40'], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert imread(tmp_path / 'rep' / 'map.png').shape[:2] == (288, 480)
    assert (tmp_path / 'rep' / 'routes.kml').exists()
    bad = subprocess.run([*run, '--dpi', '-1'], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and 'dpi=-1' in bad.stderr


# --- KML ------------------------------------------------------------------------------------

def _coordinates(element, ns):
    text = element.find('.//k:coordinates', ns).text
    return [tuple(float(v) for v in c.split(',')[:2]) for c in text.split()]


def test_kml_parses_back_with_the_paths(doc, ensemble):
    plans, _ = rounding_costs(doc, MeanWind.of(ensemble))
    departure = datetime(2016, 1, 9, tzinfo=UTC)
    root = ET.fromstring(to_kml(doc, plans, departure).kml())
    ns = {'k': KML_NAMESPACE}
    assert root.tag == f'{{{KML_NAMESPACE}}}kml'
    document = root.find('k:Document', ns)
    folders = {f.find('k:name', ns).text: f for f in document.findall('k:Folder', ns)}
    assert set(folders) == {'Paths', 'Trajectory interval band',
                            *(f'Filed route: {n}' for n in PATHS)}
    lines = {p.find('k:name', ns).text: p for p in folders['Paths'].findall('k:Placemark', ns)}
    assert list(lines) == list(PATHS)
    for name, placemark in lines.items():
        assert placemark.find('k:LineString', ns) is not None
        assert _coordinates(placemark, ns) == [(lon, lat) for lat, lon in doc[name]['path']]
        assert f"{doc[name]['time_s']:.0f} s" in placemark.find('k:description', ns).text
    band = folders['Trajectory interval band'].find('k:Placemark', ns)
    polygons = band.findall('k:MultiGeometry/k:Polygon', ns)
    assert polygons  # one per stretch where the two paths differ
    lower = [(lon, lat) for lat, lon in doc['lower']['path']]
    upper = [(lon, lat) for lat, lon in doc['upper']['path']]
    for polygon in polygons:
        ring = _coordinates(polygon.find('k:outerBoundaryIs', ns), ns)
        assert ring[0] == ring[-1] and shapely.is_valid(shapely.Polygon(ring))
        assert all(p in lower or p in upper or all(  # a node, or where the paths cross
            shapely.LineString(line).distance(shapely.Point(p)) < 1e-9
            for line in (lower, upper)) for p in ring)
    fill = root.find(".//k:Style[@id='" + band.find('k:styleUrl', ns).text.lstrip('#')
                     + "']/k:PolyStyle/k:color", ns).text
    assert 0 < int(fill[:2], 16) < 255  # semi-transparent (aabbggrr)
    points = folders['Filed route: mean'].findall('k:Placemark', ns)
    assert [p.find('k:name', ns).text for p in points] == [f.name for f in plans['mean'].fixes]
    last = points[-1].find('k:description', ns).text
    assert 'EET ' in last and 'ETO 2016-01-09T' in last
    ends = {p.find('k:name', ns).text: _coordinates(p, ns)
            for p in document.findall('k:Placemark', ns)}
    assert ends == {'Origin': [(-90.0, 30.0)], 'Destination': [(10.0, 60.0)]}


def _coordinates_3d(element, ns):
    text = element.find('k:coordinates', ns).text
    return [tuple(float(v) for v in c.split(',')) for c in text.split()]


def _children(element):
    return [child.tag.split('}')[1] for child in element]


def test_a_2d_plans_kml_has_no_altitude(doc, ensemble):
    plans, _ = rounding_costs(doc, MeanWind.of(ensemble))
    root = ET.fromstring(to_kml(doc, plans, datetime(2016, 1, 9, tzinfo=UTC)).kml())
    ns = {'k': KML_NAMESPACE}
    assert root.find('.//k:altitudeMode', ns) is None  # clampToGround, KML's default
    for element in root.iter(f'{{{KML_NAMESPACE}}}coordinates'):
        assert {c.split(',')[2] for c in element.text.split()} == {'0.0'}  # simplekml's 0
    for line in root.iter(f'{{{KML_NAMESPACE}}}LineString'):
        assert line.find('k:tessellate', ns).text == '1'


def test_a_3d_plans_kml_flies_its_paths_and_points_at_their_levels():
    """KML: a 3-D plan's paths are lon,lat,alt with altitudeMode absolute (before the
    coordinates, as the KML 2.2 schema orders them), alt the node's altitude, FL x 100 ft by
    hand; each filed point at the level its description files; band and ends on the
    ground."""
    from interval_planner.outputs.report import profile_plans

    doc = plan_doc_3d((30, -90), (60, 10), request_id='kml-3d')
    assert len(set(doc['lower']['flight_level'])) > 1
    plans = profile_plans(doc)
    root = ET.fromstring(to_kml(doc, plans, datetime(2016, 1, 9, tzinfo=UTC)).kml())
    ns = {'k': KML_NAMESPACE}
    document = root.find('k:Document', ns)
    folders = {f.find('k:name', ns).text: f for f in document.findall('k:Folder', ns)}
    lines = {p.find('k:name', ns).text: p.find('k:LineString', ns)
             for p in folders['Paths'].findall('k:Placemark', ns)}
    assert list(lines) == list(PATHS)
    for name, line in lines.items():
        assert _children(line) == ['altitudeMode', 'coordinates']  # no tessellate
        assert line.find('k:altitudeMode', ns).text == 'absolute'
        coords = np.array(_coordinates_3d(line, ns))
        assert coords[:, :2].tolist() == [[lon, lat] for lat, lon in doc[name]['path']]
        assert coords[:, 2].tolist() == doc[name]['altitude_m']
        np.testing.assert_allclose(coords[:, 2], fl_altitude_m(doc[name]['flight_level']),
                                   rtol=0, atol=ALTITUDE_ROUNDING_M)
    for name in PATHS:
        placemarks = folders[f'Filed route: {name}'].findall('k:Placemark', ns)
        assert [p.find('k:name', ns).text for p in placemarks] == [
            f.name for f in plans[name].fixes]
        levels = []
        for placemark in placemarks:
            point = placemark.find('k:Point', ns)
            assert _children(point) == ['altitudeMode', 'coordinates']
            assert point.find('k:altitudeMode', ns).text == 'absolute'
            ((_, _, alt),) = _coordinates_3d(point, ns)
            (fl,) = re.findall(r'; FL(\d{3})', placemark.find('k:description', ns).text)
            assert abs(alt - fl_altitude_m(int(fl))) <= ALTITUDE_ROUNDING_M
            levels.append(int(fl))
        # the origin files the first link's level, the destination the level arrived at
        assert levels[0] == doc[name]['flight_level'][1]
        assert levels[-1] == doc[name]['flight_level'][-1]
    band = folders['Trajectory interval band']
    assert band.find('.//k:Polygon', ns) is not None
    assert band.find('.//k:altitudeMode', ns) is None  # draped on the ground
    ends = {p.find('k:name', ns).text: p for p in document.findall('k:Placemark', ns)}
    for role, k, verb in (('Origin', 0, 'leaves at'), ('Destination', -1, 'arrives at')):
        assert ends[role].find('.//k:altitudeMode', ns) is None
        text = ends[role].find('k:description', ns).text
        assert f"lower path (T_lo) {verb} FL{doc['lower']['flight_level'][k]:03d}" in text
        assert f"no-wind path {verb} FL{doc['no_wind']['flight_level'][k]:03d}" in text


# --- the chart ------------------------------------------------------------------------------

@pytest.mark.parametrize(('lon', 'text'), [(-80, '80W'), (10, '10E'), (0, '0'), (190, '170W'),
                                           (180, '180'), (-7.5, '7.5W')])
def test_longitude_labels(lon, text):
    assert format_lon(lon) == text


def test_latitude_labels():
    assert [format_lat(v) for v in (40, -12.5, 0)] == ['40N', '12.5S', '0']


def test_chart_projection_is_conformal_with_its_standard_parallels():
    proj = ChartProjection(30, 70, -90, 10)
    assert (proj.lat_1, proj.lat_2, proj.lon_0) == (pytest.approx(36.6667, abs=1e-4),
                                                    pytest.approx(63.3333, abs=1e-4), -40)
    lon, lat = np.array([-90.0, -40.0, 10.0, -40.0]), np.array([30.0, 36.6667, 63.3333, 70.0])
    factors = proj.proj.get_factors(lon, lat)
    # Conformal: the same scale along meridians and parallels, no angular distortion (PROJ
    # computes the factors by finite differences, hence the tolerances).
    assert np.allclose(factors.meridional_scale, factors.parallel_scale, rtol=1e-5)
    assert np.allclose(factors.angular_distortion, 0, atol=1e-5)
    assert np.allclose(factors.parallel_scale[1:3], 1, atol=1e-5)  # true on the parallels
    # The map's north at a point: along the projected meridian.
    u, v = proj.vectors(np.array([-80.0]), np.array([50.0]), np.array([0.0]), np.array([1.0]))
    x0, y0 = proj(-80.0, 50.0)
    x1, y1 = proj(-80.0, 51.0)
    assert np.degrees(np.arctan2(v, u))[0] == pytest.approx(
        np.degrees(np.arctan2(y1 - y0, x1 - x0)), abs=0.1)
    assert 'Mercator' in ChartProjection(-20, 20, 0, 60).name  # symmetric: a cylinder


def test_map_reads_like_a_chart(doc, ensemble):
    fig = map_figure(doc, MeanWind.of(ensemble))
    fig.canvas.draw()
    ax = fig.axes[0]
    bottom = [t.get_text() for t in ax.get_xticklabels()]
    left = [t.get_text() for t in ax.get_yticklabels()]
    assert '80W' in bottom and '10W' in bottom and all(re.fullmatch(r'\d+[EW]?', t)
                                                       for t in bottom)
    assert '30N' in left and all(re.fullmatch(r'\d+N', t) for t in left)
    title = fig.get_suptitle()
    assert 'valid 2016-01-09 00:00 UTC' in title and '250 hPa (FL340)' in title
    assert 'synthetic:seed=2016' in title
    assert 'Lambert conformal conic' in fig.get_supxlabel()
    assert ax.get_legend() is None and len(fig.legends) == 1  # off the route
    renderer = fig.canvas.get_renderer()
    legend_box = fig.legends[0].get_window_extent(renderer)
    assert not legend_box.overlaps(ax.get_window_extent(renderer))
