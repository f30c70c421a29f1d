"""Planning in time (4-D): winds that change between forecast steps.

The wind of a link, at both its ends, is the forecast interpolated linearly in time between
its steps, at the time the aircraft leaves the link's origin node (the earliest arrival
there along the best path). A flight that outlasts the last step holds the last step's
wind, and the result says so (``held_last_step``).

**Why the sweep stays exact.** The graph is still a DAG (columns in order), and link times
are FIFO: leaving later never arrives earlier, i.e. ``t + tau(t)`` never decreases. Then
the earliest arrival at a node is reached through the earliest arrival at a predecessor,
and one sweep in column order finds it. FIFO holds when ``|d tau / d t| < 1`` on every
link; with ``tau = d / gs``, ``|d tau/d t| = d |d gs/d t| / gs^2``. :func:`fifo_ratio`
bounds this from above for the whole plan, from the longest link, the strongest wind and
the fastest wind change between steps (Shepard and the time interpolation are convex
combinations, so the coarse grid's extremes bound the fine grid's); a plan whose bound
reaches 1 is refused (:class:`FifoError`), never planned silently. Typical values are
below 0.01.

**Why the interval still holds.** Run with the fast (slow) interval ends, the sweep gives
T_lo (T_hi). For any wind inside the intervals at every place and time, by induction along
the columns: its arrival at a node is no earlier than T_lo there, because its link time at
the same departure time is no shorter (the interpolations are monotone in the winds), and
by FIFO of the fast bound a later departure does not arrive earlier. The same argument
along the upper path bounds the wind's optimum by T_hi.

**Only the steps a flight reaches.** The kernel interpolates the coarse forecast to the
fine grid itself, one column at a time and only at the steps that the column's arrival
times fall between (``_kernels.sweep_time``); a step before the departure's interval or
after the latest arrival is never read. The winds are the same float32 numbers as
:meth:`Planner.sweep_winds` gives for every step, so the result is the same to the bit,
and the 4-D plan costs about what the static one does (``bench/bench_timed.py``).

**Global and large grids** are cut to the route as :func:`~interval_planner.planner.plan`
cuts them (:mod:`interval_planner.area`), every step and ensemble to the same window.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from weakref import WeakKeyDictionary

import numpy as np
from numba import get_num_threads

from grey_quant import QuantError, WindIntervals
from interval_planner import _kernels
from interval_planner._validation import check_intervals
from interval_planner.errors import FifoError, ParameterError
from interval_planner.grid import LinkGeometry, ShepardWeights
from interval_planner.planner import (
    GROUND_SPEED_MODELS,
    Path,
    Planner,
    PlannerConfig,
    Route,
    TrajectoryInterval,
    WindBound,
    result_settings,
    route_setup,
)
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.times import parse_time

__all__ = ['FifoError', 'WindSeries', 'fifo_ratio', 'plan_in_time',
           'solve_in_time', 'sweep_in_time']


@dataclass(frozen=True, eq=False)
class WindSeries:
    """One sweep's wind in time: a :class:`WindBound` per forecast step.

    ``step_s`` are the steps' times [s] relative to the departure, increasing; every bound
    has the same ``fast``.
    """

    step_s: np.ndarray
    bounds: tuple[WindBound, ...]

    def __post_init__(self):
        step = np.asarray(self.step_s, dtype=np.float64)
        if step.ndim != 1 or step.size != len(self.bounds) or step.size < 1:
            raise ParameterError(f'{step.size} step times for {len(self.bounds)} winds, '
                                 'expected one time per step')
        if not np.all(np.isfinite(step)) or np.any(np.diff(step) <= 0):
            raise ParameterError(f'step times {step.tolist()} s, expected finite and '
                                 'strictly increasing')
        if len({b.fast for b in self.bounds}) != 1:
            raise ParameterError('the bounds of one series must all be fast or all slow')
        object.__setattr__(self, 'step_s', step)

    @property
    def fast(self) -> bool:
        return self.bounds[0].fast

    def arrays(self) -> list[np.ndarray]:
        return [a for b in self.bounds for a in (b.north_lo_mps, b.north_hi_mps,
                                                 b.east_lo_mps, b.east_hi_mps)]


def fifo_ratio(planner: Planner, series: Sequence[WindSeries]) -> float:
    """An upper bound of ``max |d tau / d t|`` over every link and time of these winds.

    Below 1, link times are FIFO and the time sweep is exact. Bounds used: the longest link
    ``d``; the strongest wind component ``W`` and the fastest change ``r`` [m/s per s]
    between consecutive steps, over every channel; the tailwind changes at most
    ``sqrt(2) r`` and is at most ``sqrt(2) W`` in size; for the wind triangle the
    crosswind term adds ``x / sqrt(TAS^2 - x^2)`` times the crosswind's change, x <=
    ``sqrt(2) W``. Returns inf where the bound cannot be made (ground speed may reach 0).
    """
    tas = planner.config.tas_mps
    d = float(planner.geometry.dist_m.max())
    w = max(float(np.max(np.abs(a))) for s in series for a in s.arrays())
    r = 0.0
    for s in series:
        for k in range(len(s.bounds) - 1):
            dt = s.step_s[k + 1] - s.step_s[k]
            for a0, a1 in zip(s.bounds[k].__dict__.values(), s.bounds[k + 1].__dict__.values(),
                              strict=True):
                if isinstance(a0, np.ndarray):
                    r = max(r, float(np.max(np.abs(a1 - a0))) / dt)
    tail, dtail = math.sqrt(2) * w, math.sqrt(2) * r
    if planner.config.ground_speed == 'paper':
        gs_min, dgs = tas - tail, dtail
    else:
        if tail >= tas:
            return math.inf
        root = math.sqrt(tas * tas - tail * tail)
        gs_min, dgs = root - tail, dtail + tail / root * dtail
    if gs_min <= 0:
        return math.inf
    return d * dgs / (gs_min * gs_min)


def solve_in_time(planner: Planner, route: Route, series: Sequence[WindSeries]) -> list[Path]:
    """One time sweep per series (in parallel), each backtracked to its path.

    Raises FifoError if :func:`fifo_ratio` is not below 1. Each path's ``node_time_s`` is
    the time over each node; all series must share their step times.
    """
    return _solve(planner, route, series)[0]


def _solve(planner: Planner, route: Route, series: Sequence[WindSeries]
           ) -> tuple[list[Path], float]:
    """:func:`solve_in_time`, and the FIFO bound it checked."""
    step_s = series[0].step_s
    if any(not np.array_equal(s.step_s, step_s) for s in series):
        raise ParameterError('every series of one solve must have the same step times')
    ratio = fifo_ratio(planner, series)
    if not ratio < 1.0:
        raise FifoError(f'the winds may change too fast in time for exact planning: the FIFO '
                        f'bound max |d tau/d t| <= {ratio:.3g}, expected < 1 (strong winds '
                        'near TAS, or a large change between steps)')
    cost, pred_row, pred_span = sweep_in_time(planner, route, series)
    return [planner.backtrack(route, cost[b], pred_row[b], pred_span[b])
            for b in range(len(series))], ratio


def sweep_in_time(planner: Planner, route: Route, series: Sequence[WindSeries]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The time sweeps of :func:`solve_in_time` without the checks: ``(cost, pred_row,
    pred_span)``, each ``[B, n_cols, n_rows]`` (see ``_kernels.sweep_time``).

    The kernel interpolates each coarse field to the fine grid itself, column by column and
    only at the steps the sweep's arrival times reach; the winds are the float32 numbers of
    :meth:`Planner.sweep_winds` (one distinct coarse array is stored once).
    """
    coarse, chan, east_sign = _coarse_channels(route, series)
    cell_start, cell_row, weights = _shepard_tables(planner.shepard)
    north_ch, east_ch = _family_channels(planner.geometry)
    n_batch, n_cols, n_rows = len(series), route.cols.size, planner.grid.lat.size
    cost = np.empty((n_batch, n_cols, n_rows))
    pred_row = np.empty((n_batch, n_cols, n_rows), dtype=np.int32)
    pred_span = np.empty((n_batch, n_cols, n_rows), dtype=np.int32)
    fast = np.array([s.fast for s in series], dtype=np.bool_)
    g = planner.geometry
    _kernels.sweep_time_batch(g.dist_m, g.cos_b, g.sin_b, g.span, g.offset, north_ch, east_ch,
                              coarse, chan, east_sign, cell_start, cell_row,
                              planner.shepard.col_cell, weights, route.cols, series[0].step_s,
                              planner.config.tas_mps,
                              GROUND_SPEED_MODELS[planner.config.ground_speed], fast,
                              route.origin_row, cost, pred_row, pred_span)
    return cost, pred_row, pred_span


