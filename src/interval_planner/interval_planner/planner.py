"""The interval Bellman planner: trajectory intervals, mean-wind, no-wind and member paths.

Typical use::

    intervals = grey_quant.quantify(ensemble, 'grey', c=2.5)
    result = plan(intervals, origin=(30, -90), destination=(60, 10), ensemble=ensemble)
    result.lower.time_s, result.upper.time_s, result.coverage

A :class:`Planner` holds what depends only on the grids (link geometry, Shepard weights) and
can be reused for every plan on the same wind grid and configuration.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt
from numba import get_num_threads

from grey_quant import WindIntervals
from interval_planner import _kernels
from interval_planner._validation import (
    check_ensemble,
    check_intervals,
    check_position,
    check_wind_axes,
)
from interval_planner.area import align_to_grid, fit_to_route
from interval_planner.errors import ParameterError, PlannerError, UnreachableError
from interval_planner.fine_winds import FineWinds
from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.grid import LinkGeometry, PlanningGrid, ShepardWeights
from interval_planner.paths import Path, TrajectoryInterval
from interval_planner.settings import BY_FIELD, BY_NAME, MPS_PER_KT, SETTINGS
from wind_ingest import WindEnsemble
from wind_ingest.times import times_listing

__all__ = ['GROUND_SPEED_MODELS', 'MPS_PER_KT', 'FineWinds', 'Path', 'Planner', 'PlannerConfig',
           'Route', 'RouteSetup', 'TrajectoryInterval', 'WindBound', 'plan', 'route_setup',
           'warm_up']

#: Ground-speed models: 'paper' is eq. (6), TAS + tailwind (crosswind ignored); 'triangle'
#: is the wind triangle, tailwind + sqrt(TAS^2 - crosswind^2).
GROUND_SPEED_MODELS = {'paper': _kernels.PAPER, 'triangle': _kernels.TRIANGLE}
assert tuple(GROUND_SPEED_MODELS) == BY_NAME['ground_speed'].choices


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planning graph, in SI; the defaults are the paper's case.

    The tunable fields, their defaults and ranges come from :data:`settings.SETTINGS`.
    """

    #: True airspeed [m/s] (the paper: 400 kt).
    tas_mps: float = BY_FIELD['tas_mps'].default_si
    #: Fan-out K: a node links to the rows within +-K of it in the next column. With the
    #: default steps, K = 20 allows headings up to about 80 deg off east at 45 N (1 deg of
    #: latitude per 0.25 deg of longitude); the heading step next to due east is about 16 deg.
    fanout: int = BY_FIELD['fanout'].default_si
    #: Planning grid spacing: rows [deg latitude] and columns [deg longitude].
    dlat_deg: float = BY_FIELD['dlat_deg'].default_si
    dlon_deg: float = BY_FIELD['dlon_deg'].default_si
    #: Earth radius [m].
    earth_radius_m: float = EARTH_RADIUS_M
    #: Ground-speed model: 'paper' (eq. 6, the default, as in the paper) or 'triangle'.
    ground_speed: str = BY_FIELD['ground_speed'].default_si
    #: Link stencil: the longest link in columns (1: the paper's, next column only) and, for
    #: the links that skip columns, the steepest slope in rows per column (see LinkGeometry).
    stencil_span: int = BY_FIELD['stencil_span'].default_si
    stencil_slope: int = BY_FIELD['stencil_slope'].default_si
    #: Margin around the great circle's bounding box when a grid is cut to a route [deg].
    route_margin_deg: float = BY_FIELD['route_margin_deg'].default_si
    #: Figure of the earth for link lengths and bearings: 'sphere' (the paper's, of radius
    #: ``earth_radius_m``) or 'wgs84' (ellipsoid geodesics; Shepard weights stay spherical).
    earth: str = BY_FIELD['earth'].default_si

    def __post_init__(self):
        for setting in SETTINGS:
            problem = setting.check_si(getattr(self, setting.field))
            if problem is not None:
                raise ParameterError(problem)
        if not (np.isfinite(self.earth_radius_m) and self.earth_radius_m > 0):
            raise ParameterError(f'earth_radius_m={self.earth_radius_m}, expected > 0')

    @property
    def grid_key(self) -> tuple:
        """What the planning graph depends on: configs with equal keys share tables."""
        return (self.fanout, self.dlat_deg, self.dlon_deg, self.earth_radius_m,
                self.stencil_span, self.stencil_slope, self.earth)


