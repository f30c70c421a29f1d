"""Outputs across the antimeridian and the interval band as valid polygons.

A transpacific plan (Tokyo Narita to Seattle, its paths continuous from 140.5 to 237.5 deg
east) and the paper's North Atlantic case, written as GeoJSON, KML and Foxglove: every
longitude in -180..180; every path that crosses 180 a MultiLineString whose pieces meet at
+180 and -180 at the latitude of the crossing, interpolated here independently (and checked
against the ``antimeridian`` package and the great circle of the crossing link); every band
polygon valid by shapely, with the area of a sum of per-column trapezoids between the two
paths; and the report, map included, of transpacific plans.
"""

import csv
import json
import math
import re
import xml.etree.ElementTree as ET

import antimeridian
import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from matplotlib.colors import to_rgb
from matplotlib.image import imread
from mcap.reader import make_reader
from shapely.geometry import LineString, Polygon, shape

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.cli import main as cli_main
from interval_planner.outputs import MeanWind, summary, to_geojson, to_kml, write_report
from interval_planner.outputs.figures import map_figure
from interval_planner.outputs.foxglove import foxglove_layers
from interval_planner.outputs.geometry import band_polygons, split_line
from interval_planner.outputs.kml import KML_NAMESPACE
from interval_planner.wire import result_to_doc
from msgs_json import decode, encode
from tests.plan3d_docs import ALTITUDE_ROUNDING_M, fl_altitude_m, plan_doc_3d
from wind_ingest import SyntheticJet, load_forecast, synthetic_ensemble

PATHS = ('lower', 'upper', 'mean', 'no_wind')
NRT, SEA = (35.76, 140.39), (47.45, -122.31)
GFS = 'tests/data/gfs_250hPa_uv_gh.grib2'  # global 2.5 deg, longitudes 0 .. 357.5
COARSE = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=5)
NS = {'k': KML_NAMESPACE}


def _doc(ensemble, origin, destination, config):
    result = plan(quantify(ensemble), origin, destination, config, ensemble=ensemble)
    return decode(encode(result_to_doc(result, 'antimeridian-test')))


@pytest.fixture(scope='module')
def pacific_ensemble():
    """8 synthetic members on an area across the antimeridian (130 E .. 110 W)."""
    return synthetic_ensemble(SyntheticJet(n_members=8, lat_min_deg=25.0, lat_max_deg=65.0,
                                           lon_min_deg=130.0, lon_max_deg=250.0))


@pytest.fixture(scope='module')
def pacific(pacific_ensemble):
    return _doc(pacific_ensemble, NRT, SEA, COARSE)


@pytest.fixture(scope='module')
def pacific_west(pacific_ensemble):
    """Seattle to Tokyo: the continuous frame runs west past -180."""
    return _doc(pacific_ensemble, SEA, NRT, COARSE)


@pytest.fixture(scope='module')
def paper():
    """The paper's case at the default settings (34 members, 801 x 401 nodes)."""
    return _doc(synthetic_ensemble(), (30.0, -90.0), (60.0, 10.0), PlannerConfig())


def _hand_doc(lat_lower, lat_upper, lon):
    """A document of two hand-made paths on the columns ``lon`` (mean = lower, no-wind =
    upper)."""
    def path(lats):
        return {'path': [[float(a), float(b)] for a, b in zip(lats, lon, strict=True)],
                'time_s': 1000.0, 'distance_m': 1.0e6}
    return {'schema': 'msgs_json/TrajectoryInterval', 'request_id': 'hand',
            'forecast_id': 'hand-made', 'status': 'ok', 'stamp_ns': 1,
            'lower': path(lat_lower), 'upper': path(lat_upper), 'mean': path(lat_lower),
            'no_wind': path(lat_upper)}


@pytest.fixture(scope='module')
def never_meet():
    """Two paths from 170.25 E across 180 to 169.75 W that meet only at their ends; the
    crossing of 180 falls between two nodes."""
    lon = np.linspace(170.25, 190.25, 41)
    t = (lon - lon[0]) / (lon[-1] - lon[0])
    return _hand_doc(40.0 - 2.0 * np.sin(np.pi * t), 40.0 + 3.0 * np.sin(np.pi * t), lon)


