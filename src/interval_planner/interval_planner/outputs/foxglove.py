"""A plan as a Foxglove-ready MCAP file: ``foxglove.GeoJSON`` messages for the Map panel.

Foxglove's Map panel draws ``foxglove.GeoJSON`` (and NavSatFix/LocationFix) messages only; the
pipeline's recordings carry the paths as ``nav_msgs/Path`` with lon/lat stored as x/y, which it
does not draw. This module writes a TrajectoryInterval document as one ``foxglove.GeoJSON``
message per layer, JSON-encoded (message encoding ``json``) with the schema registered as
JSON Schema (schema encoding ``jsonschema``), as Foxglove defines them:

=================  ===========================================================================
topic              content (one FeatureCollection message)
=================  ===========================================================================
/plan/lower        the lower path (T_lo) as a LineString, ``[lon, lat]`` in degrees
/plan/upper        the upper path (T_hi)
/plan/mean         the mean-wind path
/plan/no_wind      the no-wind path
/plan/band         the MultiPolygon between the lower and the upper path (no feature where
                   the two coincide all the way)
/plan/endpoints    origin and destination as Points
=================  ===========================================================================

The geometries are those of the GeoJSON export (:func:`~interval_planner.outputs.exports.
to_geojson`): longitudes in -180..180, a path across the antimeridian a MultiLineString cut
at 180, the band valid polygons, one per stretch where the paths differ, counterclockwise.

A 3-D plan (paths with ``altitude_m``): ``foxglove.GeoJSON`` has one field, the GeoJSON
string, and no altitude field of its own; the altitude goes where GeoJSON puts it, the third
element of each position (RFC 7946, 3.1.1): the paths are ``[lon, lat, altitude]``, the
altitude the node's ``altitude_m`` [m] (the ISA pressure altitude of its flight level),
interpolated with the latitude at a cut at 180, exactly as in the GeoJSON export; the
endpoints carry ``flight_level`` (by path, as there). The Map panel is a 2-D Leaflet map: it
reads the third element as a LatLng's ``alt`` and draws the ground track. The band stays 2-D;
a 2-D plan's messages have no third coordinate.

Every feature has the properties ``request_id`` and ``forecast_id``; paths also ``path``,
``time_s`` and ``distance_m``; the band ``time_lo_s`` and ``time_hi_s``. Foxglove labels a
feature with its ``name`` property and draws LineStrings and Polygons with its ``style``
property, Leaflet path options (``color``, ``weight``, ``opacity``, ``dashArray``,
``fillColor``, ``fillOpacity``; docs.foxglove.dev, Map panel, "GeoJSON"); the colours are the
report map's. Points are drawn as Leaflet markers, which take no path style, so they carry a
``name`` only. Each message's log and publish time is the result's ``stamp_ns``.

The schema (``foxglove_GeoJSON.schema.json`` beside this file) is Foxglove's own definition:
``schemas/jsonschema/GeoJSON.json`` of the foxglove/schemas repository (commit 1660613958c2),
unchanged. Its later home, foxglove/foxglove-sdk, adds the optional ``message_id`` and
``lineage`` fields and makes ``geojson`` required; the messages written here satisfy both.

The document's ids are properties, JSON strings (:func:`json.dumps` quotes and escapes them,
control characters included); the ``name`` Foxglove shows is the layer's own label, never a
document's string.
"""

from __future__ import annotations

import json
from pathlib import Path

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import CompressionType, Writer

from interval_planner.outputs.exports import band_pieces, endpoint_levels, line_pieces
from interval_planner.outputs.geometry import geojson_line, geojson_polygons, wrap_lon
from interval_planner.summary import printable

__all__ = ['LAYERS', 'SCHEMA_NAME', 'SCHEMA_PATH', 'foxglove_layers', 'geojson_schema',
           'write_foxglove_mcap']

SCHEMA_NAME = 'foxglove.GeoJSON'
SCHEMA_PATH = Path(__file__).with_name('foxglove_GeoJSON.schema.json')
#: Topic of each path layer (the band and the endpoints follow them).
LAYERS = {'lower': '/plan/lower', 'upper': '/plan/upper', 'mean': '/plan/mean',
          'no_wind': '/plan/no_wind'}
BAND_TOPIC = '/plan/band'
ENDPOINTS_TOPIC = '/plan/endpoints'

