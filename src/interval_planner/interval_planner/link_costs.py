"""The link-cost hooks of the 3-D sweep (:mod:`interval_planner.vertical`): the protocol a
hook keeps (:class:`LinkCosts`), the built-in flight-time hooks on frozen winds
(:class:`FrozenLinkTimes`) and in time (:class:`LinkTimesInTime`), and what lets a sweep drop
nodes exactly (:class:`SweepBound`). Another objective plugs in as a hook of its own (the fuel
and cost hooks of :mod:`interval_planner.fuel_costs`)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels_3d
from interval_planner.errors import ParameterError
from interval_planner.fine_winds import FineWinds
from interval_planner.paths import LevelPath
from interval_planner.planner import GROUND_SPEED_MODELS, Planner, Route, WindBound
from interval_planner.timed import WindSeries, _coarse_channels, _shepard_tables

__all__ = ['FROZEN_BLOCK', 'FrozenLinkTimes', 'LinkCosts', 'LinkTimesInTime', 'SweepBound',
           'level_tas']

#: Columns of frozen link times computed per call of the hook (memory: L x this x F x rows).
FROZEN_BLOCK = 8


class LinkCosts(Protocol):
    """The hook that gives the sweep its link costs, a block of columns at a time.

    ``fill(k0, k1, dep, out, lo, hi, base)`` writes the float32 costs of the links into
    sweep columns ``k0 .. k1 - 1``, flown at each level, into ``out[L, k1 - k0, F, W]`` (by
    link family and destination row j, in slot ``j - base[k]``; layout in
    :mod:`interval_planner._kernels_3d`), those out of the origin rows ``lo[k] .. hi[k] -
    1`` of each column k (``lo``, ``hi``, ``base``: ``[n_cols]`` each; the rows the sweep
    has reached, whose links land in the slots; a hook may fill more only where ``base``
    is 0 and W the grid's rows). ``block`` is the most
    columns one call may fill. With ``needs_departures`` the costs depend on when a link is
    flown: ``block`` is then 1 and ``dep[L, F, n_rows]`` gives the departure of every link
    into column ``k0`` (for the time objective the time it leaves its origin node, after
    any level change); otherwise ``dep`` is None.
    """

    block: int
    needs_departures: bool

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, base: np.ndarray) -> None: ...


class _Prune(NamedTuple):
    """The sweep kernels' last arguments (``_kernels_3d.settle_column``): whether to prune,
    the bound's costs to go and limit, the columns' windows (filled as the sweep goes)."""

    prune: bool
    go: np.ndarray
    limit: float
    lo: np.ndarray
    hi: np.ndarray


@dataclass(frozen=True, eq=False)
class SweepBound:
    """What lets a sweep drop nodes (exactly): ``go_cost[L, n_cols, n_rows]`` a lower bound
    of every node's cost to the destination (:meth:`VerticalPlanner.costs_to_go` on link
    costs nowhere above the sweep's; or ``[1, n_cols, n_rows]``, one bound for every
    level) and ``limit`` an upper bound of the optimum (the cost
    of a path the sweep could take). A node whose cost plus ``go_cost`` exceeds ``limit``
    lies on no optimal path; the sweep drops it and relaxes no link out of it, so the
    optimal path and its cost are those of the sweep without the bound."""

    go_cost: np.ndarray
    limit: float


_NO_RATE = np.zeros((1, 1, 1))


class FrozenLinkTimes:
    """Link times [s] on frozen winds: one :class:`WindBound` per level (all fast or all
    slow), interpolated as :meth:`Planner.sweep_winds` does (``fine`` shares a cache).
    ``tas_mps`` gives each level's true airspeed [m/s] (default: the planner's TAS at
    every level)."""

    block = FROZEN_BLOCK
    needs_departures = False

    def __init__(self, planner: Planner, route: Route, bounds: Sequence[WindBound],
                 fine: FineWinds | None = None, tas_mps: npt.ArrayLike | None = None):
        if len({b.fast for b in bounds}) != 1:
            raise ParameterError('the bounds of one sweep must all be fast or all slow')
        self.planner, self.fast = planner, bounds[0].fast
        self.tas_mps = level_tas(planner, len(bounds), tas_mps)
        self.winds = planner.sweep_winds(route, list(bounds), fine)

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, base: np.ndarray) -> None:
        self.fill_scaled(k0, k1, out, lo, hi, base, None)

    def fill_scaled(self, k0: int, k1: int, out: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                    base: np.ndarray, rate: np.ndarray | None) -> None:
        """:meth:`fill`, each link time then times its rate ``rate[L, n_cols, F]`` [per s]
        as ``float32(float64(t) * rate)`` (None: the times): the fuel and cost hooks."""
        g, config = self.planner.geometry, self.planner.config
        _kernels_3d.static_costs(g.dist_m, g.cos_b, g.sin_b, g.span, g.offset, self.winds,
                                 k0, k1, self.tas_mps,
                                 GROUND_SPEED_MODELS[config.ground_speed], self.fast, lo, hi,
                                 base, rate is not None, _NO_RATE if rate is None else rate,
                                 out)

    def along(self, lp: LevelPath) -> np.ndarray:
        """The flight time [s] of every link of a path (from :meth:`VerticalPlanner.backtrack`)
        at its destination's level: the float32 time the sweep used
        (``_kernels.family_rows`` on that link's winds and row), as float64."""
        planner = self.planner
        g, steps, rows, levels = planner.geometry, lp.steps, lp.path.rows, lp.levels
        if steps is None:
            raise ParameterError('a level path without its sweep columns, expected one from '
                                 'VerticalPlanner.backtrack')
        steps, rows = np.asarray(steps, np.int64), np.asarray(rows, np.int64)
        family = g.families(steps, rows)
        t = np.empty(family.size)
        _kernels_3d.path_times(g.dist_m, g.cos_b, g.sin_b, g.offset, self.winds,
                               self.tas_mps, GROUND_SPEED_MODELS[planner.config.ground_speed],
                               self.fast, steps[:-1], steps[1:], rows[1:],
                               np.asarray(levels, np.int64)[1:], family,
                               np.full(planner.grid.lat.size, np.inf, np.float32), t)
        return t


def _given(hook: LinkCosts) -> Callable[[], LinkCosts]:
    return lambda: hook


def level_tas(planner: Planner, n_levels: int, tas_mps: npt.ArrayLike | None
              ) -> np.ndarray:
    """``[L]`` float64: the TAS of each level [m/s], the planner's where None; raises
    ParameterError for a wrong count or a speed that is not finite and > 0."""
    if tas_mps is None:
        return np.full(n_levels, float(planner.config.tas_mps))
    try:
        tas = np.array(tas_mps, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        tas = np.array([np.nan])
    if tas.size != n_levels or not np.all(np.isfinite(tas) & (tas > 0)):
        raise ParameterError(f'tas_mps={_short_list(tas_mps)}, expected {n_levels} finite '
                             'speeds > 0 m/s, one per level')
    return tas


def _short_list(v) -> str:
    text = repr(v if not isinstance(v, np.ndarray) else v.tolist())
    return text if len(text) <= 80 else text[:77] + '...'


class LinkTimesInTime:
    """Link times [s] in time: one :class:`WindSeries` per level (the same steps), each
    link's wind at its departure (the time over its origin node, after any level change),
    linear between the steps, the last held, as :func:`interval_planner.timed.sweep_in_time`
    takes it. ``tas_mps`` as :class:`FrozenLinkTimes`."""

    block = 1
    needs_departures = True

    def __init__(self, planner: Planner, route: Route, series: Sequence[WindSeries],
                 tas_mps: npt.ArrayLike | None = None):
        if any(not np.array_equal(s.step_s, series[0].step_s) for s in series):
            raise ParameterError('every level of one sweep must have the same step times')
        if len({s.fast for s in series}) != 1:
            raise ParameterError('the series of one sweep must all be fast or all slow')
        self.planner, self.route, self.fast = planner, route, series[0].fast
        self.tas_mps = level_tas(planner, len(series), tas_mps)
        self.step_s = series[0].step_s
        self.coarse, self.chan, self.east_sign = _coarse_channels(route, series)
        self.tables = _shepard_tables(planner.shepard)
        n_lev, n_steps, n_rows = len(series), self.step_s.size, planner.grid.lat.size
        n_slots = int(planner.geometry.span.max()) + 1
        self.fine = np.zeros((n_slots, n_lev, n_steps + 1, 4, n_rows), np.float32)
        self.have = np.zeros((n_slots, n_lev, n_steps), np.bool_)
        n_fam = planner.geometry.span.size
        self.step_at = np.full((n_fam, n_rows), -1, np.int64)
        self.take = np.zeros((n_fam, n_rows), np.float32)
        self.w_o = np.zeros((4, n_rows), np.float32)
        self.w_d = np.zeros((4, n_rows), np.float32)

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, base: np.ndarray) -> None:
        if dep is None or k1 != k0 + 1 or base[k0] != 0 \
                or out.shape[3] != self.planner.grid.lat.size:
            raise ParameterError('link times in time fill one column of whole rows from its '
                                 f'departures, got columns {k0}..{k1 - 1}, base {base[k0]}, '
                                 f'{out.shape[3]} slots')
        g, config, (cell_start, cell_row, weights) = (self.planner.geometry,
                                                      self.planner.config, self.tables)
        _kernels_3d.timed_costs(
            k0, dep, lo, hi, g.dist_m, g.cos_b, g.sin_b, g.span, g.offset, self.coarse, self.chan,
            self.east_sign, cell_start, cell_row, self.planner.shepard.col_cell, weights,
            self.route.cols, self.step_s, self.tas_mps,
            GROUND_SPEED_MODELS[config.ground_speed], self.fast, self.fine, self.have,
            self.step_at, self.take, self.w_o, self.w_d, out)
