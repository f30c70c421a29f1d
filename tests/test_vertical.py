"""The 3-D layered sweep (interval_planner.vertical): against an independent 3-D Dijkstra
(static and in time), against fixed-level plans and the 2-D planner, the level rules, the
climb limits and bad input."""

import dataclasses
import heapq
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, WindBound, _kernels
from interval_planner.errors import ParameterError, UnreachableError
from interval_planner.planner import GROUND_SPEED_MODELS
from interval_planner.timed import WindSeries, solve_in_time
from interval_planner.vertical import (
    FrozenLinkTimes,
    LevelRule,
    LinkTimesInTime,
    SweepBound,
    VerticalPlanner,
    climb_steps,
    flight_level_altitude_m,
    plan_levels,
    semicircular,
)
from wind_ingest import WindEnsemble

LAT, LON = np.arange(40.0, 45.0), np.arange(-10.0, -4.0)
SMALL = dict(tas_mps=100.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
A, B = (41.0, -10.0), (43.0, -5.0)
#: Ends inside the grid, and on its first and last rows (links that leave from near an
#: edge: the stencil hangs off the grid there).
ENDS = {'inner': (A, B), 'edge': ((40.0, -10.0), (44.0, -5.0))}
#: Eastbound (odd) and westbound (even) RVSM levels, typed in from ICAO Annex 2, App. 3.
EAST_FL = {290, 310, 330, 350, 370, 390, 410, 450, 490}
WEST_FL = {300, 320, 340, 360, 380, 400, 430, 470, 510}
T0 = datetime(2016, 1, 9, tzinfo=UTC)


def planner_for(model='paper', span=1):
    return Planner(LAT, LON, PlannerConfig(**SMALL, ground_speed=model, stencil_span=span,
                                           stencil_slope=2))


def random_bounds(rng, n_levels, scale=6.0, mean=10.0):
    shape = (n_levels, LAT.size, LON.size)
    east = mean + scale * rng.standard_normal(shape)
    north = scale * rng.standard_normal(shape)
    return [WindBound.exact(e, n) for e, n in zip(east, north, strict=True)]


def random_rule(rng, planner, levels, allowed='any', ceiling_m=np.inf, penalty=7.5):
    """Climb and descent rates that allow 0 to about 3 levels (1000 ft apart) per link."""
    up, down = climb_steps(planner, levels, *rng.uniform(0.2, 2.5, 2))
    assert up.max() >= 1 and down.max() >= 1
    return LevelRule(levels, up, down, allowed, ceiling_m, penalty)


def usable_by_hand(rule, eastbound):
    table = EAST_FL if eastbound else WEST_FL
    return [(rule.allowed == 'any' or fl in table)
            and fl * 100 * 0.3048 <= rule.ceiling_m for fl in rule.flight_levels]


def dijkstra_3d(planner, route, rule, winds_at, fast=True):
    """An independent solver: Dijkstra with a heap on (column, row, level), link by link.
    ``winds_at(level, col, row, t)`` gives the kernel's 4 wind channels of a node at time t;
    each link's time is ``_kernels.family_times`` of that one link. A link from level src
    to level lev within its reach (``lev - src <= max_up[src]``, ``src - lev <=
    max_down[src]``) leaves at t + the penalty and is flown at level lev.
    Returns ``{(column, row, level): cost}``."""
    g = planner.geometry
    n_rows = planner.grid.lat.size
    n_cols = route.cols.size
    n_lev = len(rule.flight_levels)
    up = np.broadcast_to(rule.max_up_steps, (n_lev,) + g.dist_m.shape)
    down = np.broadcast_to(rule.max_down_steps, (n_lev,) + g.dist_m.shape)
    usable = usable_by_hand(rule, route.eastbound)
    model = GROUND_SPEED_MODELS[planner.config.ground_speed]
    out = np.empty(n_rows, np.float32)

    def link_time(lev, f, k, i, j, t):
        w_o = np.zeros((4, n_rows), np.float32)
        w_d = np.zeros((4, n_rows), np.float32)
        w_o[:, i], w_d[:, j] = winds_at(lev, k, i, t), winds_at(lev, k + int(g.span[f]), j, t)
        out[:] = np.inf
        _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], int(g.offset[f]), w_o,
                              w_d, planner.config.tas_mps, model, fast, out)
        return float(out[j])

    starts = [rule.start_level] if rule.start_level is not None else range(n_lev)
    best, heap, done = {}, [], set()
    for lev in starts:
        if usable[lev]:
            best[(0, route.origin_row, lev)] = 0.0
            heap.append((0.0, 0, route.origin_row, lev))
    while heap:
        t, k, i, src = heapq.heappop(heap)
        if (k, i, src) in done:
            continue
        done.add((k, i, src))
        for f in range(g.span.size):
            s, off = int(g.span[f]), int(g.offset[f])
            j = i + off
            if k + s >= n_cols or not 0 <= j < n_rows:
                continue
            for lev in range(n_lev):
                if not usable[lev] or not -down[src, f, j] <= lev - src <= up[src, f, j]:
                    continue
                leave = t if lev == src else t + rule.change_penalty_s
                cost = leave + link_time(lev, f, k, i, j, leave)
                if cost < best.get((k + s, j, lev), np.inf):
                    best[(k + s, j, lev)] = cost
                    heapq.heappush(heap, (cost, k + s, j, lev))
    return best