@dataclass(frozen=True, eq=False)
class WindBound:
    """The wind of one sweep on the coarse grid [m/s], ``[n_lat, n_lon]`` each.

    For an interval, ``fast`` picks the end of each component that makes every link
    fastest (True: the lower bound T_lo) or slowest (False: T_hi); a deterministic wind has
    ``lo is hi``.
    """

    north_lo_mps: np.ndarray
    north_hi_mps: np.ndarray
    east_lo_mps: np.ndarray
    east_hi_mps: np.ndarray
    fast: bool = True

    @classmethod
    def exact(cls, east_mps: np.ndarray, north_mps: np.ndarray) -> WindBound:
        """A deterministic wind."""
        return cls(north_mps, north_mps, east_mps, east_mps)

    @classmethod
    def of_intervals(cls, intervals: WindIntervals, fast: bool, step: int = 0) -> WindBound:
        """The lower (``fast``) or upper bound of per-node wind intervals at a step."""
        field = intervals.step_field
        return cls(field('north_lo_mps', step), field('north_hi_mps', step),
                   field('east_lo_mps', step), field('east_hi_mps', step), fast)

    @classmethod
    def mean_of(cls, intervals: WindIntervals, step: int = 0) -> WindBound:
        """The ensemble-mean wind of the intervals at a step (deterministic)."""
        return cls.exact(intervals.step_field('east_mean_mps', step),
                         intervals.step_field('north_mean_mps', step))

    @classmethod
    def calm(cls, intervals: WindIntervals) -> WindBound:
        """No wind, on the intervals' grid."""
        zero = np.zeros(intervals.east_mean_mps.shape[1:])
        return cls.exact(zero, zero)

    @classmethod
    def member(cls, ensemble: WindEnsemble, m: int, step: int = 0) -> WindBound:
        """Member ``m``'s wind at a step (deterministic)."""
        return cls.exact(ensemble.east_mps[step, m], ensemble.north_mps[step, m])

    def channels(self, eastbound: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                 np.ndarray]:
        """The four coarse arrays in the order the sweep kernels read them (see
        :func:`sweep_channels`)."""
        return sweep_channels(self.north_lo_mps, self.north_hi_mps, self.east_lo_mps,
                              self.east_hi_mps, self.fast, eastbound)


def sweep_channels(north_lo: np.ndarray, north_hi: np.ndarray, east_lo: np.ndarray,
                   east_hi: np.ndarray, fast: bool, eastbound: bool
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The kernels' four wind channels of one bound: (north for links going north, north
    for links going south, east, east negated by the caller when westbound) as the end of
    each interval that makes the link fastest (``fast``) or slowest; westbound, a tailwind
    is a negative east wind, so the east ends swap."""
    if not eastbound:
        east_lo, east_hi = east_hi, east_lo
    return ((north_hi, north_lo, east_hi, east_lo) if fast
            else (north_lo, north_hi, east_lo, east_hi))


@dataclass(frozen=True)
class Route:
    """Origin and destination snapped to planning-grid nodes, and the sweep's columns."""

    origin_row: int
    origin_col: int
    dest_row: int
    dest_col: int

    @property
    def eastbound(self) -> bool:
        return self.dest_col > self.origin_col

    @property
    def cols(self) -> np.ndarray:
        """Grid columns in sweep order, origin column first."""
        step = 1 if self.eastbound else -1
        return np.arange(self.origin_col, self.dest_col + step, step)


