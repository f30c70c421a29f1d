"""Outputs: figures (looked at by pixel), GeoJSON and route strings parsed back, the report."""

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from matplotlib.image import imread

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.outputs import (
    MeanWind,
    format_position,
    parse_route_string,
    route_string,
    to_geojson,
    write_report,
)
from interval_planner.outputs.coastlines import coastlines
from interval_planner.outputs.exports import thin_path
from interval_planner.wire import result_to_doc
from msgs_json import decode, encode
from tests.plan3d_docs import (
    ALTITUDE_ROUNDING_M,
    PATHS,
    fl_altitude_m,
    plan_doc_3d,
    without_profile,
)
from wind_ingest import SyntheticJet, synthetic_ensemble

CONFIG = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=5)


@pytest.fixture(scope='module')
def ensemble():
    return synthetic_ensemble(SyntheticJet(n_members=8))


def plan_doc(ensemble, origin, destination):
    result = plan(quantify(ensemble), origin, destination, CONFIG, ensemble=ensemble)
    return decode(encode(result_to_doc(result, 'test')))


def colour_pixels(png, colour, tol=0.06):
    image = imread(png)[..., :3]
    return int((np.abs(image - np.array(to_rgb(colour))).max(axis=-1) < tol).sum())


@pytest.mark.slow  # two reports drawn in full: about 3 s each
@pytest.mark.parametrize(('origin', 'destination'), [((30, -90), (60, 10)), ((55, 0), (40, -70))],
                         ids=['paper-eastbound', 'westbound'])
def test_report_figures_show_paths_wind_and_land(tmp_path, ensemble, origin, destination):
    doc = plan_doc(ensemble, origin, destination)
    files = write_report(doc, tmp_path, MeanWind.of(ensemble), svg=True)
    image = imread(files['map'])
    assert image.shape[:2] == (720, 1200)
    assert colour_pixels(files['map'], '#c0392b') > 300   # the lower path
    assert colour_pixels(files['map'], '#7b241c') > 150   # the upper path (dashed)
    assert colour_pixels(files['map'], '#27ae60') > 30    # origin marker
    assert np.std(image[..., :3]) > 0.1                  # not a blank canvas
    assert files['map_svg'].read_text().lstrip().startswith('<?xml')
    times = imread(files['times'])
    assert colour_pixels(files['times'], '#1e8449') > 50  # member markers inside
    assert times.shape[:2] == (480, 900)
    summary = files['summary'].read_text()
    assert f"{doc['lower']['time_s']:.0f} s" in summary and 'map.png' in summary


def test_map_without_wind_still_draws(tmp_path, ensemble):
    doc = plan_doc(ensemble, (30, -90), (60, 10))
    files = write_report(doc, tmp_path)
    assert colour_pixels(files['map'], '#c0392b') > 300


def test_coastlines_cover_the_north_atlantic():
    polys = coastlines(30, 70, -90, 10)
    pts = np.concatenate(polys)
    # Newfoundland (47.5 N, 53 W) and Ireland (53 N, 8 W) are land: a vertex nearby.
    for lat, lon in ((47.5, -53.0), (53.0, -8.0)):
        assert (np.hypot(pts[:, 0] - lon, pts[:, 1] - lat) < 1.5).any()
    across = coastlines(40, 70, 170, 200)  # Aleutians/Alaska across the antimeridian
    assert max(p[:, 0].max() for p in across) > 180


def test_geojson_parses_back(ensemble):
    doc = plan_doc(ensemble, (30, -90), (60, 10))
    back = json.loads(json.dumps(to_geojson(doc)))
    assert back['type'] == 'FeatureCollection'
    lines = [f for f in back['features'] if f['geometry']['type'] == 'LineString']
    assert [f['properties']['path'] for f in lines[:4]] == ['lower', 'upper', 'mean', 'no_wind']
    assert len(lines) == 4 + 8
    lower = lines[0]
    assert lower['properties']['time_s'] == doc['lower']['time_s']
    assert lower['geometry']['coordinates'] == [[lon, lat] for lat, lon in doc['lower']['path']]
    points = [f for f in back['features'] if f['geometry']['type'] == 'Point']
    assert points[0]['geometry']['coordinates'] == [-90.0, 30.0]