def _coarse_channels(route: Route, series: Sequence[WindSeries]
                     ) -> tuple[np.ndarray, np.ndarray, float]:
    """(coarse [U, n_lat, n_lon] float64, chan [B, n_steps, 4], east_sign): the distinct
    coarse arrays of every bound and, per series and step, the array of each kernel channel,
    as :meth:`Planner.sweep_winds` orders them (the tailwind ends first; a westbound route
    swaps the east ends and negates them)."""
    index: dict[int, int] = {}
    arrays: list[np.ndarray] = []
    chan = np.empty((len(series), series[0].step_s.size, 4), dtype=np.int64)
    for b, s in enumerate(series):
        for k, bound in enumerate(s.bounds):
            for ch, coarse in enumerate(bound.channels(route.eastbound)):
                if id(coarse) not in index:  # ``arrays`` keeps it alive: its id stays unique
                    index[id(coarse)] = len(arrays)
                    arrays.append(coarse)
                chan[b, k, ch] = index[id(coarse)]
    stack = np.stack([np.asarray(a, dtype=np.float64) for a in arrays])
    return stack, chan, 1.0 if route.eastbound else -1.0


#: Kernel tables derived once per planning grid, dropped with it.
_SHEPARD_TABLES: WeakKeyDictionary[ShepardWeights, tuple[np.ndarray, np.ndarray, np.ndarray]] \
    = WeakKeyDictionary()