@pytest.fixture(scope='module')
def crossing():
    """Paths that swap sides twice between nodes (and so cross each other mid-link)."""
    lon = np.linspace(-20.0, 20.0, 33)
    t = (lon - lon[0]) / (lon[-1] - lon[0])
    wave = 2.0 * np.sin(3 * np.pi * t + 0.3) * np.sin(np.pi * t)
    return _hand_doc(50.0 - wave, 50.0 + wave, lon)


# -- independent references ----------------------------------------------------------------

def continuous(path):
    """(lon, lat) of a document path, longitudes unwrapped by hand (steps under 180 deg)."""
    lat = np.array([p[0] for p in path])
    lon = np.array([p[1] for p in path], float)
    for i in range(1, lon.size):
        while lon[i] - lon[i - 1] > 180:
            lon[i:] -= 360
        while lon[i] - lon[i - 1] < -180:
            lon[i:] += 360
    return lon, lat


def crossing_values(path, values):
    """``values`` (one per node) at every crossing of 180 + 360 k, linear in longitude
    between nodes, or the node's own where a node lies on it (and the path goes on to the
    other side)."""
    lon, _ = continuous(path)
    v = np.asarray(values, dtype=float)
    out = []
    for i in range(lon.size - 1):
        a, b = lon[i], lon[i + 1]
        for k in range(-2, 3):
            m = 180.0 + 360.0 * k
            if min(a, b) < m < max(a, b):
                out.append(v[i] + (m - a) / (b - a) * (v[i + 1] - v[i]))
            elif a == m and 0 < i and (lon[i - 1] - m) * (b - m) < 0:
                out.append(v[i])
    return out


def crossing_latitudes(path):
    """Latitude of every crossing of 180 + 360 k, linear in (lon, lat) between nodes, or the
    node's own where a node lies on it (and the path goes on to the other side)."""
    return crossing_values(path, continuous(path)[1])


def great_circle_latitude(p, q, lon_deg=180.0):
    """Latitude where the great circle through (lat, lon) p and q crosses ``lon_deg``."""
    def xyz(lat, lon):
        la, lo = math.radians(lat), math.radians(lon)
        return np.array([math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo),
                         math.sin(la)])
    normal = np.cross(xyz(*p), xyz(*q))
    lo = math.radians(lon_deg)
    meridian = np.array([-math.sin(lo), math.cos(lo), 0.0])  # normal of the meridian plane
    d = np.cross(normal, meridian)
    d /= np.linalg.norm(d)
    if d[0] * math.cos(lo) + d[1] * math.sin(lo) < 0:
        d = -d
    return math.degrees(math.asin(d[2]))


def trapezoid_area(doc):
    """Area [deg^2] between the lower and upper paths: per column step, the integral of
    |lat_upper - lat_lower| of two linear functions (a trapezoid, or two triangles where
    they cross)."""
    lon, lo = continuous(doc['lower']['path'])
    lon_u, hi = continuous(doc['upper']['path'])
    assert np.array_equal(lon, lon_u)  # the paths share their columns here
    d = hi - lo
    total = 0.0
    for i in range(lon.size - 1):
        d0, d1, w = d[i], d[i + 1], abs(lon[i + 1] - lon[i])
        if d0 * d1 >= 0:
            total += 0.5 * abs(d0 + d1) * w
        else:
            total += 0.5 * (d0 * d0 + d1 * d1) / (abs(d0) + abs(d1)) * w
    return total


def lens_count(doc):
    """Stretches where the paths differ: runs of columns with the same nonzero sign of
    lat_upper - lat_lower (a change of sign between columns is a crossing: a new run)."""
    d = np.sign(np.array(doc['upper']['path'])[:, 0] - np.array(doc['lower']['path'])[:, 0])
    runs, previous = 0, 0.0
    for s in d:
        if s != 0 and s != previous:
            runs += 1
        previous = s
    return runs


# -- reading the outputs back --------------------------------------------------------------

