"""Flights in 3-D (interval_planner.flight, fuel_costs, the per-level TAS): the fuel and cost
sweeps against an independent 3-D Dijkstra, free against fixed levels, the mass iteration
against an exact integration of OpenAP, every member inside the bracket, and bad input."""

import dataclasses
import heapq
import json
import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, WindBound, _kernels, flight
from interval_planner.aircraft import (
    AircraftError,
    aircraft,
    burn_along,
    fuel_table,
    openap_fuel_flow_kgps,
    tas_from_mach,
)
from interval_planner.errors import ParameterError
from interval_planner.flight import FlightSpec, plan_flight
from interval_planner.flight_members import plan_members_3d
from interval_planner.fuel_costs import FrozenLinkFuel, costates, link_masses_kg
from interval_planner.level_winds import flight_level_pressure_pa
from interval_planner.levels import LevelRule, climb_steps, flight_level_altitude_m
from interval_planner.outputs.isa import pressure_altitude_m
from interval_planner.planner import GROUND_SPEED_MODELS
from interval_planner.timed import WindSeries
from interval_planner.vertical import FrozenLinkTimes, VerticalPlanner
from wind_ingest import WindEnsemble

LAT, LON = np.arange(40.0, 45.0), np.arange(-10.0, -4.0)
SMALL = dict(tas_mps=240.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
A, B = (41.0, -10.0), (43.0, -5.0)
#: Forecast pressure levels [Pa] around the cruise levels (FL300..FL390 lie inside).
PRESSURES = (30000.0, 25000.0, 20000.0)
T0 = datetime(2016, 1, 9, tzinfo=UTC)


@pytest.fixture(scope='module')
def table():
    return fuel_table('A359')


def planner_for(model='paper', span=1):
    return Planner(LAT, LON, PlannerConfig(**{**SMALL, 'ground_speed': model,
                                              'stencil_span': span, 'stencil_slope': 2}))


def random_bounds(rng, n_levels, scale=8.0, mean=10.0):
    shape = (n_levels, LAT.size, LON.size)
    east = mean + scale * rng.standard_normal(shape)
    north = scale * rng.standard_normal(shape)
    return [WindBound.exact(e, n) for e, n in zip(east, north, strict=True)]


def ensembles(rng, n_members=5, spread=4.0, temperature=False):
    """A forecast of three pressure levels, the jet strongest at 250 hPa."""
    out = []
    for p, jet in zip(PRESSURES, (15.0, 30.0, 20.0), strict=True):
        base = jet + 6.0 * rng.standard_normal((1, LAT.size, LON.size))
        east = base + spread * rng.standard_normal((n_members, LAT.size, LON.size))
        north = 4.0 * rng.standard_normal((1, LAT.size, LON.size)) \
            + spread * rng.standard_normal((n_members, LAT.size, LON.size))
        e = WindEnsemble.one_step(LAT, LON, east, north).replace(level_pa=p)
        if temperature:
            t = 220.0 + 3.0 * rng.standard_normal((1, n_members, LAT.size, LON.size))
            e = e.replace(temperature_k=t)
        out.append(e)
    return out


def one_line(exc_info):
    assert '\n' not in str(exc_info.value)


# ------------------------------------------------------------------ the sweep, exactly

def dijkstra_costs(planner, route, rule, winds, tas, link_rate):
    """An independent solver: Dijkstra with a heap on (column, row, level), link by link;
    a link's cost is float32(t * link_rate(level, dest column, family)), t the float32
    ``_kernels.family_times`` of that one link at its level's TAS; a change of level adds
    the rule's penalty. Returns ``{(column, row, level): cost}``."""
    g = planner.geometry
    n_rows, n_cols, n_lev = planner.grid.lat.size, route.cols.size, len(rule.flight_levels)
    up = np.broadcast_to(rule.max_up_steps, (n_lev,) + g.dist_m.shape)
    down = np.broadcast_to(rule.max_down_steps, (n_lev,) + g.dist_m.shape)
    usable = rule.usable(route.eastbound)
    model = GROUND_SPEED_MODELS[planner.config.ground_speed]
    out = np.empty(n_rows, np.float32)

    def link_cost(lev, f, k, i, j):
        w_o = np.zeros((4, n_rows), np.float32)
        w_d = np.zeros((4, n_rows), np.float32)
        w_o[:, i], w_d[:, j] = winds[lev, k, :, i], winds[lev, k + int(g.span[f]), :, j]
        out[:] = np.inf
        _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], int(g.offset[f]), w_o,
                              w_d, float(tas[lev]), model, True, out)
        return float(np.float32(np.float64(out[j]) * link_rate(lev, k + int(g.span[f]), f)))

    best, heap, done = {}, [], set()
    for lev in range(n_lev):
        if usable[lev]:
            best[(0, route.origin_row, lev)] = 0.0
            heap.append((0.0, 0, route.origin_row, lev))
    while heap:
        c, k, i, src = heapq.heappop(heap)
        if (k, i, src) in done:
            continue
        done.add((k, i, src))
        for f in range(g.span.size):
            s, j = int(g.span[f]), i + int(g.offset[f])
            if k + s >= n_cols or not 0 <= j < n_rows:
                continue
            for lev in range(n_lev):
                if not usable[lev] or not -down[src, f, j] <= lev - src <= up[src, f, j]:
                    continue
                leave = c if lev == src else c + rule.change_penalty_s
                cost = leave + link_cost(lev, f, k, i, j)
                if cost < best.get((k + s, j, lev), np.inf):
                    best[(k + s, j, lev)] = cost
                    heapq.heappush(heap, (cost, k + s, j, lev))
    return best


def fuel_case(rng, westbound=False, span=2, model='paper'):
    """A fuel hook's pieces on the small grid: planner, route, rule (four levels, random
    climb limits and penalty), level altitudes and TAS (Mach 0.85, ISA), frozen link times
    on random winds."""
    planner = planner_for(model, span)
    route = planner.route(*((B, A) if westbound else (A, B)))
    levels = (310, 330, 350, 370)
    up, down = climb_steps(planner, levels, *rng.uniform(0.5, 8.0, 2), 260.0)
    rule = LevelRule(levels, up, down, change_penalty_s=float(rng.uniform(0.0, 30.0)))
    alt = np.array([flight_level_altitude_m(fl) for fl in levels])
    tas = np.array([tas_from_mach(0.85, None, flight_level_pressure_pa(fl)) for fl in levels])
    times = FrozenLinkTimes(planner, route, random_bounds(rng, len(levels)), tas_mps=tas)
    return planner, route, rule, alt, tas, times


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('span', [1, 2])
@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('ci', [0.0, 40.0], ids=['fuel', 'cost'])
def test_fuel_and_cost_sweeps_equal_a_3d_dijkstra(rng, table, model, span, westbound, ci):
    planner, route, rule, alt, tas, times = fuel_case(rng, westbound, span, model)
    n_cols = route.cols.size
    interval_mass = 230_000.0 - np.cumsum(rng.uniform(200.0, 900.0, n_cols - 1))
    weight = rng.uniform(0.9, 1.0, n_cols - 1)  # costates (fuel_costs.costates) of a path
    hook = FrozenLinkFuel(times, table, alt, interval_mass, ci, weight)
    vp = VerticalPlanner(planner, rule)
    cost, pred = vp.sweep(route, hook)
    g = planner.geometry

    def rate(lev, k, f):  # typed in from the definition: mean mass of the spanned intervals
        s = int(g.span[f])
        m, w = float(np.mean(interval_mass[k - s:k])), float(np.mean(weight[k - s:k]))
        return float(table.fuel_flow_kgps(m, tas[lev], alt[lev])) * w + ci / 60.0

    best = dijkstra_costs(planner, route, rule, times.winds, tas, rate)
    expected = np.full_like(cost, np.inf)
    for (k, j, lev), c in best.items():
        expected[lev, k, j] = c
    np.testing.assert_allclose(cost, expected, rtol=1e-12, atol=0)
    came_from = vp.came_from(route, cost, pred)
    assert np.any((came_from >= 0) & (came_from != np.arange(4)[:, None, None]))  # changes


