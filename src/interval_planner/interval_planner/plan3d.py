"""A 3-D plan in the one request path (:mod:`interval_planner.jobs`): which requests are
3-D, their :class:`~interval_planner.flight.FlightSpec`, and the flight planner's result as
the :class:`~interval_planner.paths.TrajectoryInterval` every output reads.

The rule: a request is planned in 3-D (levels, aircraft, fuel: :func:`interval_planner.
flight.plan_flight`) when its forecast has several pressure levels, or it (or the planner's
defaults: :class:`FlightDefaults`) names an aircraft or any other 3-D field; otherwise it is
the 2-D plan, unchanged. Every value is checked by ``FlightSpec`` (one line naming it and
what is expected); nothing here checks ranges.

``settings`` of a 3-D result flown at a Mach has no ``tas_mps``/``tas_kt`` (the planner's
TAS, not flown): the TAS flown at each level is ``settings.flight.level_tas_mps`` and, per
node, each path's ``tas_mps``; one flown at a TAS has that TAS there.

The four paths of a 3-D result are those of the 2-D one: the lower (every link at its
fast interval ends) and upper (slow ends) paths of the trajectory interval, the path
planned on the ensemble-mean wind of every level and the one planned in still air, each
with its vertical profile (flight level, altitude, fuel, speed per node).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from grey_quant import WindIntervals
from interval_planner.errors import ParameterError
from interval_planner.paths import Path, TrajectoryInterval
from interval_planner.planner import Planner, PlannerConfig, result_settings
from interval_planner.scheduler import Limits, job_size, size_problem
from interval_planner.settings import MPS_PER_KT
from interval_planner.wire import FLIGHT_FIELDS, PlanRequest
from wind_ingest import WindEnsemble

__all__ = ['FlightDefaults', 'LevelStack', 'as_levels', 'ensemble_of_doc', 'flight_spec',
           'intervals_of_doc', 'is_3d', 'plan_3d', 'profile_path']

#: Stacks: the wind intervals of one forecast, a WindIntervals per pressure level.
Stack = tuple[WindIntervals, ...]


class LevelStack(tuple):
    """A forecast of several pressure levels (a WindIntervals or a WindEnsemble per level,
    pressure descending) handled as one input where one level is expected: the planner
    node's scheduler and the fleet read its forecast id, valid times, members and grid,
    which are every level's, from its first level; :func:`interval_planner.jobs.prepare`
    takes its levels."""

    __slots__ = ()

    def __new__(cls, levels):
        levels = tuple(levels)
        if not levels:
            raise ParameterError('a forecast of no levels, expected at least one')
        return super().__new__(cls, levels)

    def __getattr__(self, name: str) -> Any:
        if name.startswith('__'):  # copy and the Dask transport ask for hooks: not the levels'
            raise AttributeError(name)
        return getattr(tuple.__getitem__(self, 0), name)

    def __reduce__(self):
        return (LevelStack, (tuple(self),))

    @property
    def levels_pa(self) -> list[float | None]:
        """Every level's pressure [Pa]."""
        return [level.level_pa for level in self]


def as_levels(winds: Sequence[Any]) -> Any:
    """One level as itself (the 2-D plan takes it), several as a :class:`LevelStack`."""
    winds = tuple(winds)
    return winds[0] if len(winds) == 1 else LevelStack(winds)


@dataclass(frozen=True)
class FlightDefaults:
    """What a request that leaves a 3-D field out takes (the planner node's parameters,
    the command line's options); None: the flight planner's own default. A default
    ``aircraft`` makes every request 3-D."""

    aircraft: str | None = None
    mach: float | None = None
    mass_kg: float | None = None
    objective: str | None = None
    cost_index_kg_per_min: float | None = None
    fl_min: int | None = None
    fl_max: int | None = None
    fl_step: int | None = None
    level_rule: str | None = None

    def __post_init__(self):
        assert tuple(f.name for f in dataclasses.fields(self)) == tuple(FLIGHT_FIELDS)