class Planner:
    """Plans on one coarse wind grid with one configuration.

    Building it computes the planning grid over the wind grid's area, the link geometry and
    the Shepard weights once; every plan afterwards only interpolates and sweeps.
    """

    def __init__(self, wind_lat_deg: np.ndarray, wind_lon_deg: np.ndarray,
                 config: PlannerConfig = PlannerConfig()):
        self.config = config
        self.wind_lat_deg, self.wind_lon_deg = check_wind_axes(wind_lat_deg, wind_lon_deg)
        self.grid = PlanningGrid(self.wind_lat_deg[0], self.wind_lat_deg[-1],
                                 self.wind_lon_deg[0], self.wind_lon_deg[-1],
                                 config.dlat_deg, config.dlon_deg)
        self.geometry = LinkGeometry(self.grid.lat, config.dlon_deg, config.fanout,
                                     config.earth_radius_m, config.stencil_span,
                                     config.stencil_slope, config.earth)
        self.shepard = ShepardWeights(self.wind_lat_deg, self.wind_lon_deg, self.grid.lat,
                                      self.grid.lon, config.earth_radius_m)

    def for_config(self, config: PlannerConfig) -> Planner:
        """This planner with another TAS or ground-speed model, sharing its tables; raises
        ParameterError if ``config`` changes the grid (steps, fan-out, radius, stencil)."""
        if config == self.config:
            return self
        if config.grid_key != self.config.grid_key:
            raise ParameterError(f'planner was built for grid settings {self.config.grid_key}, '
                                 f'not {config.grid_key} (fanout, dlat, dlon, radius, span, '
                                 'slope, earth)')
        other = copy.copy(self)
        other.config = config
        return other

    def accepts(self, lat_deg: np.ndarray, lon_deg: np.ndarray) -> bool:
        """Whether this planner was built for the wind grid with these axes."""
        return (np.array_equal(lat_deg, self.wind_lat_deg)
                and np.array_equal(lon_deg, self.wind_lon_deg))

    def route(self, origin: Sequence[float], destination: Sequence[float]) -> Route:
        """Snap ``origin`` and ``destination`` ((lat, lon) [deg]) to grid nodes."""
        o = self.grid.node(*check_position(origin, 'origin'), 'origin')
        d = self.grid.node(*check_position(destination, 'destination'), 'destination')
        if o[1] == d[1]:
            raise ParameterError(
                f'origin {tuple(origin)} and destination {tuple(destination)} fall in the same '
                f'grid column (lon {self.grid.lon[o[1]]:g}); the graph links each meridian to '
                'the next, so they need longitudes at least one column apart')
        return Route(o[0], o[1], d[0], d[1])

    def fine_winds(self) -> FineWinds:
        """An empty cache of whole fine-grid winds for :meth:`sweep_winds` (shared by every
        planner of this wind and planning grid, whatever its TAS)."""
        return FineWinds(self.shepard)

    def sweep_winds(self, route: Route, bounds: list[WindBound],
                    fine: FineWinds | None = None) -> np.ndarray:
        """Sweep-ordered fine-grid winds ``[B, n_cols, 4, n_rows]`` for :meth:`sweep`.

        Channels per column: the north and east components at the ends that ``bound.fast``
        asks for (north tailwind end, other north end, east tailwind end, other east end).
        A westbound route is swept as an eastbound one on the mirrored grid: columns
        reversed and the east wind negated. Each distinct coarse array is interpolated once
        per call, or once for good with a ``fine`` cache (:meth:`fine_winds`); the winds
        are the same to the bit either way.
        """
        cols = route.cols
        out = np.empty((len(bounds), cols.size, 4, self.grid.lat.size), dtype=np.float32)
        #: id of a coarse array -> (the array, kept alive so that its id stays unique, and
        #: the (bound, channel) it was first interpolated into, unsigned there).
        done: dict[int, tuple[np.ndarray, int, int, float]] = {}
        sign = 1.0 if route.eastbound else -1.0
        sh = self.shepard
        for b, bound in enumerate(bounds):
            for ch, coarse in enumerate(bound.channels(route.eastbound)):
                s = 1.0 if ch < 2 else sign
                if fine is not None:
                    values = fine(coarse)[cols]
                    out[b, :, ch, :] = values if s == 1.0 else s * values
                elif id(coarse) in done:  # the same field again: a copy (the sign is exact)
                    _, b0, ch0, s0 = done[id(coarse)]
                    out[b, :, ch, :] = out[b0, :, ch0, :] * np.float32(s * s0)
                else:
                    _kernels.shepard_sweep_columns(
                        np.ascontiguousarray(coarse, dtype=np.float64), sh.row_cell,
                        sh.col_cell, sh.weights, cols, s, out[b, :, ch, :])
                    done[id(coarse)] = (coarse, b, ch, s)
        return out

    def solve(self, route: Route, bounds: list[WindBound]) -> list[Path]:
        """One sweep per bound, run in parallel, each backtracked to its path."""
        return self.sweep(route, self.sweep_winds(route, bounds),
                          [bound.fast for bound in bounds])

    def sweep(self, route: Route, winds: np.ndarray,
              fast: npt.ArrayLike | None = None) -> list[Path]:
        """Run one sweep per wind of ``winds`` (from :meth:`sweep_winds`) and backtrack.

        ``fast[b]`` (default all True) says whether item b is a fast (lower) bound; it picks
        the crosswind end of the wind-triangle model (the tailwind end is in the winds).
        """
        cost, pred_row, pred_span = self.sweep_tables(route, winds, fast)
        return [self.backtrack(route, cost[b], pred_row[b], pred_span[b])
                for b in range(winds.shape[0])]

    def sweep_tables(self, route: Route, winds: np.ndarray, fast: npt.ArrayLike | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sweep` before backtracking: ``cost`` [s] and the predecessors' rows and
        spans, each ``[B, n_cols, n_rows]``, every node from ``route``'s origin (a fleet
        backtracks several destinations from one sweep)."""
        n_batch, n_cols, _, n_rows = winds.shape
        fast = np.ones(n_batch, np.bool_) if fast is None else np.asarray(fast, np.bool_)
        cost = np.empty((n_batch, n_cols, n_rows))
        pred_row = np.empty((n_batch, n_cols, n_rows), dtype=np.int32)
        pred_span = np.empty((n_batch, n_cols, n_rows), dtype=np.int32)
        g = self.geometry
        _kernels.sweep_batch(g.dist_m, g.cos_b, g.sin_b, g.span, g.offset, winds,
                             self.config.tas_mps, GROUND_SPEED_MODELS[self.config.ground_speed],
                             fast, route.origin_row, cost, pred_row, pred_span)
        return cost, pred_row, pred_span

    def backtrack(self, route: Route, cost: np.ndarray, pred_row: np.ndarray,
                  pred_span: np.ndarray | None = None) -> Path:
        """Step 3: the path to the destination from the sweep's cost and predecessors."""
        time_s = cost[-1, route.dest_row]
        if not np.isfinite(time_s):
            k = self.config.fanout
            raise UnreachableError(
                f'destination ({self.grid.lat[route.dest_row]:g}, '
                f'{self.grid.lon[route.dest_col]:g}) cannot be reached from origin '
                f'({self.grid.lat[route.origin_row]:g}, {self.grid.lon[route.origin_col]:g}): '
                f'with fan-out K={k} a path moves at most {k * self.config.dlat_deg:g} deg of '
                f'latitude per {self.config.dlon_deg:g} deg of longitude, and links with '
                f'ground speed <= 0 (TAS {self.config.tas_mps:.1f} m/s) are excluded')
        rows, steps = [route.dest_row], [cost.shape[0] - 1]
        while steps[-1] > 0:
            k, row = steps[-1], rows[-1]
            steps.append(k - (int(pred_span[k, row]) if pred_span is not None else 1))
            rows.append(int(pred_row[k, row]))
        path_rows, path_steps = np.array(rows[::-1]), np.array(steps[::-1])
        links = self.geometry.families(path_steps, path_rows)
        distance_m = float(self.geometry.dist_m[links, path_rows[1:]].astype(np.float64).sum())
        return Path(float(time_s), distance_m, self.grid.lat[path_rows],
                    self.grid.lon[route.cols[path_steps]], path_rows,
                    cost[path_steps, path_rows].astype(np.float64))

    @property
    def next_column_links(self) -> bool:
        """Whether every link goes to the next column and the families are in offset order
        (the paper's stencil): then :meth:`backtrack_many` backtracks all paths at once."""
        g = self.geometry
        return (bool(np.all(g.span == 1))
                and np.array_equal(g.offset, np.arange(-g.fanout, g.fanout + 1)))

    def backtrack_many(self, routes: Sequence[Route], cost: np.ndarray, pred_row: np.ndarray,
                       pred_span: np.ndarray) -> list[list[Path] | PlannerError]:
        """Every route's path in every sweep of a batch (:meth:`sweep_tables` from the
        routes' shared origin, ``cost[B, n_cols, n_rows]``): those of :meth:`backtrack`,
        each route from its own destination node and column; a route that cannot be
        reached gets its error.

        With the paper's stencil (:attr:`next_column_links`) all routes and sweeps are
        backtracked together, one column at a time; otherwise one by one.
        """
        n_batch = cost.shape[0]
        if not self.next_column_links:
            out: list[list[Path] | PlannerError] = []
            for route in routes:
                n = abs(route.dest_col - route.origin_col) + 1
                try:
                    out.append([self.backtrack(route, cost[b, :n], pred_row[b, :n],
                                               pred_span[b, :n]) for b in range(n_batch)])
                except PlannerError as exc:
                    out.append(exc)
            return out
        n_cols = np.array([abs(r.dest_col - r.origin_col) + 1 for r in routes])
        dest = np.array([r.dest_row for r in routes])
        order = np.argsort(-n_cols, kind='stable')  # the longest first: actives are a prefix
        lengths = n_cols[order]
        rows = np.empty((n_batch, len(routes), int(lengths[0])), dtype=np.int64)
        cur = np.repeat(dest[order][None, :], n_batch, axis=0).astype(np.int64)
        batch = np.arange(n_batch)[:, None]
        for k in range(int(lengths[0]) - 1, -1, -1):
            active = int(np.searchsorted(-lengths, -(k + 1), side='right'))
            rows[:, :active, k] = cur[:, :active]
            if k:
                cur[:, :active] = pred_row[batch, k, cur[:, :active]]
        grid, geometry = self.grid, self.geometry
        found: list[list[Path] | PlannerError | None] = [None] * len(routes)
        for at, j in enumerate(order):
            route, n = routes[j], int(n_cols[j])
            times = cost[:, n - 1, route.dest_row]
            if not np.isfinite(times).all():
                b = int(np.flatnonzero(~np.isfinite(times))[0])
                try:  # raises its UnreachableError, with the reason
                    self.backtrack(route, cost[b, :n], pred_row[b, :n], pred_span[b, :n])
                except PlannerError as exc:
                    found[j] = exc
                    continue
            lon = grid.lon[route.cols]
            paths = []
            for b in range(n_batch):
                path_rows = rows[b, at, :n]
                links = np.diff(path_rows) + geometry.fanout
                distance_m = float(geometry.dist_m[links, path_rows[1:]]
                                   .astype(np.float64).sum())
                paths.append(Path(float(times[b]), distance_m, grid.lat[path_rows], lon,
                                  path_rows, cost[b, np.arange(n), path_rows]))
            found[j] = paths
        assert all(f is not None for f in found)
        return [f for f in found if f is not None]

    def plan_members(self, route: Route, ensemble: WindEnsemble,
                     progress: Callable[[int, int], object] | None = None) -> list[Path]:
        """One deterministic path per member of a frozen ensemble, in batches that keep every
        core busy.

        ``progress(done, total)`` is called after each batch, if given.
        """
        batch = max(1, get_num_threads())
        paths = []
        for start in range(0, ensemble.n_members, batch):
            stop = min(start + batch, ensemble.n_members)
            paths.extend(self.solve(route, [WindBound.member(ensemble, m)
                                            for m in range(start, stop)]))
            if progress is not None:
                progress(len(paths), ensemble.n_members)
        return paths


@dataclass(frozen=True, eq=False)
class RouteSetup:
    """What a plan starts from: the planner for the (cut) wind grid, the route on it, the
    checked winds (every step), and what ``settings`` say of the route as asked."""

    planner: Planner
    route: Route
    intervals: WindIntervals
    ensemble: WindEnsemble | None
    requested: tuple[tuple[float, ...], tuple[float, ...]]
    window_deg: list[float] | None


def route_setup(intervals: WindIntervals, origin: Sequence[float],
                destination: Sequence[float], config: PlannerConfig,
                planner: Planner | None = None, ensemble: WindEnsemble | None = None,
                requested: tuple[Sequence[float], Sequence[float]] | None = None,
                window_deg: list[float] | None = None) -> RouteSetup:
    """The one setup of :func:`plan` and :func:`interval_planner.timed.plan_in_time`.

    Without a ``planner``, a global or large grid is cut to the route first, every step and
    the ensemble alike (:func:`interval_planner.area.fit_to_route`), and a planner is built
    for it. With one (built for these winds, e.g. already cut by
    :func:`interval_planner.jobs.prepare`), the route is put in its longitudes the shorter
    way round; ``requested`` and ``window_deg`` then say how the route was asked and cut.

    Raises
    ------
    ParameterError
        Bad winds, an ensemble of other valid times, a planner or ensemble for another
        grid, a route off the grid or not covered the shorter way round.
    """
    iv = check_intervals(intervals)
    ens = check_ensemble(ensemble)
    if ens is not None and ens.valid_times != iv.valid_times:
        raise ParameterError(f'the ensemble has {ens.n_steps} valid times '
                             f'({times_listing(ens.valid_times)}), the intervals '
                             f'{iv.n_steps} ({times_listing(iv.valid_times)})')
    asked = (tuple(origin), tuple(destination)) if requested is None else (
        tuple(requested[0]), tuple(requested[1]))
    if planner is None:
        fit = fit_to_route(iv, origin, destination, ens, config.route_margin_deg)
        iv, ens = fit.intervals, fit.ensemble
        origin, destination, window = fit.origin, fit.destination, fit.window
        if window is not None:
            window_deg = [window.lat_min, window.lat_max, window.lon_min, window.lon_max]
        planner = Planner(iv.lat_deg, iv.lon_deg, config)
    else:
        origin, destination = align_to_grid(planner.wind_lon_deg, origin, destination)
        if not planner.accepts(iv.lat_deg, iv.lon_deg):
            raise ParameterError('planner was built for another wind grid')
        planner = planner.for_config(config)
    if ens is not None and not planner.accepts(ens.lat_deg, ens.lon_deg):
        raise ParameterError(f'ensemble grid {ens.shape[2:]} differs from the intervals grid '
                             f'{iv.east_lo_mps.shape[1:]}')
    return RouteSetup(planner, planner.route(origin, destination), iv, ens, asked,
                      window_deg)


def plan(intervals: WindIntervals, origin: Sequence[float], destination: Sequence[float],
         config: PlannerConfig = PlannerConfig(), ensemble: WindEnsemble | None = None,
         planner: Planner | None = None,
         progress: Callable[[int, int], object] | None = None, *,
         requested: tuple[Sequence[float], Sequence[float]] | None = None,
         window_deg: list[float] | None = None) -> TrajectoryInterval:
    """Plan the trajectory interval, the mean-wind and no-wind paths, and member paths.

    Parameters
    ----------
    intervals : WindIntervals
        Per-node wind intervals of one valid time (``grey_quant.quantify``; a forecast in
        time is planned by :func:`interval_planner.timed.plan_in_time`).
    origin, destination : (float, float)
        (lat, lon) [deg]; snapped to the nearest planning-grid node.
    config : PlannerConfig
    ensemble : WindEnsemble, optional
        The intervals' ensemble: when given, one deterministic path per member is planned
        too (the baseline).
    planner : Planner, optional
        A planner built for the same wind grid and config, to reuse its tables.
    progress : callable, optional
        ``progress(done, total)`` as member paths are planned.
    requested, window_deg : optional
        For winds already cut to the route (:func:`interval_planner.jobs.prepare`): the
        positions as asked and the window, for ``settings`` (see :func:`route_setup`).

    Raises
    ------
    ParameterError
        Origin or destination off the grid or in the same column, bad settings.
    UnreachableError
        No flyable path joins them.
    """
    if isinstance(intervals, WindIntervals) and intervals.in_time:
        raise ParameterError(f'{intervals.n_steps} valid times: plan() plans on one frozen '
                             'wind; plan a forecast in time with timed.plan_in_time or '
                             'jobs.plan_request, or pick a step (intervals.at(valid_time))')
    setup = route_setup(intervals, origin, destination, config, planner, ensemble,
                        requested, window_deg)
    planner, route, iv, ensemble = setup.planner, setup.route, setup.intervals, setup.ensemble
    lower, upper, mean, no_wind = planner.solve(route, [
        WindBound.of_intervals(iv, fast=True),
        WindBound.of_intervals(iv, fast=False),
        WindBound.mean_of(iv),
        WindBound.calm(iv),
    ])
    members = (None if ensemble is None
               else tuple(planner.plan_members(route, ensemble, progress)))
    settings = result_settings(planner, route, iv, setup.requested, setup.window_deg)
    return TrajectoryInterval(lower, upper, mean, no_wind, members, settings)


def result_settings(planner: Planner, route: Route, intervals: WindIntervals,
                    requested: tuple[Sequence[float], Sequence[float]],
                    window_deg: list[float] | None = None) -> dict:
    """The ``settings`` of a result: the config, grid, route as asked and as snapped, and
    the intervals it was planned on (one place for :func:`plan`, the time and fleet plans)."""
    config, grid, iv = planner.config, planner.grid, intervals
    return {
        **asdict(config),
        'tas_kt': config.tas_mps / MPS_PER_KT,
        'grid_shape': list(grid.shape),
        'origin_requested_deg': [float(v) for v in requested[0]],
        'destination_requested_deg': [float(v) for v in requested[1]],
        'window_deg': window_deg,
        'origin_deg': [float(grid.lat[route.origin_row]), float(grid.lon[route.origin_col])],
        'destination_deg': [float(grid.lat[route.dest_row]), float(grid.lon[route.dest_col])],
        'direction': 'eastbound' if route.eastbound else 'westbound',
        'quantifier': iv.method,
        'grey_c': iv.c,
        'n_members': iv.n_members,
        'forecast_id': iv.forecast_id,
    }


def warm_up() -> None:
    """Load (or compile) every kernel now, on a tiny problem, so the first real plan does not
    pay for it; a node calls this while it waits for its first input."""
    lat, lon = np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])
    zero = np.zeros((2, 3))
    config = PlannerConfig(fanout=1, dlat_deg=0.5, dlon_deg=0.5)
    planner = Planner(lat, lon, config)
    route = planner.route((0.0, 0.0), (1.0, 2.0))
    planner.solve(route, [WindBound.exact(zero, zero)])
    # The whole-grid winds a fleet (and a 3-D interval's two bounds) share.
    planner.sweep_winds(route, [WindBound.exact(zero, zero)], planner.fine_winds())
