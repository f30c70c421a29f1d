"""Re-flying a path or a filed route by the planner's own rule, in time: the one evaluator of
every report table (waypoints, EET/ETO, rounding costs, KML). The winds a plan's paths are
re-flown on are :mod:`~interval_planner.outputs.winds_of_plan`'s; where a 3-D path flies each
level is :mod:`~interval_planner.outputs.level_profile`'s.

The rule is the planner's link time (``_kernels.family_times`` and ``sweep_time``), in
float64: a piece of route from ``a`` to ``b`` takes ``d / ground_speed``, where ``d`` is its
length on the plan's earth (a great circle of the plan's radius, or the WGS-84 geodesic),
the course is the one at ``a``, and the tailwind (crosswind) is the mean of the winds at
``a`` and ``b``, both interpolated in space as the planning grid is (Shepard, eq. 1, over
the coarse cell) and in time as the sweep does: linearly between the forecast steps at the
time the aircraft leaves ``a``, clamped to the first and last step. An interval bound picks
the ends of each wind component that make the piece fastest (``fast``) or slowest, as the
sweep's channels do. Re-flying a planned path node by node therefore gives the planner's
own times, to float32 rounding; a filed route's long legs are cut into pieces of one grid
column first, so a route and the path are flown at the same resolution.

A 3-D plan (its paths carry a flight level per node) is flown the same way, each piece at a
level (:class:`~interval_planner.outputs.level_profile.LevelProfile`): a link of the path at
the level of the node it ends at (a link that changes level is flown at its new level, as
the 3-D sweep flies it), a piece of a filed route at the level of the path's link that its
middle longitude lies on; at that level's TAS and on that level's winds (the forecast
interpolated in log-pressure to the level's pressure, as the planner does:
:func:`~interval_planner.level_winds.at_pressure`), the plan's change penalty added to a
piece whose level differs from the one before it (in time: the piece leaves that much
later), and, with an aircraft, the fuel of each piece burnt as the plan burns it
(:func:`~interval_planner.aircraft.burn_along`, the mass falling from the plan's initial
mass). A 2-D plan is the one-level case: every piece at level 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from interval_planner.geodesy import EARTH_RADIUS_M, great_circle_distance_m, initial_bearing_rad
from interval_planner.grid import EARTH_MODELS
from interval_planner.outputs.level_profile import LevelProfile
from interval_planner.planner import GROUND_SPEED_MODELS

__all__ = ['EARTH_MODELS', 'RouteTimes', 'WindField', 'WindTimeline', 'cut_at', 'fly',
           'timeline_of']


class WindField(Protocol):
    """A gridded wind: a MeanWind, a WindEnsemble (members first) or anything alike."""

    @property
    def lat_deg(self) -> np.ndarray:
        """Latitudes [deg], increasing, ``(n_lat,)``."""

    @property
    def lon_deg(self) -> np.ndarray:
        """Longitudes [deg], increasing, ``(n_lon,)``."""

    @property
    def east_mps(self) -> np.ndarray:
        """Eastward wind [m/s], ``(n_lat, n_lon)`` or ``(n_members, n_lat, n_lon)``."""

    @property
    def north_mps(self) -> np.ndarray:
        """Northward wind [m/s], shaped as ``east_mps``."""


@dataclass(frozen=True, eq=False)
class RouteTimes:
    """Per-leg results of flying a route (:func:`fly`); leg i joins point i to point i + 1."""

    #: Great-circle length of each leg [m], shape ``(n_legs,)``.
    leg_distance_m: np.ndarray
    #: Flight time of each leg [s], ``(n_legs,)`` or ``(n_members, n_legs)``; inf where a
    #: sample's ground speed is not positive (or the crosswind reaches TAS, 'triangle').
    leg_time_s: np.ndarray
    #: Distance-weighted mean tailwind along each leg [m/s] (positive: from behind), shape as
    #: ``leg_time_s``.
    leg_tailwind_mps: np.ndarray
    #: Distance-weighted mean crosswind [m/s], positive when the wind blows towards the right
    #: of the track (comes from the left), shape as ``leg_time_s``.
    leg_crosswind_mps: np.ndarray
    #: Fuel burnt on each leg [kg], ``(n_legs,)``: a 3-D plan's with an aircraft
    #: (:class:`~interval_planner.outputs.level_profile.LevelProfile`), else None.
    leg_fuel_kg: np.ndarray | None = None

    @property
    def fuel_kg(self) -> float | None:
        """Total fuel [kg], or None (no aircraft)."""
        return None if self.leg_fuel_kg is None else float(self.leg_fuel_kg.sum())

    @property
    def time_s(self) -> float | np.ndarray:
        """Total flight time [s]: a float, or one per member ``(n_members,)``."""
        total = self.leg_time_s.sum(axis=-1)
        return float(total) if np.ndim(total) == 0 else total

    @property
    def distance_m(self) -> float:
        """Total length [m]."""
        return float(self.leg_distance_m.sum())

    @property
    def elapsed_s(self) -> np.ndarray:
        """Elapsed time at each point [s] (0 at the first), ``(n_points,)`` or
        ``(n_members, n_points)``."""
        zeros = np.zeros(self.leg_time_s.shape[:-1] + (1,))
        return np.concatenate([zeros, np.cumsum(self.leg_time_s, axis=-1)], axis=-1)

@dataclass(frozen=True, eq=False)
class WindTimeline:
    """The wind a path was planned on: one bound per forecast step on the coarse grid.

    ``step_s`` are the steps' times from the departure [s], increasing; each field is
    ``[n_steps, n_lat, n_lon]`` [m/s]. A deterministic wind has ``lo is hi``; ``fast`` picks
    the interval ends that make a piece fastest (the lower bound T_lo) or slowest (T_hi).
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    step_s: np.ndarray
    north_lo_mps: np.ndarray
    north_hi_mps: np.ndarray
    east_lo_mps: np.ndarray
    east_hi_mps: np.ndarray
    fast: bool = True

    def __post_init__(self):
        step = np.atleast_1d(np.asarray(self.step_s, dtype=np.float64))
        shape = (step.size, np.size(self.lat_deg), np.size(self.lon_deg))
        for name in ('north_lo_mps', 'north_hi_mps', 'east_lo_mps', 'east_hi_mps'):
            field = np.asarray(getattr(self, name), dtype=np.float64)
            if field.shape != shape:
                raise ValueError(f'{name} of shape {field.shape}, expected {shape} '
                                 '(n_steps, n_lat, n_lon)')
            object.__setattr__(self, name, field)
        if not (np.all(np.isfinite(step)) and np.all(np.diff(step) > 0)):
            raise ValueError(f'step times {step.tolist()} s, expected finite and increasing')
        object.__setattr__(self, 'step_s', step)

    @classmethod
    def exact(cls, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, step_s: npt.ArrayLike,
              east_mps: npt.ArrayLike, north_mps: npt.ArrayLike) -> WindTimeline:
        """A deterministic wind, ``[n_steps, n_lat, n_lon]`` (or ``[n_lat, n_lon]``: one
        step at time 0)."""
        east, north = np.asarray(east_mps, float), np.asarray(north_mps, float)
        if east.ndim == 2:
            east, north = east[None], north[None]
        return cls(np.asarray(lat_deg, float), np.asarray(lon_deg, float),
                   np.atleast_1d(np.asarray(step_s, float)), north, north, east, east)

    @classmethod
    def of_mean(cls, wind: Any) -> WindTimeline:
        """One step at time 0 from a 2-D wind (a MeanWind: ``lat_deg``, ``lon_deg``,
        ``east_mps``, ``north_mps``)."""
        return cls.exact(wind.lat_deg, wind.lon_deg, [0.0], wind.east_mps, wind.north_mps)

    @classmethod
    def of_intervals(cls, steps: list[Any], step_s: npt.ArrayLike, fast: bool | None
                     ) -> WindTimeline:
        """From frozen WindIntervals, one per step: their ends (``fast`` True or False) or
        their means (``fast`` None)."""
        first = steps[0]
        if fast is None:
            return cls.exact(first.lat_deg, first.lon_deg, step_s,
                             np.concatenate([iv.east_mean_mps for iv in steps]),
                             np.concatenate([iv.north_mean_mps for iv in steps]))
        n_lo, n_hi, e_lo, e_hi = (np.concatenate([getattr(iv, name) for iv in steps]) for name in (
            'north_lo_mps', 'north_hi_mps', 'east_lo_mps', 'east_hi_mps'))
        return cls(np.asarray(first.lat_deg, float), np.asarray(first.lon_deg, float),
                   np.asarray(step_s, float), n_lo, n_hi, e_lo, e_hi, fast=fast)