def intervals_of_doc(doc: dict) -> Any:
    """The wind intervals of a WindIntervalGrid document: of one level a WindIntervals (the
    2-D plan's input, as before), of several a :class:`LevelStack`."""
    from grey_quant.wire import doc_to_stack

    return as_levels(doc_to_stack(doc))


def ensemble_of_doc(doc: dict) -> Any:
    """The ensemble of an EnsembleWindGrid document: of one level a WindEnsemble, of
    several a :class:`LevelStack`."""
    from wind_ingest.wire import doc_to_stack

    return as_levels(doc_to_stack(doc))


def is_3d(request: PlanRequest, winds: WindIntervals | Sequence[WindIntervals],
          defaults: FlightDefaults | None = None) -> bool:
    """Whether ``request`` on ``winds`` (one level, or a stack) is planned in 3-D (the
    module's rule)."""
    levels = 1 if isinstance(winds, WindIntervals) else len(winds)
    return (levels > 1 or bool(request.flight_fields)
            or (defaults is not None and defaults.aircraft is not None))


def flight_spec(request: PlanRequest, config: PlannerConfig,
                defaults: FlightDefaults | None = None) -> Any:
    """The FlightSpec of a 3-D request: its fields over ``defaults``. The speed: the
    request's Mach and TAS as given (both: FlightSpec refuses the pair); neither: with an
    aircraft the default Mach (the type's cruise Mach), without one ``config``'s TAS.

    Raises
    ------
    ParameterError
        What FlightSpec refuses, one line naming the value and what is expected.
    """
    from interval_planner.flight import FlightSpec

    d = defaults or FlightDefaults()
    given = {name: getattr(request, name) if getattr(request, name) is not None
             else getattr(d, name) for name in FLIGHT_FIELDS}
    aircraft = given['aircraft']
    mach = request.mach
    tas = None if request.tas_mps is None else float(request.tas_mps)
    if mach is None and tas is None:
        if aircraft is None:
            tas = float(config.tas_mps)
        else:
            mach = d.mach
    kwargs: dict[str, Any] = {
        'aircraft': aircraft, 'mach': mach, 'tas_mps': tas, 'mass_kg': given['mass_kg'],
        'objective': given['objective'] or 'time',
        'cost_index_kg_per_min': (0.0 if given['cost_index_kg_per_min'] is None
                                  else given['cost_index_kg_per_min']),
        'fl_min': given['fl_min'], 'fl_max': given['fl_max'],
        'allowed': given['level_rule'] or 'any'}
    if given['fl_step'] is not None:
        kwargs['fl_step'] = given['fl_step']
    return FlightSpec(**kwargs)


#: Passes of the mass iteration a fuel or cost plan is sized for (its plans converge in 3 or
#: 4 on the tests' flights; :func:`~interval_planner.aircraft.iterate_mass` allows 20).
SIZE_MASS_PASSES = 4


def flight_level_count(stack: Sequence[WindIntervals], spec: Any) -> int:
    """How many flight levels ``spec`` plans ``stack`` on: the flight planner's own rule
    (:func:`interval_planner.flight.plan_flight`, step 1: the fuel table's floor, the
    rounding of the lowest level to FL10, the type's ceiling, ``fl_step``), so that a job
    is sized by the levels it will plan. One line (ParameterError) where no level is left,
    as planning would say."""
    from interval_planner.flight import _planning_levels

    return len(_planning_levels(stack, spec)[0])


