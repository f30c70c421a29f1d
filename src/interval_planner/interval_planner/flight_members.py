"""The probability method in 3-D: every member's own optimum (:func:`plan_members_3d`), on
the setup of :func:`interval_planner.flight.plan_flight` (the same levels, TAS per level and
climb limits: the ensemble's). The members' sweeps are bounded (docs/method.md "Bounded
sweeps"): for the time objective those after the first
(:meth:`~interval_planner.vertical.VerticalPlanner.solve_bounded`), for fuel and cost every
pass of every member, by one whole sweep on the members' hull
(:func:`~interval_planner.fuel_costs.mass_pass_bound`): the same paths to the bit, a
fraction of the work."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime

import numpy as np

from interval_planner._validation import check_ensemble
from interval_planner.flight import (
    FlightSpec,
    _as_list,
    _flight_path,
    _in_time_objective,
    _leg_times,
    _level_max_mass,
    _link_times,
    _one_line,
    _prepare,
    _Setup,
    _solve_all,
    _steps,
    _time_limited,
)
from interval_planner.flight_path import FlightPath
from interval_planner.fuel_costs import (
    FrozenLinkFuel,
    ReferencePass,
    first_profile,
    reference_pass,
)
from interval_planner.link_costs import LinkCosts
from interval_planner.planner import Planner, PlannerConfig, WindBound
from interval_planner.timed import WindSeries
from wind_ingest import WindEnsemble

__all__ = ['plan_members_3d']


def plan_members_3d(stack: Sequence[WindEnsemble], spec: FlightSpec,
                    origin: Sequence[float], destination: Sequence[float],
                    config: PlannerConfig | None = None, planner: Planner | None = None,
                    departure: datetime | None = None) -> tuple[FlightPath, ...]:
    """Every member's own 3-D optimum for ``spec`` (the probability method per member, in
    3-D): the ensemble's pressure levels interpolated as :func:`plan_flight`'s, each
    member's winds deterministic, the same TAS per level; frozen on one valid time, in time
    from ``departure`` on several (the time objective, as :func:`plan_flight`).

    Raises
    ------
    ParameterError
        As :func:`plan_flight`.
    """
    levels_in = []
    for e in _as_list(stack):
        checked = check_ensemble(e)
        _one_line(checked is not None, 'a forecast level is None, expected a WindEnsemble')
        levels_in.append(checked)
    setup = _prepare(levels_in, spec, origin, destination, config, planner)
    first = setup.levels[0]
    step_s = _steps(first, departure)
    if step_s is None:
        return tuple(_solve_members(setup, [[WindBound.member(e, m) for e in setup.levels]
                                            for m in range(first.n_members)]))
    _in_time_objective(spec, step_s)
    series = [[WindSeries(step_s, tuple(WindBound.member(e, m, k) for k in range(e.n_steps)))
               for e in setup.levels] for m in range(first.n_members)]
    with ThreadPoolExecutor(1) as pool:  # the bound beside the first member's sweep
        go = pool.submit(_hull_costs_to_go, setup, range(first.n_steps)).result \
            if first.n_members >= 3 else None
        paths, _ = setup.vp.solve_in_time(setup.route, series, setup.tas_mps,
                                          wrap=_time_limited(setup), go_cost=go)
    return tuple(_flight_path(setup, lp, _leg_times(lp), lp.time_s, None) for lp in paths)


def _solve_members(setup: _Setup, members: Sequence[Sequence[WindBound]]
                   ) -> list[FlightPath]:
    """Every member's own frozen plan, as :func:`_solve_all`'s, from three members on
    bounded by the members' hull (the same paths and times, a fraction of the work): for
    the time objective the sweeps after the first (:meth:`VerticalPlanner.solve_bounded`,
    :func:`_hull_costs_to_go`), for fuel and cost each pass (:func:`_hull_reference`)."""
    if len(members) < 3:
        return _solve_all(setup, members, share=False)
    if setup.spec.objective != 'time':
        return _solve_all(setup, members, share=False, reference=_hull_reference(setup))
    wrap = _time_limited(setup)

    def maker(bounds: Sequence[WindBound]) -> Callable[[], LinkCosts]:
        def make() -> LinkCosts:
            times = _link_times(setup, bounds, None)
            return times if wrap is None else wrap(times)
        return make

    with ThreadPoolExecutor(1) as pool:
        go = pool.submit(_hull_costs_to_go, setup, [0])
        paths = setup.vp.solve_bounded(setup.route, [maker(b) for b in members], go.result)
    return [_flight_path(setup, lp, _leg_times(lp), lp.time_s, None) for lp in paths]


def _hull(setup: _Setup, steps: Sequence[int]) -> list[WindBound]:
    """The members' hull over the ``steps``, per level: per coarse node and component
    their least and largest wind, each link at its fastest ends. No member's link is faster
    (the interpolation and the link time are monotone float32 operations; in time a wind
    is a blend of two steps)."""
    hull = []
    for e in setup.levels:
        north, east = e.north_mps[list(steps)], e.east_mps[list(steps)]
        hull.append(WindBound(north.min(axis=(0, 1)), north.max(axis=(0, 1)),
                              east.min(axis=(0, 1)), east.max(axis=(0, 1)), True))
    return hull


def _hull_costs_to_go(setup: _Setup, steps: Sequence[int]) -> np.ndarray:
    """A lower bound of every node's time to the destination in every member's winds at
    any time between the ``steps``: :meth:`VerticalPlanner.costs_to_go` on the members'
    hull (:func:`_hull`)."""
    return setup.vp.costs_to_go(setup.route, _link_times(setup, _hull(setup, steps), None))


def _hull_reference(setup: _Setup) -> ReferencePass:
    """What bounds every member's fuel or cost sweeps (:func:`~interval_planner.fuel_costs.
    mass_pass_bound`): the whole sweep on the members' hull (:func:`_hull`: no member's link
    time is below its) at the members' first mass profile and costates
    (:func:`~interval_planner.fuel_costs.first_profile`, the same for every member), its
    cost blocks filled beside it."""
    spec, table = setup.spec, setup.table
    assert table is not None and spec.mass_kg is not None
    times = _link_times(setup, _hull(setup, [0]), None)
    masses, weight = first_profile(setup.vp, setup.route, times, table, setup.alt_m,
                                   spec.mass_kg)
    if masses is None:  # (plan_fuel's first pass then flies the initial mass)
        masses = np.full(setup.route.cols.size - 1, float(spec.mass_kg))
    ci = spec.cost_index_kg_per_min if spec.objective == 'cost' else 0.0
    hook = FrozenLinkFuel(times, table, setup.alt_m, masses, ci, weight,
                          _level_max_mass(setup))
    return reference_pass(setup.vp, setup.route, hook, prefetch=True)