def assert_tables_equal(cost, best):
    expected = np.full_like(cost, np.inf)
    for (k, j, lev), t in best.items():
        expected[lev, k, j] = t
    np.testing.assert_allclose(cost, expected, rtol=1e-12, atol=0)


def frozen_winds(planner, route, bounds):
    fine = planner.sweep_winds(route, bounds)  # [L, n_cols, 4, n_rows]
    return lambda lev, col, row, t: fine[lev, col, :, row]


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('span', [1, 2])
@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('allowed', ['any', 'semicircular'])
@pytest.mark.parametrize('ends', ['inner', 'edge'])
def test_frozen_sweep_equals_a_3d_dijkstra(rng, model, span, westbound, allowed, ends):
    planner = planner_for(model, span)
    a, b = ENDS[ends]
    route = planner.route(*((b, a) if westbound else (a, b)))
    rule = random_rule(rng, planner, (290, 300, 310, 320, 330), allowed,
                       ceiling_m=flight_level_altitude_m(325))
    bounds = random_bounds(rng, 5)
    vp = VerticalPlanner(planner, rule)
    cost, pred = vp.sweep(route, FrozenLinkTimes(planner, route, bounds))
    best = dijkstra_3d(planner, route, rule, frozen_winds(planner, route, bounds))
    assert_tables_equal(cost, best)
    came_from = vp.came_from(route, cost, pred)  # some node's link changed level
    assert np.any((came_from >= 0) & (came_from != np.arange(5)[:, None, None]))
    path, = vp.solve(route, [bounds])
    ends = [best.get((route.cols.size - 1, route.dest_row, lev), np.inf) for lev in range(5)]
    assert path.time_s == pytest.approx(min(ends), rel=1e-12)
    # The path re-costed link by link from its own levels gives its time.
    assert path.path.node_time_s[-1] == path.time_s
    assert np.all(np.diff(path.path.node_time_s) > 0)


def timed_winds(planner, route, series_per_level):
    fine = [planner.sweep_winds(route, list(s.bounds)) for s in series_per_level]
    step = series_per_level[0].step_s
    n_steps = step.size

    def wind(lev, col, row, t):
        f = fine[lev]
        if t >= step[-1]:
            return f[-1, col, :, row]
        j = max(0, min(int(np.searchsorted(step, t, side='right')) - 1, n_steps - 2))
        a = np.float32(min(max((t - step[j]) / (step[j + 1] - step[j]), 0.0), 1.0))
        return (np.float32(1) - a) * f[j, col, :, row] + a * f[j + 1, col, :, row]
    return wind


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('span', [1, 2])
@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('steps', [[-1800.0, 1800.0, 5400.0, 9000.0], [-1800.0, 600.0, 1500.0]],
                         ids=['spanning', 'held'])
@pytest.mark.parametrize('ends', ['inner', 'edge'])
def test_sweep_in_time_equals_a_time_dependent_3d_dijkstra(rng, model, span, westbound,
                                                           steps, ends):
    planner = planner_for(model, span)
    a, b = ENDS[ends]
    route = planner.route(*((b, a) if westbound else (a, b)))
    rule = random_rule(rng, planner, (300, 320, 340, 360))
    step_s = np.array(steps)
    series = [WindSeries(step_s, tuple(random_bounds(rng, step_s.size, scale=2.5)))
              for _ in range(4)]
    vp = VerticalPlanner(planner, rule)
    cost, _ = vp.sweep(route, LinkTimesInTime(planner, route, series))
    best = dijkstra_3d(planner, route, rule, timed_winds(planner, route, series))
    assert_tables_equal(cost, best)
    (path,), ratio = vp.solve_in_time(route, [series])
    assert ratio < 1
    ends = [best.get((route.cols.size - 1, route.dest_row, lev), np.inf) for lev in range(4)]
    assert path.time_s == pytest.approx(min(ends), rel=1e-12)


