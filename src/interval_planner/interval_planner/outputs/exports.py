"""Route exports: GeoJSON, and ICAO-style lat/lon waypoint strings (``3000N09000W``)."""

from __future__ import annotations

import re

import numpy as np
import numpy.typing as npt
from shapely.geometry import Polygon

from interval_planner.outputs.geometry import (
    band_polygons,
    geojson_line,
    geojson_polygons,
    path_lonlat,
    split_line,
    split_polygons,
    wrap_lon,
)

__all__ = ['band_pieces', 'endpoint_levels', 'format_position', 'line_pieces',
           'parse_route_string', 'route_string', 'thin_path', 'to_geojson']

PATH_NAMES = ('lower', 'upper', 'mean', 'no_wind')


def to_geojson(doc: dict) -> dict:
    """A GeoJSON (RFC 7946) FeatureCollection of a TrajectoryInterval document.

    One Feature per path, a LineString of ``[lon, lat]`` [deg], or a MultiLineString where
    the path crosses the antimeridian (cut at 180, RFC 7946 3.1.9; see
    :mod:`~interval_planner.outputs.geometry`), with properties ``path``
    (lower/upper/mean/no_wind/member), ``time_s``, ``distance_m``, ``request_id``,
    ``forecast_id`` and ``member`` for member paths; the band between the lower and the upper
    path (``path: band``, ``time_lo_s``, ``time_hi_s``), a MultiPolygon of valid polygons, or
    no geometry (``null``) where the two paths coincide; the origin and the destination as
    Points. Every longitude is in -180..180.

    A 3-D plan's paths (those with ``altitude_m``) are ``[lon, lat, altitude]`` positions,
    the altitude the node's ``altitude_m`` [m] (RFC 7946 3.1.1: the third element is the
    height in metres; here the ISA pressure altitude of the flight level), interpolated
    with the latitude where a line is cut at 180. The origin and destination Points then
    carry ``flight_level``: the flight level [FL] each path leaves the origin at (arrives
    at the destination at), by path name; the paths may differ there, so the Points stay
    ``[lon, lat]`` on the ground track. The band stays 2-D. A 2-D plan's output has no
    third coordinate and no ``flight_level``.
    """
    common = {'request_id': doc['request_id'], 'forecast_id': doc['forecast_id']}
    reference = doc['lower']['path'][0][1]
    features = []
    for name in PATH_NAMES:
        features.append(_line(doc[name], {**common, 'path': name}, reference, name))
    for i, member in enumerate(doc.get('members', [])):
        features.append(_line(member, {**common, 'path': 'member',
                                       'member': member.get('member', i)}, reference,
                              f'member {i}'))
    features.append({'type': 'Feature', 'geometry': geojson_polygons(band_pieces(doc)),
                     'properties': {**common, 'path': 'band',
                                    'time_lo_s': doc['lower']['time_s'],
                                    'time_hi_s': doc['upper']['time_s']}})
    first, last = doc['lower']['path'][0], doc['lower']['path'][-1]
    levels = endpoint_levels(doc)
    for role, (lat, lon) in (('origin', first), ('destination', last)):
        features.append({'type': 'Feature', 'geometry': {'type': 'Point',
                                                         'coordinates': [wrap_lon(lon), lat]},
                         'properties': {**common, 'role': role, **levels.get(role, {})}})
    return {'type': 'FeatureCollection', 'features': features}


def line_pieces(path: dict, reference_lon_deg: float | None = None,
                name: str = 'path') -> list[list[list[float]]]:
    """A document path's ``[lon, lat]`` pieces in -180..180, cut at the antimeridian;
    ``[lon, lat, altitude]`` for a 3-D plan's path (with ``altitude_m`` [m]), the altitude
    interpolated with the latitude at a cut. ValueError (one line, starting with ``name``)
    for altitudes that are not one finite value per node."""
    try:
        lonlat = path_lonlat(path['path'], reference_lon_deg, path.get('altitude_m'))
    except ValueError as e:
        raise ValueError(f'{name}: {e}') from None
    return split_line(lonlat)