def kml_geometries(doc):
    """{placemark name: [shapely geometries]} of the KML document's paths and band."""
    root = ET.fromstring(to_kml(doc).kml())
    out = {}
    for placemark in root.iter(f'{{{KML_NAMESPACE}}}Placemark'):
        name = placemark.find('k:name', NS).text
        geoms = []
        for line in placemark.iter(f'{{{KML_NAMESPACE}}}LineString'):
            geoms.append(LineString(_kml_coords(line)))
        for polygon in placemark.iter(f'{{{KML_NAMESPACE}}}Polygon'):
            outer = _kml_coords(polygon.find('k:outerBoundaryIs', NS))
            inner = [_kml_coords(r) for r in polygon.findall('k:innerBoundaryIs', NS)]
            geoms.append(Polygon(outer, inner))
        for point in placemark.iter(f'{{{KML_NAMESPACE}}}Point'):
            geoms.append(shapely.Point(_kml_coords(point)[0]))
        out[name] = geoms
    return out


def _kml_coords(element):
    text = element.find('.//k:coordinates', NS).text
    return [tuple(float(v) for v in c.split(',')[:2]) for c in text.split()]


def band_geometries(doc):
    """The band's polygons in each output: {'geojson': [...], 'kml': [...], 'foxglove': [...]}."""
    geojson = next(f for f in to_geojson(doc)['features'] if f['properties'].get('path') == 'band')
    fox = foxglove_layers(doc)['/plan/band']['features']
    kml = kml_geometries(doc).get('band between the lower and upper paths', [])
    return {'geojson': [] if geojson['geometry'] is None
            else list(shape(geojson['geometry']).geoms),
            'foxglove': [p for f in fox for p in shape(f['geometry']).geoms],
            'kml': kml}


def all_longitudes(doc):
    lons = []
    for feature in to_geojson(doc)['features']:
        if feature['geometry'] is not None:
            lons += list(shapely.get_coordinates(shape(feature['geometry']))[:, 0])
    for layer in foxglove_layers(doc).values():
        for feature in layer['features']:
            lons += list(shapely.get_coordinates(shape(feature['geometry']))[:, 0])
    for geoms in kml_geometries(doc).values():
        for g in geoms:
            lons += list(shapely.get_coordinates(g)[:, 0])
    return np.array(lons)


#: The paper's case plans at full resolution (about 9 s): slow.
CASES = ['pacific', 'pacific_west', pytest.param('paper', marks=pytest.mark.slow),
         'never_meet', 'crossing']


# -- longitudes and lines ------------------------------------------------------------------

@pytest.mark.parametrize('case', CASES)
def test_every_longitude_written_is_in_range(request, case):
    doc = request.getfixturevalue(case)
    lons = all_longitudes(doc)
    assert lons.size > 8 * len(doc['lower']['path'])
    assert lons.min() >= -180.0 and lons.max() <= 180.0


@pytest.mark.parametrize('case', ['pacific', 'pacific_west', 'never_meet'])
def test_paths_across_180_are_split_where_they_cross(request, case):
    doc = request.getfixturevalue(case)
    lon = [p[1] for p in doc['lower']['path']]
    assert max(lon) > 180 or min(lon) < -180  # the planner's continuous frame
    eastbound = lon[-1] > lon[0]
    lines = {f['properties']['path']: f['geometry'] for f in to_geojson(doc)['features']
             if f['properties'].get('path') in PATHS}
    fox = {name: foxglove_layers(doc)[f'/plan/{name}']['features'][0]['geometry']
           for name in PATHS}
    kml = kml_geometries(doc)
    for name in PATHS:
        geometry = lines[name]
        assert geometry['type'] == 'MultiLineString' and fox[name] == geometry
        (expected,) = crossing_latitudes(doc[name]['path'])
        first, second = geometry['coordinates']
        side = 180.0 if eastbound else -180.0  # where the first piece leaves the map
        assert first[-1] == [side, pytest.approx(expected, abs=1e-9)]
        assert second[0] == [-side, first[-1][1]]
        # every node is in one of the pieces, in order, shifted by 360 past +-180
        lon, lat = continuous(doc[name]['path'])
        nodes = [[(x + 180) % 360 - 180, y] for x, y in zip(lon, lat, strict=True)]
        assert [p for p in first + second if abs(p[0]) != 180 or p in nodes] == nodes
        # KML: the same two pieces
        assert [list(map(list, g.coords)) for g in kml[name]] == [first, second]
        # the antimeridian package (flat crossings) cuts the wrapped line the same way
        wrapped = [((x + 180) % 360 - 180, y) for x, y in zip(lon, lat, strict=True)]
        fixed = antimeridian.fix_line_string(LineString(wrapped), great_circle=False)
        theirs = [_dedup(list(g.coords)) for g in fixed.geoms]
        assert len(theirs) == 2
        for mine, other in zip((first, second), theirs, strict=True):
            np.testing.assert_allclose(np.array(mine), np.array(other), atol=1e-7)