@pytest.mark.parametrize('westbound', [False, True])
def test_merged_costs_to_go_are_the_free_level_graphs_and_bound_the_3d_ones(rng, table,
                                                                          westbound):
    """merged_costs_to_go on the costs a sweep merges (``merged``): at the origin the optimum
    of the 3-D sweep with every level change allowed and free (a second kernel, forwards);
    at every node the sweep reached at most the 3-D costs to go of the rule's graph
    (costs_to_go) at any level; the merging leaves the sweep's own costs as they are,
    prefetched or not."""
    planner, route, rule, alt, tas, times = fuel_case(rng, westbound)
    n_cols, n_lev = route.cols.size, len(rule.flight_levels)
    mass = 230_000.0 - np.cumsum(rng.uniform(200.0, 900.0, n_cols - 1))
    vp = VerticalPlanner(planner, rule)
    plain = FrozenLinkFuel(times, table, alt, mass)
    merged = np.full((n_cols, planner.geometry.span.size, planner.grid.lat.size), np.inf,
                     np.float32)
    cost, _ = vp.sweep(route, plain, merged=merged)
    np.testing.assert_array_equal(cost, vp.sweep(route, plain)[0])
    again = np.full_like(merged, np.inf)
    vp.sweep(route, plain, True, merged=again)
    np.testing.assert_array_equal(again, merged)  # prefetched: the same costs
    go = vp.merged_costs_to_go(route, merged)
    free = VerticalPlanner(planner, LevelRule(rule.flight_levels, n_lev - 1, n_lev - 1))
    best = free.sweep(route, FrozenLinkFuel(times, table, alt, mass))[0][:, -1, route.dest_row]
    assert go[0, route.origin_row] == pytest.approx(float(best.min()), rel=1e-12)
    exact = vp.costs_to_go(route, plain)
    reached = np.isfinite(exact) & np.isfinite(cost)  # (it merges the links it relaxes)
    assert reached.sum() > n_lev * n_cols
    assert np.all(np.broadcast_to(go, exact.shape)[reached] <= exact[reached] * (1 + 1e-12))
    with pytest.raises(ParameterError, match='merged link costs of shape'):
        vp.merged_costs_to_go(route, merged[1:])
    with pytest.raises(ParameterError, match=r'merged link costs of shape .*, expected'):
        vp.sweep(route, plain, merged=merged[1:])


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('westbound', [False, True])
def test_the_merged_reference_bounds_the_3d_sweep_from_both_ends(rng, table, westbound, model):
    """merged_reference, the first pass's bound without a 3-D sweep: its merged costs are
    under the sweep's own link costs' least over the usable levels (the sweep's ``merged``)
    by 1e-6 at most, never above; its one-level sweeps forwards and backwards bound the
    3-D costs from the origin and to go at every level, and agree with each other at the
    ends; its path, at one level, costs on the hook what the 3-D sweep's arithmetic gives
    it and no less than the 3-D optimum; a rule with a start level gets none."""
    from interval_planner._kernels_3d import MERGED_UNDER
    from interval_planner.fuel_costs import merged_reference

    planner, route, rule, alt, tas, times = fuel_case(rng, westbound, model=model)
    n_cols = route.cols.size
    mass = 230_000.0 - np.cumsum(rng.uniform(200.0, 900.0, n_cols - 1))
    vp = VerticalPlanner(planner, rule)
    hook = FrozenLinkFuel(times, table, alt, mass, 20.0, rng.uniform(0.85, 1.0, n_cols - 1))
    ref = merged_reference(vp, route, hook)
    assert ref is not None and ref.merged is not None and ref.cost.shape[0] == 1
    swept = np.full_like(ref.merged, np.inf)
    cost, _ = vp.sweep(route, hook, merged=swept)
    reached = np.isfinite(swept)
    got, least = ref.merged[reached].astype(np.float64), swept[reached].astype(np.float64)
    assert np.all(got <= least) and np.all(got >= least * (1 - 1.3 * MERGED_UNDER))
    assert np.any(got < least)  # (the margin is taken)
    # The sweeps forwards and backwards (two kernels) agree on the merged optimum.
    assert ref.go[0, route.origin_row] == pytest.approx(ref.cost[0, -1, route.dest_row],
                                                        rel=1e-12)
    to_go = vp.costs_to_go(route, hook)
    ok = np.isfinite(cost)
    assert np.all(np.broadcast_to(ref.cost, cost.shape)[ok] <= cost[ok] * (1 + 1e-12))
    ok = np.isfinite(to_go)
    assert np.all(np.broadcast_to(ref.go, to_go.shape)[ok] <= to_go[ok] * (1 + 1e-12))
    assert np.unique(ref.path.levels).size == 1 and ref.path.n_changes == 0
    limit = hook.path_cost(ref.path, times.along(ref.path), rule.change_penalty_s)
    assert limit == vp.path_bound(route, hook, ref.path) == ref.path.time_s  # (takeable)
    assert limit >= float(cost[:, -1, route.dest_row].min())
    fixed = VerticalPlanner(planner, dataclasses.replace(rule, start_level=1))
    assert merged_reference(fixed, route, hook) is None


