"""The 3-D layered sweep: planning on a stack of flight levels (issue #23, item 2).

A state is (meridian, row, level). Between meridians a link keeps its level or changes it
by a bounded number of steps (:class:`LevelRule`: the most steps up and down per link,
which :func:`climb_steps` computes from climb and descent rates over the link's length),
between levels that the rule allows (``any``, or ``semicircular``: eastbound odd thousands
of feet, westbound even, as ICAO Annex 2 Appendix 3 lists them) and below the ceiling.

Link costs come from a :class:`LinkCosts` hook (:mod:`interval_planner.link_costs`), per
level (in time, given when each link is flown), so that another objective plugs in without
touching the sweep. The built-in hooks are flight times from each level's winds through the
2-D link-time kernel (``_kernels.family_times``): :class:`FrozenLinkTimes` on frozen winds (a
:class:`~interval_planner.planner.WindBound` per level) and :class:`LinkTimesInTime` in time
(a :class:`~interval_planner.timed.WindSeries` per level, the time over a node as the 2-D
in-time sweep takes it).

The cost of a level change (the simplification, see ``docs/method.md``): a link that
changes level is flown at its new level, as if the change were made at its origin node,
plus a fixed ``change_penalty_s``; the change must fit in the link (the rule's steps). In
time the penalty delays the departure. A link that keeps its level costs that level's
cost, added as the 2-D sweep adds it, so that one level gives the 2-D planner's result to
the bit.

Typical use::

    vp = VerticalPlanner(planner, LevelRule((290, 310, 330, 350, 370, 390)))
    route = planner.route((30, -90), (60, 10))
    lower, upper = vp.solve(route, [[WindBound.of_intervals(iv, True) for iv in levels],
                                    [WindBound.of_intervals(iv, False) for iv in levels]])
    lower.time_s, lower.levels, lower.flight_levels
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from datetime import datetime

import numpy as np
import numpy.typing as npt
from numba import get_num_threads

from grey_quant import QuantError, WindIntervals
from interval_planner import _kernels_3d, _kernels_merged
from interval_planner._validation import check_intervals
from interval_planner.errors import FifoError, ParameterError, UnreachableError
from interval_planner.fine_winds import FineWinds
from interval_planner.levels import (
    LEVEL_SETS,
    LevelRule,
    _reach,
    _runs,
    climb_steps,
    flight_level_altitude_m,
    semicircular,
)
from interval_planner.link_costs import (
    FrozenLinkTimes,
    LinkCosts,
    LinkTimesInTime,
    SweepBound,
    _given,
    _Prune,
    level_tas,
)
from interval_planner.paths import LevelPath, Path
from interval_planner.planner import (
    Planner,
    PlannerConfig,
    Route,
    WindBound,
)
from interval_planner.timed import (
    WindSeries,
    fifo_ratio,
)
from wind_ingest import EnsembleError
from wind_ingest.times import parse_time

__all__ = ['LEVEL_SETS', 'FrozenLinkTimes', 'LevelInterval', 'LevelPath', 'LevelRule',
           'LinkCosts', 'LinkTimesInTime', 'SweepBound', 'VerticalPlanner',
           'climb_steps', 'flight_level_altitude_m', 'level_tas', 'plan_levels',
           'semicircular']



@dataclass(frozen=True, eq=False)
class LevelInterval:
    """The 3-D trajectory interval: lower (fast interval ends) and upper (slow) paths."""

    lower: LevelPath
    upper: LevelPath
    settings: dict = field(default_factory=dict)


class VerticalPlanner:
    """Plans on a stack of levels that share one 2-D :class:`Planner` (grid, stencil)."""

    def __init__(self, planner: Planner, rule: LevelRule):
        if not isinstance(planner, Planner):
            raise ParameterError(f'planner is a {type(planner).__name__}, expected a Planner')
        if not isinstance(rule, LevelRule):
            raise ParameterError(f'rule is a {type(rule).__name__}, expected a LevelRule')
        self.planner, self.rule = planner, rule
        n_lev, shape = len(rule.flight_levels), planner.geometry.dist_m.shape
        steps = []
        for name in ('max_up_steps', 'max_down_steps'):
            v = np.asarray(getattr(rule, name))
            try:
                steps.append(np.broadcast_to(v, (n_lev,) + shape).astype(np.int64))
            except ValueError:
                raise ParameterError(f'{name} of shape {v.shape}, expected one broadcast to '
                                     f'(levels, families, rows) = {(n_lev,) + shape}') from None
        up, down = steps
        self.from_below = _reach(up, -1, 'climb to')
        self.from_above = _reach(down, 1, 'descend to')
        self.reach = int(max(self.from_below.max(), self.from_above.max()))
        self.run_ptr, self.runs = _runs(self.from_below, self.from_above,
                                        planner.geometry.offset)
        # The reaches each level's runs of each span have (relax_block's combos).
        span = planner.geometry.span
        n_fam = span.size
        run_group = np.repeat(np.arange(n_lev * n_fam), np.diff(self.run_ptr))
        self.combos = np.zeros((n_lev, int(span.max()), self.reach + 1, self.reach + 1),
                               np.bool_)
        self.combos[run_group // n_fam, span[run_group % n_fam] - 1, self.runs[:, 2],
                    self.runs[:, 3]] = True

    @property
    def n_levels(self) -> int:
        return len(self.rule.flight_levels)

    def fixed_level(self, level: int) -> VerticalPlanner:
        """The plan at one level only, with the same settings otherwise."""
        return VerticalPlanner(self.planner, dataclasses.replace(
            self.rule, max_up_steps=0, max_down_steps=0, start_level=level, end_level=level))

    def usable(self, route: Route) -> np.ndarray:
        """The levels this route may fly; raises ParameterError if none."""
        usable = self.rule.usable(route.eastbound)
        for name in ('start_level', 'end_level'):
            v = getattr(self.rule, name)
            if v is not None and not usable[v]:
                usable[:] = False
        if not usable.any():
            r = self.rule
            raise ParameterError(
                f'no level of {list(r.flight_levels)} may be flown '
                f'{"eastbound" if route.eastbound else "westbound"} (allowed={r.allowed!r}, '
                f'ceiling {r.ceiling_m:g} m, start {r.start_level}, end {r.end_level})')
        return usable

    def sweep(self, route: Route, costs: LinkCosts, prefetch: bool = False,
              bound: SweepBound | None = None, merged: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
        """Steps 1-2 on the 3-D graph: ``(cost, pred)``, each ``[L, n_cols, n_rows]``: the
        cheapest cost of each node and the link family it was reached by (layout in
        :mod:`interval_planner._kernels_3d`; :meth:`backtrack` finds the level each link
        left from). Links are computed and relaxed only out of the rows a column has
        reached, and with a ``bound`` only out of the nodes it keeps (the others' costs are
        then inf: the optimal path is the same).

        ``prefetch`` (costs that do not depend on the departure): the next block's costs
        are filled in a second thread while this block is relaxed (the kernels release the
        GIL; for a sweep that runs alone on several cores), the same numbers. ``merged``
        (frozen costs; ``[n_cols, F, n_rows]`` float32, filled): each link the sweep relaxes
        at its cheapest cost over the usable levels (inf for the others), for
        :meth:`merged_costs_to_go`."""
        usable = self.usable(route)
        start = usable.copy()
        if self.rule.start_level is not None:
            start[:] = False
            start[self.rule.start_level] = True
        g = self.planner.geometry
        n_lev, n_cols, n_rows = self.n_levels, route.cols.size, self.planner.grid.lat.size
        n_fam, n_span = g.span.size, int(g.span.max())
        cost = np.empty((n_lev, n_cols, n_rows))
        pred = np.empty((n_lev, n_cols, n_rows), np.int32)
        _kernels_3d.init_tables(cost, pred, route.origin_row, start)
        near = np.empty((n_span, n_lev, 2, self.reach + 1, n_rows))
        dep_scratch = np.empty((n_span, n_lev, self.reach + 1, self.reach + 1, n_rows))
        block = max(1, int(costs.block)) if prefetch and not costs.needs_departures else 1
        penalty = float(self.rule.change_penalty_s)
        if bound is not None and bound.go_cost.shape not in (cost.shape, (1,) + cost.shape[1:]):
            raise ParameterError(f'a bound of shape {bound.go_cost.shape}, expected the '
                                 f'sweep\'s {cost.shape} or one level of it')
        if bound is not None and (np.isnan(bound.limit) or np.isnan(bound.go_cost).any()):
            where = 'limit' if np.isnan(bound.limit) else 'cost to go'
            raise ParameterError(f'a bound\'s {where} nan, expected costs or inf')
        prune = _Prune(bound is not None,
                       np.zeros((1, 1, 1)) if bound is None else bound.go_cost,
                       np.inf if bound is None else float(bound.limit),
                       np.zeros(n_cols, np.int64), np.zeros(n_cols, np.int64))
        lo, hi = prune.lo, prune.hi
        if merged is not None and (costs.needs_departures
                                   or merged.shape != (n_cols, n_fam, n_rows)
                                   or merged.dtype != np.float32):
            raise ParameterError(f'merged link costs of shape {merged.shape} ({merged.dtype}) '
                                 f'for a {"sweep in time" if costs.needs_departures else "sweep"}'
                                 f', expected frozen costs and float32 {(n_cols, n_fam, n_rows)}')
        if merged is not None:
            merged[...] = np.inf  # (the links the sweep relaxes lower it)
        merge = (merged is not None,
                 np.zeros((1, 1, 1), np.float32) if merged is None else merged)
        _kernels_3d.settle_column(cost, pred, 0, *prune)
        if block > 1:
            self._sweep_prefetched(route, costs, block, cost, pred, usable, near, dep_scratch,
                                   prune, merge)
            return cost, pred
        # (a slot is read only where the hook filled it: the windows' links on the grid)
        out = np.empty((n_lev, 1, n_fam, n_rows), np.float32)
        whole = np.zeros(n_cols, np.int64)  # (whole rows: slot j holds row j)
        dep = np.full((n_lev, n_fam, n_rows), np.inf)
        for k in range(1, n_cols):
            if costs.needs_departures:
                _kernels_3d.departures(cost, k, g.span, g.offset, usable, self.run_ptr,
                                       self.runs, penalty, lo, hi, near, dep)
                costs.fill(k, k + 1, dep, out, lo, hi, whole)
                _kernels_3d.relax_departed(cost, k, 0, out, g.span, g.offset, usable, lo, hi,
                                           whole, dep, pred)
                _kernels_3d.settle_column(cost, pred, k, *prune)
            else:
                costs.fill(k, k + 1, None, out, lo, hi, whole)
                _kernels_3d.relax_block(cost, k, k + 1, out, whole, g.span, g.offset, usable,
                                        self.run_ptr, self.runs, penalty, near, self.combos,
                                        dep_scratch, pred, *merge, *prune)
        return cost, pred

    def _sweep_prefetched(self, route, costs, block, cost, pred, usable, near, dep,
                          prune: _Prune, merge: tuple[bool, np.ndarray]) -> None:
        """The frozen sweep with each block's costs filled (for every row: the windows of a
        block's columns are not known before it is relaxed) while the previous block is
        relaxed. With a bound the costs keep only the rows the bound's windows reach
        (:func:`_slots`)."""
        g, n_cols, n_rows = self.planner.geometry, route.cols.size, cost.shape[2]
        starts = list(range(1, n_cols, block))
        # The rows a column may keep: every row, or with a bound those with a finite cost
        # to go at some level (the others are dropped, whatever their cost).
        if prune.prune:
            fill_lo, fill_hi = _finite_rows(prune.go)
        else:
            fill_lo, fill_hi = np.zeros(n_cols, np.int64), np.full(n_cols, n_rows, np.int64)
        base, width = _slots(fill_lo, fill_hi, g.span, g.offset, n_rows)
        bufs = tuple(np.empty((cost.shape[0], block, g.span.size, width), np.float32)
                     for _ in range(2))

        def fill(n: int) -> None:
            k0 = starts[n]
            costs.fill(k0, min(k0 + block, n_cols), None, bufs[n % 2], fill_lo, fill_hi, base)

        penalty = float(self.rule.change_penalty_s)
        with ThreadPoolExecutor(1) as pool:
            pending = pool.submit(fill, 0)
            for n, k0 in enumerate(starts):
                pending.result()
                if n + 1 < len(starts):
                    pending = pool.submit(fill, n + 1)
                _kernels_3d.relax_block(cost, k0, min(k0 + block, n_cols), bufs[n % 2],
                                        base, g.span, g.offset, usable, self.run_ptr,
                                        self.runs, penalty, near, self.combos, dep, pred,
                                        *merge, *prune)

    def costs_to_go(self, route: Route, costs: LinkCosts) -> np.ndarray:
        """``[L, n_cols, n_rows]``: each node's cheapest cost to the destination (at the
        end level, else any usable level) on frozen link costs ``costs``, inf where it
        cannot reach it: the sweep run backwards. With link costs nowhere above another
        hook's, a lower bound of that hook's costs to go (:class:`SweepBound`)."""
        if costs.needs_departures:
            raise ParameterError('costs to go need link costs that do not depend on the '
                                 'departure (frozen winds), got a hook in time')
        usable = self.usable(route)
        g = self.planner.geometry
        n_lev, n_cols, n_rows = self.n_levels, route.cols.size, self.planner.grid.lat.size
        go = np.full((n_lev, n_cols, n_rows), np.inf)
        end = usable.copy()
        if self.rule.end_level is not None:
            end[:] = False
            end[self.rule.end_level] = usable[self.rule.end_level]
        go[end, -1, route.dest_row] = 0.0
        block = max(1, int(costs.block))
        out = np.full((n_lev, block, g.span.size, n_rows), np.inf, np.float32)
        every_lo, every_hi = np.zeros(n_cols, np.int64), np.full(n_cols, n_rows, np.int64)
        for k1 in range(n_cols, 1, -block):
            k0 = max(1, k1 - block)
            costs.fill(k0, k1, None, out, every_lo, every_hi, every_lo)
            _kernels_3d.relax_back_block(go, k0, k1, out, every_lo, g.span, g.offset, usable,
                                         self.run_ptr, self.runs,
                                         float(self.rule.change_penalty_s))
        return go

    def merged_costs_to_go(self, route: Route, costs: np.ndarray,
                           scale: np.ndarray | None = None) -> np.ndarray:
        """``[n_cols, n_rows]``: each node's cheapest cost to the destination on the graph
        with the levels merged, ``costs[n_cols, F, n_rows]`` (each link's cheapest at any
        usable level, level changes free: a sweep's ``merged``), each link into column k
        times ``scale[k]`` (default 1; in float64), the one-level sweep run backwards. A 3-D
        path costs at least its rows' path there, so at each level a lower bound of the
        3-D costs to go on those link costs (:class:`SweepBound`) at every node the sweep
        that merged them reached (it merges only the links it relaxes: the paths from a node
        it reached pass only nodes it reached)."""
        go = np.full(self._merged_shape(route, costs), np.inf)
        go[-1, route.dest_row] = 0.0
        g = self.planner.geometry
        _kernels_merged.merged_backward(go, costs, self._scale(route, scale), g.span, g.offset)
        return go

    def merged_costs_from(self, route: Route, costs: np.ndarray,
                          scale: np.ndarray | None = None, track: bool = True
                          ) -> tuple[np.ndarray, np.ndarray]:
        """``(cost, pred)``, ``[n_cols, n_rows]`` each: :meth:`merged_costs_to_go` forwards,
        each node's cheapest cost from the origin on the merged graph (a lower bound of the
        3-D costs from the origin at every level) and, with ``track``, the family of its
        link (NO_PRED everywhere without)."""
        cost = np.full(self._merged_shape(route, costs), np.inf)
        cost[0, route.origin_row] = 0.0
        pred = np.full(cost.shape, _kernels_3d.NO_PRED, np.int32)
        g = self.planner.geometry
        _kernels_merged.merged_forward(cost, pred, costs, self._scale(route, scale), g.span,
                                   g.offset, track)
        return cost, pred

    def merged_sweeps(self, route: Route, costs: np.ndarray, scale: np.ndarray | None = None,
                      track: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(cost, pred, go)``: :meth:`merged_costs_from` (its ``pred`` only with
        ``track``, else NO_PRED) and :meth:`merged_costs_to_go` on the same link costs,
        side by side in two threads (the kernels release the GIL)."""
        with ThreadPoolExecutor(1) as pool:
            backward = pool.submit(self.merged_costs_to_go, route, costs, scale)
            cost, pred = self.merged_costs_from(route, costs, scale, track)
            return cost, pred, backward.result()

    def _merged_shape(self, route: Route, costs: np.ndarray) -> tuple[int, int]:
        g = self.planner.geometry
        n_cols, n_rows = route.cols.size, self.planner.grid.lat.size
        if costs.shape != (n_cols, g.span.size, n_rows):
            raise ParameterError(f'merged link costs of shape {costs.shape}, expected '
                                 f'(columns, families, rows) = {(n_cols, g.span.size, n_rows)}')
        return n_cols, n_rows

    @staticmethod
    def _scale(route: Route, scale: np.ndarray | None) -> np.ndarray:
        if scale is None:
            return np.ones(route.cols.size)
        w = np.asarray(scale, dtype=np.float64)
        if w.shape != (route.cols.size,) or not np.all(np.isfinite(w) & (w >= 0)):
            raise ParameterError(f'scale of shape {w.shape}, expected ({route.cols.size},) '
                                 'finite factors >= 0, one per column')
        return w

    def backtrack(self, route: Route, cost: np.ndarray, pred: np.ndarray) -> LevelPath:
        """Step 3: the best path to the destination (at the end level, else the cheapest)."""
        end = cost[:, -1, route.dest_row].copy()
        if self.rule.end_level is not None:
            keep = end[self.rule.end_level]
            end[:] = np.inf
            end[self.rule.end_level] = keep
        lev = int(np.argmin(end))
        grid, planner = self.planner.grid, self.planner
        if not np.isfinite(end[lev]):
            raise UnreachableError(
                f'destination ({grid.lat[route.dest_row]:g}, {grid.lon[route.dest_col]:g}) '
                f'cannot be reached from origin ({grid.lat[route.origin_row]:g}, '
                f'{grid.lon[route.origin_col]:g}) at levels {list(self.rule.flight_levels)}: '
                f'fan-out K={planner.config.fanout}, links with ground speed <= 0 excluded')
        g = planner.geometry
        r, s, lv = _kernels_3d.trace_back(cost, pred, g.span, g.offset, self.usable(route),
                                          self.from_below, self.from_above,
                                          float(self.rule.change_penalty_s), route.dest_row,
                                          lev)
        links = g.families(s, r)
        distance_m = float(g.dist_m[links, r[1:]].astype(np.float64).sum())
        n_changes = int(np.count_nonzero(np.diff(lv)))
        path = Path(float(end[int(lv[-1])]), distance_m, grid.lat[r],
                    grid.lon[route.cols[s]], r, cost[lv, s, r].astype(np.float64))
        return LevelPath(path, lv, np.array(self.rule.flight_levels)[lv], n_changes,
                         n_changes * float(self.rule.change_penalty_s), s)

    def came_from(self, route: Route, cost: np.ndarray, pred: np.ndarray) -> np.ndarray:
        """``[L, n_cols, n_rows]`` int32 of a :meth:`sweep`'s tables: the level each node's
        link left from (a change of level where it is not the node's own), -1 where not
        reached; as :meth:`backtrack` finds it along its path."""
        g, out = self.planner.geometry, np.empty(pred.shape, np.int32)
        _kernels_3d.source_levels(cost, pred, g.span, g.offset, self.usable(route),
                                  self.from_below, self.from_above,
                                  float(self.rule.change_penalty_s), out)
        return out

    def _run(self, route: Route, hooks: Sequence[LinkCosts]) -> list[LevelPath]:
        def one(hook: LinkCosts) -> LevelPath:
            return self.backtrack(route, *self.sweep(route, hook))

        if len(hooks) == 1:
            return [one(hooks[0])]
        # The kernels release the GIL: the sweeps run side by side in threads.
        with ThreadPoolExecutor(max(1, min(len(hooks), get_num_threads()))) as pool:
            return list(pool.map(one, hooks))

    def solve(self, route: Route, bounds: Sequence[Sequence[WindBound]],
              fine: FineWinds | None = None, tas_mps: npt.ArrayLike | None = None
              ) -> list[LevelPath]:
        """One 3-D sweep per item of ``bounds`` (a :class:`WindBound` per level), in
        parallel, each backtracked: the time objective on frozen winds. Each distinct
        coarse array is interpolated once per call (the lower and upper bounds share
        theirs), or once for good with a ``fine`` cache. ``tas_mps``: each level's TAS
        (default the planner's)."""
        fine = self.planner.fine_winds() if fine is None else fine
        return self._run(route, [FrozenLinkTimes(self.planner, route,
                                                 self._per_level(b, 'bounds'), fine, tas_mps)
                                 for b in bounds])

    def solve_in_time(self, route: Route, series: Sequence[Sequence[WindSeries]],
                      tas_mps: npt.ArrayLike | None = None,
                      wrap: Callable[[LinkCosts], LinkCosts] | None = None,
                      go_cost: Callable[[], np.ndarray] | None = None
                      ) -> tuple[list[LevelPath], float]:
        """One 3-D sweep in time per item of ``series`` (a :class:`WindSeries` per level,
        all with the same steps), and the FIFO bound checked first, over every level. With
        FIFO link times the earliest departure from a node (after any change of level)
        arrives first, so the sweep stays exact. ``wrap`` (optional) wraps each sweep's
        link-time hook (a thrust limit that makes links unusable keeps it exact).
        ``go_cost`` (optional): the sweeps after the first are bounded
        (:meth:`solve_bounded`) by what it returns, a lower bound of every node's time to
        the destination in every item's winds at any time."""
        per = [self._per_level(s, 'series') for s in series]
        tas = level_tas(self.planner, self.n_levels, tas_mps)
        if tas_mps is None:
            ratio = fifo_ratio(self.planner, [s for p in per for s in p])
        else:  # the bound of each level at its own TAS
            base = self.planner.config
            ratio = max(fifo_ratio(self.planner.for_config(dataclasses.replace(
                base, tas_mps=float(tas[lev]))), [p[lev] for p in per])
                for lev in range(self.n_levels))
        if not ratio < 1.0:
            raise FifoError(f'the winds may change too fast in time for exact planning: the '
                            f'FIFO bound max |d tau/d t| <= {ratio:.3g}, expected < 1')
        hooks: list[LinkCosts] = [LinkTimesInTime(self.planner, route, p, tas_mps)
                                  for p in per]
        hooks = hooks if wrap is None else [wrap(h) for h in hooks]
        if go_cost is None or len(hooks) < 2:
            return self._run(route, hooks), ratio
        # In time a wind is a float32 blend of two steps, which may pass the steps' hull by
        # an ulp: a margin far above that (a link time's relative change ~1e-8).
        return self.solve_bounded(route, [_given(h) for h in hooks], go_cost, rtol=1e-6), ratio

    def solve_bounded(self, route: Route, makers: Sequence[Callable[[], LinkCosts]],
                      go_cost: Callable[[], np.ndarray], rtol: float = 1e-9
                      ) -> list[LevelPath]:
        """One sweep per hook that ``makers`` build (each in the task that sweeps it, so
        that two hooks' winds are held at once), each backtracked: the first as
        :meth:`sweep` does it, every other bounded (:class:`SweepBound`) by ``go_cost()``,
        a lower bound of every node's cost to the destination on every hook, and the
        first path's cost on its own hook (:meth:`path_bound`) times ``1 + rtol`` (the
        margin for the bound's sums, added in another order). The same paths as
        unbounded sweeps', each from a fraction of the nodes."""
        first = self.backtrack(route, *self.sweep(route, makers[0]()))
        if len(makers) == 1:
            return [first]
        go = go_cost()

        def one(make: Callable[[], LinkCosts]) -> LevelPath:
            hook = make()
            limit = self.path_bound(route, hook, first) * (1.0 + float(rtol))
            return self.backtrack(route, *self.sweep(route, hook,
                                                     bound=SweepBound(go, limit)))

        with ThreadPoolExecutor(2) as pool:
            return [first, *pool.map(one, makers[1:])]

    def path_bound(self, route: Route, costs: LinkCosts, lp: LevelPath) -> float:
        """The cheapest cost on ``costs`` of a path through the nodes of ``lp`` only (a sweep
        that drops every other node): an upper bound of the sweep's optimum, ``lp``'s own
        cost there or less (equal when ``lp`` is optimal); inf if they reach nothing."""
        if lp.steps is None:
            raise ParameterError('a level path without its sweep columns, expected one from '
                                 'VerticalPlanner.backtrack')
        n_cols, n_rows = route.cols.size, self.planner.grid.lat.size
        keep = np.full((self.n_levels, n_cols, n_rows), np.inf)
        keep[lp.levels, lp.steps, lp.path.rows] = 0.0
        cost, _ = self.sweep(route, costs, bound=SweepBound(keep, float(np.finfo(float).max)))
        return float(cost[:, -1, route.dest_row].min())

    def _per_level(self, items, what: str) -> list:
        items = list(items)
        if len(items) != self.n_levels:
            raise ParameterError(f'{len(items)} {what} for {self.n_levels} levels '
                                 f'{list(self.rule.flight_levels)}, expected one per level')
        shape = (self.planner.wind_lat_deg.size, self.planner.wind_lon_deg.size)
        for lev, item in enumerate(items):
            for b in (item.bounds if isinstance(item, WindSeries) else (item,)):
                got = np.shape(b.east_lo_mps)
                if got != shape:
                    raise ParameterError(f'level {lev} (FL{self.rule.flight_levels[lev]}) '
                                         f'winds of shape {got}, expected the planner\'s '
                                         f'wind grid {shape}')
        return items