@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('ends', ['inner', 'edge'])
def test_costs_to_go_are_each_nodes_cheapest_cost_to_the_destination(rng, westbound, ends):
    """costs_to_go (the sweep run backwards) against forward sweeps: at the origin the
    optimum, nowhere below it along with the cost to come; at other nodes the optimum of a
    forward sweep from there (a route of its own from the node, at the node's level)."""
    planner = planner_for(span=2)
    a, b = ENDS[ends]
    origin, dest = (b, a) if westbound else (a, b)
    route = planner.route(origin, dest)
    rule = random_rule(rng, planner, (290, 300, 310, 320, 330))
    bounds = random_bounds(rng, 5)
    vp = VerticalPlanner(planner, rule)
    hook = FrozenLinkTimes(planner, route, bounds)
    go = vp.costs_to_go(route, hook)
    cost, _ = vp.sweep(route, hook)
    best = float(cost[:, -1, route.dest_row].min())
    assert float(go[:, 0, route.origin_row].min()) == pytest.approx(best, rel=1e-12)
    reached = np.isfinite(cost) & np.isfinite(go)
    assert np.all(cost[reached] + go[reached] >= best * (1 - 1e-12))
    grid, checked = planner.grid, 0
    while checked < 6:
        k = int(rng.integers(1, route.cols.size - 1))
        j, lev = int(rng.integers(0, grid.lat.size)), int(rng.integers(0, 5))
        if not vp.usable(route)[lev]:
            continue
        sub = planner.route((float(grid.lat[j]), float(grid.lon[route.cols[k]])), dest)
        assert np.array_equal(sub.cols, route.cols[k:])
        sub_vp = VerticalPlanner(planner, dataclasses.replace(rule, start_level=lev))
        sub_cost, _ = sub_vp.sweep(sub, FrozenLinkTimes(planner, sub, bounds))
        expected = float(sub_cost[:, -1, sub.dest_row].min())
        if np.isinf(expected):
            assert np.isinf(go[lev, k, j])
        else:
            assert float(go[lev, k, j]) == pytest.approx(expected, rel=1e-12)
            checked += 1


@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('ends', ['inner', 'edge'])
def test_a_bound_drops_nodes_but_keeps_each_members_optimal_path(rng, westbound, ends):
    """A SweepBound as plan_members_3d builds it: costs to go on the members' hull (each
    link at the fastest ends of its winds: no member's link is faster) and the cost of
    another member's path in each member's winds (path_bound). Each member's path, levels
    and times are those of the sweep without the bound, with fewer nodes reached; a limit
    below the optimum leaves the destination unreached; solve_bounded gives them all."""
    planner = planner_for(span=2)
    a, b = ENDS[ends]
    route = planner.route(*((b, a) if westbound else (a, b)))
    rule = random_rule(rng, planner, (290, 300, 310, 320, 330))
    vp = VerticalPlanner(planner, rule)
    base = random_bounds(rng, 5, scale=8.0)
    members = [[WindBound.exact(lv.east_lo_mps + 3.0 * rng.standard_normal(lv.east_lo_mps.shape),
                                lv.north_lo_mps + 3.0 * rng.standard_normal(lv.north_lo_mps.shape))
                for lv in base] for _ in range(5)]
    hull = [WindBound(np.min([m[lev].north_lo_mps for m in members], axis=0),
                      np.max([m[lev].north_hi_mps for m in members], axis=0),
                      np.min([m[lev].east_lo_mps for m in members], axis=0),
                      np.max([m[lev].east_hi_mps for m in members], axis=0), True)
            for lev in range(5)]
    go = vp.costs_to_go(route, FrozenLinkTimes(planner, route, hull))
    hooks = [FrozenLinkTimes(planner, route, m) for m in members]
    exact = [vp.backtrack(route, *vp.sweep(route, h)) for h in hooks]
    fewer = []
    for n, (hook, want) in enumerate(zip(hooks, exact, strict=True)):
        assert vp.path_bound(route, hook, want) == want.time_s  # its own path: to the bit
        other = exact[(n + 1) % 5]
        limit = vp.path_bound(route, hook, other)
        assert want.time_s <= limit <= sum_link_times(hook, other, rule.change_penalty_s)
        full, _ = vp.sweep(route, hook)
        cost, pred = vp.sweep(route, hook, bound=SweepBound(go, limit * (1 + 1e-9)))
        got = vp.backtrack(route, cost, pred)
        assert np.array_equal(got.path.rows, want.path.rows)
        assert np.array_equal(got.levels, want.levels)
        assert np.array_equal(got.path.node_time_s, want.path.node_time_s)
        assert got.time_s == want.time_s
        kept = np.isfinite(cost)
        assert np.array_equal(cost[kept], full[kept])  # the nodes kept keep their costs
        # One level of bound for every level: the least over the levels, as the same
        # bound repeated at each level gives it.
        low = go.min(axis=0)
        one = vp.sweep(route, hook, bound=SweepBound(low[None], limit * (1 + 1e-9)))
        each = vp.sweep(route, hook, bound=SweepBound(np.repeat(low[None], 5, axis=0),
                                                      limit * (1 + 1e-9)))
        assert np.array_equal(one[0], each[0]) and np.array_equal(one[1], each[1])
        assert vp.backtrack(route, *one).time_s == want.time_s
        fewer.append(kept.sum() < np.isfinite(full).sum())
    assert any(fewer)
    below = SweepBound(go, exact[0].time_s * (1 - 1e-6))
    with pytest.raises(UnreachableError):
        vp.backtrack(route, *vp.sweep(route, hooks[0], bound=below))
    together = vp.solve_bounded(route, [lambda h=h: h for h in hooks], lambda: go)
    for got, want in zip(together, exact, strict=True):
        assert np.array_equal(got.path.rows, want.path.rows) and got.time_s == want.time_s