_FAMILY_CHANNELS: WeakKeyDictionary[LinkGeometry, tuple[np.ndarray, np.ndarray]] = \
    WeakKeyDictionary()


def _shepard_tables(shepard: ShepardWeights) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cell_start, cell_row, weights [n_grid_cols, 4, n_rows]) for ``_kernels.shepard_column``:
    the fine rows of each coarse cell row, and the weights corner by corner."""
    if shepard not in _SHEPARD_TABLES:
        rc = shepard.row_cell
        first = np.flatnonzero(np.r_[True, rc[1:] != rc[:-1]])
        _SHEPARD_TABLES[shepard] = (np.r_[first, rc.size].astype(np.int64),
                                    rc[first].astype(np.int64),
                                    np.ascontiguousarray(shepard.weights.transpose(0, 2, 1)))
    return _SHEPARD_TABLES[shepard]


def _family_channels(geometry: LinkGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Per link family, the north channel (0 where cos >= 0, 1 where cos < 0) and the east
    channel (2 where sin >= 0, 3 where sin < 0) that all its links use, or -1 if they differ."""
    if geometry not in _FAMILY_CHANNELS:
        def uniform(values: np.ndarray, pos: int) -> np.ndarray:
            out = np.full(values.shape[0], -1, dtype=np.int64)
            for f, (v, ok) in enumerate(zip(values, geometry.valid, strict=True)):
                if np.all(v[ok] >= 0):
                    out[f] = pos
                elif np.all(v[ok] < 0):
                    out[f] = pos + 1
            return out

        _FAMILY_CHANNELS[geometry] = (uniform(geometry.cos_b, 0), uniform(geometry.sin_b, 2))
    return _FAMILY_CHANNELS[geometry]


