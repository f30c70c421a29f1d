"""The geometry the outputs write: longitudes in -180..180, lines and polygons split at the
antimeridian (RFC 7946, section 3.1.9), and the interval band as valid polygons.

The planner's paths are continuous in longitude: a route from Tokyo to Seattle runs from
140.5 to 237.75 deg east, so that every link is a short step. That is the frame to compute
in (the band, the crossings), and no output may show it: GeoJSON asks for -180..180 and for
geometries cut at 180 (a LineString from 179.75 to -179.75 would cross the whole map), and
so do KML viewers and Foxglove's Leaflet map.

- :func:`split_line`: a path in its continuous frame, cut where it crosses a meridian
  ``180 + 360 k``, each piece shifted into -180..180. The crossing is interpolated linearly
  in (lon, lat), which is how GeoJSON draws a line between two positions (RFC 7946, 3.1.1),
  so the pieces draw the same line; two pieces meet at +180 and -180 at one latitude.
- :func:`band_polygons`: the area between the lower and the upper path. The two paths share
  the origin, the destination and, where the intervals are narrow, whole runs of nodes; the
  ring "lower forward, upper back" then retraces itself and is no valid polygon (GEOS: Ring
  Self-intersection). Instead the two paths are noded together and polygonized: one polygon
  for each stretch where the paths differ (a "lens" between two points where they meet),
  none where they coincide, each valid.
- :func:`split_polygons`: polygons of the continuous frame clipped to the 360 deg strips
  ``[-180 + 360 k, 180 + 360 k]`` and shifted into -180..180, counterclockwise (RFC 7946's
  right-hand rule).

All coordinates are ``(lon, lat)`` in degrees, as GeoJSON and shapely take them; the
documents' paths are ``[lat, lon]`` (:func:`path_lonlat` turns them). A 3-D plan's lines have
a third coordinate, the altitude [m] (GeoJSON's position ``[lon, lat, height]``, RFC 7946,
3.1.1): :func:`path_lonlat` appends it, and :func:`split_line` interpolates it at a crossing
of 180 as it interpolates the latitude, so both pieces carry it and draw the same line. The
band stays 2-D: it lies between paths at different levels and has no one altitude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, MultiPolygon, Polygon, box

__all__ = ['band_polygons', 'geojson_line', 'geojson_polygons', 'path_lonlat', 'polygon_rings',
           'split_line', 'split_polygons', 'wrap_lon']

#: Coordinates this close to +-180 after the shift [deg] are set to +-180 exactly.
_SNAP_DEG = 1e-9


def wrap_lon(lon_deg: float) -> float:
    """A longitude [deg] in -180..180 (180 itself, the antimeridian, comes out as -180)."""
    return (float(lon_deg) + 180.0) % 360.0 - 180.0


def path_lonlat(path: Sequence[Sequence[float]] | npt.ArrayLike,
                reference_lon_deg: float | None = None,
                altitude_m: npt.ArrayLike | None = None) -> np.ndarray:
    """A document's ``[[lat, lon], ...]`` path as a continuous ``(lon, lat)`` array, or
    ``(lon, lat, altitude)`` with ``altitude_m``.

    Longitudes are unwrapped (no step of 180 deg or more between two nodes; a planner path
    already has none) and shifted by a multiple of 360 so that the first lies within 180 deg
    of ``reference_lon_deg`` (default: as it is), so several paths share one frame.

    Parameters
    ----------
    path : array_like [shape=(N, 2)]
        ``[lat, lon]`` of each node [deg].
    reference_lon_deg : float, optional
        The longitude [deg] the first node is brought within 180 deg of.
    altitude_m : array_like [shape=(N,)], optional
        The altitude of each node [m] (a 3-D plan's ``altitude_m``), the third column.

    Returns
    -------
    ndarray [shape=(N, 2)] or [shape=(N, 3)]

    Raises
    ------
    ValueError
        for altitudes that are not one finite value per node (one line).
    """
    points = np.asarray(path, dtype=float).reshape(-1, 2)
    lon = np.unwrap(points[:, 1], period=360.0)
    if reference_lon_deg is not None and lon.size:
        lon = lon + 360.0 * np.round((reference_lon_deg - lon[0]) / 360.0)
    if altitude_m is None:
        return np.column_stack([lon, points[:, 0]])
    alt = np.asarray(altitude_m, dtype=float)
    if alt.shape != lon.shape:
        raise ValueError(f'altitude_m of shape {alt.shape} for a path of {lon.size} nodes, '
                         'expected one altitude [m] per node')
    if not np.isfinite(alt).all():
        bad = int(np.flatnonzero(~np.isfinite(alt))[0])
        raise ValueError(f'altitude_m {alt[bad]} at node {bad}, expected a finite altitude [m]')
    return np.column_stack([lon, points[:, 0], alt])


def _strip(lon_deg: float) -> int:
    """Index k of the strip [-180 + 360 k, 180 + 360 k) holding ``lon_deg``."""
    return math.floor((lon_deg + 180.0) / 360.0)


def split_line(lonlat: npt.ArrayLike) -> list[list[list[float]]]:
    """A continuous ``(lon, lat)`` or ``(lon, lat, altitude)`` line cut at every meridian
    ``180 + 360 k`` it crosses.

    Parameters
    ----------
    lonlat : array_like [shape=(N, 2)] or [shape=(N, 3)]
        The line's points, longitudes continuous (:func:`path_lonlat`) [deg], latitudes
        [deg] and, in a third column, altitudes [m].

    Returns
    -------
    list of pieces, each a list of ``[lon, lat]`` [deg] (or ``[lon, lat, altitude]``) in
    -180..180
        One piece for a line that does not cross; otherwise a piece ends on +180 (or -180)
        where the next starts on -180 (or +180), at the same latitude and altitude: the
        linear interpolation (in longitude) of the crossing link, or the node itself where
        one lies on 180.
    """
    raw = np.asarray(lonlat, dtype=float)
    width = raw.shape[-1] if raw.ndim == 2 and raw.shape[-1] in (2, 3) else 2
    points = raw.reshape(-1, width)
    lon = points[:, 0]
    lo, hi = np.minimum(lon[:-1], lon[1:]), np.maximum(lon[:-1], lon[1:])
    # links that may cross a meridian 180 + 360 k (ends included), and interior nodes on one
    crossing = np.floor((hi - 180.0) / 360.0) >= np.ceil((lo - 180.0) / 360.0)
    on_node = _on_boundary(lon)
    on_node[[0, -1]] = False
    pieces: list[np.ndarray] = []
    head: list[tuple[float, ...]] = []  # the crossing point that starts the next piece
    start = 0
    for i in sorted({*np.nonzero(crossing)[0].tolist(), *np.nonzero(on_node)[0].tolist()}):
        if on_node[i] and i > start:  # a node on 180: the line may go on on the other side
            pieces.append(_rows(head, points[start:i + 1]))
            head, start = [], i
        if i < len(crossing) and crossing[i]:
            (lon0, *rest0), (lon1, *rest1) = points[i], points[i + 1]
            marks = [(m, *(v0 + (m - lon0) / (lon1 - lon0) * (v1 - v0)
                           for v0, v1 in zip(rest0, rest1, strict=True)))
                     for m in _boundaries(lon0, lon1)]
            if not marks:
                continue
            pieces.append(_rows(head, points[start:i + 1], marks[:1]))
            pieces += [np.array([a, b]) for a, b in zip(marks, marks[1:], strict=False)]
            head, start = marks[-1:], i + 1
    pieces.append(_rows(head, points[start:]))
    return _merge_same_side([_shift_piece(p) for p in pieces if len(p) > 1]
                            or [_shift_piece(pieces[-1])])


def _on_boundary(lon_deg: np.ndarray) -> np.ndarray:
    return (lon_deg - 180.0) % 360.0 == 0.0


def _boundaries(lon0: float, lon1: float) -> list[float]:
    """The meridians 180 + 360 k strictly between two longitudes, in the line's order."""
    lo, hi = min(lon0, lon1), max(lon0, lon1)
    ms = [180.0 + 360.0 * k for k in range(math.ceil((lo - 180.0) / 360.0),
                                           math.floor((hi - 180.0) / 360.0) + 1)]
    ms = [m for m in ms if lo < m < hi]
    return ms if lon1 > lon0 else ms[::-1]


def _rows(head: Sequence[tuple[float, ...]], body: np.ndarray,
          tail: Sequence[tuple[float, ...]] = ()) -> np.ndarray:
    width = body.shape[1]
    return np.concatenate([np.array(head, float).reshape(-1, width), body,
                           np.array(tail, float).reshape(-1, width)])


def _shift_piece(piece: np.ndarray) -> list[list[float]]:
    """A piece that lies in one strip, shifted into -180..180 (repeated points dropped)."""
    inner = piece[~_on_boundary(piece[:, 0]), 0]
    k = _strip(float(inner.mean())) if inner.size else _strip(float(piece[0, 0]) - 1.0)
    xy = _snap_array(piece, k)
    keep = np.concatenate([[True], (np.diff(xy, axis=0) != 0).any(axis=1)])
    return xy[keep].tolist()


def _merge_same_side(pieces: list[list[list[float]]]) -> list[list[list[float]]]:
    """Join consecutive pieces that meet at the same coordinate (a line that touched 180 at
    a node without crossing it)."""
    merged: list[list[list[float]]] = []
    for piece in pieces:
        if merged and merged[-1][-1] == piece[0]:
            merged[-1] = merged[-1] + piece[1:]
        else:
            merged.append(piece)
    return merged


def band_polygons(lower: npt.ArrayLike, upper: npt.ArrayLike) -> MultiPolygon:
    """The area between two paths that share their ends, as valid polygons.

    Parameters
    ----------
    lower, upper : array_like [shape=(N, 2)], [shape=(M, 2)]
        The two paths as continuous ``(lon, lat)`` [deg] in one frame (:func:`path_lonlat`).

    Returns
    -------
    shapely.MultiPolygon
        One polygon per stretch where the paths differ, bounded by the two paths between
        the points where they meet (or cross); empty where they coincide all the way.
        Polygons touch at most at those points, so the MultiPolygon is valid.
    """
    lines = [LineString(np.asarray(p, dtype=float).reshape(-1, 2)) for p in (lower, upper)]
    noded = shapely.unary_union([line for line in lines if line.length > 0])
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(noded)))
    parts = [f for f in faces if isinstance(f, Polygon) and f.area > 0]
    return MultiPolygon(sorted(parts, key=lambda p: p.bounds[0]))


