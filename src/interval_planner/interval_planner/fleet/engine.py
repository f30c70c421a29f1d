"""The fleet's engines: flights planned on one forecast, sharing sweeps where they can
(:class:`FleetPlanner`), or in time flight by flight (:class:`TimedFleetPlanner`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

from grey_quant import WindIntervals
from interval_planner.airports import code_kind
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.fine_winds import FineWinds
from interval_planner.fleet.flights import (
    Flight,
)
from interval_planner.jobs import PlannerCache, Prepared, plan_prepared, plan_request, prepare
from interval_planner.plan3d import LevelStack
from interval_planner.planner import (
    Path,
    Planner,
    PlannerConfig,
    Route,
    RouteSetup,
    TrajectoryInterval,
    WindBound,
    result_settings,
    route_setup,
)
from interval_planner.scheduler import Limits
from interval_planner.wire import PlanRequest, encode_result, error_doc, forecast_info
from msgs_json import MessageError, encode
from wind_ingest import WindEnsemble
from wind_ingest.grids import is_global
from wind_ingest.times import times_listing


@dataclass(frozen=True)
class Outcome:
    """What became of one entry: its document line (or None), status and where it ran."""

    index: int
    line: int
    flight_id: str | None
    #: 'ok', 'error' (could not be planned) or 'refused' (bad input line).
    status: str
    #: The TrajectoryInterval document, compact JSON, validated; None without an id.
    text: str | None
    error: str | None = None
    #: Compute time of this flight [s] (its share of the sweeps it shared).
    compute_s: float = 0.0
    #: The Dask worker that planned it ('' in-process).
    worker: str = ''
    #: (members inside [T_lo, T_hi], members) when members were planned.
    coverage: tuple[int, int] | None = None


@dataclass
class _Payload:
    """What a worker needs to plan on one forecast (sent once per worker): its intervals
    and ensemble, every valid time (one: planned with shared sweeps; several: in time),
    every level (a :class:`~interval_planner.plan3d.LevelStack` each: planned in 3-D), and
    a 3-D fleet's flight options."""

    intervals: WindIntervals
    config: PlannerConfig
    ensemble: WindEnsemble | None
    forecast: dict
    threads: int | None = None
    #: The forecast's key on the cluster.
    key: str = ''
    #: The run's flight options by request field (:func:`flight_request`), or None: 2-D
    #: unless the forecast has several levels.
    flight_fields: dict | None = None

    @property
    def three_d(self) -> bool:
        """Whether its flights are planned in 3-D (several levels, or flight options)."""
        return self.flight_fields is not None or isinstance(self.intervals, LevelStack)


def flight_request(flight: Flight, members: bool, flight_fields: dict | None = None
                   ) -> PlanRequest:
    """A flight as the PlanRequest the one request path plans
    (:func:`interval_planner.jobs.prepare`): its TAS, ground-speed model, members choice,
    departure, and the airport codes its ends were written as (echoed in the result).

    ``flight_fields`` (a 3-D fleet: the run's flight options, by request field) make it a
    3-D request flying its ``aircraft`` cell (an empty one: the run's ``aircraft``); with
    an aircraft and an empty ``tas_kt`` cell it flies the Mach (the run's, else the
    type's cruise Mach)."""
    fields: dict = {}
    tas: float | None = float(flight.tas_mps)
    if flight_fields is not None:
        fields = dict(flight_fields)
        if flight.aircraft:
            fields['aircraft'] = flight.aircraft
        if fields.get('aircraft') is not None and not flight.tas_given:
            tas = None
        elif flight.tas_given:  # the line's TAS is its speed rule, not the run's Mach
            fields.pop('mach', None)
    return PlanRequest(flight.flight_id, flight.origin_deg, flight.destination_deg,
                       tas_mps=tas, members=members, standing=False,
                       ground_speed=flight.ground_speed, departure_time=flight.departure,
                       origin_code=_code(flight.origin),
                       destination_code=_code(flight.destination), **fields)