def plan_in_time(intervals: WindIntervals, departure: datetime,
                 origin: Sequence[float], destination: Sequence[float],
                 config: PlannerConfig | None = None, planner: Planner | None = None,
                 ensemble: WindEnsemble | None = None, *,
                 requested: tuple[Sequence[float], Sequence[float]] | None = None,
                 window_deg: list[float] | None = None) -> TrajectoryInterval:
    """The trajectory interval, mean-wind and no-wind paths in time-varying winds.

    Parameters
    ----------
    intervals : WindIntervals
        The intervals at every forecast step.
    departure : datetime
        When the flight leaves (timezone-aware; without a zone it is UTC), within the
        intervals' valid times.
    origin, destination : (lat, lon) [deg].
    planner : Planner, optional
        A planner built for the same wind grid, to reuse its tables. Without one, a global
        or large grid is cut to the route first, every step (and ensemble) alike, as
        :func:`~interval_planner.planner.plan` does (:func:`interval_planner.area.fit_to_route`):
        the route is planned the shorter way round, and refused where a regional grid does
        not cover that way.
    ensemble : WindEnsemble, optional
        The intervals' ensemble (the same valid times): one deterministic path in time per
        member too.
    requested, window_deg : optional
        For winds already cut to the route: see :func:`~interval_planner.planner.route_setup`.

    Each path carries ``node_time_s`` (the time over every node); ``settings`` says
    ``departure_s`` (0), the steps used and, per path, whether it outlasted the last step.

    Raises
    ------
    ParameterError
        Bad steps or inputs, steps on different grids, a route off the grid or not covered
        the shorter way round.
    FifoError
        The winds change too fast in time for the exact sweep.
    UnreachableError
        No flyable path joins them.
    """
    try:
        step = check_intervals(intervals).step_seconds(parse_time(departure, 'departure'))
    except (EnsembleError, QuantError) as exc:
        raise ParameterError(str(exc)) from None
    if not step[0] <= 0.0 <= step[-1]:
        raise ParameterError(f'departure outside the forecast: the steps cover '
                             f'{step[0]:g} .. {step[-1]:g} s from departure, expected 0 '
                             'among them')
    config = PlannerConfig() if config is None else config
    setup = route_setup(intervals, origin, destination, config, planner, ensemble, requested,
                        window_deg)
    planner, route, iv, ens = setup.planner, setup.route, setup.intervals, setup.ensemble
    ks = range(iv.n_steps)
    calm = WindBound.calm(iv)
    series = [
        WindSeries(step, tuple(WindBound.of_intervals(iv, fast=True, step=k) for k in ks)),
        WindSeries(step, tuple(WindBound.of_intervals(iv, fast=False, step=k) for k in ks)),
        WindSeries(step, tuple(WindBound.mean_of(iv, k) for k in ks)),
        WindSeries(step, (calm,) * iv.n_steps),
    ]
    (lower, upper, mean, no_wind), ratio = _solve(planner, route, series)
    members = None
    if ens is not None:
        batch = max(1, get_num_threads())
        paths: list[Path] = []
        for start in range(0, ens.n_members, batch):
            stop = min(start + batch, ens.n_members)
            paths += solve_in_time(planner, route, [
                WindSeries(step, tuple(WindBound.member(ens, m, k) for k in ks))
                for m in range(start, stop)])
        members = tuple(paths)
    named = {'lower': lower, 'upper': upper, 'mean': mean, 'no_wind': no_wind}
    settings = {
        **result_settings(planner, route, iv, setup.requested, setup.window_deg),
        'departure_s': 0.0, 'steps_s': step.tolist(),
        'held_last_step': {name: bool(p.time_s > step[-1]) for name, p in named.items()},
        'fifo_bound': ratio,
    }
    return TrajectoryInterval(lower, upper, mean, no_wind, members, settings)
