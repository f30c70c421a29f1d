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
  a wind grid with too many nodes, or a job whose planning grid, memory or link
  evaluations (:func:`job_size`, from every setting that drives them) would exceed its cap
  is refused with the reason (a refused request gets an error result).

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
from numba import get_num_threads

from grey_quant import WindIntervals
from grey_quant.limits import MAX_MEMBERS, MAX_WIND_NODES
from interval_planner.errors import ParameterError
from interval_planner.planner import PlannerConfig
from interval_planner.wire import PlanRequest
from wind_ingest import WindEnsemble

__all__ = ['Job', 'JobSize', 'Limits', 'Note', 'Scheduler', 'job_size', 'link_families',
           'size_problem']

# What one plan allocates, in bytes per thing (see :func:`job_size`). Measured with
# tracemalloc on the paper's grid (801 x 401 nodes) and rounded up; tests/test_job_size.py
# checks the whole estimate against the peak resident memory of real plans.
#: Per link family and row: LinkGeometry's dist_m, cos_b, sin_b (float32) and valid (bool).
_FAMILY_ROW_KEPT = 3 * 4 + 1
#: Per link family and row while LinkGeometry is built: its float64 and int64 temporaries
#: (rows, latitudes, lengths, bearings; measured 107, 98 for 'wgs84').
_FAMILY_ROW_BUILD = 120
#: Per node: the Shepard weights (4 float64), and their peak while built (the four corner
#: distances and their inverses, float64; measured 169).
_NODE_SHEPARD = 4 * 8
_NODE_SHEPARD_BUILD = 176
#: Per node, in time: the Shepard weights again, transposed for the time kernel.
_NODE_TIME_WEIGHTS = 4 * 8
#: Per node and sweep: its fine winds, four float32 channels ([B, n_cols, 4, n_rows]).
_NODE_SWEEP_WINDS = 4 * 4
#: Per node and sweep: its cost (float64) and two predecessor tables (int32).
_NODE_SWEEP_TABLES = 8 + 4 + 4
#: Per node and distinct coarse field of a frozen batch: the field interpolated (float64,
#: kept while the batch's winds are made); and once per batch, the interpolation's output
#: and the negated east copy (float64 each).
_NODE_FIELD = 8
_NODE_FIELD_SCRATCH = 2 * 8
#: Distinct coarse fields of the four interval sweeps (the north and east ends, the mean
#: wind's two components, the zero wind), and of one member sweep.
_INTERVAL_FIELDS = 7
_MEMBER_FIELDS = 2
#: Per coarse node and distinct field of a time batch: the fields stacked (float64), and
#: the FIFO check's two temporaries once.
_COARSE_FIELD = 8
_COARSE_FIFO = 2 * 8
#: The allocator's share: freed blocks it keeps (glibc serves blocks below its dynamic mmap
#: threshold, up to 32 MiB, from a heap it does not always trim), 1/16 of the peak; and a
#: constant for the paths, the result and page rounding.
_ALLOCATOR_SHARE = 16
_FIXED_BYTES = 4 * 2**20
#: The interval sweeps: lower, upper, mean wind, no wind.
_INTERVAL_SWEEPS = 4


def _time_scratch_per_row(span: int, n_steps: int) -> int:
    """Bytes per planning-grid row that one time sweep allocates in the kernel
    (``_kernels.sweep_time``): for each of its ``span + 1`` ring columns, the fine winds at
    every step and a zero one (4 float32 channels each), the column's own winds (4 float32),
    the time weights (2 float32), the runs (2 int64); and the link times and destination
    winds (5 float32)."""
    ring = 16 * (n_steps + 1) + 16 + 8 + 16
    return (span + 1) * ring + 5 * 4


def link_families(config: PlannerConfig, n_rows: int) -> np.ndarray:
    """The row offsets of the link families of ``config`` on a grid of ``n_rows`` rows, as
    :class:`~interval_planner.grid.LinkGeometry` makes them (one family per entry)."""
    k = config.fanout
    offsets = [np.arange(-k, k + 1)]
    for s in range(2, config.stencil_span + 1):
        o = np.arange(-config.stencil_slope * s, config.stencil_slope * s + 1)
        offsets.append(o[(np.gcd(np.abs(o), s) == 1) & (np.abs(o) < n_rows)])
    return np.concatenate(offsets)


class Grid(Protocol):
    """What a size estimate needs of a wind grid."""

    @property
    def lat_deg(self) -> np.ndarray: ...

    @property
    def lon_deg(self) -> np.ndarray: ...