def _code(text: str) -> str | None:
    """The airport code an end was written as (upper case), None for a position."""
    return text.strip().upper() if code_kind(text) is not None else None


class FleetPlanner:
    """Plans flights on one forecast and planning grid: the :class:`Planner` and its tables,
    the intervals, the ensemble (for members) and the fine-grid winds, built once.

    Parameters
    ----------
    intervals : WindIntervals
        A forecast of one valid time (several: :class:`TimedFleetPlanner`).
    config : PlannerConfig
        Grid settings and ground-speed model; each flight brings its TAS.
    ensemble : WindEnsemble, optional
        Needed for flights that plan members.
    forecast : dict, optional
        The results' ``forecast`` field (default: :func:`forecast_info` of the ensemble, or
        of the intervals).
    planner : Planner, optional
        One built for this wind grid and these grid settings, to reuse.
    limits : Limits, optional
        What one flight may cost (default: the planner node's defaults).

    Each flight goes through :func:`interval_planner.jobs.prepare` (the rule of time, the
    cut to the route, the limits). Flights whose winds are the grid whole (a regional
    forecast) share their sweeps; a flight cut to its own window (a global or large grid) is
    planned alone through :func:`interval_planner.jobs.plan_prepared`. Either way its
    result is :func:`interval_planner.jobs.plan_request`'s, to the bit (tested).
    """

    #: Flights from one node share their sweeps: batches are sweep groups.
    shares_sweeps = True
    #: A 3-D fleet's flight options (:func:`flight_request`), or None: 2-D.
    flight_fields: dict | None = None

    def __init__(self, intervals: WindIntervals, config: PlannerConfig | None = None,
                 ensemble: WindEnsemble | None = None, forecast: dict | None = None,
                 planner: Planner | None = None, limits: Limits | None = None):
        if intervals.n_steps != 1:
            raise ParameterError(f'{intervals.n_steps} valid times: a forecast in time is '
                                 'planned by TimedFleetPlanner')
        _same_times(intervals, ensemble)
        config = PlannerConfig() if config is None else config
        #: The one step planned on.
        self.intervals, self.ensemble = intervals, ensemble
        self.config = config
        self.limits = Limits() if limits is None else limits
        #: Planners of flights cut to their own window (a global or large grid).
        self.planners = PlannerCache()
        self.forecast = forecast if forecast is not None else forecast_info(
            ensemble if ensemble is not None else intervals)
        step, members = self.intervals, self.ensemble  # the step, from here on
        if planner is not None and not planner.accepts(step.lat_deg, step.lon_deg):
            raise ParameterError('planner was built for another wind grid')
        self._given_planner = planner
        self._planner: Planner | None = None
        self._fine: FineWinds | None = None
        self._build_lock = threading.Lock()
        #: The four bounds of every flight's trajectory interval, mean and no-wind paths.
        self._bounds = [WindBound.of_intervals(step, fast=True),
                        WindBound.of_intervals(step, fast=False),
                        WindBound.mean_of(step), WindBound.calm(step)]
        #: One bound per member, made once: the fine-wind cache is keyed by these arrays.
        self._member_bounds = ([] if members is None else
                               [WindBound.member(members, m) for m in range(members.n_members)])
        # Flights on a regional grid share its planner and fine winds: made now (start-up:
        # half a second on the paper grid), not by the first flight's plan. On a global grid
        # every flight is cut to its own window, so the whole grid's are never made.
        if not is_global(step.lon_deg):
            self._shared()

    def _shared(self) -> tuple[Planner, FineWinds]:
        """The planner of the whole grid and its fine winds (the interval, mean and zero
        fields made at once; at most 7 fields plus 2 per member), built on first use."""
        with self._build_lock:
            if self._planner is None or self._fine is None:
                step, members = self.intervals, self.ensemble
                given = self._given_planner
                planner = (Planner(step.lat_deg, step.lon_deg, self.config) if given is None
                           else given).for_config(self.config)
                if members is not None and not planner.accepts(members.lat_deg,
                                                               members.lon_deg):
                    raise ParameterError(f'ensemble grid {members.shape[2:]} differs from the '
                                         f'intervals grid {step.east_lo_mps.shape[1:]}')
                fine = planner.fine_winds()
                for bound in self._bounds:
                    for coarse in bound.channels(eastbound=True):
                        fine(coarse)
                self._planner, self._fine = planner, fine
            return self._planner, self._fine

    @property
    def planner(self) -> Planner:
        """The planner of the whole grid (shared by the flights that are not cut)."""
        return self._shared()[0]

    @property
    def fine(self) -> FineWinds:
        """The whole grid's fine winds (:meth:`Planner.fine_winds`)."""
        return self._shared()[1]

    def prepare(self, flight: Flight, members: bool = False) -> Prepared:
        """A flight through :func:`interval_planner.jobs.prepare` (``members``: the
        default where the flight's ``members`` is None)."""
        want = members if flight.members is None else flight.members
        if want and self.ensemble is None:
            raise ParameterError('members asked for, but this forecast was prepared '
                                 'without its ensemble')
        return prepare(flight_request(flight, want, self.flight_fields), self.intervals,
                       self.config, self.ensemble if want else None, limits=self.limits)

    def plan(self, flights: Sequence[Flight], members: bool = False
             ) -> list[TrajectoryInterval | PlannerError]:
        """Plan flights, sharing the sweeps of those that can; one result or error each,
        in the order given (``members``: the default of flights whose ``members`` is None).
        """
        out: list[TrajectoryInterval | PlannerError | None] = [None] * len(flights)
        groups: dict[tuple, list[int]] = {}
        setups: dict[int, RouteSetup] = {}
        jobs: dict[int, Prepared] = {}
        for i, flight in enumerate(flights):
            try:
                job = self.prepare(flight, members)
                if job.window_deg is not None or job.levels is not None:
                    # cut to its own window, or in 3-D: planned alone
                    out[i] = plan_prepared(job, self.planners)
                    continue
                setup = route_setup(job.intervals, job.origin, job.destination,
                                    job.config, self.planner, requested=job.requested)
            except PlannerError as exc:
                out[i] = exc
                continue
            jobs[i], setups[i] = job, setup
            route = setup.route
            key = (route.origin_row, route.origin_col, route.eastbound, job.config,
                   job.ensemble is not None)
            groups.setdefault(key, []).append(i)
        for (_, _, _, config, want), members_of in groups.items():
            for i, result in zip(members_of, self._plan_group(
                    [jobs[i] for i in members_of], [setups[i] for i in members_of], config,
                    want), strict=True):
                out[i] = result
        assert all(r is not None for r in out)
        return [r for r in out if r is not None]

    def _plan_group(self, jobs: list[Prepared], setups: list[RouteSetup],
                    config: PlannerConfig, members: bool
                    ) -> list[TrajectoryInterval | PlannerError]:
        """Flights from one node, one way, one configuration: one sweep per bound to the
        farthest destination column, each flight backtracked from its destination."""
        planner = self.planner.for_config(config)
        routes = [setup.route for setup in setups]
        first = routes[0]
        far = (max if first.eastbound else min)(r.dest_col for r in routes)
        sweep_route = Route(first.origin_row, first.origin_col, first.dest_row, far)
        paths = self._sweep(planner, sweep_route, routes, self._bounds)
        member_paths: list[list[Path]] = [[] for _ in routes]
        if members:
            batch = max(1, _num_threads())
            for start in range(0, len(self._member_bounds), batch):
                found_batch = self._sweep(planner, sweep_route, routes,
                                          self._member_bounds[start:start + batch])
                for j, found in enumerate(found_batch):
                    if isinstance(paths[j], PlannerError):
                        continue
                    if isinstance(found, PlannerError):
                        paths[j] = found
                    else:
                        member_paths[j] += found
        results: list[TrajectoryInterval | PlannerError] = []
        for job, setup, p, m in zip(jobs, setups, paths, member_paths, strict=True):
            if isinstance(p, PlannerError):
                results.append(p)
                continue
            lower, upper, mean, no_wind = p
            settings = result_settings(planner, setup.route, self.intervals, setup.requested,
                                       None)
            settings.update(job.request_settings())
            results.append(TrajectoryInterval(lower, upper, mean, no_wind,
                                              tuple(m) if members else None, settings))
        return results

    def _sweep(self, planner: Planner, sweep_route: Route, routes: list[Route],
               bounds: list[WindBound]) -> list[list[Path] | PlannerError]:
        """One sweep per bound along ``sweep_route`` (on the cached fine winds), every
        route's paths backtracked from it (:meth:`Planner.backtrack_many`)."""
        winds = planner.sweep_winds(sweep_route, bounds, self.fine)
        tables = planner.sweep_tables(sweep_route, winds, [b.fast for b in bounds])
        return planner.backtrack_many(routes, *tables)

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 worker: str = '') -> list[Outcome]:
        """:meth:`plan` as outcomes with their validated document lines."""
        started = time.perf_counter()
        results = self.plan(flights, members)
        share = (time.perf_counter() - started) / max(1, len(flights))
        return _outcomes(flights, results, [share] * len(flights), self.forecast,
                         self.intervals.forecast_id, worker)


