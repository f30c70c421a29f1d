"""One request planned on one forecast: what the planner node runs, in its own process or on
a Dask worker (no ROS here).

The rule of time: a forecast of one valid time is planned as the paper does, on that frozen
wind (a request's departure is recorded, not checked); a forecast of several valid times is
planned in time (:mod:`interval_planner.timed`) from the request's ``departure_time``, else
the node's default departure, else the forecast's first valid time. A departure outside
the forecast's valid times is refused with the range it covers.

Global and large grids are cut to the route first (:func:`interval_planner.area.fit_to_route`,
every step alike), and the job's size is checked against the limits on the cut grid, before
any planning.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from grey_quant import WindIntervals
from interval_planner.area import fit_to_route
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.plan3d import (
    FlightDefaults,
    flight_level_count,
    flight_spec,
    is_3d,
    plan_3d,
    size_problem_3d,
)
from interval_planner.planner import Planner, PlannerConfig, TrajectoryInterval, plan
from interval_planner.scheduler import Limits, size_problem
from interval_planner.timed import plan_in_time
from interval_planner.wire import PlanRequest
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.times import departure_for, iso_z

__all__ = ['PlannerCache', 'Prepared', 'departure_of', 'plan_prepared', 'plan_request',
           'prepare', 'request_config']


class PlannerCache:
    """Planners kept for reuse, one per wind grid and planning-grid setting (the Shepard
    tables and link geometry are built once), the least recently used dropped first."""

    def __init__(self, size: int = 4):
        self.size = max(1, size)
        self._planners: OrderedDict[tuple, Planner] = OrderedDict()

    def get(self, lat_deg: np.ndarray, lon_deg: np.ndarray, config: PlannerConfig) -> Planner:
        key = (lat_deg.tobytes(), lon_deg.tobytes(), config.grid_key)
        planner = self._planners.pop(key, None)
        if planner is None:
            planner = Planner(lat_deg, lon_deg, config)
        self._planners[key] = planner
        while len(self._planners) > self.size:
            self._planners.popitem(last=False)
        return planner


def request_config(config: PlannerConfig, request: PlanRequest) -> PlannerConfig:
    """``config`` with what a request sets itself: its TAS and ground-speed model."""
    changes: dict[str, Any] = {}
    if request.tas_mps is not None:
        changes['tas_mps'] = float(request.tas_mps)
    if request.ground_speed:
        changes['ground_speed'] = request.ground_speed
    return dataclasses.replace(config, **changes) if changes else config


@dataclass(frozen=True, eq=False)
class Prepared:
    """A request made ready to plan: its configuration, its departure by the rule of time,
    its winds cut to the route (every step alike), checked against the limits."""

    request: PlanRequest
    config: PlannerConfig
    #: The departure planned from (None: a frozen forecast and no departure asked for).
    departure: datetime | None
    #: The forecast's valid times (as given, before the cut).
    valid_times: list[datetime | None]
    intervals: WindIntervals
    ensemble: WindEnsemble | None
    #: The route's ends in the cut grid's longitudes.
    origin: tuple[float, float]
    destination: tuple[float, float]
    #: The window the winds were cut to [lat_min, lat_max, lon_min, lon_max], or None.
    window_deg: list[float] | None
    #: A 3-D plan (:mod:`interval_planner.plan3d`): every level's winds cut to the route
    #: (``intervals`` is the first), and its FlightSpec; None for a 2-D plan.
    levels: tuple[WindIntervals, ...] | None = None
    spec: Any = None
    #: A 3-D plan's ensemble, a WindEnsemble per level (member paths), or None.
    ensembles: tuple[WindEnsemble, ...] | None = None

    @property
    def requested(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The route's ends as the request gave them."""
        return tuple(self.request.origin_deg), tuple(self.request.destination_deg)

    @property
    def in_time(self) -> bool:
        return self.intervals.in_time

    def request_settings(self) -> dict:
        """What a result's ``settings`` echo of the request: its ends' airport codes
        (``origin_code``, ``destination_code``, where given as codes), and
        :meth:`time_settings`."""
        settings = {f'{end}_code': code for end, code in (
            ('origin', self.request.origin_code),
            ('destination', self.request.destination_code)) if code is not None}
        return {**settings, **self.time_settings()}

    def time_settings(self) -> dict:
        """What ``settings`` say of time: the valid times, the departure, the time model."""
        settings: dict = {'valid_times': [None if t is None else t.isoformat()
                                          for t in self.valid_times]}
        if self.departure is not None:
            settings['departure_time'] = self.departure.isoformat()
        settings['time_model'] = 'in_time' if self.in_time else 'frozen'
        return settings


