"""Routes on any grid: longitudes matched modulo 360, the shorter way round, and the planning
area cut around the route.

The rule (:func:`fit_to_route`):

1. The destination's longitude is taken within 180 deg of the origin's (the great circle's
   sense: the shorter way round, across 0 deg or the antimeridian where that is shorter).
2. The window is the great circle's bounding box (sampled every 0.5 deg of arc) plus
   ``margin_deg`` on every side (latitudes clipped to the poles).
3. A global grid (its longitudes close the circle) is cut to the window, unrolled so its
   longitudes run continuously across it; so a global 0.25 deg file never builds a
   planet-sized planning grid.
4. A regional grid is shifted by a multiple of 360 deg to the route's longitudes, and cut to
   the window only where the window covers less than half of it (a large file). If the
   shorter way round leaves the grid's longitudes, the route is refused (never planned the
   long way): the message names both ranges.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from grey_quant import WindIntervals
from interval_planner.errors import ParameterError
from interval_planner.geodesy import great_circle_distance_m
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.grids import Area, crop_indices, is_global

_Model = TypeVar('_Model', WindIntervals, WindEnsemble)

__all__ = ['RouteFit', 'align_to_grid', 'fit_to_route', 'route_window', 'shorter_way']

#: Default margin around the great circle's bounding box [deg].
DEFAULT_MARGIN_DEG = 10.0
#: A regional grid is cut to the route only where the window covers less than this part of
#: its area (a "large file"); otherwise it is used whole, so plans on the same regional
#: forecast share one planning grid (the node's planner cache, fleet runs).
LARGE_GRID_RATIO = 0.5


def shorter_way(origin: Sequence[float], destination: Sequence[float]
                ) -> tuple[tuple[float, float], tuple[float, float]]:
    """Origin with its longitude in -180..180, destination within 180 deg of it."""
    o_lat, o_lon = float(origin[0]), ((float(origin[1]) + 180.0) % 360.0) - 180.0
    d_lat, d_lon = float(destination[0]), float(destination[1])
    d_lon = o_lon + ((d_lon - o_lon + 180.0) % 360.0) - 180.0
    return (o_lat, o_lon), (d_lat, d_lon)


def route_window(origin: Sequence[float], destination: Sequence[float],
                 margin_deg: float = DEFAULT_MARGIN_DEG) -> Area:
    """The great circle's bounding box plus ``margin_deg``, longitudes continuous along the
    shorter way (see :func:`shorter_way`)."""
    (o_lat, o_lon), (d_lat, d_lon) = shorter_way(origin, destination)
    arc_deg = np.degrees(great_circle_distance_m(o_lat, o_lon, d_lat, d_lon) / 6371000.0)
    n = max(2, int(np.ceil(arc_deg / 0.5)) + 1)
    lat, lon = _great_circle_points(o_lat, o_lon, d_lat, d_lon, n)
    lon = o_lon + np.degrees(np.unwrap(np.radians(lon - o_lon)))
    return Area(max(-90.0, float(lat.min()) - margin_deg),
                min(90.0, float(lat.max()) + margin_deg),
                float(lon.min()) - margin_deg, float(lon.max()) + margin_deg)


def _great_circle_points(lat1: float, lon1: float, lat2: float, lon2: float, n: int
                         ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points along the great circle (spherical linear interpolation of unit vectors)."""
    p1, p2 = (np.array([np.cos(np.radians(a)) * np.cos(np.radians(b)),
                        np.cos(np.radians(a)) * np.sin(np.radians(b)),
                        np.sin(np.radians(a))]) for a, b in ((lat1, lon1), (lat2, lon2)))
    omega = np.arccos(np.clip(p1 @ p2, -1.0, 1.0))
    f = np.linspace(0.0, 1.0, n)[:, None]
    if omega < 1e-12:
        pts = np.repeat(p1[None], n, axis=0)
    else:
        pts = (np.sin((1 - f) * omega) * p1 + np.sin(f * omega) * p2) / np.sin(omega)
    return (np.degrees(np.arcsin(np.clip(pts[:, 2], -1, 1))),
            np.degrees(np.arctan2(pts[:, 1], pts[:, 0])))


@dataclass(frozen=True, eq=False)
class RouteFit:
    """Winds cut to a route, and the route in the grid's longitudes."""

    intervals: WindIntervals
    ensemble: WindEnsemble | None
    origin: tuple[float, float]
    destination: tuple[float, float]
    #: The window the winds were cut to, or None if the grid was used whole.
    window: Area | None


