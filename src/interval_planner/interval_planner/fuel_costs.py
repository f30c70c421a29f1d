"""Fuel and cost objectives of the 3-D sweep: a :class:`~interval_planner.vertical.LinkCosts`
hook on frozen winds, the mass profile it is costed at, and the link times along a path.

A link into sweep column k, flown at level l, costs

    c = t * (ff(m_k, TAS_l, h_l) S_k + CI / 60)        [kg]

with ``t`` its flight time [s] (the time objective's float32 link time, the same kernel),
``ff`` the type's fuel flow [kg/s] from the OpenAP table (:class:`~interval_planner.aircraft.
FuelTable`) at the link's mass, the level's TAS and pressure altitude, ``S_k`` its costate
(:func:`costates`: what a kg burnt on the link costs at the destination; 1 without) and
``CI`` the cost index [kg/min] (0 for the fuel objective). The mass ``m_k`` and ``S_k`` are the
profile's: one value per column interval of the sweep (between columns i and i + 1), from the
previous pass's path (:func:`~interval_planner.aircraft.iterate_mass`); a link over several
columns takes the mean of the intervals it spans, which for that path's own links is the
mass in their middle.

The cost is monotone in ``t`` at a given mass (its rate is > 0), so a link at its fast wind
end is never dearer than at any wind inside the interval: the bracket argument of
docs/method.md, with its exceptions.
"""

from __future__ import annotations

import dataclasses
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels_3d, _kernels_merged
from interval_planner.aircraft import (
    AircraftError,
    FuelTable,
    burn_along,
    iterate_mass,
    mid_leg_masses_kg,
)
from interval_planner.errors import ParameterError
from interval_planner.geodesy import great_circle_distance_m
from interval_planner.link_costs import FROZEN_BLOCK, FrozenLinkTimes, LinkCosts, SweepBound
from interval_planner.paths import Path
from interval_planner.planner import GROUND_SPEED_MODELS, Planner, Route
from interval_planner.vertical import LevelPath, VerticalPlanner

__all__ = ['FrozenLinkFuel', 'FuelPlan', 'ReferencePass', 'ThrustLimited', 'costates',
           'first_profile', 'interval_fuel_kg', 'link_masses_kg', 'mass_pass_bound',
           'merged_reference', 'plan_fuel', 'reference_pass', 'still_air_masses_kg',
           'thrust_factor']


def link_masses_kg(planner: Planner, interval_mass_kg: np.ndarray) -> np.ndarray:
    """``[n_cols, F]``: the mass of a link of family f into sweep column k, the mean of the
    column intervals k - s .. k - 1 it spans (``interval_mass_kg[i]``: between columns i and
    i + 1); slots with s > k get the first interval's."""
    m = np.asarray(interval_mass_kg, dtype=np.float64)
    n_cols = m.size + 1
    span = planner.geometry.span.astype(np.int64)
    c = np.concatenate(([0.0], np.cumsum(m)))
    k = np.arange(n_cols)[:, None]
    lo = np.maximum(k - span[None, :], 0)
    out = (c[k] - c[lo]) / np.maximum(k - lo, 1)
    return np.where(span[None, :] <= k, out, m[0])