#: Leaflet path options of each layer (the colours and line styles of the report map).
_STYLE = {
    'lower': {'color': '#c0392b', 'weight': 3, 'opacity': 1.0},
    'upper': {'color': '#7b241c', 'weight': 3, 'opacity': 1.0, 'dashArray': '8 6'},
    'mean': {'color': '#1f4e9e', 'weight': 2, 'opacity': 1.0},
    'no_wind': {'color': '#000000', 'weight': 2, 'opacity': 1.0, 'dashArray': '2 5'},
    'band': {'color': '#c0392b', 'weight': 1, 'opacity': 0.6, 'fillColor': '#e74c3c',
             'fillOpacity': 0.25},
}
_LABEL = {'lower': 'lower path (T_lo)', 'upper': 'upper path (T_hi)',
          'mean': 'mean-wind path', 'no_wind': 'no-wind path'}


def geojson_schema() -> dict:
    """Foxglove's ``foxglove.GeoJSON`` JSON Schema (the file beside this module)."""
    return json.loads(SCHEMA_PATH.read_text(encoding='utf-8'))


def foxglove_layers(doc: dict) -> dict[str, dict]:
    """The GeoJSON FeatureCollection of each topic (see the module's table) of ``doc``.

    Raises
    ------
    ValueError
        for a document whose status is not ok (it has no paths).
    """
    if doc.get('status') != 'ok':
        raise ValueError(f"request {printable(doc.get('request_id'))} has status "
                         f"{doc.get('status')!r}: no paths to draw")
    common = {'request_id': doc['request_id'], 'forecast_id': doc['forecast_id']}
    layers = {}
    reference = doc['lower']['path'][0][1]
    for name, topic in LAYERS.items():
        p = doc[name]
        layers[topic] = _collection([{
            'type': 'Feature',
            'geometry': geojson_line(line_pieces(p, reference, name)),
            'properties': {'name': f"{_LABEL[name]}: {p['time_s']:.0f} s", 'path': name,
                           'time_s': p['time_s'], 'distance_m': p['distance_m'], **common,
                           'style': dict(_STYLE[name])}}])
    band = geojson_polygons(band_pieces(doc))
    layers[BAND_TOPIC] = _collection([] if band is None else [{
        'type': 'Feature', 'geometry': band,
        'properties': {'name': 'trajectory interval band', 'path': 'band',
                       'time_lo_s': doc['lower']['time_s'],
                       'time_hi_s': doc['upper']['time_s'], **common,
                       'style': dict(_STYLE['band'])}}])
    (olat, olon), (dlat, dlon) = doc['lower']['path'][0], doc['lower']['path'][-1]
    levels = endpoint_levels(doc)
    layers[ENDPOINTS_TOPIC] = _collection([
        {'type': 'Feature', 'geometry': {'type': 'Point', 'coordinates': [wrap_lon(lon), lat]},
         'properties': {'name': role, 'role': role, **common, **levels.get(role, {})}}
        for role, lat, lon in (('origin', olat, olon), ('destination', dlat, dlon))])
    return layers


def _collection(features: list[dict]) -> dict:
    return {'type': 'FeatureCollection', 'features': features}


def write_foxglove_mcap(doc: dict, path: str | Path) -> Path:
    """Write ``doc`` (a TrajectoryInterval document with status ok) as a Foxglove-ready MCAP
    file of ``foxglove.GeoJSON`` messages, one topic per layer; return the path.

    Raises
    ------
    ValueError
        for a document whose status is not ok.
    OSError
        if the file cannot be written.
    """
    layers = foxglove_layers(doc)
    path = Path(path)
    stamp = int(doc['stamp_ns'])
    with path.open('wb') as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile='', library='interval_planner.outputs.foxglove')
        schema_id = writer.register_schema(SCHEMA_NAME, SchemaEncoding.JSONSchema,
                                           SCHEMA_PATH.read_bytes())
        for topic, collection in layers.items():
            channel = writer.register_channel(topic, MessageEncoding.JSON, schema_id)
            message = {'geojson': json.dumps(collection, separators=(',', ':'))}
            writer.add_message(channel, log_time=stamp, publish_time=stamp, sequence=0,
                               data=json.dumps(message).encode('utf-8'))
        writer.finish()
    return path
