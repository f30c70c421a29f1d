"""Foxglove-ready MCAP of a plan (issue 15, item 4): read back with the mcap library, every
message validated against Foxglove's foxglove.GeoJSON JSON Schema, coordinates as planned."""

import json

import jsonschema_rs
import pytest
import shapely
from mcap.reader import make_reader
from shapely.geometry import LineString, Point, Polygon

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.outputs.foxglove import (
    SCHEMA_NAME,
    SCHEMA_PATH,
    geojson_schema,
    write_foxglove_mcap,
)
from interval_planner.wire import result_to_doc
from msgs_json import decode, encode
from tests.plan3d_docs import ALTITUDE_ROUNDING_M, fl_altitude_m, plan_doc_3d
from wind_ingest import SyntheticJet, synthetic_ensemble

PATH_TOPICS = {'/plan/lower': 'lower', '/plan/upper': 'upper', '/plan/mean': 'mean',
               '/plan/no_wind': 'no_wind'}
TOPICS = {*PATH_TOPICS, '/plan/band', '/plan/endpoints'}
#: Leaflet path options (what Foxglove's Map panel passes on from a feature's ``style``).
LEAFLET_PATH_OPTIONS = {'stroke', 'color', 'weight', 'opacity', 'lineCap', 'lineJoin',
                        'dashArray', 'dashOffset', 'fill', 'fillColor', 'fillOpacity',
                        'fillRule'}


@pytest.fixture(scope='module')
def doc():
    ensemble = synthetic_ensemble(SyntheticJet(n_members=4))
    result = plan(quantify(ensemble), (30, -90), (60, 10),
                  PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4), ensemble=ensemble)
    return decode(encode(result_to_doc(result, 'foxglove-test')))


def read_back(path):
    with open(path, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
        messages = [(schema, channel, message) for schema, channel, message
                    in reader.iter_messages()]
    return header, summary, messages


def positions(coordinates):
    return [[float(x) for x in c] for c in coordinates]


def test_channels_schemas_and_encodings_are_foxglove_geojson(tmp_path, doc):
    path = write_foxglove_mcap(doc, tmp_path / 'map.mcap')
    header, summary, messages = read_back(path)
    assert header.profile == ''
    assert len(summary.schemas) == 1
    (schema,) = summary.schemas.values()
    assert schema.name == SCHEMA_NAME == 'foxglove.GeoJSON'
    assert schema.encoding == 'jsonschema'
    assert json.loads(schema.data) == geojson_schema() == json.loads(SCHEMA_PATH.read_text())
    assert {c.topic for c in summary.channels.values()} == TOPICS
    assert {c.message_encoding for c in summary.channels.values()} == {'json'}
    assert {c.schema_id for c in summary.channels.values()} == {schema.id}
    assert sorted(channel.topic for _, channel, _ in messages) == sorted(TOPICS)
    assert {m.log_time for _, _, m in messages} == {doc['stamp_ns']}
    assert {m.publish_time for _, _, m in messages} == {doc['stamp_ns']}
    assert summary.statistics.message_count == len(TOPICS)


def test_every_message_validates_and_carries_the_planned_paths(tmp_path, doc):
    _, _, messages = read_back(write_foxglove_mcap(doc, tmp_path / 'map.mcap'))
    validator = jsonschema_rs.validator_for(geojson_schema())
    layers = {}
    for schema, channel, message in messages:
        payload = json.loads(message.data)
        validator.validate(payload)                       # foxglove.GeoJSON, as Foxglove says
        jsonschema_rs.validator_for(json.loads(schema.data)).validate(payload)  # as stored
        assert set(payload) == {'geojson'} and isinstance(payload['geojson'], str)
        layers[channel.topic] = json.loads(payload['geojson'])
    common = {'request_id': doc['request_id'], 'forecast_id': doc['forecast_id']}
    assert all(layer['type'] == 'FeatureCollection' for layer in layers.values())
    for topic, name in PATH_TOPICS.items():
        (feature,) = layers[topic]['features']
        assert feature['type'] == 'Feature' and feature['geometry']['type'] == 'LineString'
        assert feature['geometry']['coordinates'] == [[lon, lat] for lat, lon
                                                      in doc[name]['path']]
        props = feature['properties']
        assert props['time_s'] == doc[name]['time_s']
        assert props['distance_m'] == doc[name]['distance_m']
        assert {k: props[k] for k in common} == common and props['path'] == name
        assert props['name'].startswith(('lower', 'upper', 'mean', 'no-wind'))
        assert set(props['style']) <= LEAFLET_PATH_OPTIONS
        assert props['style']['color'].startswith('#') and props['style']['weight'] > 0
    (band,) = layers['/plan/band']['features']
    assert band['geometry']['type'] == 'MultiPolygon'    # one polygon per stretch apart
    lower = [[lon, lat] for lat, lon in doc['lower']['path']]
    upper = [[lon, lat] for lat, lon in doc['upper']['path']]
    lines = LineString(lower), LineString(upper)
    for polygon in band['geometry']['coordinates']:
        (ring,) = polygon                                 # no holes between two paths
        assert ring[0] == ring[-1] and len(ring) >= 4    # a closed linear ring (RFC 7946)
        assert shapely.is_valid(Polygon(ring))
        twice_area = sum(x0 * y1 - x1 * y0
                         for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:], strict=True))
        assert twice_area > 0                             # counterclockwise exterior ring
        for p in ring:  # a node of a path, or where the two paths cross
            assert p in lower or p in upper or all(
                line.distance(Point(p)) < 1e-9 for line in lines)
    assert band['properties']['time_lo_s'] == doc['lower']['time_s']
    assert band['properties']['time_hi_s'] == doc['upper']['time_s']
    assert set(band['properties']['style']) <= LEAFLET_PATH_OPTIONS
    assert 'fillColor' in band['properties']['style']
    origin, destination = layers['/plan/endpoints']['features']
    for feature, role, (lat, lon) in ((origin, 'origin', doc['lower']['path'][0]),
                                      (destination, 'destination', doc['lower']['path'][-1])):
        assert feature['geometry'] == {'type': 'Point', 'coordinates': [lon, lat]}
        assert feature['properties']['role'] == role == feature['properties']['name']
        assert {k: feature['properties'][k] for k in common} == common
    for layer in layers.values():
        for feature in layer['features']:
            geometry = feature['geometry']
            flat = (geometry['coordinates'] if geometry['type'] == 'LineString'
                    else [p for polygon in geometry['coordinates'] for p in polygon[0]]
                    if geometry['type'] == 'MultiPolygon' else [geometry['coordinates']])
            assert all(len(p) == 2 and positions([p]) == [p] for p in flat)
    assert 'flight_level' not in origin['properties']  # a 2-D plan's ends have no level