@dataclass(frozen=True)
class Limits:
    """Caps on what one input may cost; the defaults fit real forecasts with room to spare
    (ECMWF ENS: 51 members; the paper's grid: 321 k planning nodes, 0.06 GB and 0.5 G link
    evaluations with its 34 members)."""

    #: Members of an ensemble (the quantifier's default too).
    max_members: int = MAX_MEMBERS
    #: Nodes of a wind grid (lat x lon): a global 0.25 deg grid has 1.04 M.
    max_wind_nodes: int = MAX_WIND_NODES
    #: Nodes of the planning grid of one job.
    max_grid_nodes: int = 4_000_000
    #: Memory one job may take [bytes] (estimated before it runs, see :func:`job_size`).
    max_job_bytes: int = 2 * 1024**3
    #: Link evaluations one job may take (estimated before it runs, see :func:`job_size`):
    #: 20 times the paper's case with its 34 members, the largest planning grid
    #: (``max_grid_nodes``) with the paper's stencil and 51 members; a few 10 s on 2 cores.
    max_link_evaluations: int = 10_000_000_000
    #: Standing requests kept, and one-off requests waiting for intervals.
    max_standing: int = 100
    max_pending: int = 100

    def __post_init__(self):
        for name in ('max_members', 'max_wind_nodes', 'max_grid_nodes', 'max_job_bytes',
                     'max_link_evaluations', 'max_standing', 'max_pending'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ParameterError(f'{name}={value!r}, expected an integer >= 1')


@dataclass(frozen=True)
class JobSize:
    """What a plan will cost, estimated from the grids and settings alone (:func:`job_size`)."""

    #: Nodes of the planning grid (rows x columns).
    grid_nodes: int
    #: Sweeps: the four of the interval plan, one per member.
    sweeps: int
    #: Peak memory the plan allocates, an upper bound [bytes].
    memory_bytes: int
    #: Link families of the stencil, and the link evaluations of the whole plan (each
    #: interpolation of a node's winds at a forecast step counted as one).
    link_families: int = 0
    link_evaluations: int = 0


def job_size(intervals: Grid, config: PlannerConfig, n_members: int = 0, n_steps: int = 1,
             threads: int | None = None) -> JobSize:
    """Estimate a plan's planning grid, sweeps, peak memory and work without building it.

    ``intervals`` is the wind grid the job plans on (already cut to the route), ``n_steps``
    its valid times (more than one: the plan in time), ``n_members`` the member paths to
    plan, ``threads`` the planning process's numba threads (default: this one's), which is
    how many member sweeps run at once.

    Let R x C = N be the planning grid (rows x columns), F the link families of the stencil
    (:func:`link_families`: 2 K + 1 for fan-out K, plus the multi-column ones of
    ``stencil_span`` and ``stencil_slope``), V = sum over the families of (R - |offset|)
    the links into one column, n the wind grid's nodes, S the steps, M the members and
    m = min(M, threads) the member sweeps run at once. The memory is an upper bound of
    what the plan allocates at its peak: the link geometry it keeps throughout, plus the
    largest of its phases, which follow one another (bytes per thing)::

        13 F R                              geometry kept: dist, cos, sin (float32), valid
        + max(
          120 F R,                          geometry being built (float64 temporaries)
          176 N,                            Shepard weights being built
          frozen (S = 1), for a batch of B sweeps with D distinct coarse fields:
            32 N + 16 B N + max(8 D N + 16 N, 16 B N)
                                            weights kept, winds (4 float32 per sweep),
                                            then the interpolated fields or the cost
                                            (float64) and two predecessors (int32)
            intervals: B = 4, D = 7; members: B = m, D = 2 m
          in time (S > 1), for a batch of B sweeps with U coarse fields:
            64 N + 16 B N + B R ((span + 1)(16 (S + 1) + 40) + 20) + 8 U n + 16 n
                                            weights twice (the time kernel's transposed
                                            copy), cost and predecessors, each sweep's
                                            ring of fine winds per step, the coarse stack
            intervals: B = 4, U = 7 S; members: B = m, U = 2 S m
        )
        + 1/16 of that + 4 MiB              what the allocator keeps, paths, the result

    The link evaluations are ``(4 + M) C V``, and in time ``(4 + M) N S`` more: each sweep
    interpolates a node's winds at most at every step (one link evaluation each, about
    the same work); the winds at the steps are looked up, the links are evaluated once per
    sweep whatever S. The paper's case (K = 20, 34 members) is 0.5 G of them, 1 to 2 s
    on 2 cores (2 to 5 x 10^8 a second). The cut to the route
    (:func:`interval_planner.area.fit_to_route`) and a reused planner's tables are not
    counted: the one is made before the check, capped by ``max_wind_nodes``; the other only
    makes a plan cheaper.
    """
    lat, lon = intervals.lat_deg, intervals.lon_deg
    rows = math.floor((float(lat[-1]) - float(lat[0])) / config.dlat_deg + 1e-9) + 1
    cols = math.floor((float(lon[-1]) - float(lon[0])) / config.dlon_deg + 1e-9) + 1
    nodes, coarse = rows * cols, int(np.size(lat)) * int(np.size(lon))
    offsets = link_families(config, rows)
    families = int(offsets.size)
    links_per_col = int(np.maximum(rows - np.abs(offsets), 0).sum())
    threads = max(1, get_num_threads() if threads is None else int(threads))
    batch = min(max(n_members, 0), threads)
    span = config.stencil_span

    phases = [_FAMILY_ROW_BUILD * families * rows, _NODE_SHEPARD_BUILD * nodes]
    # Each batch: (sweeps at once, distinct coarse fields per step).
    batches = [(_INTERVAL_SWEEPS, _INTERVAL_FIELDS)]
    if batch:
        batches.append((batch, _MEMBER_FIELDS * batch))
    for b, fields in batches:
        if n_steps <= 1:
            winds = (_NODE_SHEPARD + _NODE_SWEEP_WINDS * b) * nodes
            phases.append(winds + max((_NODE_FIELD * fields + _NODE_FIELD_SCRATCH) * nodes,
                                      _NODE_SWEEP_TABLES * b * nodes))
        else:
            phases.append((_NODE_SHEPARD + _NODE_TIME_WEIGHTS + _NODE_SWEEP_TABLES * b) * nodes
                          + b * rows * _time_scratch_per_row(span, n_steps)
                          + (_COARSE_FIELD * fields * n_steps + _COARSE_FIFO) * coarse)
    peak = _FAMILY_ROW_KEPT * families * rows + max(phases)
    memory = peak + peak // _ALLOCATOR_SHARE + _FIXED_BYTES
    n_sweeps = _INTERVAL_SWEEPS + max(n_members, 0)
    work = n_sweeps * cols * links_per_col + (n_sweeps * nodes * n_steps if n_steps > 1 else 0)
    return JobSize(nodes, n_sweeps, memory, families, work)


def size_problem(limits: Limits, grid: Grid, config: PlannerConfig, n_members: int = 0,
                 n_steps: int = 1, threads: int | None = None) -> str | None:
    """Why a job on ``grid`` with ``config`` exceeds a limit, or None (one line, naming the
    value, the limit and its parameter)."""
    size = job_size(grid, config, n_members, n_steps, threads)
    if size.grid_nodes > limits.max_grid_nodes:
        return (f'planning grid of {size.grid_nodes} nodes, expected at most '
                f'{limits.max_grid_nodes} (max_grid_nodes)')
    if size.memory_bytes > limits.max_job_bytes:
        return (f'estimated memory {size.memory_bytes / 2**20:.3g} MiB, expected at most '
                f'{limits.max_job_bytes / 2**20:.3g} MiB (max_job_mb)')
    if size.link_evaluations > limits.max_link_evaluations:
        return (f'estimated {size.link_evaluations:.3g} link evaluations ({size.sweeps} '
                f'sweeps of {size.link_families} link families on {size.grid_nodes} nodes), '
                f'expected at most {limits.max_link_evaluations:.3g} (max_job_links)')
    return None


@dataclass(frozen=True, eq=False)
class Job:
    """One plan to run: a request on these intervals, with member paths if ``ensemble``."""

    request: PlanRequest
    intervals: WindIntervals
    ensemble: WindEnsemble | None = None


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

    intervals: WindIntervals | None = None
    ensemble: WindEnsemble | None = None
    standing: OrderedDict[str, PlanRequest] = field(default_factory=OrderedDict)
    #: One-off requests that came before any intervals.
    pending: list[PlanRequest] = field(default_factory=list)
    #: Monotonic time until which new intervals wait for their ensemble, or None.
    wait_deadline: float | None = None
    notes: list[Note] = field(default_factory=list)
    _planned_members: set[str] = field(default_factory=set)

    # -- events -----------------------------------------------------------------------------

    def on_intervals(self, intervals: WindIntervals, now: float) -> list[Job]:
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

    def on_ensemble(self, ensemble: WindEnsemble, now: float) -> list[Job]:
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

    def _too_large(self, what: str, grid: WindIntervals | WindEnsemble) -> bool:
        """Refuse (with a note) a wind grid of more than ``max_wind_nodes`` nodes."""
        nodes = grid.lat_deg.size * grid.lon_deg.size
        if nodes <= self.limits.max_wind_nodes:
            return False
        self._note('error', f'refused {what} {grid.forecast_id}: {nodes} wind-grid nodes, '
                   f'expected at most {self.limits.max_wind_nodes} (max_wind_nodes)')
        return True

    def _note(self, level: str, message: str, refused: PlanRequest | None = None) -> None:
        self.notes.append(Note(level, message, refused))
