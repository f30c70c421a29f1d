"""Re-flying a path or a filed route by the planner's own rule, in time: the one evaluator of
every report table (waypoints, EET/ETO, rounding costs, KML).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from grey_quant import DEFAULT_QUANTIFIER, quantify
from interval_planner.geodesy import EARTH_RADIUS_M, great_circle_distance_m, initial_bearing_rad
from interval_planner.grid import EARTH_MODELS
from interval_planner.planner import GROUND_SPEED_MODELS
from wind_ingest.times import iso_z, parse_time

__all__ = ['EARTH_MODELS', 'PlanWinds', 'RouteTimes', 'WindField', 'WindTimeline', 'cut_at',
           'fly', 'plan_winds', 'timeline_of']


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


def fly(points_deg: npt.ArrayLike, wind: WindTimeline | None, tas_mps: float,
        ground_speed: str = 'paper', earth: str = 'sphere', radius_m: float = EARTH_RADIUS_M,
        split_deg: float | None = None) -> RouteTimes:
    """Fly a route by the planner's link rule, in time from the departure (module docstring).

    Parameters
    ----------
    points_deg : array_like [shape=(n_points, 2)]
        (lat, lon) [deg], in order, n_points >= 2: a planned path's nodes, or a filed route.
    wind : WindTimeline or None
        The wind the path was planned on (None: still air).
    tas_mps : float
        True airspeed [m/s], > 0.
    ground_speed : str
        'paper' (TAS + tailwind) or 'triangle' (the wind triangle), as the plan.
    earth, radius_m
        The plan's figure of the earth ('sphere' of ``radius_m``, or 'wgs84').
    split_deg : float or None
        Cut each leg into pieces of at most this much longitude [deg] (a filed route: the
        plan's column spacing); None flies each leg as one link (a planned path).

    Returns
    -------
    RouteTimes
        Per leg: length on the plan's earth [m], time [s] (inf once a piece is unflyable),
        distance-weighted mean tailwind and crosswind [m/s] (for a bound, the tailwind of
        the ends it picks and the middle of the crosswind's interval).

    Raises
    ------
    ValueError
        Fewer than two points, a TAS that is not positive, an unknown model or earth.
    """
    pts = np.asarray(points_deg, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2 or not np.isfinite(pts).all():
        raise ValueError(f'points_deg of shape {pts.shape}, expected (n >= 2, 2) finite '
                         '(lat, lon) [deg]')
    if not (np.isfinite(tas_mps) and tas_mps > 0):
        raise ValueError(f'tas_mps={tas_mps}, expected > 0 m/s')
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
    tail = np.zeros(n_piece)
    cross = np.zeros(n_piece)
    times = np.empty(n_piece)
    if wind is None:
        times[:] = dist / tas_mps
    else:
        _fly_in_wind(sub, dist, course, wind, tas_mps, ground_speed, radius_m, times, tail,
                     cross)
    n_legs = pts.shape[0] - 1
    leg_m = np.bincount(leg, dist, n_legs)
    safe_m = np.where(leg_m > 0, leg_m, 1.0)
    leg_time = np.full(n_legs, np.inf)
    finite = np.isfinite(times)
    ok = np.bincount(leg, ~finite, n_legs) == 0
    leg_time[ok] = np.bincount(leg, np.where(finite, times, 0.0), n_legs)[ok]
    return RouteTimes(leg_m, leg_time, np.bincount(leg, tail * dist, n_legs) / safe_m,
                      np.bincount(leg, cross * dist, n_legs) / safe_m)


def _fly_in_wind(sub, dist, course, wind, tas_mps, ground_speed, radius_m, times, tail,
                 cross) -> None:
    """The time march of :func:`fly`: each piece's winds at the time it is started."""
    rows, cols, w = _shepard(np.asarray(wind.lat_deg, float), np.asarray(wind.lon_deg, float),
                             sub[:, 0], sub[:, 1], radius_m)
    # Each field at every point and step, [4, n_steps, n_points]: space first (linear, so
    # the order of the two interpolations does not matter).
    fields = np.stack([(f[:, rows, cols] * w).sum(-1) for f in (
        wind.north_lo_mps, wind.north_hi_mps, wind.east_lo_mps, wind.east_hi_mps)])
    step = wind.step_s
    n_steps = step.size
    cos_c, sin_c = np.cos(course), np.sin(course)
    triangle = ground_speed == 'triangle'
    t = 0.0
    for p in range(dist.size):
        if n_steps == 1 or t >= step[-1]:
            v = fields[:, -1, p:p + 2]
        else:  # the sweep's rule: the step interval of t, clamped before the first step
            k = min(max(int(np.searchsorted(step, t, side='right')) - 1, 0), n_steps - 2)
            a = min(max((t - step[k]) / (step[k + 1] - step[k]), 0.0), 1.0)
            v = (1.0 - a) * fields[:, k, p:p + 2] + a * fields[:, k + 1, p:p + 2]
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
        times[p] = dist[p] / gs if gs > 0 else math.inf
        t += times[p]
        if not math.isfinite(t):
            times[p + 1:] = math.inf
            return


def cut_at(points_deg: npt.ArrayLike, flown: RouteTimes, cut_lon_deg: npt.ArrayLike
           ) -> RouteTimes:
    """A flight of ``points_deg`` (``flown``, from :func:`fly` without ``split_deg``) cut at
    the meridians ``cut_lon_deg`` (the filed points, origin and destination included, in
    the route's order): per section, the length and time flown along the path and the
    distance-weighted mean tail- and crosswind. Within a link the ground speed is constant,
    so distance and time are linear in it; a meridian is placed on its link by longitude."""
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
    safe = np.where(m > 0, m, 1.0)
    return RouteTimes(m, np.where(np.isnan(s), np.inf, s), tw / safe, cw / safe)


def timeline_of(wind: Any) -> WindTimeline | None:
    """``wind`` as a WindTimeline: None (still air) and a WindTimeline as they are, a 2-D
    wind (a MeanWind) as one step."""
    if wind is None or isinstance(wind, WindTimeline):
        return wind
    return WindTimeline.of_mean(wind)


@dataclass(frozen=True, eq=False)
class PlanWinds:
    """What a report re-flies each path of a plan on, and the rule of time it follows."""

    #: The wind of each path (lower, upper, mean, no_wind); None: still air.
    paths: dict[str, WindTimeline | None]
    #: 'in_time' (4-D, from the departure through the steps) or 'frozen' (one step).
    time_model: str
    #: The plan's departure (None: a frozen plan that records none).
    departure: datetime | None
    #: Valid times of the steps flown through, and their times from the departure [s].
    valid_times: list[datetime | None]
    step_s: np.ndarray
    #: What the winds are, in words, for the report.
    source: str

    def describe(self) -> str:
        """One sentence naming the time model, the departure and the steps (built from
        times and numbers only: safe in Markdown as it is)."""
        when = 'none recorded' if self.departure is None else iso_z(self.departure)
        if self.time_model == 'in_time':
            steps = ', '.join(f'{iso_z(t)} ({s:+.0f} s)' for t, s in zip(
                self.valid_times, self.step_s, strict=True))
            return (f'Time model: in time (4-D); departure {when}; {len(self.valid_times)} '
                    f'steps: {steps}; the winds linear in time between steps, the last '
                    'held after it')
        valid = self.valid_times[0] if self.valid_times else None
        return (f"Time model: frozen (one step, valid {iso_z(valid) if valid else 'unknown'})"
                f'; departure {when}')


def plan_winds(doc: dict, forecast: Any = None) -> PlanWinds:
    """The winds the plan of ``doc`` used, for re-flying its paths.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document (its ``settings``: ``time_model``, ``departure_time``,
        ``valid_times``, ``quantifier``, ``grey_c``).
    forecast : optional
        A WindEnsemble or WindIntervals (every step the plan used, or one), a 2-D mean
        wind (a MeanWind), or None (still air). An ensemble is quantified as the plan was
        (its quantifier and grey coefficient): the lower path flies the fast ends, the upper
        the slow ends, the mean path the mean and the no-wind path still air. A MeanWind
        has no intervals: every path but the no-wind one flies on it. Given one step of a
        plan in time, the paths fly frozen on it, as :meth:`PlanWinds.describe` then says.

    Raises
    ------
    ValueError
        A forecast of several steps that lacks one of the plan's valid times.
    """
    s = doc.get('settings') or {}
    departure = parse_time(s['departure_time'], 'departure') if s.get(
        'departure_time') else None
    planned = [parse_time(t, 'valid time') if t else None for t in s.get('valid_times', [])]
    planned_s = s.get('steps_s')  # the steps' times from departure the planner used
    in_time = s.get('time_model') == 'in_time' or (
        'time_model' not in s and planned_s is not None and len(planned_s) > 1)
    if forecast is None or hasattr(forecast, 'east_mps') and np.ndim(forecast.east_mps) == 2:
        wind = timeline_of(forecast)
        valid = (doc.get('forecast') or {}).get('valid_time')
        source = ('the mean wind given (one step, no intervals: the lower and upper paths fly '
                  'on it too)' if wind is not None else 'still air (no forecast was given)')
        return PlanWinds({'lower': wind, 'upper': wind, 'mean': wind, 'no_wind': None},
                         'frozen', departure,
                         [parse_time(valid, 'valid time') if valid else None], np.zeros(1),
                         source)
    if hasattr(forecast, 'east_mps'):  # members: quantified as the plan was
        forecast = quantify(forecast, s.get('quantifier', DEFAULT_QUANTIFIER), s.get('grey_c'))
    steps = list(forecast.steps)
    by_time = {iv.valid_time: iv for iv in steps}
    if in_time and len(steps) > 1:
        if planned and all(t is not None for t in planned):
            missing = [t for t in planned if t not in by_time]
            if missing:
                raise ValueError(f'the forecast given has valid times '
                                 f'{[iso_z(t) for t in by_time if t]}, the plan was made on '
                                 f'{[iso_z(t) for t in planned if t]}')
            chosen = [by_time[t] for t in planned]
        elif planned_s is not None and len(planned_s) == len(steps):
            chosen = steps  # a plan without valid times: its steps in order
        else:
            raise ValueError(f'the forecast given has {len(steps)} steps, the plan was made '
                             f'on {len(planned_s or planned)}')
        if planned_s is not None:
            step_s = np.asarray(planned_s, dtype=float)
        else:
            assert departure is not None  # a plan in time has one
            step_s = np.array([(t - departure).total_seconds() for t in planned
                               if t is not None])
        model, note = 'in_time', 'the winds its plan used'
    else:
        first = planned[0] if planned else None
        chosen = [by_time.get(first, steps[0])]
        step_s = np.zeros(1)
        model = 'frozen'
        note = ('the winds its plan used' if not in_time else
                'ONE step only (the report was given one step of a plan made in time): '
                'the paths fly frozen on it')
    valid_times = [iv.valid_time for iv in chosen]
    paths = {'lower': WindTimeline.of_intervals(chosen, step_s, True),
             'upper': WindTimeline.of_intervals(chosen, step_s, False),
             'mean': WindTimeline.of_intervals(chosen, step_s, None), 'no_wind': None}
    return PlanWinds(paths, model, departure, valid_times, step_s,
                     f'{note}: the lower path on the fast interval ends, the upper on the '
                     'slow ends, the mean path on the mean, the no-wind path in still air')