def endpoint_levels(doc: dict) -> dict[str, dict]:
    """``{'origin': {'flight_level': {path: FL}}, 'destination': {...}}``: the flight level
    each of the four paths that has one (a 3-D plan's) leaves the origin at and arrives at
    the destination at (its first and last ``flight_level``); ``{}`` for a 2-D plan."""
    out: dict[str, dict] = {}
    for name in PATH_NAMES:
        levels = (doc.get(name) or {}).get('flight_level')
        if not levels:
            continue
        for role, k in (('origin', 0), ('destination', -1)):
            out.setdefault(role, {'flight_level': {}})['flight_level'][name] = int(levels[k])
    return out


def band_pieces(doc: dict) -> list[Polygon]:
    """The band between the document's lower and upper path: valid polygons in -180..180,
    cut at the antimeridian, counterclockwise (none where the paths coincide)."""
    lower = path_lonlat(doc['lower']['path'])
    upper = path_lonlat(doc['upper']['path'], float(lower[0, 0]))
    return split_polygons(band_polygons(lower, upper))


def _line(path: dict, properties: dict, reference_lon_deg: float, name: str) -> dict:
    return {'type': 'Feature',
            'geometry': geojson_line(line_pieces(path, reference_lon_deg, name)),
            'properties': {**properties, 'time_s': path['time_s'],
                           'distance_m': path['distance_m']}}


def format_position(lat_deg: float, lon_deg: float) -> str:
    """ICAO lat/lon waypoint, degrees and minutes: ``ddmmNdddmmW`` (e.g. ``4530N05000W``)."""
    lat_min = int(round(abs(lat_deg) * 60))
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    lon_min = int(round(abs(lon) * 60))
    return (f'{lat_min // 60:02d}{lat_min % 60:02d}{"N" if lat_deg >= 0 else "S"}'
            f'{lon_min // 60:03d}{lon_min % 60:02d}{"E" if lon >= 0 else "W"}')


_POSITION = re.compile(r'^(\d{2})(\d{2})([NS])(\d{3})(\d{2})([EW])$')


def parse_route_string(text: str) -> list[tuple[float, float]]:
    """The (lat, lon) [deg] of each waypoint of :func:`route_string`'s output."""
    out = []
    for token in text.split():
        m = _POSITION.match(token)
        if m is None:
            raise ValueError(f'waypoint {token!r}, expected ddmmNdddmmW (e.g. 4530N05000W)')
        lat = (int(m[1]) + int(m[2]) / 60) * (1 if m[3] == 'N' else -1)
        lon = (int(m[4]) + int(m[5]) / 60) * (1 if m[6] == 'E' else -1)
        out.append((lat, lon))
    return out


def thin_path(path: npt.ArrayLike, spacing_deg: float = 10.0) -> list[tuple[float, float]]:
    """Origin, the path's crossing of every meridian that is a multiple of ``spacing_deg``
    (how east-west oceanic routes are reported: every 10 deg of longitude), destination.

    The crossing latitude is interpolated along the path's legs, so a path whose links skip
    columns is reported at the same meridians.
    """
    points = np.asarray(path, dtype=float)
    lat, lon = points[:, 0], points[:, 1]
    order = np.argsort(lon, kind='stable')
    first, last = min(lon[0], lon[-1]), max(lon[0], lon[-1])
    meridians = spacing_deg * np.arange(np.floor(first / spacing_deg) + 1,
                                        np.ceil(last / spacing_deg))
    if lon[-1] < lon[0]:
        meridians = meridians[::-1]
    crossings = np.interp(meridians, lon[order], lat[order])
    return ([(float(lat[0]), float(lon[0]))]
            + [(float(a), float(m)) for a, m in zip(crossings, meridians, strict=True)]
            + [(float(lat[-1]), float(lon[-1]))])


def route_string(path: npt.ArrayLike, spacing_deg: float = 10.0) -> str:
    """ICAO-style route of a ``[[lat, lon], ...]`` path thinned by :func:`thin_path`."""
    return ' '.join(format_position(lat, lon) for lat, lon in thin_path(path, spacing_deg))


def path_array(path: dict) -> np.ndarray:
    return np.asarray(path['path'], dtype=float)