def _dedup(coords):
    out = []
    for c in coords:
        if not out or out[-1] != c:
            out.append(c)
    return out


def test_the_crossing_is_within_metres_of_the_great_circle(never_meet):
    """The crossing link's great circle crosses 180 within 1e-3 deg (about 100 m) of the
    linear crossing, so the cut does not move the path."""
    path = never_meet['upper']['path']
    lon, lat = continuous(path)
    i = int(np.nonzero((lon[:-1] < 180) & (lon[1:] > 180))[0][0])
    (linear,) = crossing_latitudes(path)
    gc = great_circle_latitude((lat[i], lon[i]), (lat[i + 1], lon[i + 1]))
    assert abs(gc - linear) < 1e-3
    assert linear != gc  # the two are different computations


def test_a_path_that_touches_180_at_a_node_without_crossing_stays_one_line():
    lon = np.array([178.0, 179.0, 180.0, 179.0, 178.0])
    pieces = split_line(np.column_stack([lon, [10.0, 11.0, 12.0, 13.0, 14.0]]))
    assert pieces == [[[178.0, 10.0], [179.0, 11.0], [180.0, 12.0], [179.0, 13.0],
                       [178.0, 14.0]]]


def test_a_line_across_180_and_back_is_three_pieces():
    lonlat = np.array([[175.0, 10.0], [185.0, 12.0], [186.0, 13.0], [176.0, 18.0]])
    pieces = split_line(lonlat)
    # crossings by hand: 175 -> 185 at t = 0.5 (lat 11); 186 -> 176 at t = 0.6 (lat 16)
    assert pieces == [[[175.0, 10.0], [180.0, 11.0]],
                      [[-180.0, 11.0], [-175.0, 12.0], [-174.0, 13.0], [-180.0, 16.0]],
                      [[180.0, 16.0], [176.0, 18.0]]]


def test_a_line_with_altitudes_across_180_and_back_keeps_them_on_both_sides():
    """The three pieces above with an altitude per node [m]: a crossing's altitude is
    interpolated as its latitude (t = 0.5: 1500 m; t = 0.6: 2000 + 0.6 x 2000 = 3200 m) and
    is the same on both sides of the cut; lon and lat as without altitudes."""
    lonlat = np.array([[175.0, 10.0, 1000.0], [185.0, 12.0, 2000.0], [186.0, 13.0, 2000.0],
                       [176.0, 18.0, 4000.0]])
    pieces = split_line(lonlat)
    assert pieces == [[[175.0, 10.0, 1000.0], [180.0, 11.0, 1500.0]],
                      [[-180.0, 11.0, 1500.0], [-175.0, 12.0, 2000.0], [-174.0, 13.0, 2000.0],
                       [-180.0, 16.0, 3200.0]],
                      [[180.0, 16.0, 3200.0], [176.0, 18.0, 4000.0]]]
    assert [[p[:2] for p in piece] for piece in pieces] == split_line(lonlat[:, :2])


@settings(max_examples=60, deadline=None)
@given(start=st.floats(-400.0, 400.0), lat0=st.floats(-60.0, 60.0),
       steps=st.lists(st.tuples(st.floats(-40.0, 40.0), st.floats(-5.0, 5.0)),
                      min_size=1, max_size=30))