def _positions(geometry):
    """Every position of a GeoJSON geometry (None: none), flattened."""
    if geometry is None:
        return []
    depth = {'Point': 0, 'LineString': 1, 'MultiLineString': 2, 'MultiPolygon': 3}
    out = [geometry['coordinates']]
    for _ in range(depth[geometry['type']]):
        out = [p for part in out for p in part]
    return out


@pytest.fixture(scope='module')
def doc_3d():
    return plan_doc_3d((30, -90), (60, 10))


def test_geojson_of_a_3d_plan_has_the_altitude_of_every_node(doc_3d):
    """RFC 7946 3.1.1: a position's third element is its height [m]; a 3-D plan's path
    positions carry the node's altitude, FL x 100 ft by hand (within the document's 0.1 m
    rounding) and the document's altitude_m exactly; the ends name each path's flight level;
    the same paths without their profile are the 2-D GeoJSON, positions [lon, lat]."""
    doc = doc_3d
    assert len(set(doc['lower']['flight_level'])) > 1  # a step climb: altitudes change along
    back = json.loads(json.dumps(to_geojson(doc)))
    lines = [f for f in back['features'] if f['properties'].get('path') in (*PATHS, 'member')]
    paths = [doc[n] for n in PATHS] + doc['members']
    assert len(lines) == len(paths) == 4 + 4
    for line, path in zip(lines, paths, strict=True):
        assert line['geometry']['type'] == 'LineString'
        coords = np.array(line['geometry']['coordinates'])
        assert coords.shape == (len(path['path']), 3)
        assert coords[:, :2].tolist() == [[lon, lat] for lat, lon in path['path']]
        np.testing.assert_allclose(coords[:, 2], fl_altitude_m(path['flight_level']),
                                   rtol=0, atol=ALTITUDE_ROUNDING_M)
        assert coords[:, 2].tolist() == path['altitude_m']
    ends = {f['properties']['role']: f for f in back['features'] if 'role' in f['properties']}
    for role, k, (lat, lon) in (('origin', 0, (30.0, -90.0)), ('destination', -1, (60.0, 10.0))):
        assert ends[role]['geometry']['coordinates'] == [lon, lat]  # the ground track's end
        assert ends[role]['properties']['flight_level'] == {
            n: doc[n]['flight_level'][k] for n in PATHS}
    (band,) = [f for f in back['features'] if f['properties'].get('path') == 'band']
    assert all(len(p) == 2 for p in _positions(band['geometry']))
    # The 2-D plan of the same paths: as before, no third coordinate and no flight level.
    flat = to_geojson(without_profile(doc))
    assert len(flat['features']) == len(back['features'])
    for two, three in zip(flat['features'], back['features'], strict=True):
        assert all(len(p) == 2 for p in _positions(two['geometry']))
        assert [p[:2] for p in _positions(three['geometry'])] == _positions(two['geometry'])
        assert 'flight_level' not in two['properties']
        assert {k: v for k, v in three['properties'].items() if k != 'flight_level'} \
            == two['properties']


def test_geojson_refuses_altitudes_that_are_not_one_per_node_in_one_line(doc_3d):
    doc = copy.deepcopy(doc_3d)
    n = len(doc['upper']['path'])
    doc['upper']['altitude_m'] = doc['upper']['altitude_m'][:-1]
    with pytest.raises(ValueError, match=rf'^upper: altitude_m of shape \({n - 1},\) for a '
                                         rf'path of {n} nodes, expected one altitude \[m\] '
                                         r'per node$'):
        to_geojson(doc)
    doc['upper']['altitude_m'] = [*doc_3d['upper']['altitude_m'][:3], float('nan'),
                                  *doc_3d['upper']['altitude_m'][4:]]
    with pytest.raises(ValueError, match=r'^upper: altitude_m nan at node 3, expected a finite '
                                         r'altitude \[m\]$'):
        to_geojson(doc)


@pytest.mark.parametrize(('lat', 'lon', 'text'), [
    (30, -90, '3000N09000W'), (45.5, -50.25, '4530N05015W'), (-12.75, 179.9, '1245S17954E'),
    (60, 10, '6000N01000E'), (0, 0, '0000N00000E'), (52.05, 190.0, '5203N17000W')],
    ids=['paper-origin', 'minutes', 'south-east', 'paper-destination', 'zero', 'past-180'])
def test_icao_positions(lat, lon, text):
    assert format_position(lat, lon) == text