def sum_link_times(hook, lp, penalty_s):
    """A path's time on a frozen hook, link by link (the link's float32 time at its level,
    a penalty on each change), added in float64: what the sweep gives that path."""
    t = hook.along(lp)
    change = np.diff(lp.levels) != 0
    total = 0.0
    for q in range(t.size):
        total = (total + penalty_s if change[q] else total) + float(t[q])
    return total


@pytest.mark.parametrize('westbound', [False, True])
def test_bounded_sweeps_in_time_keep_each_members_path(rng, westbound):
    """solve_in_time with go_cost (costs to go on the hull over members and steps) gives
    each member's path and time as the unbounded sweeps do."""
    planner = planner_for(span=2)
    route = planner.route(*((B, A) if westbound else (A, B)))
    rule = random_rule(rng, planner, (300, 310, 320, 330))
    vp = VerticalPlanner(planner, rule)
    step_s = np.array([-1800.0, 1800.0, 5400.0])
    base = random_bounds(rng, 4 * step_s.size, scale=2.5)
    members = [[WindSeries(step_s, tuple(
        WindBound.exact(b.east_lo_mps + 1.5 * rng.standard_normal(b.east_lo_mps.shape),
                        b.north_lo_mps + 1.5 * rng.standard_normal(b.north_lo_mps.shape))
        for b in base[lev * step_s.size:(lev + 1) * step_s.size])) for lev in range(4)]
        for _ in range(4)]
    hull = []
    for lev in range(4):
        winds = [b for m in members for b in m[lev].bounds]
        hull.append(WindBound(np.min([b.north_lo_mps for b in winds], axis=0),
                              np.max([b.north_hi_mps for b in winds], axis=0),
                              np.min([b.east_lo_mps for b in winds], axis=0),
                              np.max([b.east_hi_mps for b in winds], axis=0), True))
    go = vp.costs_to_go(route, FrozenLinkTimes(planner, route, hull))
    plain, _ = vp.solve_in_time(route, members)
    bounded, _ = vp.solve_in_time(route, members, go_cost=lambda: go)
    for got, want in zip(bounded, plain, strict=True):
        assert np.array_equal(got.path.rows, want.path.rows)
        assert np.array_equal(got.levels, want.levels)
        assert np.array_equal(got.path.node_time_s, want.path.node_time_s)


@pytest.mark.parametrize('westbound', [False, True])
def test_a_bound_of_limit_inf_keeps_the_nodes_that_reach_the_destination_exactly(rng,
                                                                                westbound):
    """A bound's limit may be inf (no path known): the prefetched sweep then drops only the
    nodes whose cost to go is inf (they reach no destination), and every other node keeps
    the unbounded sweep's cost (its link costs in the slots its windows reach); a cost to go
    of -inf (a trivial lower bound) keeps its nodes; a route shorter than the stencil's
    longest span sweeps too. A nan limit or cost to go is one line."""
    levels = (290, 300, 310, 320, 330)
    for span, ends in ((2, ((40.0, -10.0), (44.0, -5.0))), (4, ((41.0, -10.0), (41.5, -9.0)))):
        planner = planner_for(span=span)
        route = planner.route(*(ends[::-1] if westbound else ends))
        up, down = climb_steps(planner, levels, 1.0, 1.0)
        vp = VerticalPlanner(planner, LevelRule(levels, up, down, change_penalty_s=7.5))
        hook = FrozenLinkTimes(planner, route, random_bounds(rng, 5, scale=8.0))
        full, _ = vp.sweep(route, hook)
        go = vp.costs_to_go(route, hook)
        cost, pred = vp.sweep(route, hook, prefetch=True, bound=SweepBound(go, np.inf))
        reach = np.isfinite(go)
        assert np.array_equal(cost[reach], full[reach])
        assert np.all(np.isinf(cost[~reach]))
        assert vp.backtrack(route, cost, pred).time_s == vp.backtrack(route, full, _).time_s
        # -inf where the destination cannot be reached: still a lower bound, nothing dropped
        # there, so the windows take those rows too.
        low = np.where(reach, go, -np.inf)
        for limit in (np.inf, float(full[:, -1, route.dest_row].min()) * (1 + 1e-9)):
            cost, pred = vp.sweep(route, hook, prefetch=True, bound=SweepBound(low, limit))
            assert vp.backtrack(route, cost, pred).time_s == vp.backtrack(route, full, _).time_s
    with pytest.raises(ParameterError, match="limit nan, expected costs or inf"):
        vp.sweep(route, hook, prefetch=True, bound=SweepBound(go, float('nan')))
    go[0, 1, 2] = np.nan
    with pytest.raises(ParameterError, match="cost to go nan, expected costs or inf"):
        vp.sweep(route, hook, bound=SweepBound(go, np.inf))