class TimedFleetPlanner:
    """Plans flights in time (4-D) on a forecast of several valid times, each from its own
    departure, through :func:`interval_planner.jobs.plan_request` (the planner node's job):
    one plan per flight, the planners (link tables, Shepard weights) built once per grid.

    Flights that leave one node at one TAS and one departure could share a sweep in time
    too, but :func:`plan_request` plans one destination, so each flight is planned on its
    own (the results are :func:`plan_request`'s, tested).

    Parameters
    ----------
    intervals : WindIntervals
        Every valid time's intervals (:func:`grey_quant.quantify`), two steps or more.
    config : PlannerConfig
        Grid settings and ground-speed model; each flight brings its TAS.
    ensemble : WindEnsemble, optional
        Needed for flights that plan members.
    forecast : dict, optional
        The results' ``forecast`` field (default: :func:`forecast_info` of the ensemble, or
        of the intervals; it lists the valid times).
    """

    #: Flights are planned one by one: batches are runs of the input, not sweep groups.
    shares_sweeps = False
    #: A 3-D fleet's flight options (:func:`flight_request`), or None: 2-D.
    flight_fields: dict | None = None

    def __init__(self, intervals: WindIntervals, config: PlannerConfig | None = None,
                 ensemble: WindEnsemble | None = None, forecast: dict | None = None,
                 limits: Limits | None = None):
        if intervals.n_steps < 2:
            raise ParameterError(f'{intervals.n_steps} valid time: a forecast of one valid '
                                 'time is planned by FleetPlanner')
        _same_times(intervals, ensemble)
        self.intervals = intervals
        self.config = PlannerConfig() if config is None else config
        self.ensemble = ensemble
        self.forecast = forecast if forecast is not None else forecast_info(
            ensemble if ensemble is not None else intervals)
        self.planners = PlannerCache()
        self.limits = Limits() if limits is None else limits

    @property
    def valid_times(self) -> list[datetime | None]:
        return list(self.intervals.valid_times)

    def plan_one(self, flight: Flight, members: bool = False) -> TrajectoryInterval:
        """One flight in time from its departure (``members``: the default where the
        flight's ``members`` is None).

        Without a departure, the flight leaves at the first valid time (the rule of time,
        :mod:`wind_ingest.times`).

        Raises
        ------
        PlannerError
            A departure outside the forecast, members without an ensemble, or what
            :func:`plan_request` refuses; the message says why.
        """
        want = members if flight.members is None else flight.members
        if want and self.ensemble is None:
            raise ParameterError('members asked for, but this forecast was prepared '
                                 'without its ensemble')
        return plan_request(flight_request(flight, want, self.flight_fields), self.intervals,
                            self.config,
                            self.ensemble if want else None, self.planners,
                            limits=self.limits)

    def plan(self, flights: Sequence[Flight], members: bool = False
             ) -> list[TrajectoryInterval | PlannerError]:
        """Plan flights one by one; one result or error each, in the order given."""
        return [r for r, _ in self._plan_timed(flights, members)]

    def _plan_timed(self, flights: Sequence[Flight], members: bool
                    ) -> list[tuple[TrajectoryInterval | PlannerError, float]]:
        out: list[tuple[TrajectoryInterval | PlannerError, float]] = []
        for flight in flights:
            started = time.perf_counter()
            result: TrajectoryInterval | PlannerError
            try:
                result = self.plan_one(flight, members)
            except PlannerError as exc:
                result = exc
            out.append((result, time.perf_counter() - started))
        return out

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 worker: str = '') -> list[Outcome]:
        """:meth:`plan` as outcomes with their validated document lines (each flight's
        ``compute_s`` its own plan's)."""
        timed = self._plan_timed(flights, members)
        return _outcomes(flights, [r for r, _ in timed], [t for _, t in timed],
                         self.forecast, self.intervals.forecast_id, worker)