def test_split_line_interpolates_the_altitude_as_the_latitude(start, lat0, steps):
    """Any continuous line whose altitude is an affine function of its latitude: a linear
    interpolation keeps that relation, so every point written, crossings included, has
    altitude = 9000 + 40 lat; its lon and lat are those of the 2-D split."""
    lon = start + np.cumsum([0.0] + [a for a, _ in steps])
    lat = np.clip(lat0 + np.cumsum([0.0] + [b for _, b in steps]), -85, 85)
    assume(np.all(np.abs(np.diff(lon)) > 1e-6))
    pieces = split_line(np.column_stack([lon, lat, 9000.0 + 40.0 * lat]))
    assert [[p[:2] for p in piece] for piece in pieces] == split_line(np.column_stack([lon,
                                                                                       lat]))
    for piece in pieces:
        for _, y, alt in piece:
            assert alt == pytest.approx(9000.0 + 40.0 * y, abs=1e-7)
    for a, b in zip(pieces, pieces[1:], strict=False):
        assert b[0][1:] == a[-1][1:]  # the same latitude and altitude on both sides


@settings(max_examples=60, deadline=None)
@given(start=st.floats(-400.0, 400.0), lat0=st.floats(-60.0, 60.0),
       steps=st.lists(st.tuples(st.floats(-40.0, 40.0), st.floats(-5.0, 5.0)),
                      min_size=1, max_size=30))
def test_split_line_agrees_with_the_antimeridian_package(start, lat0, steps):
    """Any continuous line (steps under 180 deg): pieces in -180..180 that meet at +-180 at
    one latitude, the same as the package's cut of the wrapped line (flat crossings)."""
    lon = start + np.cumsum([0.0] + [a for a, _ in steps])
    lat = np.clip(lat0 + np.cumsum([0.0] + [b for _, b in steps]), -85, 85)
    assume(all((x - 180.0) % 360.0 > 1e-6 and (x - 180.0) % 360.0 < 360 - 1e-6 for x in lon))
    assume(np.all(np.abs(np.diff(lon)) > 1e-6))
    pieces = split_line(np.column_stack([lon, lat]))
    flat = np.concatenate([np.array(p) for p in pieces])
    assert np.abs(flat[:, 0]).max() <= 180
    for a, b in zip(pieces, pieces[1:], strict=False):
        assert abs(a[-1][0]) == 180 and b[0] == [-a[-1][0], a[-1][1]]
    wrapped = [((x + 180) % 360 - 180, y) for x, y in zip(lon, lat, strict=True)]
    fixed = antimeridian.fix_line_string(LineString(wrapped), great_circle=False)
    theirs = [list(g.coords) for g in shapely.get_parts(fixed)]
    assert len(theirs) == len(pieces)
    for mine, other in zip(pieces, theirs, strict=True):
        np.testing.assert_allclose(np.array(mine), np.array(other), atol=1e-6)


# -- a 3-D plan across 180 ---------------------------------------------------------------

@pytest.fixture(scope='module')
def never_meet_3d(never_meet):
    """never_meet with a vertical profile: the lower (and mean) path climbs from FL350 to
    FL370 on the link that crosses 180 (179.75 to 180.25 E), the upper (and no-wind) path
    flies FL390; altitude_m as the documents round it (0.1 m)."""
    doc = {**never_meet, 'version': 2}
    lon = np.array([p[1] for p in never_meet['lower']['path']])
    climb = np.where(lon < 180.0, 350, 370)
    for name, levels in (('lower', climb), ('mean', climb), ('upper', np.full(lon.size, 390)),
                         ('no_wind', np.full(lon.size, 390))):
        doc[name] = {**never_meet[name], 'flight_level': levels.tolist(),
                     'altitude_m': [round(a, 1) for a in fl_altitude_m(levels)]}
    return doc


@pytest.fixture(scope='module')
def pacific_3d():
    """A 3-D plan Tokyo to Seattle (A359, minimum time) on the synthetic jet at three levels
    across the antimeridian."""
    return plan_doc_3d(NRT, SEA, SyntheticJet(n_members=4, lat_min_deg=25.0,
                                              lat_max_deg=65.0, lon_min_deg=130.0,
                                              lon_max_deg=250.0), COARSE, 'pacific-3d')


def crossing_altitudes(path, altitude_m):
    """Altitude [m] at every crossing of 180 + 360 k, linear in longitude between nodes as
    :func:`crossing_latitudes`' latitude, or the node's own where a node lies on it."""
    return crossing_values(path, altitude_m)