def _shepard(lat_axis: np.ndarray, lon_axis: np.ndarray, lat_deg: np.ndarray,
             lon_deg: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shepard weights of eq. (1) at points, as ``grid.ShepardWeights`` computes them at the
    planning grid's nodes: ``(rows [N, 4], cols [N, 4], weights [N, 4])``, corners
    (i, j), (i+1, j), (i, j+1), (i+1, j+1); a point on a coarse node takes it exactly.
    Points off the grid are moved onto its edge."""
    snap = 1e-9

    def cells(axis, x):
        pos = np.clip((x - axis[0]) / (axis[1] - axis[0]), 0.0, axis.size - 1)
        cell = np.clip(np.floor(pos + snap).astype(np.int64), 0, axis.size - 2)
        return cell, pos - cell

    lon = np.where(lon_deg < lon_axis[0] - 1e-9, lon_deg + 360.0, lon_deg)
    lon = np.where(lon > lon_axis[-1] + 1e-9, lon - 360.0, lon)
    i, fy = cells(lat_axis, lat_deg)
    j, fx = cells(lon_axis, lon)
    rows = np.stack([i, i + 1, i, i + 1], axis=-1)
    cols = np.stack([j, j, j + 1, j + 1], axis=-1)
    lat_p = np.clip(lat_deg, lat_axis[0], lat_axis[-1])
    lon_p = np.clip(lon, lon_axis[0], lon_axis[-1])
    d = great_circle_distance_m(lat_p[:, None], lon_p[:, None], lat_axis[rows],
                                lon_axis[cols], radius_m)
    with np.errstate(divide='ignore', invalid='ignore'):
        inv = 1.0 / d
        weights = inv / inv.sum(axis=-1, keepdims=True)
    at_node = (np.abs(fy - np.rint(fy)) < snap) & (np.abs(fx - np.rint(fx)) < snap)
    corner = (np.rint(fy) > 0).astype(int) + 2 * (np.rint(fx) > 0).astype(int)
    exact = np.zeros_like(weights)
    np.put_along_axis(exact, corner[:, None], 1.0, axis=-1)
    return rows, cols, np.where(at_node[:, None], exact, weights)


def _geodesic(earth: str, radius_m: float, lat1, lon1, lat2, lon2
              ) -> tuple[np.ndarray, np.ndarray]:
    """Length [m] and course at the start [rad, clockwise from north] of each piece."""
    if earth == 'wgs84':
        from pyproj import Geod  # only the ellipsoid needs it

        azimuth, _, dist = Geod(ellps='WGS84').inv(lon1, lat1, lon2, lat2)
        return np.asarray(dist, float), np.radians(np.asarray(azimuth, float))
    return (np.asarray(great_circle_distance_m(lat1, lon1, lat2, lon2, radius_m), float),
            np.asarray(initial_bearing_rad(lat1, lon1, lat2, lon2), float))


def _split(points: np.ndarray, split_deg: float | None, earth: str
           ) -> tuple[np.ndarray, np.ndarray]:
    """The points with each leg cut into ``ceil(|dlon| / split_deg)`` equal pieces along its
    great circle (sphere) or geodesic (WGS-84); and the leg of each piece."""
    if split_deg is None:
        return points, np.arange(points.shape[0] - 1)
    out, leg = [points[:1]], []
    for k in range(points.shape[0] - 1):
        (la, lo), (lb, lb_lon) = points[k], points[k + 1]
        n = max(1, math.ceil(abs(lb_lon - lo) / split_deg - 1e-9))
        if n > 1 and earth == 'wgs84':
            from pyproj import Geod

            mid = np.array(Geod(ellps='WGS84').npts(lo, la, lb_lon, lb, n - 1))
            inner = np.column_stack([mid[:, 1], lo + (mid[:, 0] - lo + 180.0) % 360.0 - 180.0])
        elif n > 1:
            a = _unit(la, lo)
            b = _unit(lb, lb_lon)
            w = math.acos(min(1.0, max(-1.0, float(a @ b))))
            f = np.arange(1, n)[:, None] / n
            pos = (np.sin((1 - f) * w) * a + np.sin(f * w) * b) / math.sin(w)
            lat = np.degrees(np.arcsin(np.clip(pos[:, 2], -1.0, 1.0)))
            lon = np.degrees(np.arctan2(pos[:, 1], pos[:, 0]))
            inner = np.column_stack([lat, lo + (lon - lo + 180.0) % 360.0 - 180.0])
        else:
            inner = np.empty((0, 2))
        out += [inner, points[k + 1:k + 2]]
        leg += [k] * n
    return np.concatenate(out), np.array(leg, dtype=np.int64)


def _unit(lat_deg: float, lon_deg: float) -> np.ndarray:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    return np.array([math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon),
                     math.sin(lat)])


def _per_level(wind: Any, tas_mps: Any, levels: LevelProfile | None
               ) -> tuple[list[WindTimeline | None], np.ndarray]:
    """The winds and TAS of each level (one level without a profile), checked."""
    n = 1 if levels is None else levels.n_levels
    winds = list(wind) if isinstance(wind, list | tuple) else [wind] * n
    if len(winds) != n or not all(w is None or isinstance(w, WindTimeline) for w in winds):
        raise ValueError(f'{len(winds)} winds, expected a WindTimeline (or None) per level '
                         f'({n})')
    try:
        tas = np.broadcast_to(np.asarray(tas_mps, dtype=np.float64), (n,))
    except (TypeError, ValueError):
        tas = np.full(n, np.nan)
    if not np.all(np.isfinite(tas) & (tas > 0)):
        raise ValueError(f'tas_mps={tas_mps}, expected > 0 m/s' + (
            '' if levels is None else f' at each of the {n} levels'))
    return winds, tas


def fly(points_deg: npt.ArrayLike, wind: WindTimeline | Any | None, tas_mps: Any,
        ground_speed: str = 'paper', earth: str = 'sphere', radius_m: float = EARTH_RADIUS_M,
        split_deg: float | None = None, levels: LevelProfile | None = None) -> RouteTimes:
    """Fly a route by the planner's link rule, in time from the departure (module docstring).

    Parameters
    ----------
    points_deg : array_like [shape=(n_points, 2)]
        (lat, lon) [deg], in order, n_points >= 2: a planned path's nodes, or a filed route.
    wind : WindTimeline, a sequence of them (one per level of ``levels``) or None
        The wind the path was planned on (None: still air).
    tas_mps : float or array_like
        True airspeed [m/s], > 0; with ``levels`` one per level (or one for all).
    ground_speed : str
        'paper' (TAS + tailwind) or 'triangle' (the wind triangle), as the plan.
    earth, radius_m
        The plan's figure of the earth ('sphere' of ``radius_m``, or 'wgs84').
    split_deg : float or None
        Cut each leg into pieces of at most this much longitude [deg] (a filed route: the
        plan's column spacing); None flies each leg as one link (a planned path).
    levels : LevelProfile, optional
        A 3-D plan's path: which level each piece flies, its change penalty and fuel
        (module docstring); None: one level.

    Returns
    -------
    RouteTimes
        Per leg: length on the plan's earth [m], time [s] (inf once a piece is unflyable;
        change penalties included), distance-weighted mean tailwind and crosswind [m/s]
        (for a bound, the tailwind of the ends it picks and the middle of the crosswind's
        interval), fuel [kg] where ``levels`` has an aircraft.

    Raises
    ------
    ValueError
        Fewer than two points, a TAS that is not positive, an unknown model or earth, winds
        or speeds that are not one per level.
    """
    pts = np.asarray(points_deg, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2 or not np.isfinite(pts).all():
        raise ValueError(f'points_deg of shape {pts.shape}, expected (n >= 2, 2) finite '
                         '(lat, lon) [deg]')
    winds, tas = _per_level(wind, tas_mps, levels)
    if ground_speed not in GROUND_SPEED_MODELS:
        raise ValueError(f'ground_speed={ground_speed!r}, expected one of '
                         f'{", ".join(GROUND_SPEED_MODELS)}')
    if earth not in EARTH_MODELS:
        raise ValueError(f'earth={earth!r}, expected one of {", ".join(EARTH_MODELS)}')
    if split_deg is not None and not (np.isfinite(split_deg) and split_deg > 0):
        raise ValueError(f'split_deg={split_deg}, expected > 0 deg or None')
    sub, leg = _split(pts, split_deg, earth)
    dist, course = _geodesic(earth, radius_m, sub[:-1, 0], sub[:-1, 1], sub[1:, 0],
                             sub[1:, 1])
    n_piece = dist.size
    if levels is None:
        level, delay = np.zeros(n_piece, np.int64), np.zeros(n_piece)
    else:
        level, change = levels.piece_levels(sub)
        delay = np.where(change, float(levels.change_penalty_s), 0.0)
    tail = np.zeros(n_piece)
    cross = np.zeros(n_piece)
    times = np.empty(n_piece)
    if all(w is None for w in winds):
        times[:] = dist / (tas[0] if levels is None else tas[level]) + delay
    else:
        _fly_in_wind(sub, dist, course, winds, level, tas, delay, ground_speed, radius_m,
                     times, tail, cross)
    n_legs = pts.shape[0] - 1
    leg_m = np.bincount(leg, dist, n_legs)
    safe_m = np.where(leg_m > 0, leg_m, 1.0)
    leg_time = np.full(n_legs, np.inf)
    finite = np.isfinite(times)
    ok = np.bincount(leg, ~finite, n_legs) == 0
    leg_time[ok] = np.bincount(leg, np.where(finite, times, 0.0), n_legs)[ok]
    fuel = None
    if levels is not None and levels.fuel_table is not None and levels.mass_kg is not None:
        fuel = np.full(n_legs, np.inf)
        if finite.all():
            from interval_planner.aircraft import burn_along  # only a flight with fuel

            burn = burn_along(levels.fuel_table, times, tas[level],
                              levels.altitude_m[level], float(levels.mass_kg))
            fuel = np.bincount(leg, burn.leg_fuel_kg, n_legs)
    return RouteTimes(leg_m, leg_time, np.bincount(leg, tail * dist, n_legs) / safe_m,
                      np.bincount(leg, cross * dist, n_legs) / safe_m, fuel)


def _point_fields(wind: WindTimeline, sub: np.ndarray, radius_m: float) -> np.ndarray:
    """Each field of ``wind`` at every point and step, ``[4, n_steps, n_points]``: space
    first (linear, so the order of the two interpolations does not matter)."""
    rows, cols, w = _shepard(np.asarray(wind.lat_deg, float), np.asarray(wind.lon_deg, float),
                             sub[:, 0], sub[:, 1], radius_m)
    return np.stack([(f[:, rows, cols] * w).sum(-1) for f in (
        wind.north_lo_mps, wind.north_hi_mps, wind.east_lo_mps, wind.east_hi_mps)])


def _fly_in_wind(sub, dist, course, winds, level, tas, delay, ground_speed, radius_m, times,
                 tail, cross) -> None:
    """The time march of :func:`fly`: each piece's winds (of its level) at the time it is
    started (after its level change's delay)."""
    fields = [None if w is None else _point_fields(w, sub, radius_m) for w in winds]
    cos_c, sin_c = np.cos(course), np.sin(course)
    triangle = ground_speed == 'triangle'
    t = 0.0
    for p in range(dist.size):
        lev = int(level[p])
        wind, field, tas_mps = winds[lev], fields[lev], float(tas[lev])
        t_dep = t + delay[p] if delay[p] else t
        if wind is None or field is None:  # still air at this level
            tw = lo = hi = 0.0
            tail[p] = cross[p] = 0.0
            gs = tas_mps
        else:
            step = wind.step_s
            n_steps = step.size
            if n_steps == 1 or t_dep >= step[-1]:
                v = field[:, -1, p:p + 2]
            else:  # the sweep's rule: the step interval of t, clamped before the first step
                k = min(max(int(np.searchsorted(step, t_dep, side='right')) - 1, 0),
                        n_steps - 2)
                a = min(max((t_dep - step[k]) / (step[k + 1] - step[k]), 0.0), 1.0)
                v = (1.0 - a) * field[:, k, p:p + 2] + a * field[:, k + 1, p:p + 2]
            n_lo, n_hi, e_lo, e_hi = v.sum(axis=-1)  # both ends, summed (halved below)
            c, s = cos_c[p], sin_c[p]
            pick_hi_n, pick_hi_e = (c >= 0) == wind.fast, (s >= 0) == wind.fast
            tw = 0.5 * (c * (n_hi if pick_hi_n else n_lo) + s * (e_hi if pick_hi_e else e_lo))
            lo = 0.5 * (min(c * e_lo, c * e_hi) - max(s * n_lo, s * n_hi))
            hi = 0.5 * (max(c * e_lo, c * e_hi) - min(s * n_lo, s * n_hi))
            tail[p], cross[p] = tw, 0.5 * (lo + hi)
            if triangle:
                if wind.fast:
                    cw = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
                else:
                    cw = max(abs(lo), abs(hi))
                rad = tas_mps * tas_mps - cw * cw
                gs = tw + math.sqrt(rad) if rad > 0 else 0.0
            else:
                gs = tas_mps + tw
        flight = dist[p] / gs if gs > 0 else math.inf
        times[p] = flight + delay[p] if delay[p] else flight
        t += times[p]
        if not math.isfinite(t):
            times[p + 1:] = math.inf
            return


def cut_at(points_deg: npt.ArrayLike, flown: RouteTimes, cut_lon_deg: npt.ArrayLike
           ) -> RouteTimes:
    """A flight of ``points_deg`` (``flown``, from :func:`fly` without ``split_deg``) cut at
    the meridians ``cut_lon_deg`` (the filed points, origin and destination included, in
    the route's order): per section, the length and time flown along the path, the
    distance-weighted mean tail- and crosswind, and the fuel (where ``flown`` has it).
    Within a link the ground speed (and the fuel flow) is constant, so distance, time and
    fuel are linear in it; a meridian is placed on its link by longitude."""
    pts = np.asarray(points_deg, dtype=float)
    lon = pts[:, 1]
    cum_m = np.concatenate([[0.0], np.cumsum(flown.leg_distance_m)])
    cum_s = np.concatenate([[0.0], np.cumsum(flown.leg_time_s)])
    cum_tail = np.concatenate([[0.0], np.cumsum(flown.leg_tailwind_mps
                                                * flown.leg_distance_m)])
    cum_cross = np.concatenate([[0.0], np.cumsum(flown.leg_crosswind_mps
                                                 * flown.leg_distance_m)])
    cuts = np.asarray(cut_lon_deg, dtype=float)
    sign = 1.0 if lon[-1] >= lon[0] else -1.0
    x, at = sign * lon, sign * cuts
    with np.errstate(invalid='ignore'):  # inf - inf after an unflyable link
        values = [np.interp(at, x, c) for c in (cum_m, cum_s, cum_tail, cum_cross)]
        m, s, tw, cw = (np.diff(v) for v in values)
        fuel = None
        if flown.leg_fuel_kg is not None:  # burnt at a constant rate along each link
            fuel = np.diff(np.interp(at, x, np.concatenate([[0.0],
                                                            np.cumsum(flown.leg_fuel_kg)])))
            fuel = np.where(np.isnan(fuel), np.inf, fuel)
    safe = np.where(m > 0, m, 1.0)
    return RouteTimes(m, np.where(np.isnan(s), np.inf, s), tw / safe, cw / safe, fuel)


def timeline_of(wind: Any) -> WindTimeline | None:
    """``wind`` as a WindTimeline: None (still air) and a WindTimeline as they are, a 2-D
    wind (a MeanWind) as one step."""
    if wind is None or isinstance(wind, WindTimeline):
        return wind
    return WindTimeline.of_mean(wind)
