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

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels
from interval_planner.aircraft import FuelTable
from interval_planner.errors import ParameterError
from interval_planner.planner import GROUND_SPEED_MODELS, Planner, Route
from interval_planner.vertical import FROZEN_BLOCK, FrozenLinkTimes, LevelPath

__all__ = ['FrozenLinkFuel', 'costates', 'interval_fuel_kg', 'link_masses_kg',
           'link_times_along']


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
    link; :func:`costates`: what a second of it costs in fuel at the destination)."""

    block = FROZEN_BLOCK
    needs_departures = False

    def __init__(self, times: FrozenLinkTimes, table: FuelTable, alt_m: npt.ArrayLike,
                 interval_mass_kg: np.ndarray, cost_index_kg_per_min: float = 0.0,
                 interval_weight: np.ndarray | None = None):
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
        self.rate = self.fuel_flow_kgps * weight + float(cost_index_kg_per_min) / 60.0

    def fill(self, k0: int, k1: int, dep: np.ndarray | None, out: np.ndarray) -> None:
        self.times.fill(k0, k1, dep, out)
        n = k1 - k0
        part = out[:, :n]
        part[...] = (part.astype(np.float64) * self.rate[:, k0:k1, :, None]).astype(np.float32)


def link_times_along(times: FrozenLinkTimes, route: Route, level_path: LevelPath
                     ) -> np.ndarray:
    """The flight time [s] of every link of a path, at its destination's level: the float32
    time the sweep used (``_kernels.family_times`` on that link's winds), as float64."""
    planner, lp = times.planner, level_path
    g, steps, rows, levels = planner.geometry, lp.steps, lp.path.rows, lp.levels
    if steps is None:
        raise ParameterError('a level path without its sweep columns, expected one from '
                             'VerticalPlanner.backtrack')
    model = GROUND_SPEED_MODELS[planner.config.ground_speed]
    n_rows = planner.grid.lat.size
    out = np.empty(n_rows, np.float32)
    t = np.empty(len(rows) - 1)
    for q in range(len(rows) - 1):
        k0, k1, i, j, lev = (int(steps[q]), int(steps[q + 1]), int(rows[q]), int(rows[q + 1]),
                             int(levels[q + 1]))
        f = g.family[(k1 - k0, j - i)]
        out[:] = np.inf
        _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], int(g.offset[f]),
                              times.winds[lev, k0], times.winds[lev, k1],
                              float(times.tas_mps[lev]), model, times.fast, out)
        t[q] = float(out[j])
    return t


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