def size_problem_3d(limits: Limits, grid: Any, config: PlannerConfig, n_members: int,
                    n_steps: int, n_levels: int, objective: str) -> str | None:
    """Why a 3-D job exceeds a limit, or None (one line, naming the value, the limit and
    its parameter): the 2-D job's estimate (:func:`~interval_planner.scheduler.job_size`,
    four sweeps and the members') times the flight levels, its link evaluations also times
    :data:`SIZE_MASS_PASSES` for fuel and cost. An upper estimate, not measured against
    the peak memory as the 2-D one is: every level's sweep tables are held at once, the
    link geometry is not (it is counted once per level)."""
    problem = size_problem(limits, grid, config, n_members, n_steps)
    if problem is not None and 'max_grid_nodes' in problem:
        return problem
    size = job_size(grid, config, n_members, n_steps)
    memory = size.memory_bytes * n_levels
    links = size.link_evaluations * n_levels * (1 if objective == 'time' else SIZE_MASS_PASSES)
    if memory > limits.max_job_bytes:
        return (f'estimated memory {memory / 2**20:.3g} MiB ({n_levels} flight levels), '
                f'expected at most {limits.max_job_bytes / 2**20:.3g} MiB (max_job_mb)')
    if links > limits.max_link_evaluations:
        return (f'estimated {links:.3g} link evaluations ({n_levels} flight levels, '
                f'objective {objective}), expected at most '
                f'{limits.max_link_evaluations:.3g} (max_job_links)')
    return None


def _with_winds(iv: WindIntervals, east: np.ndarray, north: np.ndarray) -> WindIntervals:
    """``iv`` with one deterministic wind (its interval ends and mean all that wind)."""
    return dataclasses.replace(iv, east_lo_mps=east, east_hi_mps=east, north_lo_mps=north,
                               north_hi_mps=north, east_mean_mps=east, north_mean_mps=north)


def mean_stack(stack: Sequence[WindIntervals]) -> Stack:
    """Every level's ensemble-mean wind as a deterministic stack."""
    return tuple(_with_winds(iv, iv.east_mean_mps, iv.north_mean_mps) for iv in stack)


def calm_stack(stack: Sequence[WindIntervals]) -> Stack:
    """The stack's levels in still air (their temperatures kept)."""
    return tuple(_with_winds(iv, np.zeros_like(iv.east_mean_mps),
                             np.zeros_like(iv.north_mean_mps)) for iv in stack)


def baselines(stack: Sequence[WindIntervals]) -> tuple[WindEnsemble, ...]:
    """The mean-wind and still-air baselines of a frozen stack as a two-member ensemble per
    level (member 0: the mean wind, member 1: no wind; the temperature the intervals'), so
    that one :func:`~interval_planner.flight_members.plan_members_3d` sweeps each once."""
    out = []
    for iv in stack:
        east, north = iv.east_mean_mps[:, None], iv.north_mean_mps[:, None]
        t = getattr(iv, 'temperature_k', None)
        out.append(WindEnsemble(
            iv.lat_deg, iv.lon_deg, np.concatenate([east, np.zeros_like(east)], axis=1),
            np.concatenate([north, np.zeros_like(north)], axis=1), iv.valid_times,
            level_pa=iv.level_pa, forecast_id=iv.forecast_id,
            temperature_k=None if t is None else np.repeat(t[:, None], 2, axis=1)))
    return tuple(out)


def _array(values: Any) -> np.ndarray | None:
    return None if values is None else np.asarray(values, dtype=np.float64)


def profile_path(flight_path: Any) -> Path:
    """A :class:`~interval_planner.flight.FlightPath` as a :class:`Path` with its vertical
    profile: the flight time (not the objective's cost) and the time over each node."""
    level_path = flight_path.level_path
    path = level_path.path
    times = flight_path.node_time_s
    return dataclasses.replace(
        path, time_s=float(flight_path.time_s), node_time_s=_array(times),
        flight_level=np.asarray(level_path.flight_levels, dtype=np.int64),
        altitude_m=_array(flight_path.altitude_m), fuel_kg=_array(flight_path.fuel_kg),
        tas_mps=_array(flight_path.tas_mps), mach=_array(flight_path.mach))


