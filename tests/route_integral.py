"""An independent route-time integrator, the tests' oracle for the re-flight and the planner.

It takes any sequence of points, samples each great-circle leg finely (every ``step_m``, 10
km by default), interpolates the wind bilinearly in latitude and longitude at each sample (a
rule unlike the planner's Shepard interpolation and link-end means), turns it into a ground
speed along the local course and integrates ``dt = ds / ground_speed`` with the trapezoidal
rule. A 2-D wind ``[n_lat, n_lon]`` gives one time per leg, a 3-D one ``[n_members, n_lat,
n_lon]`` one per member and leg. It was the product's first evaluator; the product now flies
every table with :func:`interval_planner.outputs.reflight.fly` (the planner's own link rule),
and this stays here as the second algorithm the tests compare with.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from interval_planner.geodesy import EARTH_RADIUS_M, great_circle_distance_m
from interval_planner.outputs.reflight import RouteTimes, WindField
from interval_planner.planner import GROUND_SPEED_MODELS

__all__ = ['evaluate_route']


def _unit_vectors(lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], -1)


def _bilinear(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell index and fraction of ``x`` on an increasing ``axis`` (clamped to its ends)."""
    cell = np.clip(np.searchsorted(axis, x, side='right') - 1, 0, axis.size - 2)
    frac = np.clip((x - axis[cell]) / (axis[cell + 1] - axis[cell]), 0.0, 1.0)
    return cell, frac