def departure_of(request: PlanRequest, intervals: WindIntervals,
                 default: datetime | None = None) -> datetime | None:
    """The departure a request is planned from (:func:`wind_ingest.times.departure_for`);
    ParameterError for one outside a forecast of several valid times. ``default`` (the
    node's ``default_departure``) stands in for a missing departure in time only: on a frozen
    forecast a request without one records none, as ``plan`` and ``fleet`` do."""
    if request.departure_time is None and intervals.in_time:
        request_departure = default
    else:
        request_departure = request.departure_time
    try:
        return departure_for(intervals.valid_times, request_departure, intervals.forecast_id)
    except EnsembleError as exc:
        raise ParameterError(str(exc)) from None


def prepare(request: PlanRequest, intervals: WindIntervals | Sequence[WindIntervals],
            config: PlannerConfig, ensemble: WindEnsemble | Sequence[WindEnsemble] | None = None,
            default_departure: datetime | None = None, limits: Limits | None = None,
            flight_defaults: FlightDefaults | None = None) -> Prepared:
    """Everything decided before planning: the request's configuration (its TAS and
    ground-speed model over ``config``), the departure (the rule of time), the winds cut to
    the route, and the job's size against ``limits``.

    ``intervals`` is one level's wind intervals, or a forecast of several pressure levels
    (a WindIntervals per level, ``ensemble`` then a WindEnsemble per level or None): a
    request on several levels, or with a 3-D field of its own or of ``flight_defaults``,
    is planned in 3-D (:mod:`interval_planner.plan3d`), its FlightSpec checked here.

    Raises
    ------
    PlannerError
        Valid times of ensemble and intervals that differ, a departure outside the forecast,
        a route the grid does not cover the shorter way, a limit; the message says why.
    """
    stack = (intervals,) if isinstance(intervals, WindIntervals) else tuple(intervals)
    ensembles = (None if ensemble is None else (ensemble,) if isinstance(
        ensemble, WindEnsemble) else tuple(ensemble))
    if not stack:
        raise ParameterError('a forecast of no levels, expected at least one')
    if ensembles is not None and len(ensembles) != len(stack):
        raise ParameterError(f'an ensemble of {len(ensembles)} levels for intervals of '
                             f'{len(stack)}, expected the same levels')
    config = request_config(config, request)
    if is_3d(request, stack, flight_defaults):
        return _prepare_3d(request, stack, config, ensembles, default_departure, limits,
                           flight_defaults)
    intervals, ensemble = stack[0], None if ensembles is None else ensembles[0]
    if ensemble is not None and ensemble.valid_times != intervals.valid_times:
        raise ParameterError(f'the ensemble of {ensemble.forecast_id} has valid times '
                             f'{[iso_z(t) for t in ensemble.valid_times]}, its intervals '
                             f'{[iso_z(t) for t in intervals.valid_times]}')
    departure = departure_of(request, intervals, default_departure)
    fit = fit_to_route(intervals, request.origin_deg, request.destination_deg, ensemble,
                       config.route_margin_deg)
    cut, cut_ensemble = fit.intervals, fit.ensemble
    if limits is not None:
        problem = size_problem(limits, cut, config,
                               0 if cut_ensemble is None else cut_ensemble.n_members,
                               cut.n_steps)
        if problem is not None:
            raise PlannerError(f'refused before planning: {problem}')
    window = fit.window
    return Prepared(request, config, departure, list(intervals.valid_times), cut,
                    cut_ensemble, fit.origin, fit.destination,
                    None if window is None else [window.lat_min, window.lat_max,
                                                 window.lon_min, window.lon_max])