def test_bounds_and_costs_to_go_refuse_what_they_cannot_use(rng):
    planner = planner_for()
    route = planner.route(A, B)
    rule = random_rule(rng, planner, (300, 310, 320))
    vp = VerticalPlanner(planner, rule)
    bounds = random_bounds(rng, 3)
    hook = FrozenLinkTimes(planner, route, bounds)
    with pytest.raises(ParameterError, match=r'a bound of shape \(3, 2, 2\), expected the '
                       r"sweep's \(3, \d+, \d+\) or one level of it"):
        vp.sweep(route, hook, bound=SweepBound(np.zeros((3, 2, 2)), 1e9))
    timed = LinkTimesInTime(planner, route, [WindSeries(np.array([0.0]), (b,)) for b in bounds])
    with pytest.raises(ParameterError, match='frozen winds'):
        vp.costs_to_go(route, timed)


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('westbound', [False, True])
def test_one_level_is_the_2d_planner_to_the_bit(rng, model, westbound):
    planner = planner_for(model, span=2)
    route = planner.route(*((B, A) if westbound else (A, B)))
    vp = VerticalPlanner(planner, LevelRule((340,), 2, 2, change_penalty_s=100.0))
    for fast in (True, False):
        e, n = 10 + 6 * rng.standard_normal((2, LAT.size, LON.size))
        bound = WindBound(n - 3, n + 3, e - 2, e + 2, fast)
        two, = planner.solve(route, [bound])
        three, = vp.solve(route, [[bound]])
        assert three.time_s == two.time_s
        assert np.array_equal(three.path.rows, two.rows)
        assert np.array_equal(three.path.node_time_s, two.node_time_s)
        assert three.path.distance_m == two.distance_m
        assert np.array_equal(three.levels, np.zeros(two.rows.size))
    step_s = np.array([-1800.0, 1800.0, 5400.0])
    series = WindSeries(step_s, tuple(random_bounds(rng, 3, scale=4.0)))
    two, = solve_in_time(planner, route, [series])
    (three,), _ = vp.solve_in_time(route, [[series]])
    assert three.time_s == two.time_s and np.array_equal(three.path.rows, two.rows)
    assert np.array_equal(three.path.node_time_s, two.node_time_s)


def test_free_level_is_never_worse_than_any_fixed_level(rng):
    planner = planner_for()
    route = planner.route(A, B)
    for _ in range(3):
        rule = random_rule(rng, planner, (310, 330, 350, 370), penalty=float(rng.uniform(0, 30)))
        bounds = random_bounds(rng, 4, scale=10.0)
        vp = VerticalPlanner(planner, rule)
        free, = vp.solve(route, [bounds])
        for lev in range(4):
            fixed, = vp.fixed_level(lev).solve(route, [bounds])
            two, = planner.solve(route, [bounds[lev]])
            assert fixed.time_s == two.time_s  # the fixed level is the 2-D plan there
            assert np.all(fixed.levels == lev) and fixed.n_changes == 0
            assert free.time_s <= fixed.time_s


def test_equal_to_the_fixed_plan_when_one_level_is_best_everywhere(rng):
    planner = planner_for()
    route = planner.route(A, B)
    bounds = random_bounds(rng, 4)
    # Level 2 gets 25 m/s more east wind everywhere: every eastbound link is faster there.
    e, n = bounds[2].east_lo_mps + 25.0, bounds[2].north_lo_mps
    bounds[2] = WindBound.exact(e, n)
    vp = VerticalPlanner(planner, LevelRule((310, 330, 350, 370), 2, 2))
    free, = vp.solve(route, [bounds])
    fixed, = vp.fixed_level(2).solve(route, [bounds])
    assert free.time_s == fixed.time_s
    assert np.all(free.levels == 2)