def _wind_at(wind: WindField, lat_deg: np.ndarray,
             lon_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lat_axis = np.asarray(wind.lat_deg, dtype=float)
    lon_axis = np.asarray(wind.lon_deg, dtype=float)
    lon = lon_deg.copy()  # into the grid's longitude convention (-180..180 or 0..360)
    lon = np.where(lon < lon_axis[0] - 1e-9, lon + 360.0, lon)
    lon = np.where(lon > lon_axis[-1] + 1e-9, lon - 360.0, lon)
    i, fy = _bilinear(lat_axis, lat_deg)
    j, fx = _bilinear(lon_axis, lon)
    out = []
    for field in (wind.east_mps, wind.north_mps):
        f = np.asarray(field, dtype=float)
        out.append((1 - fy) * (1 - fx) * f[..., i, j] + fy * (1 - fx) * f[..., i + 1, j]
                   + (1 - fy) * fx * f[..., i, j + 1] + fy * fx * f[..., i + 1, j + 1])
    return out[0], out[1]


def evaluate_route(points_deg: npt.ArrayLike, wind: WindField | None, tas_mps: float,
                   ground_speed: str = 'triangle', step_m: float = 10_000.0,
                   radius_m: float = EARTH_RADIUS_M) -> RouteTimes:
    """Fly a route of great-circle legs through a gridded wind: time and wind per leg.

    Parameters
    ----------
    points_deg : array_like [shape=(n_points, 2)]
        The route's points (lat, lon) [deg], in order; n_points >= 2. Longitudes may use
        either convention (-180..180 or 0..360); each leg takes the shorter way.
    wind : object or None
        ``lat_deg [n_lat]``, ``lon_deg [n_lon]`` (increasing) and ``east_mps``, ``north_mps``
        ``[n_lat, n_lon]`` or ``[n_members, n_lat, n_lon]`` [m/s], e.g. a MeanWind or a
        WindEnsemble. Off the grid the wind of its nearest edge is taken. None: still air.
    tas_mps : float
        True airspeed [m/s], > 0.
    ground_speed : str
        'triangle' (the wind triangle) or 'paper' (TAS + tailwind, eq. 6).
    step_m : float
        Longest sampling step along a leg [m]; each leg is cut into ``ceil(d / step_m)``
        equal pieces (at least one).
    radius_m : float
        Earth radius [m].

    Returns
    -------
    RouteTimes

    Raises
    ------
    ValueError
        Fewer than two points, a non-positive TAS or step, an unknown model, or a leg between
        (nearly) antipodal points, whose great circle is not defined.
    """
    pts = np.asarray(points_deg, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2 or not np.isfinite(pts).all():
        raise ValueError(f'points_deg of shape {pts.shape}, expected (n >= 2, 2) finite '
                         '(lat, lon) [deg]')
    if not (np.isfinite(tas_mps) and tas_mps > 0):
        raise ValueError(f'tas_mps={tas_mps}, expected > 0 m/s')
    if not (np.isfinite(step_m) and step_m > 0):
        raise ValueError(f'step_m={step_m}, expected > 0 m')
    if ground_speed not in GROUND_SPEED_MODELS:
        raise ValueError(f'ground_speed={ground_speed!r}, expected one of '
                         f'{", ".join(GROUND_SPEED_MODELS)}')
    lat, lon = pts[:, 0], pts[:, 1]
    leg_m = great_circle_distance_m(lat[:-1], lon[:-1], lat[1:], lon[1:], radius_m)
    omega = leg_m / radius_m  # central angle of each leg [rad]
    if (omega > np.pi - 1e-6).any():
        raise ValueError('a leg joins (nearly) antipodal points: its great circle is undefined')
    n_seg = np.maximum(1, np.ceil(leg_m / step_m).astype(np.int64))
    leg = np.repeat(np.arange(leg_m.size), n_seg + 1)  # leg of each sample
    start = np.concatenate([[0], np.cumsum(n_seg + 1)[:-1]])
    frac = (np.arange(leg.size) - start[leg]) / n_seg[leg]
    a, b = _unit_vectors(lat[:-1], lon[:-1])[leg], _unit_vectors(lat[1:], lon[1:])[leg]
    w = omega[leg]
    moving = w > 0
    sin_w = np.where(moving, np.sin(w), 1.0)
    ca = np.where(moving, np.sin((1 - frac) * w) / sin_w, 1 - frac)[:, None]
    cb = np.where(moving, np.sin(frac * w) / sin_w, frac)[:, None]
    pos = ca * a + cb * b  # slerp: the point a fraction ``frac`` along the great circle
    tangent = np.where(moving[:, None], (-np.cos((1 - frac) * w)[:, None] * a
                                         + np.cos(frac * w)[:, None] * b) / sin_w[:, None], 0.0)
    s_lat = np.degrees(np.arcsin(np.clip(pos[:, 2], -1.0, 1.0)))
    s_lon = np.degrees(np.arctan2(pos[:, 1], pos[:, 0]))
    lon0 = lon[:-1][leg]
    s_lon = lon0 + (s_lon - lon0 + 180.0) % 360.0 - 180.0  # the route's convention
    phi, lam = np.radians(s_lat), np.radians(s_lon)
    east = np.stack([-np.sin(lam), np.cos(lam), np.zeros_like(lam)], -1)
    north = np.stack([-np.sin(phi) * np.cos(lam), -np.sin(phi) * np.sin(lam), np.cos(phi)], -1)
    t_e, t_n = (tangent * east).sum(-1), (tangent * north).sum(-1)  # unit course (E, N)
    if wind is None:
        u = v = np.zeros(leg.size)
    else:
        u, v = _wind_at(wind, s_lat, s_lon)
    tail = u * t_e + v * t_n
    cross = u * t_n - v * t_e
    if ground_speed == 'paper':
        gs, flyable = tas_mps + tail, np.ones(tail.shape, bool)
    else:
        rad = tas_mps * tas_mps - cross * cross
        flyable = rad > 0
        gs = tail + np.sqrt(np.where(flyable, rad, 0.0))
    flyable &= gs > 0
    inv_gs = np.where(flyable, 1.0 / np.where(flyable, gs, 1.0), np.inf)
    seg_m = (leg_m / n_seg)[leg[:-1]]
    same_leg = leg[:-1] == leg[1:]

    def leg_sum(values):  # trapezoid of ``values`` over each leg, by distance [m * unit]
        mid = 0.5 * (values[..., :-1] + values[..., 1:])
        piece = np.where(same_leg, seg_m * np.where(same_leg, mid, 0.0), 0.0)
        return np.add.reduceat(piece, start, axis=-1)

    with np.errstate(invalid='ignore'):  # inf * 0 on zero-length legs
        leg_time = np.nan_to_num(leg_sum(inv_gs), nan=0.0, posinf=np.inf)
    safe_m = np.where(leg_m > 0, leg_m, 1.0)
    return RouteTimes(leg_m, leg_time, leg_sum(tail) / safe_m, leg_sum(cross) / safe_m)