def _slots(lo: np.ndarray, hi: np.ndarray, span: np.ndarray, offset: np.ndarray,
           n_rows: int) -> tuple[np.ndarray, int]:
    """``(base, width)``: the slots of a block of link costs (``_kernels_3d``'s layout) that
    hold every link out of the origin rows ``lo[k] .. hi[k] - 1`` of each column k
    (``[n_cols]`` each, 0 .. 0 where none): column k's destination rows from ``base[k]``,
    ``width`` of them for every column (the most any needs, at least 1)."""
    n_cols = lo.size
    first, last = np.full(n_cols, n_rows, np.int64), np.zeros(n_cols, np.int64)
    for s in np.unique(span):
        if s >= n_cols:  # (no link of this span on so short a route)
            continue
        offs = offset[span == s]
        src_lo, src_hi = lo[:n_cols - s], hi[:n_cols - s]  # origins of the columns s ..
        some = src_hi > src_lo
        first[s:] = np.minimum(first[s:], np.where(some, np.maximum(0, src_lo + offs.min()),
                                                   n_rows))
        last[s:] = np.maximum(last[s:], np.where(some, np.minimum(n_rows, src_hi + offs.max()),
                                                 0))
    none = last <= first
    base = np.where(none, 0, first).astype(np.int64)
    return base, max(1, int(np.max(np.where(none, 0, last - first))))