class FrozenLinkFuel:
    """Link costs [kg] on frozen winds for the fuel (``cost_index_kg_per_min`` 0) and cost
    objectives: the link times of :class:`FrozenLinkTimes`, times the rate
    ``ff(m, TAS_l, h_l) w + CI / 60`` of each level and link mass, rounded to float32 once
    (``float32(float64(t) * rate)``); ``w`` is the link's weight, the mean of
    ``interval_weight`` over the column intervals it spans (default 1: the fuel burnt on the
    link; :func:`costates`: what a second of it costs in fuel at the destination).
    ``level_max_mass_kg`` ``[L]``: a link heavier than its level's limit
    (:func:`~interval_planner.aircraft.max_cruise_mass_kg`) costs inf."""

    block = FROZEN_BLOCK
    needs_departures = False

    def __init__(self, times: FrozenLinkTimes, table: FuelTable, alt_m: npt.ArrayLike,
                 interval_mass_kg: np.ndarray, cost_index_kg_per_min: float = 0.0,
                 interval_weight: np.ndarray | None = None,
                 level_max_mass_kg: np.ndarray | None = None):
        self.times = times
        tas = times.tas_mps
        alt = np.asarray(alt_m, dtype=np.float64)
        if alt.shape != tas.shape:
            raise ParameterError(f'{alt.size} level altitudes for {tas.size} levels, expected '
                                 'one per level')
        self.link_mass_kg = link_masses_kg(times.planner, interval_mass_kg)  # [n_cols, F]
        # A link's mass depends on its span only: the table at each (level, column, span).
        spans, of_family = np.unique(times.planner.geometry.span, return_inverse=True)
        first = np.array([int(np.argmax(of_family == i)) for i in range(spans.size)])
        m = self.link_mass_kg[:, first]  # [n_cols, S]
        m = np.broadcast_to(m[None], (tas.size,) + m.shape)
        v = np.broadcast_to(tas[:, None, None], m.shape)
        h = np.broadcast_to(alt[:, None, None], m.shape)
        #: [L, n_cols, F]: the fuel flow of each link [kg/s] at its mass.
        self.fuel_flow_kgps = table.fuel_flow_kgps(m, v, h)[:, :, of_family]
        weight = 1.0 if interval_weight is None else link_masses_kg(
            times.planner, interval_weight)[None]
        #: [L, n_cols, F]: each link's rate [kg/s]: its fuel flow times its weight (the
        #: costate, :func:`costates`), plus the cost index.
        rate = self.fuel_flow_kgps * weight + float(cost_index_kg_per_min) / 60.0
        if level_max_mass_kg is not None:  # links the thrust cannot fly: unusable
            rate = rate * thrust_factor(self.link_mass_kg, level_max_mass_kg)
        self.rate = np.ascontiguousarray(rate)

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, base: np.ndarray) -> None:
        self.times.fill_scaled(k0, k1, out, lo, hi, base, self.rate)

    def merged_costs(self, usable: np.ndarray) -> np.ndarray:
        """``[n_cols, F, n_rows]`` float32: each link's cheapest cost over the ``usable``
        levels (the graph with the levels merged, level changes free), under the least of
        :meth:`fill`'s numbers by 1.3e-6 (relative) at most (``_kernels_3d.MERGED_UNDER``
        and two float32 roundings) and never above any of them, computed in two threads
        by halves of the route (the kernel releases the GIL) without a block of every
        level's costs."""
        times, g = self.times, self.times.planner.geometry
        n_cols, n_rows = self.rate.shape[1], times.planner.grid.lat.size
        merged = np.empty((n_cols, g.span.size, n_rows), np.float32)
        model = GROUND_SPEED_MODELS[times.planner.config.ground_speed]
        flags = np.asarray(usable, dtype=np.bool_)

        def part(k0: int, k1: int) -> None:
            _kernels_3d.merged_costs(g.dist_m, g.cos_b, g.sin_b, g.span, g.offset,
                                     times.winds, k0, k1, times.tas_mps, model, times.fast,
                                     self.rate, flags, np.empty(n_rows, np.float32), merged)

        half = (n_cols + 1) // 2
        merged[0] = np.inf
        with ThreadPoolExecutor(2) as pool:
            for done in [pool.submit(part, 1, half), pool.submit(part, half, n_cols)]:
                done.result()
        return merged

    def path_cost(self, lp: LevelPath, link_times_s: np.ndarray, penalty_s: float) -> float:
        """The cost of a path from :meth:`~interval_planner.vertical.VerticalPlanner.
        backtrack` on these link costs, added as the sweep adds it (float64, each level
        change's penalty before its link's cost), from its float32 link times
        (:meth:`FrozenLinkTimes.along`): the sweep's optimum is this or less."""
        steps = lp.steps
        assert steps is not None
        family = self.times.planner.geometry.families(steps, lp.path.rows)
        return _kernels_merged.path_cost(np.asarray(link_times_s, np.float64), self.rate,
                                     np.asarray(lp.levels, np.int64),
                                     np.asarray(steps, np.int64), family, float(penalty_s))