@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('ci', [0.0, 40.0], ids=['fuel', 'cost'])
@pytest.mark.parametrize('heavier', [False, True], ids=['lighter', 'heavier'])
def test_a_bounded_mass_pass_is_the_whole_pass(rng, table, westbound, ci, heavier):
    """mass_pass_bound from a whole first pass (one profile and costates) bounds a second
    (a lighter profile and other costates; or every rate 1.5 times the first's, from the
    lowest level to the highest with penalties of 20 to 300 s, so that the paths change
    level and the first pass's costs hold penalties that the ratio must not scale): the
    second pass's
    path, levels and costs along it are the whole sweep's, from fewer nodes; its costs to
    go are at most the second pass's own (costs_to_go) wherever they are finite; path_cost
    is a path's cost as the sweep adds it, to the bit; and plan_fuel bounded plans as
    plan_fuel unbounded."""
    from interval_planner.fuel_costs import ReferencePass, mass_pass_bound, plan_fuel

    planner, route, rule, alt, tas, times = fuel_case(rng, westbound)
    if heavier:
        rule = dataclasses.replace(rule, change_penalty_s=float(rng.uniform(20.0, 300.0)),
                                   start_level=0, end_level=3)
    n_cols = route.cols.size
    vp = VerticalPlanner(planner, rule)
    first_mass = 230_000.0 - np.cumsum(rng.uniform(200.0, 900.0, n_cols - 1))
    first_weight = rng.uniform(0.85, 1.0, n_cols - 1)
    first = FrozenLinkFuel(times, table, alt, first_mass, ci, first_weight)
    merged = np.full((n_cols, planner.geometry.span.size, planner.grid.lat.size), np.inf,
                     np.float32)
    first_cost, first_pred = vp.sweep(route, first, merged=merged)
    first_go = vp.merged_costs_to_go(route, merged)
    lp = vp.backtrack(route, first_cost, first_pred)
    t = times.along(lp)
    assert first.path_cost(lp, t, rule.change_penalty_s) == lp.path.time_s
    if heavier:  # every rate 1.5 times the first's: penalties scaled would be too much
        second = FrozenLinkFuel(times, table, alt, first_mass, 1.5 * ci, 1.5 * first_weight)
    else:
        second = FrozenLinkFuel(times, table, alt, first_mass - rng.uniform(0.0, 3000.0), ci,
                                rng.uniform(0.85, 1.0, n_cols - 1))
    full, full_pred = vp.sweep(route, second)
    want = vp.backtrack(route, full, full_pred)
    assert want.time_s <= second.path_cost(lp, t, rule.change_penalty_s)  # plan_fuel's limit
    # The tightest valid limit, the optimum itself: every node of the optimal path must pass.
    bound = mass_pass_bound(vp, route, second, ReferencePass(first, first_cost, first_go, lp),
                            want.time_s)
    assert bound is not None
    for prefetch in (False, True):
        cost, pred = vp.sweep(route, second, prefetch, bound)
        got = vp.backtrack(route, cost, pred)
        assert np.array_equal(got.path.rows, want.path.rows)
        assert np.array_equal(got.levels, want.levels) and got.path.time_s == want.path.time_s
        kept = np.isfinite(cost)
        # A node off the optimum may be reached through one dropped before the sweep (the
        # bound's a-priori part), so dearer; the optimal path's nodes keep their costs.
        assert np.all(cost[kept] >= full[kept])
        on_path = (got.levels, got.steps, got.path.rows)
        assert np.array_equal(cost[on_path], full[on_path])
        assert kept.sum() < np.isfinite(full).sum()
    exact = vp.costs_to_go(route, second)
    finite = np.isfinite(bound.go_cost) & np.isfinite(exact)
    assert np.all(bound.go_cost[finite] <= exact[finite])
    # The whole iteration: the same plan with and without the bounds.
    args = (vp, route, times, table, alt, 232_000.0, ci, rule.change_penalty_s)
    a, b = plan_fuel(*args), plan_fuel(*args, bounded=False)
    assert a.passes == b.passes >= 2
    assert np.array_equal(a.level_path.path.rows, b.level_path.path.rows)
    assert np.array_equal(a.level_path.levels, b.level_path.levels)
    assert a.level_path.path.time_s == b.level_path.path.time_s


def test_a_pass_whose_thrust_limit_lifts_is_not_bounded(table, rng):
    """A link the first pass's thrust limit made unusable (inf) that the second pass may
    fly: no bound (the first pass's optimum says nothing of it)."""
    from interval_planner.fuel_costs import ReferencePass, mass_pass_bound

    planner, route, rule, alt, tas, times = fuel_case(rng)
    n_cols = route.cols.size
    vp = VerticalPlanner(planner, rule)
    heavy, light = np.full(n_cols - 1, 250_000.0), np.full(n_cols - 1, 200_000.0)
    limit = np.array([260_000.0, 260_000.0, 260_000.0, 220_000.0])  # the top level
    first = FrozenLinkFuel(times, table, alt, heavy, level_max_mass_kg=limit)
    merged = np.full((n_cols, planner.geometry.span.size, planner.grid.lat.size), np.inf,
                     np.float32)
    cost, pred = vp.sweep(route, first, merged=merged)
    go = vp.merged_costs_to_go(route, merged)
    second = FrozenLinkFuel(times, table, alt, light, level_max_mass_kg=limit)
    lp = vp.backtrack(route, cost, pred)
    assert mass_pass_bound(vp, route, second, ReferencePass(first, cost, go, lp), 1e9) is None
    assert mass_pass_bound(vp, route, first, ReferencePass(second, cost, go, lp),
                           1e9) is not None


def test_link_masses_are_the_spanned_intervals_mean():
    planner = planner_for(span=2)
    m = np.array([10.0, 8.0, 6.0, 4.0, 2.0])
    got = link_masses_kg(planner, m)
    g = planner.geometry
    for f in range(g.span.size):
        s = int(g.span[f])
        for k in range(s, 6):
            assert got[k, f] == pytest.approx(np.mean(m[k - s:k]), rel=1e-15)


def test_per_level_tas_is_the_2d_plan_at_that_tas_to_the_bit(rng):
    planner = planner_for()
    route = planner.route(A, B)
    bounds = random_bounds(rng, 2)
    tas = (210.0, 255.0)
    vp = VerticalPlanner(planner, LevelRule((330, 350), 1, 1))
    for lev in range(2):
        fixed, = vp.fixed_level(lev).solve(route, [bounds], tas_mps=tas)
        other = Planner(LAT, LON, PlannerConfig(**{**SMALL, 'tas_mps': tas[lev]}))
        two, = other.solve(route, [bounds[lev]])
        assert fixed.time_s == two.time_s
        assert np.array_equal(fixed.path.rows, two.rows)
    with pytest.raises(ParameterError, match='expected 2 finite speeds') as exc:
        vp.solve(route, [bounds], tas_mps=(210.0,))
    one_line(exc)


def test_free_level_is_never_worse_than_any_fixed_level_for_fuel_and_cost(rng, table):
    planner = planner_for(span=2)
    route = planner.route(A, B)
    levels = (310, 330, 350, 370)
    alt = np.array([flight_level_altitude_m(fl) for fl in levels])
    tas = np.array([tas_from_mach(0.84, None, flight_level_pressure_pa(fl)) for fl in levels])
    for ci in (0.0, 60.0):
        up, down = climb_steps(planner, levels, 6.0, 7.0, 260.0)
        vp = VerticalPlanner(planner, LevelRule(levels, up, down, change_penalty_s=5.0))
        bounds = random_bounds(rng, 4, scale=12.0)
        mass = np.linspace(236_000.0, 232_000.0, route.cols.size - 1)
        times = FrozenLinkTimes(planner, route, bounds, tas_mps=tas)
        free = vp.backtrack(route, *vp.sweep(route, FrozenLinkFuel(times, table, alt, mass, ci)))
        for lev in range(4):
            fixed_vp = vp.fixed_level(lev)
            fixed = fixed_vp.backtrack(route, *fixed_vp.sweep(
                route, FrozenLinkFuel(times, table, alt, mass, ci)))
            assert np.all(fixed.levels == lev)
            assert free.time_s <= fixed.time_s