def test_every_wind_inside_the_intervals_flies_inside_the_3d_bracket(rng):
    planner = planner_for('triangle', span=2)
    route = planner.route(A, B)
    rule = random_rule(rng, planner, (310, 330, 350, 370))
    vp = VerticalPlanner(planner, rule)
    e, n = 10 + 6 * rng.standard_normal((2, 4, LAT.size, LON.size))
    half_e, half_n = rng.uniform(0, 4, (2, 4, LAT.size, LON.size))
    lower, upper = vp.solve(route, [
        [WindBound(n[lv] - half_n[lv], n[lv] + half_n[lv], e[lv] - half_e[lv],
                   e[lv] + half_e[lv], fast) for lv in range(4)] for fast in (True, False)])
    inside = [[WindBound.exact(e[lv] + half_e[lv] * x[0, lv], n[lv] + half_n[lv] * x[1, lv])
               for lv in range(4)]
              for x in [rng.uniform(-1, 1, (2, 4, LAT.size, LON.size)) for _ in range(4)]
              + [np.sign(rng.standard_normal((2, 4, LAT.size, LON.size))) for _ in range(2)]]
    for path in vp.solve(route, inside):
        assert lower.time_s <= path.time_s <= upper.time_s


def test_a_level_change_is_flown_at_the_new_level_plus_the_penalty():
    """Hand-worked: calm air at level 0, a 50 m/s tailwind at level 1; starting at 0 and
    ending at 1, the change is best made on the first link (then both fly the fast level)."""
    planner = Planner(LAT, LON, PlannerConfig(**SMALL))
    route = planner.route((42.0, -10.0), (42.0, -9.0))  # two links due east
    calm = np.zeros((LAT.size, LON.size))
    rule = LevelRule((330, 350), 1, 1, change_penalty_s=5.0, start_level=0, end_level=1)
    path, = VerticalPlanner(planner, rule).solve(
        route, [[WindBound.exact(calm, calm), WindBound.exact(calm + 50.0, calm)]])
    g, j = planner.geometry, route.origin_row
    f = g.family[(1, 0)]
    d, sin_b = float(g.dist_m[f, j]), float(g.sin_b[f, j])
    t_fast = d / (100.0 + 50.0 * sin_b)
    assert path.n_changes == 1 and path.penalty_s == 5.0
    assert path.time_s == pytest.approx(5.0 + 2 * t_fast, rel=1e-6)
    assert path.levels.tolist() == [0, 1, 1]


def test_one_step_in_time_is_the_frozen_plan_to_the_bit(rng):
    """The departures kernel (in time) and the fused runs (frozen) give the same sweep."""
    planner = planner_for(span=2)
    route = planner.route(A, B)
    rule = random_rule(rng, planner, (300, 310, 320, 330))
    bounds = random_bounds(rng, 4)
    vp = VerticalPlanner(planner, rule)
    frozen = vp.sweep(route, FrozenLinkTimes(planner, route, bounds))
    timed = vp.sweep(route, LinkTimesInTime(planner, route, [
        WindSeries(np.array([0.0]), (b,)) for b in bounds]))
    for a, b in zip(frozen, timed, strict=True):
        assert np.array_equal(a, b)
    assert vp.reach >= 1 and vp.runs.shape[0] > vp.run_ptr.size - 1  # several reaches


@pytest.mark.parametrize('westbound', [False, True])
def test_the_semicircular_rule_and_the_ceiling_hold_on_every_node(rng, westbound):
    planner = planner_for()
    route = planner.route(*((B, A) if westbound else (A, B)))
    levels = (290, 300, 310, 320, 330, 340, 350)
    rule = LevelRule(levels, 3, 3, 'semicircular', ceiling_m=flight_level_altitude_m(335))
    bounds = random_bounds(rng, len(levels))
    # The forbidden levels get the best winds, so a planner that ignored the rule takes them.
    for lev, fl in enumerate(levels):
        if (fl in EAST_FL) != (not westbound) or fl > 335:
            sign = -1.0 if westbound else 1.0
            bounds[lev] = WindBound.exact(bounds[lev].east_lo_mps + sign * 40.0,
                                          bounds[lev].north_lo_mps)
    path, = VerticalPlanner(planner, rule).solve(route, [bounds])
    allowed = WEST_FL if westbound else EAST_FL
    assert all(fl in allowed and fl <= 330 for fl in path.flight_levels.tolist())
    assert [semicircular(fl, not westbound) for fl in (290, 300, 410, 430, 450)] == \
        [not westbound, westbound, not westbound, westbound, not westbound]