def flight_settings(spec: Any, paths: Sequence[Path], flight: dict) -> dict:
    """What a 3-D result's ``settings`` add: the flight planner's settings (``flight``),
    the spec, and the fuel: the trip fuel the largest of the four filed paths' (lower,
    upper, mean wind, no wind: it covers every wind of the interval and both baselines),
    its contingency and final reserve (``fuel_breakdown``,
    :mod:`interval_planner.aircraft.reserves`: held, and checked against the MLW, at the
    heaviest landing mass, the initial mass less the least of their trips) and the block
    fuel, their sum (no taxi, alternate or extra fuel)."""
    fuel = [p.fuel_total_kg for p in paths if p.fuel_total_kg is not None]
    out = {'plan_3d': True, 'aircraft': spec.aircraft, 'mach': spec.mach,
           'objective': spec.objective,
           'cost_index_kg_per_min': float(spec.cost_index_kg_per_min),
           'level_rule': spec.allowed, 'flight': flight}
    if flight.get('mass_kg') is not None:
        out['mass_kg'] = flight['mass_kg']
    elif getattr(spec, 'mass_kg', None) is not None:
        out['mass_kg'] = float(spec.mass_kg)
    if fuel and spec.aircraft is not None and out.get('mass_kg') is not None:
        from interval_planner.aircraft.reserves import (
            fuel_breakdown,
            holding_warnings,
            mass_warnings,
        )

        breakdown = fuel_breakdown(spec.aircraft, float(max(fuel)), float(out['mass_kg']),
                                   float(min(fuel)))
        out['fuel_breakdown'] = breakdown.as_dict()
        out['block_fuel_kg'] = breakdown.block_kg
        flight.setdefault('warnings', []).extend(mass_warnings(spec.aircraft, breakdown)
                                                 + holding_warnings(spec.aircraft, breakdown))
    return out


def plan_3d(stack: Sequence[WindIntervals], spec: Any, origin: Sequence[float],
            destination: Sequence[float], config: PlannerConfig, planner: Planner,
            departure: datetime | None, requested: tuple[Sequence[float], Sequence[float]],
            window_deg: list[float] | None = None, ensemble: Any = None) -> TrajectoryInterval:
    """The 3-D trajectory interval of ``stack`` (cut to the route, ``planner`` built for
    its grid), with the mean-wind and no-wind paths, as a TrajectoryInterval.

    ``ensemble`` (a WindEnsemble per level) adds a 3-D path per member.

    Raises
    ------
    PlannerError
        What :func:`interval_planner.flight.plan_flight` refuses or cannot plan.
    """
    from interval_planner import flight, flight_members

    stack = tuple(stack)
    if not stack:
        raise ParameterError('a forecast of no levels, expected at least one')
    frozen = stack[0].n_steps == 1
    when = None if frozen else departure
    def planned(levels: Sequence[WindIntervals]) -> Any:
        return flight.plan_flight(levels, spec, origin, destination, config, planner, when)

    interval = planned(stack)
    if frozen:  # one sweep each (a plan in time: the time objective, each its own plan)
        mean, calm = flight_members.plan_members_3d(baselines(stack), spec, origin, destination,
                                            config, planner)
    else:
        mean, calm = planned(mean_stack(stack)).lower, planned(calm_stack(stack)).lower
    lower, upper, mean_path, calm_path = (profile_path(p) for p in (
        interval.lower, interval.upper, mean, calm))
    paths = [lower, upper, mean_path, calm_path]
    members = None
    if ensemble is not None:
        members = tuple(profile_path(p) for p in flight_members.plan_members_3d(
            ensemble, spec, origin, destination, config, planner, when))
    route = planner.route(origin, destination)
    settings = result_settings(planner, route, stack[0], requested, window_deg)
    settings.update(flight_settings(spec, paths, dict(interval.settings)))
    settings['levels_pa'] = [iv.level_pa for iv in stack]
    if spec.mach is not None:  # a Mach flown: its TAS is per level (flight.level_tas_mps),
        settings.pop('tas_mps', None)  # not the config's, which was not flown
        settings.pop('tas_kt', None)
    else:  # the TAS flown at every level
        settings['tas_mps'] = float(spec.tas_mps)
        settings['tas_kt'] = float(spec.tas_mps) / MPS_PER_KT
    return TrajectoryInterval(lower, upper, mean_path, calm_path, members, settings)
