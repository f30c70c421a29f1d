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

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels_3d
from interval_planner.aircraft import (
    AircraftError,
    FuelTable,
    burn_along,
    iterate_mass,
    mid_leg_masses_kg,
)
from interval_planner.errors import ParameterError
from interval_planner.geodesy import great_circle_distance_m
from interval_planner.link_costs import FROZEN_BLOCK, FrozenLinkTimes, LinkCosts
from interval_planner.planner import Planner, Route
from interval_planner.vertical import LevelPath, VerticalPlanner

__all__ = ['FrozenLinkFuel', 'FuelPlan', 'ThrustLimited', 'costates', 'interval_fuel_kg',
           'link_masses_kg', 'plan_fuel', 'still_air_masses_kg',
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
        n_cols, n_fam = self.link_mass_kg.shape
        m = np.broadcast_to(self.link_mass_kg[None], (tas.size, n_cols, n_fam))
        v = np.broadcast_to(tas[:, None, None], m.shape)
        h = np.broadcast_to(alt[:, None, None], m.shape)
        #: [L, n_cols, F]: the fuel flow of each link [kg/s] at its mass.
        self.fuel_flow_kgps = table.fuel_flow_kgps(m, v, h)
        weight = 1.0 if interval_weight is None else link_masses_kg(
            times.planner, interval_weight)[None]
        #: [L, n_cols, F]: each link's rate [kg/s]: its fuel flow times its weight (the
        #: costate, :func:`costates`), plus the cost index.
        rate = self.fuel_flow_kgps * weight + float(cost_index_kg_per_min) / 60.0
        if level_max_mass_kg is not None:  # links the thrust cannot fly: unusable
            rate = rate * thrust_factor(self.link_mass_kg, level_max_mass_kg)
        self.rate = np.ascontiguousarray(rate)

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray) -> None:
        self.times.fill(k0, k1, dep, out, lo, hi)
        _kernels_3d.scale_costs(out, self.rate, k0, k1 - k0)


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
        self.inner, self.block = inner, inner.block
        self.needs_departures = inner.needs_departures
        self.factor = np.ascontiguousarray(thrust_factor(
            link_masses_kg(planner, interval_mass_kg), level_max_mass_kg))

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray, lo: np.ndarray,
             hi: np.ndarray) -> None:
        self.inner.fill(k0, k1, dep, out, lo, hi)
        _kernels_3d.scale_costs(out, self.factor, k0, k1 - k0)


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
        if best is None or burn.fuel_kg < best.fuel_kg:
            best = burn
    return None if best is None else mid_leg_masses_kg(mass_kg, best.leg_fuel_kg)


@dataclass(frozen=True, eq=False)
class FuelPlan:
    """What :func:`plan_fuel` found: the path, each link's flight time [s] (no penalty)
    and fuel flow at the last pass's profile [kg/s], and the passes."""

    level_path: LevelPath
    link_times_s: np.ndarray
    fuel_flow_kgps: np.ndarray
    passes: int


def plan_fuel(vp: VerticalPlanner, route: Route, times: FrozenLinkTimes, table: FuelTable,
              alt_m: np.ndarray, mass_kg: float, cost_index_kg_per_min: float = 0.0,
              penalty_s: float = 0.0, first_masses_kg: np.ndarray | None = None,
              prefetch: bool = False, level_max_mass_kg: np.ndarray | None = None
              ) -> FuelPlan:
    """The fuel (CI 0) or cost plan on frozen winds: the sweep with :class:`FrozenLinkFuel`
    at a mass profile iterated by :func:`~interval_planner.aircraft.iterate_mass` (until the
    fuel changes by under 0.1 %), each link weighted by its costate on the previous pass's
    path.

    Each pass's fuel, and the next pass's profile and costates, are its path flown by
    :func:`burn_along` (RK4, level-change penalties flown at the new level), not the
    sweep's estimate at the profile it was costed at: the profile is then the path's own,
    and a pass whose path burns what the previous one's did (0.1 %) ends the iteration.
    ``first_masses_kg`` (default :func:`still_air_masses_kg`) is the first pass's profile;
    ``prefetch`` as :meth:`VerticalPlanner.sweep`'s; ``level_max_mass_kg`` as
    :class:`FrozenLinkFuel`'s (the thrust limit).
    """
    n_cols = route.cols.size
    g = times.planner.geometry
    tas = times.tas_mps
    alt = np.asarray(alt_m, dtype=np.float64)
    weight: list[np.ndarray | None] = [None]  # the costates of the previous pass's path
    if first_masses_kg is None:
        first_masses_kg = still_air_masses_kg(times.planner, route, tas, table, alt,
                                              vp.usable(route), mass_kg)

    def solve(interval_mass_kg: np.ndarray):
        hook = FrozenLinkFuel(times, table, alt, interval_mass_kg, cost_index_kg_per_min,
                              weight[0], level_max_mass_kg)
        lp = vp.backtrack(route, *vp.sweep(route, hook, prefetch))
        t = times.along(lp)
        steps, lv = lp.steps, lp.levels
        assert steps is not None
        fam = np.array([g.family[(int(b - a), int(j - i))] for a, b, i, j in
                        zip(steps[:-1], steps[1:], lp.path.rows[:-1], lp.path.rows[1:],
                            strict=True)], np.int64)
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