def _finite_rows(go: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)``, ``[n_cols]`` each: the rows ``lo .. hi - 1`` of each column that hold a
    value of ``go[L, n_cols, n_rows]`` below inf at some level (0 .. 0 where none): those
    ``settle_column`` may keep."""
    finite = np.less(go, np.inf).any(axis=0)
    n_rows = finite.shape[1]
    lo = np.argmax(finite, axis=1)
    hi = n_rows - np.argmax(finite[:, ::-1], axis=1)
    none = ~finite.any(axis=1)
    return np.where(none, 0, lo).astype(np.int64), np.where(none, 0, hi).astype(np.int64)


def plan_levels(intervals: Sequence[WindIntervals], rule: LevelRule,
                origin: Sequence[float], destination: Sequence[float],
                config: PlannerConfig | None = None, planner: Planner | None = None,
                departure: datetime | None = None,
                tas_mps: npt.ArrayLike | None = None) -> LevelInterval:
    """The 3-D trajectory interval on per-level wind intervals (one per rule level, on one
    grid, with the same valid times): frozen for one valid time, in time (4-D) from
    ``departure`` for several. ``planner`` (built for that grid) reuses its tables;
    ``tas_mps`` gives each level's TAS (default the config's at every level).

    Raises
    ------
    ParameterError
        No or mismatched levels, grids or valid times, a bad rule or route.
    FifoError, UnreachableError
        As :func:`interval_planner.timed.plan_in_time`.
    """
    levels = [check_intervals(iv) for iv in intervals]
    if len(levels) != len(rule.flight_levels):
        raise ParameterError(f'{len(levels)} wind intervals for levels '
                             f'{list(rule.flight_levels)}, expected one per level')
    first = levels[0]
    for lev, iv in enumerate(levels[1:], 1):
        if not (np.array_equal(iv.lat_deg, first.lat_deg)
                and np.array_equal(iv.lon_deg, first.lon_deg)):
            raise ParameterError(f'level {lev} winds on a {iv.lat_deg.size} x '
                                 f'{iv.lon_deg.size} grid, level 0 on {first.lat_deg.size} x '
                                 f'{first.lon_deg.size}: expected one grid')
        if iv.valid_times != first.valid_times:
            raise ParameterError(f'level {lev} winds of {iv.n_steps} valid times, level 0 '
                                 f'of {first.n_steps}: expected the same valid times')
    config = PlannerConfig() if config is None else config
    if planner is None:
        planner = Planner(first.lat_deg, first.lon_deg, config)
    elif not planner.accepts(first.lat_deg, first.lon_deg):
        raise ParameterError('planner was built for another wind grid')
    planner = planner.for_config(config)
    vp = VerticalPlanner(planner, rule)
    route = planner.route(origin, destination)
    settings: dict = {'flight_levels': list(rule.flight_levels), 'allowed': rule.allowed,
                      'ceiling_m': rule.ceiling_m, 'change_penalty_s': rule.change_penalty_s,
                      'usable_levels': vp.usable(route).tolist(),
                      'direction': 'eastbound' if route.eastbound else 'westbound'}
    if departure is None and first.n_steps == 1:
        lower, upper = vp.solve(route, [[WindBound.of_intervals(iv, fast) for iv in levels]
                                        for fast in (True, False)], tas_mps=tas_mps)
        return LevelInterval(lower, upper, {**settings, 'time_model': 'frozen'})
    if departure is None:
        raise ParameterError(f'{first.n_steps} valid times: a plan in time needs a departure')
    try:
        step_s = first.step_seconds(parse_time(departure, 'departure'))
    except (EnsembleError, QuantError) as exc:
        raise ParameterError(str(exc)) from None
    if not step_s[0] <= 0.0 <= step_s[-1]:
        raise ParameterError(f'departure outside the forecast: the steps cover '
                             f'{step_s[0]:g} .. {step_s[-1]:g} s from departure')
    (lower, upper), ratio = vp.solve_in_time(route, [
        [WindSeries(step_s, tuple(WindBound.of_intervals(iv, fast, k)
                                  for k in range(iv.n_steps))) for iv in levels]
        for fast in (True, False)], tas_mps)
    return LevelInterval(lower, upper, {**settings, 'time_model': 'in_time',
                                        'steps_s': step_s.tolist(), 'fifo_bound': ratio})