def thrust_factor(link_mass_kg: np.ndarray, level_max_mass_kg: np.ndarray) -> np.ndarray:
    """``[L, n_cols, F]``: 1 where a link's mass ``[n_cols, F]`` is within its level's
    thrust limit ``[L]`` [kg], inf where not."""
    limit = np.asarray(level_max_mass_kg, dtype=np.float64)[:, None, None]
    return np.where(link_mass_kg[None] <= limit, 1.0, np.inf)


class ThrustLimited:
    """A :class:`~interval_planner.vertical.LinkCosts` hook's costs with the links that
    the thrust cannot fly made unusable (inf): a link into column k of family f at level l
    is flown at the mass :func:`link_masses_kg` gives from ``interval_mass_kg`` and needs
    it at most ``level_max_mass_kg[l]``. The time objective's limit (its profile an
    estimate: :func:`still_air_masses_kg`)."""

    def __init__(self, inner: LinkCosts, planner: Planner, interval_mass_kg: np.ndarray,
                 level_max_mass_kg: np.ndarray):
        self.inner, self.block, self.geometry = inner, inner.block, planner.geometry
        self.needs_departures = inner.needs_departures
        self.factor = np.ascontiguousarray(thrust_factor(
            link_masses_kg(planner, interval_mass_kg), level_max_mass_kg))

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray, base: np.ndarray) -> None:
        self.inner.fill(k0, k1, dep, out, lo, hi, base)
        g = self.geometry
        _kernels_3d.scale_costs(out, self.factor, k0, k1 - k0, g.span, g.offset, lo, hi, base,
                                g.dist_m.shape[1])


def interval_fuel_kg(n_cols: int, steps: np.ndarray, link_fuel_kg: np.ndarray) -> np.ndarray:
    """``[n_cols - 1]``: each link's fuel spread evenly over the column intervals it spans
    (the legs of :func:`~interval_planner.aircraft.iterate_mass`)."""
    out = np.zeros(n_cols - 1)
    for q, fuel in enumerate(np.asarray(link_fuel_kg, dtype=np.float64)):
        a, b = int(steps[q]), int(steps[q + 1])
        out[a:b] += fuel / (b - a)
    return out


def costates(table: FuelTable, interval_mass_kg: np.ndarray, interval_time_s: np.ndarray,
             interval_tas_mps: np.ndarray, interval_alt_m: np.ndarray) -> np.ndarray:
    """``[n_intervals]``: ``S_i = dm_end / dm_i`` along a path, the mass at the destination
    gained per kg of mass in the middle of column interval i, for dm/dt = -ff(m):
    ``S_i = exp(-(sum_{j > i} a_j + a_i / 2))``, ``a_j = (d ff / d m)_j tau_j`` (the interval's
    flight time tau_j, the derivative a central difference on the table).

    A second more on interval i burns ``ff_i`` there and leaves the aircraft lighter after
    it, so it costs ``ff_i S_i`` at the destination: the weight of the link's fuel in the
    sweep (docs/method.md, "Mass"). At one level and TAS ``ff_i S_i`` is the same for every
    interval (inserting time anywhere in an autonomous flow moves its end by ``ff(m_end)``),
    so the fuel plan flies the time plan's path there, as the exact optimum does.
    """
    m = np.asarray(interval_mass_kg, dtype=np.float64)
    tau = np.asarray(interval_time_s, dtype=np.float64)
    dm = 0.5 * float(table.mass_kg[1] - table.mass_kg[0])
    lo, hi = float(table.mass_kg[0]), float(table.mass_kg[-1])
    m_a, m_b = np.clip(m - dm, lo, hi), np.clip(m + dm, lo, hi)
    slope = (table.fuel_flow_kgps(m_b, interval_tas_mps, interval_alt_m)
             - table.fuel_flow_kgps(m_a, interval_tas_mps, interval_alt_m)) \
        / np.maximum(m_b - m_a, 1e-9)
    a = slope * tau
    after = np.cumsum(a[::-1])[::-1] - a
    return np.exp(-(after + 0.5 * a))