def test_climb_steps_from_climb_and_descent_rates():
    planner = planner_for()
    levels = (310, 330, 350, 370)  # 2000 ft = 609.6 m apart
    g = planner.geometry
    f, j = g.family[(1, 0)], 8
    link_s = float(g.dist_m[f, j]) / 100.0
    climb = 1.5 * 609.6 / link_s  # 1.5 levels' climb over that link, 0.6 levels' descent
    up, down = climb_steps(planner, levels, climb, 0.6 * 609.6 / link_s)
    assert up[:, f, j].tolist() == [1, 1, 1, 0]
    assert down[:, f, j].tolist() == [0, 0, 0, 0]
    up, down = climb_steps(planner, levels, 10 * climb, 10 * climb)
    assert up[:, f, j].tolist() == [3, 2, 1, 0] and down[:, f, j].tolist() == [0, 1, 2, 3]
    assert up[:, ~g.valid].max() == 0


def test_climb_steps_between_the_levels_own_altitudes():
    # A forecast's levels labelled FL300, FL340, FL390 at 300, 250, 200 hPa: 9164.2,
    # 10 363.0, 11 783.8 m (ISA), 1198.8 m and 1420.8 m apart, not the labels' 1219.2 and
    # 1524.0 m. A climb of 1210 m over the link reaches the second level from its own
    # altitude (1198.8 <= 1210), not from the label's (1219.2 > 1210); from there 1420.8 m
    # is out of reach.
    planner = planner_for()
    g = planner.geometry
    f, j = g.family[(1, 0)], 8
    link_s = float(g.dist_m[f, j]) / 100.0
    own = (9164.2, 10363.0, 11783.8)
    up, down = climb_steps(planner, (300, 340, 390), 1210.0 / link_s, 1210.0 / link_s,
                           altitudes_m=own)
    assert up[:, f, j].tolist() == [1, 0, 0] and down[:, f, j].tolist() == [0, 1, 0]
    up, _ = climb_steps(planner, (300, 340, 390), 1210.0 / link_s, 1210.0 / link_s)
    assert up[:, f, j].tolist() == [0, 0, 0]
    with pytest.raises(ParameterError, match=r'altitudes_m of shape \(2,\), expected 3'):
        climb_steps(planner, (300, 340, 390), 1.0, 1.0, altitudes_m=own[:2])


def test_levels_in_reach_are_the_nearest_in_a_row_and_a_gap_is_one_line(rng):
    """The sweep's reach of each link (VerticalPlanner.from_below / from_above): how many
    levels just below (above) a level in a row may climb (descend) to it, counted here
    directly; steps where a farther level may change to a level and a nearer one may not
    are refused in one line that names both."""
    planner = planner_for()
    shape = planner.geometry.dist_m.shape
    levels = (290, 310, 330, 350, 370)
    # Random reaches per link, one more at odd levels: no gaps (a level in reach of
    # R + 1 has its nearer ones within R).
    odd = (np.arange(5) % 2)[:, None, None]
    up = np.minimum(np.arange(5)[::-1, None, None], rng.integers(0, 3, shape) + odd)
    down = np.minimum(np.arange(5)[:, None, None], rng.integers(0, 3, shape) + odd)
    vp = VerticalPlanner(planner, LevelRule(levels, max_up_steps=up, max_down_steps=down))
    for lev in range(5):
        below = np.zeros(shape, int)
        run = np.ones(shape, bool)
        for u in range(1, lev + 1):
            run &= up[lev - u] >= u
            below += run
        above = np.zeros(shape, int)
        run = np.ones(shape, bool)
        for u in range(1, 5 - lev):
            run &= down[lev + u] >= u
            above += run
        assert np.array_equal(vp.from_below[lev], below)
        assert np.array_equal(vp.from_above[lev], above)
    gap = np.zeros((5,) + shape, int)
    gap[0, 3, 7] = 2  # level 0 may climb 2 levels (to 2) over one link, level 1 may not
    with pytest.raises(ParameterError, match=r'^level 0 may climb to level 2 over a link but '
                       r'a level between them may not'):
        VerticalPlanner(planner, LevelRule(levels, max_up_steps=gap))


def in_time(ivs, step_s):
    return type(ivs[0]).concat([iv.replace(valid_times=(T0 + timedelta(seconds=float(t)),))
                                for iv, t in zip(ivs, step_s, strict=True)])