def fit_to_route(intervals: WindIntervals, origin: Sequence[float],
                 destination: Sequence[float], ensemble: WindEnsemble | None = None,
                 margin_deg: float = DEFAULT_MARGIN_DEG) -> RouteFit:
    """Apply the module's rule: the winds cut to the route's window, and the route's
    positions in the cut grid's longitudes. Raises ParameterError where the shorter way
    round needs data the grid does not cover."""
    if not (np.isfinite(margin_deg) and margin_deg >= 0):
        raise ParameterError(f'route margin {margin_deg} deg, expected >= 0')
    (o_lat, o_lon), (d_lat, d_lon) = shorter_way(origin, destination)
    lat, lon = intervals.lat_deg, intervals.lon_deg
    window = route_window(origin, destination, margin_deg)
    if is_global(lon):
        area = window
    else:
        shift = _shift_into(lon, min(o_lon, d_lon), max(o_lon, d_lon))
        if shift is None:
            raise ParameterError(_uncovered(lon, origin, destination, o_lon, d_lon))
        o_lon, d_lon = o_lon - shift, d_lon - shift
        area = Area(max(window.lat_min, float(lat[0])), min(window.lat_max, float(lat[-1])),
                    max(window.lon_min - shift, float(lon[0])),
                    min(window.lon_max - shift, float(lon[-1])))
        window_area = (area.lat_max - area.lat_min) * (area.lon_max - area.lon_min)
        grid_area = (lat[-1] - lat[0]) * (lon[-1] - lon[0])
        if window_area >= LARGE_GRID_RATIO * grid_area:  # not a large file: used whole
            return RouteFit(intervals, ensemble, (o_lat, o_lon), (d_lat, d_lon), None)
    try:
        rows, cols, new_lat, new_lon = crop_indices(lat, lon, area)
    except EnsembleError as exc:
        raise ParameterError(f'route {tuple(origin)} -> {tuple(destination)}: {exc}') from None
    cut = _cut(intervals, rows, cols, new_lat, new_lon)
    cut_ens = None if ensemble is None else _cut(ensemble, rows, cols, new_lat, new_lon)
    # The route in the cut grid's longitudes (they run continuously across the window).
    shift = _shift_into(new_lon, min(o_lon, d_lon), max(o_lon, d_lon))
    if shift is None:  # the window always holds the route; a grid too coarse might not
        raise ParameterError(f'route {tuple(origin)} -> {tuple(destination)} falls outside '
                             f'the cut grid {new_lon[0]:g}..{new_lon[-1]:g}')
    return RouteFit(cut, cut_ens, (o_lat, o_lon - shift), (d_lat, d_lon - shift), area)


def align_to_grid(lon: np.ndarray, origin: Sequence[float], destination: Sequence[float]
                  ) -> tuple[tuple[float, float], tuple[float, float]]:
    """The route's positions in the grid's longitudes, the shorter way round; ParameterError
    if the grid does not cover it (it is never planned the long way)."""
    (o_lat, o_lon), (d_lat, d_lon) = shorter_way(origin, destination)
    shift = _shift_into(lon, min(o_lon, d_lon), max(o_lon, d_lon))
    if shift is None:
        raise ParameterError(_uncovered(lon, origin, destination, o_lon, d_lon))
    return (o_lat, o_lon - shift), (d_lat, d_lon - shift)


def _uncovered(lon: np.ndarray, origin: Sequence[float], destination: Sequence[float],
               o_lon: float, d_lon: float) -> str:
    """Why a route is not on a regional grid: an end off its longitudes, or the shorter way
    round between two ends that are on it."""
    for name, position, value in (('origin', origin, o_lon), ('destination', destination,
                                                               d_lon)):
        if _shift_into(lon, value, value) is None:
            return (f'{name} ({position[0]:g}, {position[1]:g}) lies outside the planning '
                    f'grid: its longitudes are {lon[0]:g}..{lon[-1]:g} (mod 360)')
    return (f'the shorter way round from {tuple(origin)} to {tuple(destination)} spans '
            f'longitudes {min(o_lon, d_lon):g}..{max(o_lon, d_lon):g} (mod 360), which the '
            f'grid ({lon[0]:g}..{lon[-1]:g}) does not cover; it is not planned the long way '
            'round')


def _shift_into(lon: np.ndarray, lo: float, hi: float) -> float | None:
    """A multiple of 360 that moves [lo, hi] into the grid's longitudes, or None."""
    for k in range(-2, 3):
        s = 360.0 * k
        if lon[0] - 1e-9 <= lo - s and hi - s <= lon[-1] + 1e-9:
            return s
    return None


def _cut(model: _Model, rows: slice, cols: np.ndarray, lat: np.ndarray, lon: np.ndarray
         ) -> _Model:
    """``model`` (WindIntervals or WindEnsemble) cut to the window: every gridded field it
    holds (the winds, and the temperature where it has one), every step alike."""
    return model.on_grid(lat, lon, lambda a: np.ascontiguousarray(a[..., rows, :][..., cols]))