def still_air_masses_kg(planner: Planner, route: Route, tas_mps: np.ndarray,
                        table: FuelTable, alt_m: np.ndarray, usable: np.ndarray,
                        mass_kg: float) -> np.ndarray | None:
    """``[n_cols - 1]``: a first mass profile for :func:`plan_fuel`, the great circle flown
    in still air at the usable level of least fuel (its TAS, :func:`burn_along`), its burn
    spread evenly over the column intervals (the mass in the middle of each); None where
    even that burns the aircraft below its OEW (the first pass then flies at
    ``mass_kg``, and says why)."""
    first = _still_air(planner, route, tas_mps, table, alt_m, usable, mass_kg)
    return None if first is None else first[0]


def _still_air(planner: Planner, route: Route, tas_mps: np.ndarray, table: FuelTable,
               alt_m: np.ndarray, usable: np.ndarray, mass_kg: float
               ) -> tuple[np.ndarray, int, float] | None:
    """(:func:`still_air_masses_kg`'s profile, the level it flies, each interval's time
    [s]), or None."""
    grid, cols = planner.grid, route.cols
    n = cols.size - 1
    d = float(great_circle_distance_m(grid.lat[route.origin_row], grid.lon[route.origin_col],
                                      grid.lat[route.dest_row], grid.lon[route.dest_col],
                                      planner.config.earth_radius_m))
    best = None
    for lev in np.flatnonzero(usable):
        tas = float(tas_mps[lev])
        try:
            burn = burn_along(table, np.full(n, d / tas / n), np.full(n, tas),
                              np.full(n, float(alt_m[lev])), mass_kg)
        except AircraftError:
            continue
        if best is None or burn.fuel_kg < best[0].fuel_kg:
            best = (burn, int(lev), d / tas / n)
    if best is None:
        return None
    burn, best_level, tau = best
    return mid_leg_masses_kg(mass_kg, burn.leg_fuel_kg), best_level, tau


@dataclass(frozen=True, eq=False)
class FuelPlan:
    """What :func:`plan_fuel` found: the path, each link's flight time [s] (no penalty)
    and fuel flow at the last pass's profile [kg/s], and the passes."""

    level_path: LevelPath
    link_times_s: np.ndarray
    fuel_flow_kgps: np.ndarray
    passes: int


@dataclass(frozen=True, eq=False)
class ReferencePass:
    """A whole fuel or cost sweep that bounds others (:func:`mass_pass_bound`): its hook
    (the rates), its cost table from the origin ``[L, n_cols, n_rows]``, its costs to go on
    the graph with the levels merged ``[n_cols, n_rows]`` and its path. Its link times must
    be nowhere above those of the sweeps it bounds: the same winds (a plan's own first
    pass) or the fastest ends of theirs (the members' hull)."""

    hook: FrozenLinkFuel
    cost: np.ndarray
    go: np.ndarray
    #: A path the sweeps it bounds could take (its ``time_s`` its cost on ``hook``).
    path: LevelPath
    #: The merged link costs ``[n_cols, F, n_rows]`` of a reference without a 3-D sweep
    #: (:func:`merged_reference`; ``cost`` then has one level), else None.
    merged: np.ndarray | None = None


def reference_pass(vp: VerticalPlanner, route: Route, hook: FrozenLinkFuel,
                   prefetch: bool = False) -> ReferencePass:
    """The whole sweep of ``hook``, its link costs merged over the levels as it relaxes them
    (38 MB on the paper grid at 12 levels), backtracked: a :class:`ReferencePass`."""
    g, n_rows = vp.planner.geometry, vp.planner.grid.lat.size
    merged = np.full((route.cols.size, g.span.size, n_rows), np.inf, np.float32)
    cost, pred = vp.sweep(route, hook, prefetch, merged=merged)
    return ReferencePass(hook, cost, vp.merged_costs_to_go(route, merged),
                         vp.backtrack(route, cost, pred))