def split_polygons(geometry: Polygon | MultiPolygon) -> list[Polygon]:
    """Polygons of the continuous frame cut at every meridian ``180 + 360 k`` and shifted
    into -180..180, each counterclockwise (holes clockwise), west to east in the frame."""
    parts = [p for p in shapely.get_parts(geometry) if not p.is_empty]
    if not parts:
        return []
    west, _, east, _ = MultiPolygon(parts).bounds
    out = []
    for k in range(_strip(west), _strip(east) + 1):
        strip = box(-180.0 + 360.0 * k, -90.0, 180.0 + 360.0 * k, 90.0)
        for polygon in parts:
            piece = polygon.intersection(strip)
            for p in shapely.get_parts(piece):
                if isinstance(p, Polygon) and p.area > 0:
                    shifted = shapely.transform(p, lambda xy, k=k: _snap_array(xy, k))
                    out.append(shapely.orient_polygons(shifted, exterior_cw=False))
    return out


def _snap_array(xy: np.ndarray, k: int) -> np.ndarray:
    xy = xy.copy()
    xy[:, 0] -= 360.0 * k
    xy[np.abs(xy[:, 0] - 180.0) < _SNAP_DEG, 0] = 180.0
    xy[np.abs(xy[:, 0] + 180.0) < _SNAP_DEG, 0] = -180.0
    return xy


def geojson_line(pieces: list[list[list[float]]]) -> dict:
    """A GeoJSON geometry of :func:`split_line`'s pieces: a LineString for one piece, a
    MultiLineString for several."""
    if len(pieces) == 1:
        return {'type': 'LineString', 'coordinates': pieces[0]}
    return {'type': 'MultiLineString', 'coordinates': pieces}


def polygon_rings(polygon: Polygon) -> list[list[list[float]]]:
    """A polygon's rings (exterior first) as ``[[lon, lat], ...]`` lists, closed."""
    return [[[float(x), float(y)] for x, y in ring.coords]
            for ring in (polygon.exterior, *polygon.interiors)]


def geojson_polygons(polygons: list[Polygon]) -> dict | None:
    """A GeoJSON MultiPolygon of :func:`split_polygons`'s polygons; None (a Feature without
    geometry, RFC 7946 3.2) where there is none."""
    if not polygons:
        return None
    return {'type': 'MultiPolygon', 'coordinates': [polygon_rings(p) for p in polygons]}