def test_plan_flight_free_level_against_fixed_levels(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    config = PlannerConfig(**SMALL)
    for objective in ('fuel', 'cost'):
        spec = dict(aircraft='A359', objective=objective, cost_index_kg_per_min=30.0)
        free = plan_flight(ivs, FlightSpec(**spec, fl_min=310, fl_max=370), A, B, config)
        for fl in (310, 330, 350, 370):
            fixed = plan_flight(ivs, FlightSpec(**spec, fl_min=fl, fl_max=fl), A, B, config)
            assert np.all(fixed.lower.flight_levels == fl)
            for side in ('lower', 'upper'):
                f, x = getattr(free, side), getattr(fixed, side)
                # Each plan iterates its own mass profile to 0.1 %: the reported fuel of
                # the free level is within that of the best fixed level's, or below it.
                assert f.cost <= x.cost * (1 + 1e-3)
                assert f.sweep_cost <= x.sweep_cost * (1 + 1e-3)


# ------------------------------------------------------------------ the mass, measured

def test_mass_iteration_against_openap_integrated_exactly(rng):
    """The sweep's iterated fuel and the reported (burn_along) fuel of the final path
    against OpenAP's fuel flow integrated by scipy (no table, rtol 1e-10) along it."""
    from scipy.integrate import solve_ivp

    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    spec = FlightSpec('A359', objective='fuel', mass_kg=250_000.0, fl_min=310, fl_max=370)
    config = PlannerConfig(**{**SMALL, 'dlat_deg': 0.5, 'dlon_deg': 0.5})
    result = plan_flight(ivs, spec, (40.0, -10.0), (44.0, -5.0), config)
    for path in (result.lower, result.upper):
        leg_t = np.diff(path.node_time_s)
        tas, alt = path.tas_mps[1:], path.altitude_m[1:]
        m = spec.mass_kg
        for t, v, h in zip(leg_t, tas, alt, strict=True):
            sol = solve_ivp(lambda _, y, v=v, h=h: [-float(openap_fuel_flow_kgps(
                'A359', y[0], v, h))], (0.0, t), [m], rtol=1e-10, atol=1e-6)
            m = float(sol.y[0, -1])
        exact = spec.mass_kg - m
        assert path.mass_passes >= 2
        assert abs(path.fuel_kg_total / exact - 1) < 1e-3  # the table's bound
        assert abs(path.sweep_cost / exact - 1) < 1e-3  # the midpoint-rule mass profile
        assert path.fuel_kg[0] == 0.0 and np.all(np.diff(path.fuel_kg) > 0)
        np.testing.assert_allclose(path.mass_kg, spec.mass_kg - path.fuel_kg, rtol=1e-15)
        # The first pass (every link at the initial mass) is far off: the iteration matters.
        ff0 = openap_fuel_flow_kgps('A359', np.full(leg_t.size, spec.mass_kg), tas, alt)
        assert float(np.sum(ff0 * leg_t)) / exact - 1 > 2e-3


def test_a_degenerate_interval_is_one_sweep_and_the_member_plan(rng):
    """One member's hull (lo == hi): the upper path is the lower's, and both are that
    member's own plan (plan_members_3d, through WindBound.member: another way to its winds);
    the fuel plan's first profile (the still-air burn) ends in two passes."""
    ens = ensembles(rng, n_members=1)
    ivs = [quantify(e, 'hull') for e in ens]
    config = PlannerConfig(**SMALL)
    for objective in ('time', 'fuel'):
        spec = FlightSpec('A359', objective=objective, fl_min=310, fl_max=370)
        r = plan_flight(ivs, spec, A, B, config)
        (m,) = plan_members_3d(ens, spec, A, B, config)
        assert r.settings['degenerate_interval'] is True and r.upper is r.lower
        assert np.array_equal(r.lower.level_path.path.rows, m.level_path.path.rows)
        assert np.array_equal(r.lower.flight_levels, m.flight_levels)
        assert r.lower.cost == m.cost and r.lower.time_s == m.time_s
        if objective == 'fuel':
            assert r.lower.mass_passes == 2
    two = plan_flight([quantify(e, 'hull') for e in ensembles(rng, n_members=3)],
                      FlightSpec('A359', fl_min=310, fl_max=370), A, B, config)
    assert two.settings['degenerate_interval'] is False and two.upper is not two.lower


def unbounded_members(ens, spec, a, b, config, departure=None):
    """Each member's sweep of plan_members_3d's own setup (its levels, TAS and climb limits:
    the ensemble's), without a bound: frozen through flight._solve_all, in time through
    VerticalPlanner.solve_in_time without go_cost."""
    setup = flight._prepare(ens, spec, a, b, config, None)
    first = setup.levels[0]
    if departure is None:
        return [p.level_path for p in flight._solve_all(setup, [
            [WindBound.member(e, m) for e in setup.levels] for m in range(first.n_members)],
            share=False)]
    step_s = flight._steps(first, departure)
    paths, _ = setup.vp.solve_in_time(setup.route, [
        [WindSeries(step_s, tuple(WindBound.member(e, m, k) for k in range(e.n_steps)))
         for e in setup.levels] for m in range(first.n_members)], setup.tas_mps)
    return paths


@pytest.mark.parametrize('westbound', [False, True])
def test_members_bounded_are_the_unbounded_sweeps(rng, westbound):
    """plan_members_3d bounds the sweeps of a time plan's members (SweepBound: nodes no
    optimal path crosses are dropped); each member's path, levels and time are its unbounded
    sweep's, to the bit."""
    ens = ensembles(rng, n_members=5, spread=6.0)
    config = PlannerConfig(**SMALL)
    spec = FlightSpec('A359', fl_min=310, fl_max=370, change_penalty_s=5.0)
    a, b = (B, A) if westbound else (A, B)
    together = plan_members_3d(ens, spec, a, b, config)
    assert len(together) == 5
    for plan, want in zip(together, unbounded_members(ens, spec, a, b, config), strict=True):
        assert np.array_equal(plan.level_path.path.rows, want.path.rows)
        assert np.array_equal(plan.level_path.levels, want.levels)
        assert plan.time_s == want.time_s


@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('objective', ['fuel', 'cost'])
def test_fuel_members_bounded_by_the_hull_are_the_unbounded_plans(rng, westbound, objective):
    """plan_members_3d bounds every pass of a fuel or cost plan's members by one whole sweep
    on the members' hull (flight_members._hull_reference, fuel_costs.mass_pass_bound):
    each member's path, levels, sweep cost and passes are those of plan_fuel without any
    bound on that member's winds, to the bit; and the hull's bound drops nodes."""
    from interval_planner import flight_members
    from interval_planner.fuel_costs import first_profile, mass_pass_bound, plan_fuel

    ens = ensembles(rng, n_members=5, spread=6.0)
    config = PlannerConfig(**SMALL)
    spec = FlightSpec('A359', fl_min=310, fl_max=370, change_penalty_s=5.0,
                      objective=objective, cost_index_kg_per_min=30.0)
    a, b = (B, A) if westbound else (A, B)
    together = plan_members_3d(ens, spec, a, b, config)
    setup = flight._prepare(ens, spec, a, b, config, None)
    ci = 30.0 if objective == 'cost' else 0.0
    reference = flight_members._hull_reference(setup)
    fewer = []
    for m, plan in enumerate(together):
        times = flight._link_times(setup, [WindBound.member(e, m) for e in setup.levels], None)
        want = plan_fuel(setup.vp, setup.route, times, setup.table, setup.alt_m,
                         spec.mass_kg, ci, setup.vp.rule.change_penalty_s, bounded=False)
        assert np.array_equal(plan.level_path.path.rows, want.level_path.path.rows)
        assert np.array_equal(plan.level_path.levels, want.level_path.levels)
        assert plan.level_path.time_s == want.level_path.time_s
        assert plan.mass_passes == want.passes
        masses, weight = first_profile(setup.vp, setup.route, times, setup.table,
                                       setup.alt_m, spec.mass_kg)
        hook = FrozenLinkFuel(times, setup.table, setup.alt_m, masses, ci, weight)
        t = times.along(reference.path)
        bound = mass_pass_bound(setup.vp, setup.route, hook, reference, hook.path_cost(
            reference.path, t, setup.vp.rule.change_penalty_s))
        full, _ = setup.vp.sweep(setup.route, hook)
        kept, _ = setup.vp.sweep(setup.route, hook, bound=bound)
        fewer.append(np.isfinite(kept).sum() < np.isfinite(full).sum())
    assert any(fewer)


def test_members_in_time_bounded_are_the_unbounded_sweeps(rng):
    """As above in time (several valid times, bounded by the hull over members and steps)."""
    ens = [e.replace(valid_times=(T0,)) for e in ensembles(rng, n_members=4, spread=6.0)]
    later = [e.replace(valid_times=(T0 + timedelta(hours=3),),
                       east_mps=e.east_mps + 4.0 * rng.standard_normal(e.east_mps.shape))
             for e in ens]
    series = [WindEnsemble.concat([a, b]) for a, b in zip(ens, later, strict=True)]
    config = PlannerConfig(**SMALL)
    spec = FlightSpec('A359', fl_min=310, fl_max=370, change_penalty_s=5.0)
    together = plan_members_3d(series, spec, A, B, config, departure=T0)
    want = unbounded_members(series, spec, A, B, config, departure=T0)
    for plan, lp in zip(together, want, strict=True):
        assert np.array_equal(plan.level_path.path.rows, lp.path.rows)
        assert np.array_equal(plan.level_path.levels, lp.levels)
        assert plan.time_s == lp.time_s


def test_forecast_levels_above_the_isa_top_are_left_out(rng):
    """A forecast up to 1 hPa (ERA5's top; above the ISA's 32 km, 8.68 hPa) plans as its
    levels below the top do, and says which it left out; one with none below is refused."""
    ens = ensembles(rng, n_members=3)
    top = ens[-1].replace(level_pa=100.0)  # 1 hPa
    ivs = [quantify(e, 'hull') for e in ens]
    config = PlannerConfig(**SMALL)
    spec = FlightSpec('A359', objective='fuel', fl_min=310, fl_max=370)
    without = plan_flight(ivs, spec, A, B, config)
    with_top = plan_flight([*ivs, quantify(top, 'hull')], spec, A, B, config)
    assert with_top.settings['forecast_levels_above_isa_top_pa'] == [100.0]
    assert without.settings['forecast_levels_above_isa_top_pa'] == []
    for name in ('lower', 'upper'):
        a, b = getattr(without, name), getattr(with_top, name)
        assert np.array_equal(a.level_path.path.rows, b.level_path.path.rows)
        assert a.fuel_kg_total == b.fuel_kg_total and a.time_s == b.time_s
    with pytest.raises(ParameterError, match=r'forecast levels 1\.\.1 hPa, expected at least '
                       r"one at or below the ISA's top \(8\.68 hPa, 32000 m\)") as e:
        plan_flight([quantify(top, 'hull')], spec, A, B, config)
    one_line(e)


def test_still_air_profile_is_the_great_circle_burn(table):
    """The first profile: the great circle at each level's TAS in still air, burn_along,
    the level of least fuel; by hand on a 4-column route."""
    from interval_planner.aircraft import mid_leg_masses_kg
    from interval_planner.fuel_costs import still_air_masses_kg
    from interval_planner.geodesy import great_circle_distance_m

    planner = planner_for()
    route = planner.route(A, B)
    n = route.cols.size - 1
    tas = np.array([250.0, 245.0, 240.0])
    alt = np.array([flight_level_altitude_m(fl) for fl in (310, 350, 390)])
    got = still_air_masses_kg(planner, route, tas, table, alt, np.array([True, True, False]),
                              250_000.0)
    g = planner.grid
    d = float(great_circle_distance_m(g.lat[route.origin_row], g.lon[route.origin_col],
                                      g.lat[route.dest_row], g.lon[route.dest_col]))
    burns = [burn_along(table, np.full(n, d / tas[i] / n), np.full(n, tas[i]),
                        np.full(n, alt[i]), 250_000.0) for i in (0, 1)]
    best = min(burns, key=lambda b: b.fuel_kg)
    np.testing.assert_allclose(got, mid_leg_masses_kg(250_000.0, best.leg_fuel_kg),
                               rtol=1e-14)
    # Even the still air runs the mass below the OEW: no profile (the first pass says why).
    oew = aircraft('A359').oew_kg
    assert still_air_masses_kg(planner, route, tas, table, alt, np.ones(3, bool),
                               oew + 1.0) is None


def test_costates_are_the_fuel_a_second_costs_at_the_destination(table):
    """d(trip fuel)/d(tau_i), by central differences of burn_along with interval i
    lengthened and shortened, equals ff_i S_i; at one level ff_i S_i is the same for every
    interval (an autonomous flow: time inserted anywhere moves its end by ff(m_end))."""
    tau = np.full(30, 600.0)
    lev_alt = np.where(np.arange(30) < 15, flight_level_altitude_m(330),
                       flight_level_altitude_m(390))
    for alt, tas in ((np.full(30, flight_level_altitude_m(370)), np.full(30, 250.0)),
                     (lev_alt, np.where(np.arange(30) < 15, 250.0, 245.0))):
        burn = burn_along(table, tau, tas, alt, 250_000.0)
        mid = burn.leg_start_mass_kg - 0.5 * burn.leg_fuel_kg
        w = table.fuel_flow_kgps(mid, tas, alt) * costates(table, mid, tau, tas, alt)
        for i in (0, 7, 14, 15, 29):
            d = 1.0
            up, down = tau.copy(), tau.copy()
            up[i] += d
            down[i] -= d
            grad = (burn_along(table, up, tas, alt, 250_000.0).fuel_kg
                    - burn_along(table, down, tas, alt, 250_000.0).fuel_kg) / (2 * d)
            assert grad == pytest.approx(w[i], rel=2e-4)
        if np.all(alt == alt[0]):
            assert w.max() / w.min() - 1 < 1e-4
            assert w[-1] == pytest.approx(float(table.fuel_flow_kgps(
                burn.final_mass_kg, tas[-1], alt[-1])), rel=2e-4)


def test_at_one_level_the_fuel_plan_is_the_time_plan_the_exact_optimum(rng):
    """At one level and TAS the trip fuel is a growing function of the flight time alone
    (dm/dt = -ff(m) is autonomous), so the least fuel flies the least time: the fuel plan
    must take the time plan's path."""
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    config = PlannerConfig(**{**SMALL, 'ground_speed': 'triangle', 'stencil_span': 2,
                              'stencil_slope': 2})
    for fl in (310, 350):
        t = plan_flight(ivs, FlightSpec('A359', fl_min=fl, fl_max=fl), A, B, config)
        f = plan_flight(ivs, FlightSpec('A359', objective='fuel', fl_min=fl, fl_max=fl), A, B,
                        config)
        for side in ('lower', 'upper'):
            a, b = getattr(t, side), getattr(f, side)
            assert np.array_equal(a.level_path.path.rows, b.level_path.path.rows)
            assert b.fuel_kg_total == a.fuel_kg_total and b.time_s == a.time_s


# ------------------------------------------------------------------ the bracket

@pytest.mark.parametrize('objective', ['time', 'fuel', 'cost'])
def test_every_member_flies_inside_the_bracket_in_3d(rng, objective):
    ens = ensembles(rng, n_members=6, temperature=True)
    ivs = [quantify(e, 'hull') for e in ens]
    spec = FlightSpec('A359', objective=objective, cost_index_kg_per_min=45.0, fl_min=310,
                      fl_max=370, change_penalty_s=10.0)
    config = PlannerConfig(**{**SMALL, 'ground_speed': 'triangle'})
    result = plan_flight(ivs, spec, A, B, config)
    members = plan_members_3d(ens, spec, A, B, config)
    assert len(members) == 6
    lo, hi = result.lower.cost, result.upper.cost
    assert lo < hi
    for m in members:
        assert lo <= m.cost <= hi
        if objective != 'time':
            assert result.lower.fuel_kg_total <= m.fuel_kg_total <= result.upper.fuel_kg_total
    level_tas = np.array(result.settings['level_tas_mps'])
    for m in members:  # the same TAS per level as the interval's (the members' mean T)
        np.testing.assert_allclose(m.tas_mps, level_tas[m.level_path.levels], rtol=1e-12)
    assert result.settings['temperature_source'] == ['forecast'] * 4  # the forecast's T
    assert result.settings['level_tas_mps'] == pytest.approx(
        [tas_from_mach(spec.mach, t, flight_level_pressure_pa(fl)) for t, fl in zip(
            result.settings['level_temperature_k'], result.settings['flight_levels'],
            strict=True)], rel=1e-15)


def test_flight_path_per_node_values(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    spec = FlightSpec('A359', objective='cost', cost_index_kg_per_min=50.0, fl_min=310,
                      fl_max=370)
    r = plan_flight(ivs, spec, A, B, PlannerConfig(**SMALL))
    p = r.lower
    n = p.level_path.levels.size
    for a in (p.altitude_m, p.fuel_kg, p.mass_kg, p.tas_mps, p.mach, p.node_time_s):
        assert a.shape == (n,)
    assert np.all(p.mach == aircraft('A359').cruise_mach)
    np.testing.assert_allclose(p.altitude_m, [flight_level_altitude_m(fl)
                                              for fl in p.flight_levels], rtol=1e-12)
    assert p.cost == pytest.approx(p.fuel_kg_total + 50.0 * p.time_s / 60.0, rel=1e-15)
    assert p.fuel_kg_total == p.fuel_kg[-1]
    assert r.settings['temperature_source'] == ['isa'] * 4
    assert r.settings['time_model'] == 'frozen'
    assert json.loads(json.dumps(r.settings)) == r.settings


def test_time_objective_in_time_and_fuel_refused_in_time(rng):
    steps = [ensembles(rng), ensembles(rng)]
    ivs = [type(quantify(steps[0][0], 'hull')).concat([
        quantify(steps[k][lev], 'hull').replace(valid_times=(T0 + timedelta(hours=3 * k),))
        for k in range(2)]) for lev in range(3)]
    spec = FlightSpec('A359', fl_min=310, fl_max=370)
    r = plan_flight(ivs, spec, A, B, PlannerConfig(**SMALL), departure=T0)
    assert r.settings['time_model'] == 'in_time'
    assert r.lower.time_s <= r.upper.time_s and r.lower.fuel_kg_total > 0
    frozen = plan_flight([iv.step(0) for iv in ivs], FlightSpec('A359', objective='fuel',
                         fl_min=310, fl_max=370), A, B, PlannerConfig(**SMALL), departure=T0)
    assert frozen.settings['time_model'] == 'frozen'  # one valid time: frozen, any departure
    with pytest.raises(ParameterError, match="objective='fuel' with 2 valid times") as exc:
        plan_flight(ivs, FlightSpec('A359', objective='fuel', fl_min=310, fl_max=370), A, B,
                    PlannerConfig(**SMALL), departure=T0)
    one_line(exc)


def test_members_in_time_are_each_its_own_plan_and_inside_the_bracket(rng):
    # Two valid times 3 h apart: each member's 4-D path is the plan of its own winds alone
    # (its hull intervals, lower = upper = the member; a second way through plan_flight),
    # and inside the interval's bracket. Fuel in time is refused for members as for plans.
    steps = [ensembles(rng), ensembles(rng)]
    ens = [WindEnsemble.concat([steps[k][lev].replace(valid_times=(T0 + timedelta(hours=3 * k),))
                                for k in range(2)]) for lev in range(3)]
    spec = FlightSpec('A359', fl_min=310, fl_max=370, change_penalty_s=10.0)
    config = PlannerConfig(**SMALL)
    members = plan_members_3d(ens, spec, A, B, config, departure=T0)
    result = plan_flight([quantify(e, 'hull') for e in ens], spec, A, B, config, departure=T0)
    assert len(members) == ens[0].n_members
    for m, path in enumerate(members):
        alone = plan_flight([quantify(e.select([m]), 'hull') for e in ens], spec, A, B, config,
                            departure=T0).lower
        assert path.time_s == pytest.approx(alone.time_s, rel=1e-12)
        np.testing.assert_array_equal(path.level_path.levels, alone.level_path.levels)
        assert result.lower.time_s <= path.time_s <= result.upper.time_s
    with pytest.raises(ParameterError, match="objective='fuel' with 2 valid times") as exc:
        plan_members_3d(ens, FlightSpec('A359', objective='fuel', fl_min=310, fl_max=370), A,
                        B, config, departure=T0)
    one_line(exc)


def test_a_tas_without_aircraft_plans_time_as_today(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    r = plan_flight(ivs, FlightSpec(tas_mps=230.0, fl_min=310, fl_max=380), A, B,
                    PlannerConfig(**SMALL))
    assert r.lower.fuel_kg is None and r.lower.mach is None
    assert np.all(r.lower.tas_mps == 230.0)
    assert r.lower.cost == r.lower.time_s


# ------------------------------------------------------------------ bad input

@pytest.mark.parametrize('kwargs, match', [
    (dict(aircraft='XX99'), "aircraft 'XX99' unknown, expected one of the 37 types"),
    (dict(aircraft='A359', mach=0.95), r'mach=0.95, expected a Mach number in 0..0.89'),
    (dict(aircraft='A359', mass_kg=500_000.0), 'mass_kg=500000, expected a mass in the A359'),
    (dict(aircraft='A359', mass_kg=100_000.0), 'mass_kg=100000, expected a mass in the A359'),
    (dict(aircraft='A359', objective='cost', cost_index_kg_per_min=-1.0),
     'cost_index=-1, expected a finite cost index >= 0'),
    (dict(aircraft='A359', fl_max=450), r'level at 13716 m \(FL450\), expected a level at most'),
    (dict(aircraft='A359', mach=0.8, tas_mps=230.0), 'expected exactly one speed rule'),
    (dict(objective='fuel'), "objective='fuel' without an aircraft"),
    (dict(mach=0.8), 'mach=0.8 without an aircraft'),
    (dict(aircraft='A359', objective='speed'), "objective='speed', expected one of time"),
    (dict(fl_min=350, fl_max=310), 'fl_min=350 above fl_max=310'),
    (dict(fl_step=0), 'fl_step=0, expected a whole flight level'),
    (dict(level_source='model'), "level_source='model', expected one of flight, forecast"),
    (dict(change_penalty_s=-2.0), 'change_penalty_s=-2.0, expected a finite time >= 0 s'),
], ids=['unknown-type', 'mach-above-mmo', 'mass-above-mtow', 'mass-below-oew', 'ci-negative',
        'above-ceiling', 'two-speeds', 'fuel-no-aircraft', 'mach-no-aircraft', 'objective',
        'fl-order', 'fl-step', 'level-source', 'penalty'])
def test_bad_specs_are_one_line(kwargs, match):
    with pytest.raises(ParameterError, match=match) as exc:
        FlightSpec(**kwargs)
    one_line(exc)
    if 'aircraft' in kwargs and kwargs['aircraft'] == 'XX99':
        assert isinstance(exc.value, AircraftError)


def test_bad_forecasts_are_one_line(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    config = PlannerConfig(**SMALL)
    cases = [
        (ivs, FlightSpec('A359', fl_min=250, fl_max=350),
         r'FL250 \(ISA 376.0 hPa\) outside the forecast\'s levels 300..200 hPa, expected '
         'flight levels between FL301 and FL386'),
        (ivs[1:2], FlightSpec('A359', fl_min=310, fl_max=370),
         r'flight levels \[310, 330, 350, 370\] from a one-level forecast \(250 hPa, FL340\)'),
        (ivs[::-1], FlightSpec('A359'), 'expected pressure descending'),
        ([ivs[0].replace(level_pa=None)] + ivs[1:], FlightSpec('A359'),
         'level 0 of the forecast has level_pa=None'),
        ([], FlightSpec('A359'), 'a forecast of list, expected a sequence'),
        (ivs, FlightSpec('A359', level_source='forecast', fl_min=400),
         r'no forecast level \(FL300, FL340, FL390\) in FL400 to FL429, expected at least one'),
        ([ivs[0].replace(level_pa=50000.0)], FlightSpec('A359'),
         r'no forecast level \(FL180\) in FL197 to FL429'),
        ([iv.replace(level_pa=p) for iv, p in zip(ivs, (70000.0, 50000.0, 30000.0),
                                                  strict=True)],
         FlightSpec('A359', fl_min=150, fl_max=190),
         r'altitude 4572 m, expected 6000..13205.9 m \(the A359 fuel table\)'),
    ]
    for stack, spec, match in cases:
        with pytest.raises(ParameterError, match=match) as exc:
            plan_flight(stack, spec, A, B, config)
        one_line(exc)


def test_one_level_forecast_plans_at_its_own_level(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    r = plan_flight(ivs[1:2], FlightSpec('A359', objective='fuel'), A, B,
                    PlannerConfig(**SMALL))
    assert r.settings['flight_levels'] == [340]
    assert r.settings['level_pressure_hpa'] == [250.0]
    assert math.isfinite(r.lower.fuel_kg_total)


def test_the_forecast_own_levels(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    r = plan_flight(ivs, FlightSpec('A359', objective='fuel', level_source='forecast'), A, B,
                    PlannerConfig(**SMALL))
    # Labelled as the 2-D plans label a level (nearest 10: 30 065, 33 999, 38 661 ft), each
    # at its own pressure.
    assert r.settings['flight_levels'] == [300, 340, 390]
    assert r.settings['level_pressure_hpa'] == [300.0, 250.0, 200.0]
    np.testing.assert_allclose(r.settings['level_altitude_m'],
                               [pressure_altitude_m(p) for p in PRESSURES], rtol=1e-15)
    # The ceiling and fl_max cut the forecast's levels.
    r = plan_flight(ivs, FlightSpec('A359', level_source='forecast', fl_max=350), A, B,
                    PlannerConfig(**SMALL))
    assert r.settings['flight_levels'] == [300, 340]


def test_fuel_beyond_what_the_mass_carries_is_one_line(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    oew = aircraft('A359').oew_kg
    # The first pass's path, flown by burn_along, is what runs out.
    with pytest.raises(AircraftError, match=r'mass falls below 142400 kg \(the A359 OEW.*'
                                            r'expected an initial mass 142450 kg that carries '
                                            "the whole path's fuel") as exc:
        plan_flight(ivs, FlightSpec('A359', objective='fuel', mass_kg=oew + 50.0, fl_min=310,
                                    fl_max=370), A, B, PlannerConfig(**SMALL))
    one_line(exc)


def test_fuel_plan_against_every_path_of_a_small_graph(rng):
    """The exact optimum another way: every path of a small 3-D graph (4 links, fan-out 1,
    3 levels, any change of one level per link) flown by burn_along from the initial mass,
    the least fuel taken; the fuel plan's reported fuel is within 1e-6 of it."""
    import itertools

    from interval_planner.level_winds import at_flight_levels

    ivs = [quantify(e, 'hull') for e in ensembles(rng, spread=6.0)]
    fls = (310, 330, 350)
    config = PlannerConfig(**{**SMALL, 'fanout': 1})
    origin, dest = (42.0, -10.0), (42.0, -8.0)
    spec = FlightSpec('A359', objective='fuel', fl_min=310, fl_max=350, mass_kg=240_000.0)
    result = plan_flight(ivs, spec, origin, dest, config)
    tas = np.array(result.settings['level_tas_mps'])
    alt = np.array(result.settings['level_altitude_m'])
    planner = Planner(LAT, LON, PlannerConfig(**{**SMALL, 'fanout': 1,
                                                 'tas_mps': float(tas.max())}))
    route = planner.route(origin, dest)
    table = fuel_table('A359')
    g = planner.geometry
    n_rows = planner.grid.lat.size
    model = GROUND_SPEED_MODELS[planner.config.ground_speed]
    for side, fast in (('lower', True), ('upper', False)):
        winds = planner.sweep_winds(route, [WindBound.of_intervals(iv, fast)
                                            for iv in at_flight_levels(ivs, fls)])
        def link_time(lev, k, i, j, winds=winds, fast=fast):
            out = np.empty(n_rows, np.float32)
            f = g.family[(1, j - i)]
            w_o, w_d = np.zeros((4, n_rows), np.float32), np.zeros((4, n_rows), np.float32)
            w_o[:, i], w_d[:, j] = winds[lev, k, :, i], winds[lev, k + 1, :, j]
            out[:] = np.inf
            _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], int(g.offset[f]), w_o,
                                  w_d, float(tas[lev]), model, fast, out)
            return float(out[j])

        best = np.inf
        n_links = route.cols.size - 1
        for moves in itertools.product((-1, 0, 1), repeat=n_links):
            rows = route.origin_row + np.concatenate(([0], np.cumsum(moves)))
            if rows[-1] != route.dest_row:
                continue
            for levels in itertools.product(range(3), repeat=n_links + 1):
                if np.any(np.abs(np.diff(levels)) > 1):
                    continue
                lv = np.array(levels)
                t = [link_time(int(lv[q + 1]), q, int(rows[q]), int(rows[q + 1]))
                     for q in range(n_links)]
                fuel = burn_along(table, t, tas[lv[1:]], alt[lv[1:]], spec.mass_kg).fuel_kg
                best = min(best, fuel)
        got = getattr(result, side).fuel_kg_total
        assert got >= best * (1 - 1e-12)
        assert got / best - 1 < 1e-6, (side, got, best)


def test_a_real_forecast_of_three_levels_end_to_end():
    """ECMWF operational, 15 Dec 2011 (tests/data, a jet up to 96 m/s at 250 hPa): 300, 250
    and 200 hPa, FL310..FL370 every 2000 ft, A359 at its cruise Mach and ISA (the file has
    no temperature), 40 N 50 W -> 55 N 5 W with the jet, time and fuel."""
    from pathlib import Path

    from wind_ingest.load import load_forecast

    path = Path(__file__).parent / 'data' / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'
    ivs = [quantify(load_forecast(path, level_hpa=h), 'hull') for h in (300, 250, 200)]
    config = PlannerConfig(dlat_deg=0.75, dlon_deg=0.75, fanout=6)
    fast = {}
    for objective in ('time', 'fuel'):
        r = plan_flight(ivs, FlightSpec('A359', objective=objective, fl_min=310, fl_max=370),
                        (40.0, -50.0), (55.0, -5.0), config)
        assert r.settings['flight_levels'] == [310, 330, 350, 370]
        assert r.settings['temperature_source'] == ['isa'] * 4
        # One member: the interval is a point, both bounds the same path.
        assert r.lower.cost == r.upper.cost
        assert 2 * 3600 < r.lower.time_s < 4 * 3600  # 3500 km with the jet at ~250 m/s
        fast[objective] = r.lower
    assert fast['time'].time_s <= fast['fuel'].time_s
    assert fast['fuel'].fuel_kg_total <= fast['time'].fuel_kg_total


# ------------------------------------------------- flight levels, range, climb limits (#23)

def uniform_stack(pressures, east_of=lambda p, lon: 0.0, n_members=2):
    """One-step ensembles at ``pressures`` [Pa], east wind ``east_of(p, lon)`` (+ 1 m/s per
    member), no north wind."""
    out = []
    for p in pressures:
        east = np.array([[[east_of(p, x) + m for x in LON] for _ in LAT]
                         for m in range(n_members)])
        out.append(WindEnsemble.one_step(LAT, LON, east, np.zeros_like(east)
                                         ).replace(level_pa=p))
    return out


def test_the_forecast_levels_semicircular_westbound():
    # 300, 250, 200 hPa are FL300, FL340, FL390 (nearest 10: 30 065, 33 999, 38 661 ft).
    # ICAO Annex 2 App. 3: westbound flies even thousands (FL300, FL340), eastbound odd
    # (FL390). Labelled FL301 / FL387, no forecast level but 250 hPa was westbound.
    ivs = [quantify(e, 'hull') for e in uniform_stack(PRESSURES)]
    config = PlannerConfig(**SMALL)
    for (a, b), usable in (((B, A), [True, True, False]), ((A, B), [False, False, True])):
        r = plan_flight(ivs, FlightSpec('A359', level_source='forecast',
                                        allowed='semicircular'), a, b, config)
        assert r.settings['flight_levels'] == [300, 340, 390]
        assert r.settings['usable_levels'] == usable
        lv = set(r.lower.flight_levels.tolist())
        assert lv <= {fl for fl, u in zip((300, 340, 390), usable, strict=True) if u}
        # The physics at each level's own pressure, not at its label's.
        for fl, alt in zip(r.lower.flight_levels, r.lower.altitude_m, strict=True):
            p = dict(zip((300, 340, 390), PRESSURES, strict=True))[int(fl)]
            assert alt == pytest.approx(pressure_altitude_m(p), rel=1e-12)


def test_the_default_levels_stop_at_fl990():
    # 10 hPa is 31.0 km (101 700 ft, FL1020): levels above FL990 are not flight levels.
    # 1000 hPa is 111 m (364 ft, FL0): the lowest is FL10 (the first multiple of 10 above).
    config = PlannerConfig(**SMALL)
    ivs = [quantify(e, 'hull') for e in uniform_stack((100000.0, 30000.0, 1000.0))]
    r = plan_flight(ivs, FlightSpec(fl_step=20), A, B, config)
    assert r.settings['flight_levels'] == list(range(10, 991, 20))
    assert r.settings['flight_levels'][-1] == 990
    # The forecast's own levels: FL0 and FL1020 are left out, 300 hPa is FL300.
    r = plan_flight(ivs, FlightSpec(level_source='forecast'), A, B, config)
    assert r.settings['flight_levels'] == [300]
    assert r.settings['level_pressure_hpa'] == [300.0]
    # 950 and 925 hPa are 1773 and 2500 ft (h = T0 / L (1 - (p / p0)^(R L / g))): both FL20;
    # 950 hPa, 227 ft from it (925 hPa: 500 ft), is kept.
    ivs = [quantify(e, 'hull') for e in uniform_stack((95000.0, 92500.0, 30000.0))]
    r = plan_flight(ivs, FlightSpec(level_source='forecast'), A, B, config)
    assert r.settings['flight_levels'] == [20, 300]
    assert r.settings['level_pressure_hpa'] == [950.0, 300.0]


def test_no_link_climbs_or_descends_faster_than_the_aircraft_in_a_tailwind():
    # An 80..100 m/s tailwind low in the west and high in the east: the fastest path
    # stays low, then climbs as fast as the B77W may; the reverse route descends as fast.
    # Each link's vertical rate (its altitude change over its own time, still-air or not)
    # must stay within WRAP's rates: the limit is for TAS + the strongest wind.
    ac = aircraft('B77W')
    west, east = LON[0], LON[-1]

    def east_of(p, lon):
        high = (30000.0 - p) / 10000.0  # 0 at 300 hPa, 1 at 200 hPa
        x = (lon - west) / (east - west)  # 0 west, 1 east
        return 20.0 + 80.0 * (high * x + (1.0 - high) * (1.0 - x))

    # FL310..FL380 every 1000 ft on 0.5 deg links; the forecast's own levels (4000 and
    # 5000 ft apart) on 1 deg links, long enough for one step.
    cases = ((FlightSpec('B77W', fl_step=10), PlannerConfig(**SMALL)),
             (FlightSpec('B77W', level_source='forecast'),
              PlannerConfig(**dict(SMALL, dlon_deg=1.0))))
    for sign, (a, b), rate in ((1.0, (A, B), ac.climb_rate_mps),
                               (-1.0, (B, A), ac.descent_rate_mps)):
        stack = uniform_stack(PRESSURES, lambda p, x, s=sign: s * east_of(p, x))
        ivs = [quantify(e, 'hull') for e in stack]
        for spec, config in cases:
            r = plan_flight(ivs, spec, a, b, config)
            for path in (r.lower, r.upper):
                dz = np.diff(path.altitude_m)
                dt = np.diff(path.node_time_s)
                assert np.any(dz * sign > 0), 'the test needs a level change'
                assert np.all(np.abs(dz) / dt <= rate * (1 + 1e-9)), (
                    float(np.max(np.abs(dz) / dt)), rate)
