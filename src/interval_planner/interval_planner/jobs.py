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

from collections import OrderedDict
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from grey_quant import IntervalSeries
from interval_planner.area import fit_to_route
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.planner import Planner, PlannerConfig, TrajectoryInterval, plan
from interval_planner.scheduler import Limits, size_problem
from interval_planner.timed import plan_in_time
from interval_planner.wire import PlanRequest
from wind_ingest import ForecastSeries
from wind_ingest.series import departure_outside, iso_z

__all__ = ['PlannerCache', 'departure_of', 'plan_request']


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


@dataclass(frozen=True)
class _Fit:
    intervals: IntervalSeries
    ensemble: ForecastSeries | None
    origin: tuple[float, float]
    destination: tuple[float, float]
    window: list[float] | None


def _fit(request: PlanRequest, intervals: IntervalSeries, ensemble: ForecastSeries | None,
         margin_deg: float) -> _Fit:
    """Every step cut to the request's route (the same window: the steps share a grid)."""
    fits = [fit_to_route(iv, request.origin_deg, request.destination_deg,
                         None if ensemble is None else ensemble.steps[k], margin_deg)
            for k, iv in enumerate(intervals.steps)]
    first = fits[0]
    window = first.window
    return _Fit(IntervalSeries(tuple(f.intervals for f in fits)),
                None if ensemble is None else ForecastSeries(tuple(
                    f.ensemble for f in fits if f.ensemble is not None)),
                first.origin, first.destination,
                None if window is None else [window.lat_min, window.lat_max,
                                             window.lon_min, window.lon_max])


def departure_of(request: PlanRequest, intervals: IntervalSeries,
                 default: datetime | None = None) -> datetime | None:
    """The departure a request is planned from (the module's rule); ParameterError for one
    outside a forecast of several valid times."""
    departure = request.departure_time or default
    if intervals.n_steps == 1:
        return departure
    times = [t for t in intervals.valid_times if t is not None]
    if departure is None:
        return times[0]
    problem = departure_outside(times, departure, intervals.forecast_id)
    if problem is not None:
        raise ParameterError(problem)
    return departure


def plan_request(request: PlanRequest, intervals: IntervalSeries, config: PlannerConfig,
                 ensemble: ForecastSeries | None = None, planners: PlannerCache | None = None,
                 default_departure: datetime | None = None, limits: Limits | None = None
                 ) -> TrajectoryInterval:
    """Plan ``request`` on ``intervals`` (member paths too with ``ensemble``).

    ``config`` is the planner's; the request's TAS and ground-speed model override it.
    The result's ``settings`` carry ``departure_time`` (where there is one) and
    ``valid_times``; a plan in time also its steps and ``held_last_step``.

    Raises
    ------
    PlannerError
        Refused before planning (a limit, a departure outside the forecast, a route the
        grid does not cover the shorter way), or unplannable; the message says why.
    """
    if ensemble is not None and ensemble.valid_times != intervals.valid_times:
        raise ParameterError(f'the ensemble of {ensemble.forecast_id} has valid times '
                             f'{[iso_z(t) for t in ensemble.valid_times]}, its intervals '
                             f'{[iso_z(t) for t in intervals.valid_times]}')
    departure = departure_of(request, intervals, default_departure)
    fit = _fit(request, intervals, ensemble, config.route_margin_deg)
    if limits is not None:
        problem = size_problem(limits, fit.intervals, config,
                               0 if fit.ensemble is None else fit.ensemble.n_members,
                               fit.intervals.n_steps)
        if problem is not None:
            raise PlannerError(f'refused before planning: {problem}')
    planners = PlannerCache() if planners is None else planners
    planner = planners.get(fit.intervals.lat_deg, fit.intervals.lon_deg, config)
    if fit.intervals.n_steps == 1:
        result = plan(fit.intervals.first, fit.origin, fit.destination, config,
                      ensemble=None if fit.ensemble is None else fit.ensemble.first,
                      planner=planner)
    else:
        assert departure is not None  # departure_of gives one for several steps
        result = plan_in_time(list(fit.intervals.steps), fit.intervals.step_seconds(departure),
                              fit.origin, fit.destination, config, planner,
                              None if fit.ensemble is None else list(fit.ensemble.steps))
    settings = result.settings
    settings['origin_requested_deg'] = [float(v) for v in request.origin_deg]
    settings['destination_requested_deg'] = [float(v) for v in request.destination_deg]
    settings['window_deg'] = fit.window
    settings['valid_times'] = [None if t is None else t.isoformat()
                               for t in intervals.valid_times]
    if departure is not None:
        settings['departure_time'] = departure.isoformat()
    settings['time_model'] = 'frozen' if fit.intervals.n_steps == 1 else 'in_time'
    return result