def _prepare_3d(request: PlanRequest, stack: tuple[WindIntervals, ...], config: PlannerConfig,
                ensembles: tuple[WindEnsemble, ...] | None,
                default_departure: datetime | None, limits: Limits | None,
                defaults: FlightDefaults | None) -> Prepared:
    """:func:`prepare` of a 3-D request: its FlightSpec, every level cut to the route alike
    (the ensembles too), the size of one level's plan against ``limits``."""
    spec = flight_spec(request, config, defaults)
    departure = departure_of(request, stack[0], default_departure)
    fits = [fit_to_route(iv, request.origin_deg, request.destination_deg,
                         None if ensembles is None else ensembles[k], config.route_margin_deg)
            for k, iv in enumerate(stack)]
    fit = fits[0]
    if limits is not None:
        problem = size_problem_3d(limits, fit.intervals, config, 0 if ensembles is None
                                  else ensembles[0].n_members, fit.intervals.n_steps,
                                  flight_level_count([f.intervals for f in fits], spec),
                                  spec.objective)
        if problem is not None:
            raise PlannerError(f'refused before planning: {problem}')
    window = fit.window
    cut_ensembles = (None if ensembles is None
                     else tuple(f.ensemble for f in fits if f.ensemble is not None))
    return Prepared(request, config, departure, list(stack[0].valid_times), fit.intervals,
                    None, fit.origin, fit.destination,
                    None if window is None else [window.lat_min, window.lat_max,
                                                 window.lon_min, window.lon_max],
                    tuple(f.intervals for f in fits), spec, cut_ensembles)


def plan_prepared(job: Prepared, planners: PlannerCache | None = None,
                  progress: Callable[[int, int], object] | None = None) -> TrajectoryInterval:
    """Plan a prepared request: on its one frozen step, or in time from its departure; in
    3-D on its levels (:func:`interval_planner.plan3d.plan_3d`)."""
    planners = PlannerCache() if planners is None else planners
    iv = job.intervals
    planner = planners.get(iv.lat_deg, iv.lon_deg, job.config)
    if job.levels is not None:
        result = plan_3d(job.levels, job.spec, job.origin, job.destination, job.config,
                         planner, job.departure, job.requested, job.window_deg,
                         job.ensembles)
    elif not job.in_time:
        result = plan(iv, job.origin, job.destination, job.config, ensemble=job.ensemble,
                      planner=planner, progress=progress, requested=job.requested,
                      window_deg=job.window_deg)
    else:
        assert job.departure is not None  # the rule of time gives one for several steps
        result = plan_in_time(iv, job.departure, job.origin,
                              job.destination, job.config, planner, job.ensemble,
                              requested=job.requested, window_deg=job.window_deg)
    result.settings.update(job.request_settings())
    return result


def plan_request(request: PlanRequest, intervals: WindIntervals | Sequence[WindIntervals],
                 config: PlannerConfig,
                 ensemble: WindEnsemble | Sequence[WindEnsemble] | None = None,
                 planners: PlannerCache | None = None,
                 default_departure: datetime | None = None, limits: Limits | None = None,
                 progress: Callable[[int, int], object] | None = None,
                 flight_defaults: FlightDefaults | None = None) -> TrajectoryInterval:
    """Plan ``request`` on ``intervals`` (member paths too with ``ensemble``): the one request
    path of the node (local and on Dask), ``plan`` and ``fleet``.

    ``config`` is the planner's; the request's TAS and ground-speed model override it.
    ``intervals`` of several levels (and a request with a 3-D field, or ``flight_defaults``
    with an aircraft) are planned in 3-D, see :func:`prepare`.
    The result's ``settings`` carry ``departure_time`` (where there is one),
    ``valid_times`` and ``time_model``; a plan in time also its steps and
    ``held_last_step``; an end given as an airport code its code (``origin_code``,
    ``destination_code``).

    Raises
    ------
    PlannerError
        Refused before planning (a limit, a departure outside the forecast, a route the
        grid does not cover the shorter way), or unplannable; the message says why.
    """
    return plan_prepared(prepare(request, intervals, config, ensemble, default_departure,
                                 limits, flight_defaults), planners, progress)