def _kml_lines_3d(doc):
    """{path name: [[(lon, lat, alt), ...] per LineString]} of the KML's paths, and whether
    every one of them is altitudeMode absolute."""
    root = ET.fromstring(to_kml(doc).kml())
    paths = next(f for f in root.iter(f'{{{KML_NAMESPACE}}}Folder')
                 if f.find('k:name', NS).text == 'Paths')
    out, absolute = {}, True
    for placemark in paths.findall('k:Placemark', NS):
        lines = list(placemark.iter(f'{{{KML_NAMESPACE}}}LineString'))
        absolute &= all(line.find('k:altitudeMode', NS).text == 'absolute' for line in lines)
        out[placemark.find('k:name', NS).text] = [
            [list(map(float, c.split(','))) for c in line.find('k:coordinates', NS).text.split()]
            for line in lines]
    return out, absolute


@pytest.mark.parametrize('case', ['never_meet_3d', 'pacific_3d'])
def test_a_3d_path_split_at_180_keeps_its_altitudes_on_both_sides(request, case):
    """GeoJSON, Foxglove and KML: a 3-D path across 180 is two pieces of [lon, lat, alt];
    the cut's altitude, interpolated by hand as its latitude (on never_meet_3d, in the
    climb: 10668 + (180 - 179.75) / 0.5 x 609.6 = 10972.8 m), the same on both sides;
    every node at FL x 100 ft; lon and lat those of the same paths without a profile."""
    doc = request.getfixturevalue(case)
    lines = {f['properties']['path']: f['geometry'] for f in to_geojson(doc)['features']
             if f['properties'].get('path') in PATHS}
    layers = foxglove_layers(doc)
    kml, absolute = _kml_lines_3d(doc)
    assert absolute
    flat = {n: {k: v for k, v in doc[n].items() if k not in ('flight_level', 'altitude_m')}
            for n in PATHS}
    flat_lines = {f['properties']['path']: f['geometry']
                  for f in to_geojson({**doc, **flat})['features']
                  if f['properties'].get('path') in PATHS}
    for name in PATHS:
        geometry = lines[name]
        assert geometry['type'] == 'MultiLineString'
        assert layers[f'/plan/{name}']['features'][0]['geometry'] == geometry
        assert kml[name] == geometry['coordinates']
        first, second = geometry['coordinates']
        (expected,) = crossing_altitudes(doc[name]['path'], doc[name]['altitude_m'])
        assert first[-1][2] == pytest.approx(expected, abs=1e-9)
        assert second[0][1:] == first[-1][1:]  # latitude and altitude: one point, two sides
        assert [[p[:2] for p in piece] for piece in geometry['coordinates']] \
            == flat_lines[name]['coordinates']
        lon, lat = continuous(doc[name]['path'])
        nodes = [[(x + 180) % 360 - 180, y] for x, y in zip(lon, lat, strict=True)]
        at_nodes = [p[2] for p in first + second if abs(p[0]) != 180 or p[:2] in nodes]
        assert at_nodes == doc[name]['altitude_m']
        assert max(abs(a - b) for a, b in zip(
            at_nodes, fl_altitude_m(doc[name]['flight_level']), strict=True)) \
            <= ALTITUDE_ROUNDING_M
    if case == 'never_meet_3d':
        assert lines['lower']['coordinates'][0][-1][2] == pytest.approx(10972.8, abs=1e-9)
        assert lines['upper']['coordinates'][1][0][2] == pytest.approx(11887.2, abs=1e-9)


def test_endpoints_and_printed_longitudes_are_in_range(pacific):
    points = [f['geometry']['coordinates'] for f in to_geojson(pacific)['features']
              if f['properties'].get('role')]
    destination = pacific['lower']['path'][-1]
    assert points[-1] == [destination[1] - 360.0, destination[0]]
    text = summary(pacific)
    assert f'-> [{destination[0]}, {destination[1] - 360.0}]' in text
    assert all(abs(float(v)) <= 180 for v in re.findall(r'\[[-\d.]+, ([-\d.]+)\]', text))


# -- the band ------------------------------------------------------------------------------