Engine = FleetPlanner | TimedFleetPlanner


def _same_times(intervals: WindIntervals, ensemble: WindEnsemble | None) -> None:
    if ensemble is not None and ensemble.valid_times != intervals.valid_times:
        raise ParameterError(f'the ensemble has valid times '
                             f'{times_listing(ensemble.valid_times)}, the intervals '
                             f'{times_listing(intervals.valid_times)}')


def fleet_planner(intervals: WindIntervals, config: PlannerConfig | None = None,
                  ensemble: WindEnsemble | None = None,
                  forecast: dict | None = None, flight_fields: dict | None = None) -> Engine:
    """The engine for a forecast: :class:`FleetPlanner` (shared sweeps, on the frozen wind)
    for one valid time, :class:`TimedFleetPlanner` (in time, flight by flight) for
    several. ``flight_fields`` (or a forecast of several levels,
    :class:`~interval_planner.plan3d.LevelStack`) plan every flight in 3-D, one by one."""
    engine_type = TimedFleetPlanner if intervals.n_steps > 1 else FleetPlanner
    engine = engine_type(intervals, config, ensemble, forecast)
    if flight_fields is not None:
        engine.flight_fields = flight_fields
    return engine


def _outcomes(flights: Sequence[Flight], results: Sequence[TrajectoryInterval | PlannerError],
              compute_s: Sequence[float], forecast: dict, forecast_id: str,
              worker: str) -> list[Outcome]:
    """Results as outcomes with their validated document lines."""
    out = []
    for flight, result, share in zip(flights, results, compute_s, strict=True):
        if isinstance(result, PlannerError):
            doc = error_doc(flight.flight_id, forecast_id, str(result))
            out.append(Outcome(flight.index, flight.line, flight.flight_id, 'error',
                               encode(doc), str(result), share, worker))
            continue
        try:
            text = encode_result(result, flight.flight_id, forecast, compute_s=share)
        except MessageError as exc:  # a result the contract refuses: report, go on
            text = encode(error_doc(flight.flight_id, forecast_id, str(exc)))
            out.append(Outcome(flight.index, flight.line, flight.flight_id, 'error', text,
                               str(exc), share, worker))
            continue
        out.append(Outcome(flight.index, flight.line, flight.flight_id, 'ok', text, None,
                           share, worker, result.coverage))
    return out


def _num_threads() -> int:
    from numba import get_num_threads
    return int(get_num_threads())


def _set_threads(threads: int | None) -> None:
    """Numba threads of the calling thread, at most what numba was started with."""
    if threads is None:
        return
    import numba
    most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(int(threads), most)))