def test_a_3d_plan_carries_the_altitude_of_every_node_in_its_geojson(tmp_path):
    """foxglove.GeoJSON has one field, the GeoJSON string: a 3-D plan's altitudes are the
    third element of its positions [m] (RFC 7946 3.1.1), FL x 100 ft by hand; the messages
    still validate; the band stays 2-D; the ends name each path's flight level."""
    doc = plan_doc_3d((30, -90), (60, 10), request_id='foxglove-3d')
    assert len(set(doc['lower']['flight_level'])) > 1
    _, _, messages = read_back(write_foxglove_mcap(doc, tmp_path / 'map3d.mcap'))
    validator = jsonschema_rs.validator_for(geojson_schema())
    layers = {}
    for _, channel, message in messages:
        payload = json.loads(message.data)
        validator.validate(payload)
        layers[channel.topic] = json.loads(payload['geojson'])
    for topic, name in PATH_TOPICS.items():
        (feature,) = layers[topic]['features']
        coords = feature['geometry']['coordinates']
        assert feature['geometry']['type'] == 'LineString'
        assert [c[:2] for c in coords] == [[lon, lat] for lat, lon in doc[name]['path']]
        altitudes = [c[2] for c in coords]
        assert altitudes == doc[name]['altitude_m']
        assert max(abs(a - b) for a, b in zip(
            altitudes, fl_altitude_m(doc[name]['flight_level']), strict=True)) \
            <= ALTITUDE_ROUNDING_M
    (band,) = layers['/plan/band']['features']
    assert all(len(p) == 2 for polygon in band['geometry']['coordinates']
               for ring in polygon for p in ring)
    origin, destination = layers['/plan/endpoints']['features']
    assert origin['geometry']['coordinates'] == [-90.0, 30.0]
    assert origin['properties']['flight_level'] == {n: doc[n]['flight_level'][0]
                                                    for n in PATH_TOPICS.values()}
    assert destination['properties']['flight_level'] == {n: doc[n]['flight_level'][-1]
                                                         for n in PATH_TOPICS.values()}


def test_a_failed_result_has_nothing_to_draw(tmp_path, doc):
    failed = {**{k: doc[k] for k in ('schema', 'version', 'stamp_ns', 'request_id',
                                     'forecast_id')}, 'status': 'error', 'error': 'no route'}
    with pytest.raises(ValueError, match='no paths to draw'):
        write_foxglove_mcap(failed, tmp_path / 'x.mcap')
    assert not (tmp_path / 'x.mcap').exists()


def test_the_report_writes_the_foxglove_file_too(tmp_path, doc):
    from interval_planner.outputs import write_report

    files = write_report(doc, tmp_path / 'rep')
    _, _, messages = read_back(files['foxglove'])
    assert files['foxglove'].name == 'routes.foxglove.mcap'
    _, _, direct = read_back(write_foxglove_mcap(doc, tmp_path / 'direct.mcap'))
    assert messages and [(c.topic, m.data) for _, c, m in messages] == [
        (c.topic, m.data) for _, c, m in direct]  # the same layers and data