def merged_reference(vp: VerticalPlanner, route: Route, hook: FrozenLinkFuel
                     ) -> ReferencePass | None:
    """A :class:`ReferencePass` without a 3-D sweep: ``hook``'s link costs merged over the
    usable levels (:meth:`FrozenLinkFuel.merged_costs`: each link's cheapest level, changes
    free), the one-level sweeps forwards and backwards on them (lower bounds of every 3-D
    path's cost from the origin and to the destination, at every level), and as its path
    the merged sweep's rows flown at the one usable level where they cost least on
    ``hook`` (a path the 3-D sweep could take, so its cost is a limit). None where the rule
    fixes a start or end level (a path at one level may not be one the sweep can take)."""
    rule = vp.rule
    if rule.start_level is not None or rule.end_level is not None:
        return None
    usable = vp.usable(route)
    merged = hook.merged_costs(usable)
    planner, g = vp.planner, vp.planner.geometry
    n_cols = route.cols.size
    cost, pred, go = vp.merged_sweeps(route, merged)
    if not np.isfinite(cost[-1, route.dest_row]):
        return None  # (the 3-D sweep then says why, whole)
    rows, steps = [route.dest_row], [n_cols - 1]
    while steps[-1] > 0:
        f = int(pred[steps[-1], rows[-1]])
        rows.append(rows[-1] - int(g.offset[f]))
        steps.append(steps[-1] - int(g.span[f]))
    r, k = np.array(rows[::-1]), np.array(steps[::-1])
    grid, times, fl = planner.grid, hook.times, np.array(rule.flight_levels)
    best: tuple[float, LevelPath] | None = None
    for lev in np.flatnonzero(usable):
        lv = np.full(r.size, lev)
        lp = LevelPath(Path(0.0, 0.0, grid.lat[r], grid.lon[route.cols[k]], r), lv, fl[lv],
                       0, 0.0, k)
        c = hook.path_cost(lp, times.along(lp), rule.change_penalty_s)
        if best is None or c < best[0]:
            best = (c, lp)
    assert best is not None
    c, lp = best  # (its time_s the path's cost on ``hook``; no length or node times)
    lp = dataclasses.replace(lp, path=dataclasses.replace(lp.path, time_s=c))
    return ReferencePass(hook, cost[None], go, lp, merged)