@pytest.mark.slow  # the paper's case at full resolution
def test_the_paper_case_has_coinciding_columns_and_the_old_ring_is_invalid(paper):
    lower, upper = np.array(paper['lower']['path']), np.array(paper['upper']['path'])
    same = int((lower == upper).all(axis=1).sum())
    assert 0 < same < len(lower)  # 159 of 401 at the time of writing
    ring = [(b, a) for a, b in paper['lower']['path']] + \
        [(b, a) for a, b in paper['upper']['path'][::-1]]
    assert not shapely.is_valid(Polygon(ring))  # what the outputs used to write


@pytest.mark.parametrize('case', CASES)
def test_the_band_is_valid_in_every_output_with_the_trapezoid_area(request, case):
    doc = request.getfixturevalue(case)
    expected = trapezoid_area(doc)
    assert expected > 0
    for output, polygons in band_geometries(doc).items():
        assert polygons, output
        assert all(isinstance(p, Polygon) and shapely.is_valid(p) for p in polygons), output
        assert shapely.is_valid(shapely.MultiPolygon(polygons)), output
        assert sum(p.area for p in polygons) == pytest.approx(expected, rel=1e-9), output
        lons = shapely.get_coordinates(shapely.MultiPolygon(polygons))[:, 0]
        assert lons.min() >= -180 and lons.max() <= 180, output
        # counterclockwise exteriors (RFC 7946's right-hand rule) where written as GeoJSON
        if output != 'kml':
            assert all(shapely.is_ccw(p.exterior) for p in polygons), output


@pytest.mark.parametrize('case', CASES)
def test_one_polygon_per_stretch_where_the_paths_differ(request, case):
    doc = request.getfixturevalue(case)
    lon, lower = continuous(doc['lower']['path'])
    _, upper = continuous(doc['upper']['path'])
    band = band_polygons(np.column_stack([lon, lower]), np.column_stack([lon, upper]))
    assert len(band.geoms) == lens_count(doc)
    assert band.area == pytest.approx(trapezoid_area(doc), rel=1e-9)


def test_paths_that_never_meet_give_one_polygon_split_into_two_at_180(never_meet):
    assert lens_count(never_meet) == 1
    for output, polygons in band_geometries(never_meet).items():
        assert len(polygons) == 2, output
        west, east = sorted(polygons, key=lambda p: -p.bounds[0])
        assert west.bounds[2] == 180.0 and east.bounds[0] == -180.0
        on_west = sorted(y for x, y in west.exterior.coords if x == 180.0)
        on_east = sorted(y for x, y in east.exterior.coords if x == -180.0)
        assert on_west == on_east and len(set(on_west)) == 2, output
        expected = sorted(crossing_latitudes(never_meet['lower']['path'])
                          + crossing_latitudes(never_meet['upper']['path']))
        np.testing.assert_allclose(sorted(set(on_west)), expected, atol=1e-9)


def test_paths_that_coincide_all_the_way_have_no_band(never_meet):
    doc = {**never_meet, 'upper': never_meet['lower']}
    (band,) = [f for f in to_geojson(doc)['features'] if f['properties'].get('path') == 'band']
    assert band['geometry'] is None
    assert foxglove_layers(doc)['/plan/band']['features'] == []
    assert 'band between the lower and upper paths' not in kml_geometries(doc)


# -- the report and its map ----------------------------------------------------------------

def colour_pixels(png, colour, tol=0.06):
    """Pixels of ``colour`` on the chart: left of x = 900 px of the 1200 px map, where the
    legend (bottom right, outside the chart) is not."""
    image = imread(png)[:, :900, :3]
    return int((np.abs(image - np.array(to_rgb(colour))).max(axis=-1) < tol).sum())