def test_route_strings_parse_back_within_rounding(ensemble):
    doc = plan_doc(ensemble, (30, -90), (60, 10))
    path = doc['lower']['path']
    text = route_string(path)
    waypoints = thin_path(path)
    assert [lon for _, lon in waypoints] == [-90, -80, -70, -60, -50, -40, -30, -20, -10, 0, 10]
    parsed = parse_route_string(text)
    assert len(parsed) == len(waypoints)
    for (lat, lon), (plat, plon) in zip(waypoints, parsed, strict=True):
        assert abs(lat - plat) <= 1 / 120 + 1e-12 and abs(lon - plon) <= 1 / 120 + 1e-12
    with pytest.raises(ValueError, match="waypoint '45N050W', expected ddmmNdddmmW"):
        parse_route_string('45N050W')


def test_cli_report_quiet_and_errors(tmp_path, ensemble):
    doc = plan_doc(ensemble, (30, -90), (60, 10))
    result = tmp_path / 'plan.json'
    result.write_text(json.dumps(doc))
    run = [sys.executable, '-m', 'interval_planner', 'report', str(result), '-o',
           str(tmp_path / 'rep'), '--synthetic']
    quiet = subprocess.run([*run, '--quiet'], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and quiet.stderr == ''
    assert (tmp_path / 'rep' / 'map.png').stat().st_size > 10000
    loud = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert 'report written to' in loud.stderr
    bad = tmp_path / 'bad.json'
    bad.write_text('{"schema": "msgs_json/TrajectoryInterval", "version": 1}')
    proc = subprocess.run([sys.executable, '-m', 'interval_planner', 'report', str(bad), '-o',
                           str(tmp_path / 'x')], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert 'is a required property' in proc.stderr


def test_plan_progress_goes_to_stderr_unless_quiet(tmp_path):
    base = [sys.executable, '-m', 'interval_planner', 'plan', '--synthetic', '--members',
            '--dlat', '0.5', '--dlon', '1', '--fanout', '4', '-o', str(tmp_path / 'p.json')]
    loud = subprocess.run(base, capture_output=True, text=True, timeout=120)
    assert 'planned 34 member paths' in loud.stderr
    quiet = subprocess.run([*base, '--quiet'], capture_output=True, text=True, timeout=120)
    assert quiet.returncode == 0 and quiet.stderr == ''


def test_report_from_a_recording(tmp_path):
    bag = sorted((Path(__file__).resolve().parents[1] / 'bags').glob('*.mcap'))[0]
    run = [sys.executable, '-m', 'interval_planner', 'report', str(bag), '-o',
           str(tmp_path / 'rep'), '--request', 'westbound-1', '--quiet']
    proc = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / 'rep' / 'plan.json').read_text())
    assert doc['request_id'] == 'westbound-1' and doc['settings']['direction'] == 'westbound'
    assert colour_pixels(tmp_path / 'rep' / 'map.png', '#c0392b') > 200
    missing = subprocess.run([*run[:-3], '--request', 'nope'], capture_output=True, text=True,
                             timeout=120)
    assert missing.returncode == 2 and "no /plan/result for request 'nope'" in missing.stderr


def test_report_of_a_plan_in_time_from_a_recording(tmp_path):
    """The multi-step golden bag: the report names the departure and the valid times, and
    the ETOs count from the plan's departure."""
    bag = Path(__file__).resolve().parents[1] / 'bags' / 'multistep_pipeline.mcap'
    run = [sys.executable, '-m', 'interval_planner', 'report', str(bag), '-o',
           str(tmp_path / 'rep'), '--request', 'westbound-0200', '--quiet']
    proc = subprocess.run(run, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads((tmp_path / 'rep' / 'plan.json').read_text())
    assert doc['settings']['time_model'] == 'in_time'
    report = (tmp_path / 'rep' / 'report.md').read_text()
    assert "the plan's departure time" in report
    assert 'in time (4-D) from 2016-01-09T02:00:00+00:00 on 4 steps' in report
    waypoints = (tmp_path / 'rep' / 'waypoints_lower.csv').read_text().splitlines()
    assert '2016-01-09T02:00' in waypoints[1]  # the first ETO is the departure
    from interval_planner.outputs.figures import _forecast_line

    assert ('valid 2016-01-09 00:00 UTC .. 2016-01-09 09:00 UTC (4 steps), departure '
            '2016-01-09 02:00 UTC, planned in time') in _forecast_line(doc)
