"""What the planner node plans, and when: a state machine without ROS.

Events go in (new intervals, a new ensemble, a request, the clock), plans to run come out as
:class:`Job` objects; the node only decodes messages, feeds them in, runs the jobs and
publishes. The rules:

- *Standing* requests (the node's default request and every request with ``standing``
  true) are kept, at most ``max_standing`` (the oldest dropped first), and planned again on
  every new intervals. One-off requests are planned once.
- A request that comes before any intervals waits (at most ``max_pending`` of them) and is
  planned when the first intervals arrive.
- New intervals whose requests want member paths wait up to ``members_wait_s`` for the
  ensemble of the same forecast; after that they are planned without members, and planned
  again with members when the ensemble comes.
- Limits (:class:`Limits`) are checked before any work: an ensemble with too many members,
  a wind grid with too many nodes, or a job whose planning grid or memory would exceed its
  cap is refused with the reason (a refused request gets an error result).

Scheduling policy: jobs run one at a time in the order they were produced (first come,
first served); the node's input queue is bounded and a request that finds it full is
answered at once with an error result. Since every job is capped in size before it starts,
no single input can hold the planner for longer than the caps allow.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from grey_quant import IntervalSeries
from grey_quant.limits import MAX_MEMBERS, MAX_WIND_NODES
from interval_planner.errors import ParameterError
from interval_planner.planner import PlannerConfig
from interval_planner.wire import PlanRequest
from wind_ingest import ForecastSeries

__all__ = ['Job', 'JobSize', 'Limits', 'Note', 'Scheduler', 'job_size', 'size_problem']

#: Bytes per planning-grid node and sweep of a batch: the cost (float64) and two
#: predecessor arrays (int32) of the sweep, and its four float32 wind channels.
_BYTES_PER_NODE_SWEEP = 8 + 4 + 4 + 4 * 4
#: Bytes per planning-grid node for the tables built once per grid (Shepard weights and
#: interpolated winds), an upper estimate.
_BYTES_PER_NODE_TABLES = 96
#: Bytes per planning-grid node, sweep and further valid time of a plan in time: the four
#: wind channels (float64) of each step.
_BYTES_PER_NODE_STEP = 4 * 8


class Grid(Protocol):
    """What a size estimate needs of a wind grid."""

    @property
    def lat_deg(self) -> np.ndarray: ...

    @property
    def lon_deg(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Limits:
    """Caps on what one input may cost; the defaults fit real forecasts with room to spare
    (ECMWF ENS: 51 members; the paper's grid: 321 k planning nodes, 0.1 GB)."""

    #: Members of an ensemble (the quantifier's default too).
    max_members: int = MAX_MEMBERS
    #: Nodes of a wind grid (lat x lon): a global 0.25 deg grid has 1.04 M.
    max_wind_nodes: int = MAX_WIND_NODES
    #: Nodes of the planning grid of one job.
    max_grid_nodes: int = 4_000_000
    #: Memory one job may take [bytes] (estimated before it runs, see :func:`job_size`).
    max_job_bytes: int = 2 * 1024**3
    #: Standing requests kept, and one-off requests waiting for intervals.
    max_standing: int = 100
    max_pending: int = 100

    def __post_init__(self):
        for name in ('max_members', 'max_wind_nodes', 'max_grid_nodes', 'max_job_bytes',
                     'max_standing', 'max_pending'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ParameterError(f'{name}={value!r}, expected an integer >= 1')


@dataclass(frozen=True)
class JobSize:
    """What a plan will cost, estimated from the grids alone."""

    grid_nodes: int
    sweeps: int
    memory_bytes: int


def job_size(intervals: Grid, config: PlannerConfig, n_members: int = 0, batch: int = 4,
             n_steps: int = 1) -> JobSize:
    """Estimate a plan's planning-grid size, sweeps and peak memory without building it.

    ``batch`` is how many sweeps run at once (the interval plan runs 4; member sweeps run
    one per core); ``n_steps`` the forecast's valid times (a plan in time keeps each
    step's winds).
    """
    lat, lon = intervals.lat_deg, intervals.lon_deg
    rows = math.floor((float(lat[-1]) - float(lat[0])) / config.dlat_deg + 1e-9) + 1
    cols = math.floor((float(lon[-1]) - float(lon[0])) / config.dlon_deg + 1e-9) + 1
    nodes = rows * cols
    per_sweep = _BYTES_PER_NODE_SWEEP + (n_steps - 1) * _BYTES_PER_NODE_STEP
    memory = nodes * (_BYTES_PER_NODE_TABLES * n_steps + max(4, batch) * per_sweep)
    return JobSize(nodes, 4 + n_members, memory)


def size_problem(limits: Limits, grid: Grid, config: PlannerConfig, n_members: int = 0,
                 n_steps: int = 1) -> str | None:
    """Why a job on ``grid`` with ``config`` exceeds a limit, or None."""
    size = job_size(grid, config, n_members, n_steps=n_steps)
    if size.grid_nodes > limits.max_grid_nodes:
        return (f'planning grid of {size.grid_nodes} nodes, expected at most '
                f'{limits.max_grid_nodes} (max_grid_nodes)')
    if size.memory_bytes > limits.max_job_bytes:
        return (f'estimated memory {size.memory_bytes / 2**20:.3g} MiB, expected at most '
                f'{limits.max_job_bytes / 2**20:.3g} MiB (max_job_mb)')
    return None


@dataclass(frozen=True, eq=False)
class Job:
    """One plan to run: a request on these intervals, with member paths if ``ensemble``."""

    request: PlanRequest
    intervals: IntervalSeries
    ensemble: ForecastSeries | None = None


@dataclass(frozen=True)
class Note:
    """Something the node should report: ``level`` is 'ok', 'warn' or 'error'."""

    level: str
    message: str
    #: The request a refusal concerns: the node answers it with an error result.
    refused: PlanRequest | None = None


@dataclass
class Scheduler:
    """The planner's state: latest intervals and ensemble, standing and waiting requests."""

    #: Whether a request that does not say plans member paths.
    members_default: bool = True
    #: How long new intervals wait for their ensemble [s].
    members_wait_s: float = 3.0
    limits: Limits = field(default_factory=Limits)

    intervals: IntervalSeries | None = None
    ensemble: ForecastSeries | None = None
    standing: OrderedDict[str, PlanRequest] = field(default_factory=OrderedDict)
    #: One-off requests that came before any intervals.
    pending: list[PlanRequest] = field(default_factory=list)
    #: Monotonic time until which new intervals wait for their ensemble, or None.
    wait_deadline: float | None = None
    notes: list[Note] = field(default_factory=list)
    _planned_members: set[str] = field(default_factory=set)

    # -- events -----------------------------------------------------------------------------

    def on_intervals(self, intervals: IntervalSeries, now: float) -> list[Job]:
        if self._too_large('intervals', intervals):
            return []
        self.intervals = intervals
        self._planned_members.clear()
        if not self.ensemble_matches() and any(
                map(self.wants_members, [*self.standing.values(), *self.pending])):
            self.wait_deadline = now + self.members_wait_s
            self._note('ok', f'intervals of {intervals.forecast_id} wait for their ensemble '
                       '(members)')
            return []
        return self._plan_all()

    def on_ensemble(self, ensemble: ForecastSeries, now: float) -> list[Job]:
        if ensemble.n_members > self.limits.max_members:
            self._note('error', f'refused ensemble {ensemble.forecast_id}: '
                       f'{ensemble.n_members} members, expected at most '
                       f'{self.limits.max_members} (max_members)')
            return []
        if self._too_large('ensemble', ensemble):
            return []
        self.ensemble = ensemble
        if not self.ensemble_matches():
            return []
        if self.wait_deadline is not None:  # intervals were waiting for this ensemble
            return self._plan_all()
        # Intervals already planned without members: plan those requests again.
        return [self._job(r) for r in self.standing.values()
                if self.wants_members(r) and r.request_id not in self._planned_members]

    def on_request(self, request: PlanRequest, now: float) -> list[Job]:
        if request.standing:
            self.standing.pop(request.request_id, None)
            self.standing[request.request_id] = request
            while len(self.standing) > self.limits.max_standing:
                dropped, _ = self.standing.popitem(last=False)
                self._note('warn', f'standing request {dropped} dropped: more than '
                           f'{self.limits.max_standing} (max_standing_requests)')
        if self.intervals is None or self.wait_deadline is not None:
            if self.intervals is None:
                self._note('warn', f'request {request.request_id} waits for /wind/intervals')
            if not request.standing:
                if len(self.pending) >= self.limits.max_pending:
                    self._note('error', f'request {request.request_id} refused: '
                               f'{self.limits.max_pending} requests already wait for '
                               'intervals (max_pending)', refused=request)
                    return []
                self.pending.append(request)
            return []
        return [self._job(request)]

    def on_tick(self, now: float) -> list[Job]:
        """The clock: intervals that waited too long for their ensemble plan without it."""
        if self.wait_deadline is None or now < self.wait_deadline:
            return []
        assert self.intervals is not None  # a deadline is set only with intervals
        self._note('warn', f'no ensemble for {self.intervals.forecast_id} arrived in time: '
                   'planning without members')
        return self._plan_all()

    def planned(self, job: Job) -> None:
        """A job completed (with member paths if it had an ensemble). A job of an older
        forecast (one that completed late, on a cluster) says nothing of the current one."""
        if job.ensemble is not None and job.intervals is self.intervals:
            self._planned_members.add(job.request.request_id)

    # -- queries ----------------------------------------------------------------------------

    def wants_members(self, request: PlanRequest) -> bool:
        return self.members_default if request.members is None else request.members

    def ensemble_matches(self) -> bool:
        return (self.ensemble is not None and self.intervals is not None
                and self.ensemble.forecast_id == self.intervals.forecast_id
                and self.ensemble.valid_times == self.intervals.valid_times)

    def check(self, job: Job, config: PlannerConfig) -> str | None:
        """Why ``job`` with ``config`` exceeds a limit, or None: checked before it runs."""
        n_members = job.ensemble.n_members if job.ensemble is not None else 0
        return size_problem(self.limits, job.intervals, config, n_members,
                            job.intervals.n_steps)

    def take_notes(self) -> list[Note]:
        notes, self.notes = self.notes, []
        return notes

    # -- internals --------------------------------------------------------------------------

    def _job(self, request: PlanRequest) -> Job:
        assert self.intervals is not None  # jobs are made only once intervals came
        ensemble = (self.ensemble if self.wants_members(request) and self.ensemble_matches()
                    else None)
        return Job(request, self.intervals, ensemble)

    def _plan_all(self) -> list[Job]:
        self.wait_deadline = None
        waiting, self.pending = self.pending, []
        return [self._job(r) for r in [*self.standing.values(), *waiting]]

    def _too_large(self, what: str, grid: IntervalSeries | ForecastSeries) -> bool:
        """Refuse (with a note) a wind grid of more than ``max_wind_nodes`` nodes."""
        nodes = grid.lat_deg.size * grid.lon_deg.size
        if nodes <= self.limits.max_wind_nodes:
            return False
        self._note('error', f'refused {what} {grid.forecast_id}: {nodes} wind-grid nodes, '
                   f'expected at most {self.limits.max_wind_nodes} (max_wind_nodes)')
        return True

    def _note(self, level: str, message: str, refused: PlanRequest | None = None) -> None:
        self.notes.append(Note(level, message, refused))