@pytest.mark.slow  # a global forecast read, a plan and a full report: about 8 s
def test_a_transpacific_plan_with_report_on_a_global_forecast(tmp_path):
    folder = tmp_path / 'report'
    rc = cli_main(['plan', '--input', GFS, '--level', '250', '--origin', '35.76,140.39',
                   '--destination', '47.45,-122.31', '--dlat-deg', '0.25', '--dlon-deg', '0.5',
                   '--fanout', '5', '--output', str(tmp_path / 'plan.json'), '--report',
                   str(folder), '--quiet'])
    assert rc == 0
    # one member: the four paths coincide, the mean-wind path on top; the endpoints' markers
    assert colour_pixels(folder / 'map.png', '#27ae60') > 30   # origin
    assert colour_pixels(folder / 'map.png', '#f39c12') > 30   # destination
    assert imread(folder / 'map.png').shape[:2] == (720, 1200)
    doc = json.loads((tmp_path / 'plan.json').read_text())
    geojson = json.loads((folder / 'routes.geojson').read_text())
    lons = [x for f in geojson['features'] if f['geometry']
            for x in shapely.get_coordinates(shape(f['geometry']))[:, 0]]
    assert min(lons) >= -180 and max(lons) <= 180
    with open(folder / 'routes.foxglove.mcap', 'rb') as f:
        for _, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            for feature in json.loads(json.loads(message.data)['geojson'])['features']:
                xy = shapely.get_coordinates(shape(feature['geometry']))
                assert abs(xy[:, 0]).max() <= 180, channel.topic
    for name in PATHS:
        with open(folder / f'waypoints_{name}.csv', newline='') as f:
            rows = list(csv.DictReader(f))
        assert all(-180 <= float(r['lon_deg']) <= 180 for r in rows)
        assert float(rows[-1]['lon_deg']) == pytest.approx(doc[name]['path'][-1][1] - 360)
    text = (folder / 'report.md').read_text()
    assert '237.' not in text and '-122.' in text


def test_the_map_is_the_same_for_either_longitude_convention(tmp_path, pacific):
    """The global forecast in 0..357.5 and rolled to -180..177.5: the map rolls it into the
    route's frame either way, so the two PNGs are the same, pixel for pixel."""
    gfs = load_forecast([GFS], 250, None, None, False)
    wind = MeanWind.of(gfs)
    order = np.argsort((wind.lon_deg + 180) % 360 - 180)
    rolled = MeanWind(wind.lat_deg, ((wind.lon_deg + 180) % 360 - 180)[order],
                      wind.east_mps[:, order], wind.north_mps[:, order])
    assert rolled.lon_deg[0] == -180.0
    map_figure(pacific, wind, tmp_path / 'a.png')
    map_figure(pacific, rolled, tmp_path / 'b.png')
    a, b = imread(tmp_path / 'a.png'), imread(tmp_path / 'b.png')
    assert np.array_equal(a, b)
    assert colour_pixels(tmp_path / 'a.png', '#c0392b') > 50
    assert np.std(a[..., :3]) > 0.1


@pytest.mark.slow  # two full reports: about 6 s
@pytest.mark.parametrize('direction', ['eastbound', 'westbound'])
def test_reports_of_a_synthetic_pacific_band(request, tmp_path, pacific_ensemble, direction):
    doc = request.getfixturevalue('pacific' if direction == 'eastbound' else 'pacific_west')
    files = write_report(doc, tmp_path, MeanWind.of(pacific_ensemble))
    assert colour_pixels(files['map'], '#c0392b') > 50  # the lower path, on the chart
    assert colour_pixels(files['map'], '#7b241c') > 100  # the upper path
    geojson = json.loads(files['geojson'].read_text())
    (band,) = [f for f in geojson['features'] if f['properties'].get('path') == 'band']
    polygons = list(shape(band['geometry']).geoms)
    assert all(shapely.is_valid(p) for p in polygons)
    assert sum(p.area for p in polygons) == pytest.approx(trapezoid_area(doc), rel=1e-9)
    root = ET.parse(files['kml']).getroot()
    for coords in root.iter(f'{{{KML_NAMESPACE}}}coordinates'):
        assert all(abs(float(c.split(',')[0])) <= 180 for c in coords.text.split())


def test_the_map_without_wind_draws_a_route_across_180(tmp_path, never_meet):
    never_meet = {**never_meet, 'settings': {'origin_deg': [40.0, 170.25],
                                             'destination_deg': [40.0, 190.25],
                                             'tas_kt': 400.0, 'quantifier': 'grey'}}
    map_figure(never_meet, None, tmp_path / 'm.png')
    assert colour_pixels(tmp_path / 'm.png', '#7b241c') > 100  # the upper path (the lower
    # one is under the mean-wind path, the same nodes here)