def first_profile(vp: VerticalPlanner, route: Route, times: FrozenLinkTimes,
                  table: FuelTable, alt_m: np.ndarray, mass_kg: float,
                  first_masses_kg: np.ndarray | None = None
                  ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The first pass's mass profile and costates (:func:`plan_fuel`): ``first_masses_kg``
    or the still-air estimate's (:func:`still_air_masses_kg`), with the costates of the
    still-air flight's level and time at those masses; no costates (None) where even still
    air runs the aircraft below its OEW (and no profile either, without
    ``first_masses_kg``)."""
    tas, alt = times.tas_mps, np.asarray(alt_m, dtype=np.float64)
    first = _still_air(times.planner, route, tas, table, alt, vp.usable(route), mass_kg)
    if first_masses_kg is None:
        first_masses_kg = None if first is None else first[0]
    if first is None or first_masses_kg is None:
        return first_masses_kg, None
    lev0, tau0 = first[1], first[2]
    m = np.asarray(first_masses_kg, dtype=np.float64)
    return m, costates(table, m, np.full(m.size, tau0), np.full(m.size, tas[lev0]),
                       np.full(m.size, alt[lev0]))


def plan_fuel(vp: VerticalPlanner, route: Route, times: FrozenLinkTimes, table: FuelTable,
              alt_m: np.ndarray, mass_kg: float, cost_index_kg_per_min: float = 0.0,
              penalty_s: float = 0.0, first_masses_kg: np.ndarray | None = None,
              prefetch: bool = False, level_max_mass_kg: np.ndarray | None = None,
              bounded: bool = True, reference: ReferencePass | None = None) -> FuelPlan:
    """The fuel (CI 0) or cost plan on frozen winds: the sweep with :class:`FrozenLinkFuel`
    at a mass profile iterated by :func:`~interval_planner.aircraft.iterate_mass` (until the
    fuel changes by under 0.1 %), each link weighted by its costate on the previous pass's
    path (the first pass at :func:`first_profile`'s).

    Each pass's fuel, and the next pass's profile and costates, are its path flown by
    :func:`burn_along` (RK4, level-change penalties flown at the new level), not the
    sweep's estimate at the profile it was costed at: the profile is then the path's own,
    and a pass whose path burns what the previous one's did (0.1 %) ends the iteration.
    ``first_masses_kg`` (default :func:`still_air_masses_kg`) is the first pass's profile;
    ``prefetch`` as :meth:`VerticalPlanner.sweep`'s; ``level_max_mass_kg`` as
    :class:`FrozenLinkFuel`'s (the thrust limit). With ``bounded`` (the default) every pass
    after the first sweeps only the nodes that :func:`mass_pass_bound` keeps, from the first
    pass (a :class:`ReferencePass`), or every pass from ``reference`` where given (links
    nowhere slower than this plan's: the members' hull): the same paths, from a fraction of
    the nodes.
    """
    n_cols = route.cols.size
    g = times.planner.geometry
    tas = times.tas_mps
    alt = np.asarray(alt_m, dtype=np.float64)
    first_masses_kg, first_weight = first_profile(vp, route, times, table, alt, mass_kg,
                                                  first_masses_kg)
    # The costates of the previous pass's path (the first pass: of the still-air estimate).
    weight: list[np.ndarray | None] = [first_weight]
    #: The pass that bounds the others, and the last path and its link times.
    ref: list[ReferencePass | None] = [reference if bounded else None]
    last: list[Any] = []  # [LevelPath, its link times]

    def solve(interval_mass_kg: np.ndarray):
        hook = FrozenLinkFuel(times, table, alt, interval_mass_kg, cost_index_kg_per_min,
                              weight[0], level_max_mass_kg)
        r, whole = ref[0], None
        if r is None and bounded and not last:  # the first pass: the merged graph bounds
            r = ref[0] = merged_reference(vp, route, hook)  # every pass
            if r is None:  # (or the whole first pass bounds those after it)
                r = ref[0] = reference_pass(vp, route, hook, prefetch)
                whole = r.path
        if whole is not None:
            lp = whole
        elif r is None:
            lp = vp.backtrack(route, *vp.sweep(route, hook, prefetch))
        else:  # the limit: the last path, or the reference's, on this pass's costs
            prev, prev_t = last if last else (r.path, times.along(r.path))
            bound = mass_pass_bound(vp, route, hook, r, hook.path_cost(
                prev, prev_t, vp.rule.change_penalty_s))
            cost, pred = vp.sweep(route, hook, prefetch, bound)
            if bound is not None and not cost[:, -1, route.dest_row].min() <= bound.limit:
                # A valid bound keeps a path within its limit: a reference that breaks its
                # premise (link times nowhere below this plan's) loses nothing but the bound.
                cost, pred = vp.sweep(route, hook, prefetch)
            lp = vp.backtrack(route, cost, pred)
        t = times.along(lp)
        last[:] = [lp, t]
        steps, lv = lp.steps, lp.levels
        assert steps is not None
        fam = g.families(steps, lp.path.rows)
        ff = hook.fuel_flow_kgps[lv[1:], steps[1:], fam]
        leg = t + penalty_s * (np.diff(lv) != 0)
        burn = burn_along(table, leg, tas[lv[1:]], alt[lv[1:]], mass_kg)
        fuel = interval_fuel_kg(n_cols, steps, burn.leg_fuel_kg)
        # The next pass's masses (as iterate_mass makes them) and their costates.
        span = np.diff(steps)
        tau = np.repeat(leg / span, span)
        lev = np.repeat(lv[1:], span)
        weight[0] = costates(table, mid_leg_masses_kg(mass_kg, fuel), tau, tas[lev],
                             alt[lev])
        return fuel, (lp, t, ff)

    it = iterate_mass(solve, mass_kg, n_cols - 1, first_masses_kg=first_masses_kg)
    lp, t, ff = it.result
    return FuelPlan(lp, t, ff, it.passes)


#: The margins of :func:`mass_pass_bound`: on the rate ratios (a link cost is a float32
#: product, 6e-8 off the exact one either way) and on the limit (sums in another order).
RATIO_MARGIN, LIMIT_RTOL = 1e-6, 1e-9


def mass_pass_bound(vp: VerticalPlanner, route: Route, hook: FrozenLinkFuel,
                    reference: ReferencePass, path_cost: float) -> SweepBound | None:
    """What bounds a sweep of :func:`plan_fuel` (any pass, or a member's) from a
    ``reference``: lower bounds of every path's cost from the origin and to the destination
    at each node, and ``path_cost``, the cost of a path the sweep could take on this sweep's
    costs (the previous pass's, or the reference's, :meth:`FrozenLinkFuel.path_cost`), as
    the limit.

    The reference's link times are nowhere above this sweep's (the same winds, or the
    fastest ends of them); the rates may differ (mass, costate). With ``rho[k]`` the least
    ratio of this sweep's rate to the reference's over the links into column k (times
    1 - 1e-6), every link into column k costs at least ``rho[k]`` times the reference's:

    - a reference with merged link costs (:func:`merged_reference`): the one-level sweeps
      forwards and backwards on those costs times ``rho`` of their column, lower bounds of
      this sweep's costs from the origin and to go at every level (one ``rho`` for every
      column, as for the reference's own pass: the reference's sweeps times it);
    - a whole 3-D reference: ``min(1, rho[1..k])`` times its cost table from the origin
      (whose level-change penalties are not scaled) and ``min(rho[k+1..])`` times its
      merged costs to go (no penalties there).

    A node whose two bounds add up to more than the limit lies on no optimal path and is
    dropped before the sweep (cost to go inf: its links are neither computed nor relaxed).
    Only the usable levels count. None (sweep unbounded) where a link unusable in the
    reference (thrust limit) is usable here; ParameterError for a reference of another
    route, grid or levels."""
    first = reference.hook
    n_cols, n_rows = route.cols.size, vp.planner.grid.lat.size
    for what, got, want in (('rates', first.rate.shape, hook.rate.shape),
                            ('costs to go', reference.go.shape, (n_cols, n_rows)),
                            ('costs from the origin', reference.cost.shape[1:],
                             (n_cols, n_rows))):
        if got != want:
            raise ParameterError(f'a reference whose {what} are of shape {got}, expected '
                                 f'{want}: the same route, grid and levels')
    usable = vp.usable(route)
    r1, r2 = first.rate[usable], hook.rate[usable]  # [usable levels, n_cols, F]
    if np.any(np.isinf(r1) & np.isfinite(r2)):
        return None
    with np.errstate(invalid='ignore', divide='ignore', over='ignore'):
        # A link the reference has free (rate 0) or unusable (inf, here too) bounds nothing.
        ratio = np.where(np.isfinite(r1) & (r1 > 0), r2 / r1, np.inf)
    col = ratio.min(axis=(0, 2))
    col = np.where(np.isfinite(col), col, 1.0) * (1.0 - RATIO_MARGIN)
    col[0] = 1.0  # (no link into the origin's column)
    limit = float(path_cost) * (1.0 + LIMIT_RTOL)
    if reference.merged is not None and np.all(col[1:] == col[1:2]):
        # One ratio for every column (the reference's own pass): its sweeps, scaled.
        first_cost, first_go = reference.cost * col[-1], reference.go * col[-1]
        before = after = np.ones(col.size)
    elif reference.merged is not None:  # (no penalties: changes are free there)
        first_cost, _, first_go = vp.merged_sweeps(route, reference.merged, col, track=False)
        first_cost = first_cost[None]
        before = after = np.ones(col.size)
    else:
        first_cost, first_go = reference.cost, reference.go
        # The table's level-change penalties are not scaled: a ratio above 1 counts as 1.
        before = np.minimum.accumulate(np.minimum(col, 1.0))  # links into columns 1..k
        after = np.r_[np.minimum.accumulate(col[::-1])[::-1][1:], 1.0]  # into k+1..
    go = np.empty((first_cost.shape[0], n_cols, n_rows))  # (one level: for every level)
    _kernels_merged.pass_bound(first_cost, first_go, before, after, limit, go)
    return SweepBound(go, limit)