def test_plan_levels_frozen_and_in_time(rng):
    levels = (310, 330, 350)
    ens = [WindEnsemble.one_step(LAT, LON, 10 + 5 * rng.standard_normal((4, 5, 6)),
                                 5 * rng.standard_normal((4, 5, 6))) for _ in range(6)]
    frozen = [quantify(e, 'hull') for e in ens[:3]]
    rule = LevelRule(levels, 1, 1, change_penalty_s=2.0)
    config = PlannerConfig(**SMALL)
    result = plan_levels(frozen, rule, A, B, config)
    assert result.lower.time_s <= result.upper.time_s
    assert result.settings['time_model'] == 'frozen'
    planner = Planner(LAT, LON, config)
    vp = VerticalPlanner(planner, rule)
    route = planner.route(A, B)
    lower, = vp.solve(route, [[WindBound.of_intervals(iv, True) for iv in frozen]])
    assert result.lower.time_s == lower.time_s
    timed = [in_time([frozen[k], quantify(ens[3 + k], 'hull')], [0.0, 3600.0])
             for k in range(3)]
    result = plan_levels(timed, rule, A, B, config, departure=T0)
    assert result.settings['time_model'] == 'in_time'
    assert result.lower.time_s <= result.upper.time_s
    assert np.all(np.diff(result.lower.path.node_time_s) > 0)


def one_line(exc_info):
    assert '\n' not in str(exc_info.value)


@pytest.mark.parametrize('make, match', [
    (lambda p: LevelRule(()), r'flight_levels=\(\), expected at least one level'),
    (lambda p: LevelRule((330, 310)), 'expected increasing levels'),
    (lambda p: LevelRule(range(1, 990)), 'flight_levels of 989 levels, expected 1 to 100'),
    (lambda p: LevelRule((310,), -1), r'max_up_steps=-1, expected whole steps >= 0'),
    (lambda p: LevelRule((310,), 1, np.full((1, 3), -2)), 'max_down_steps=an array of min -2'),
    (lambda p: LevelRule((310,), 1.5), 'max_up_steps=1.5'),
    (lambda p: LevelRule((310,), allowed='odd'), "allowed='odd', expected one of any"),
    (lambda p: LevelRule((310,), ceiling_m=-1.0), 'ceiling_m=-1.0, expected a height > 0'),
    (lambda p: LevelRule((310,), ceiling_m='x'), "ceiling_m='x', expected a height > 0"),
    (lambda p: LevelRule((310,), change_penalty_s=-1.0), 'change_penalty_s=-1.0'),
    (lambda p: LevelRule((310,), change_penalty_s=None), 'change_penalty_s=None, expected a'),
    (lambda p: LevelRule((310,), [[1], [1, 2]]), 'max_up_steps is ragged'),
    (lambda p: LevelRule((310,), start_level=3), 'start_level=3, expected a level index'),
    (lambda p: VerticalPlanner(p, LevelRule((310, 330), np.ones((2, 5), int))),
     r'max_up_steps of shape \(2, 5\)'),
    (lambda p: VerticalPlanner(p, LevelRule((310, 330, 350), np.array([2, 0, 0])[:, None, None],
                                            0)),
     'level 0 may climb to level 2 over a link but a level between them may not'),
], ids=['no-levels', 'unordered', 'too-many', 'negative-up', 'negative-down-array', 'fractional',
        'unknown-rule', 'ceiling', 'ceiling-text', 'penalty', 'penalty-none', 'ragged-steps',
        'start-level', 'steps-shape', 'not-nearest'])
def test_bad_rules_are_refused_in_one_line(make, match):
    with pytest.raises(ParameterError, match=match) as exc:
        make(planner_for())
    one_line(exc)


def test_bad_winds_are_refused_in_one_line(rng):
    planner = planner_for()
    route = planner.route(A, B)
    vp = VerticalPlanner(planner, LevelRule((310, 330)))
    with pytest.raises(ParameterError, match='1 bounds for 2 levels') as exc:
        vp.solve(route, [random_bounds(rng, 1)])
    one_line(exc)
    other = np.zeros((4, 6))
    with pytest.raises(ParameterError, match=r'level 1 \(FL330\) winds of shape \(4, 6\)'):
        vp.solve(route, [[random_bounds(rng, 1)[0], WindBound.exact(other, other)]])
    ens = [WindEnsemble.one_step(lat, LON, np.ones((2, lat.size, 6)), np.ones((2, lat.size, 6)))
           for lat in (LAT, LAT[:4])]
    with pytest.raises(ParameterError, match='level 1 winds on a 4 x 6 grid, level 0 on 5 x '
                                             '6') as exc:
        plan_levels([quantify(e, 'hull') for e in ens], LevelRule((310, 330)), A, B,
                    PlannerConfig(**SMALL))
    one_line(exc)
    with pytest.raises(ParameterError, match='no level of .310, 330. may be flown westbound'):
        VerticalPlanner(planner, LevelRule((310, 330), allowed='semicircular')).solve(
            planner.route(B, A), [random_bounds(rng, 2)])
