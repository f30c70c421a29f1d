"""The planner node's worker, without ROS: inputs in, answers out, one at a time.

The node's subscription callbacks only decode and :meth:`PlannerWorker.put`; one thread takes
the inputs in arrival order, feeds the :class:`~interval_planner.desk.RequestDesk` (and its
scheduler), and plans each job it produces: here, or on a Dask cluster
(:class:`~interval_planner.executor.InFlight`), where each job is answered once, as it
completes; a job the cluster loses or does not answer in time is planned here
(``fallback``) or answered with the error. So a long plan never blocks the node's executor,
every forecast gets its results in order (on a cluster: as they complete), and a burst of
requests is answered one by one. Every failure of an input or of a job is contained here and
reported through the node's :class:`Outlet`; nothing a peer publishes ends the worker.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from datetime import datetime
from typing import Any, Protocol

from interval_planner.desk import RequestDesk, planned_message
from interval_planner.errors import PlannerError
from interval_planner.executor import DaskExecutor, InFlight, JobOutcome, run_job
from interval_planner.plan3d import FlightDefaults
from interval_planner.planner import PlannerConfig, TrajectoryInterval
from interval_planner.scheduler import Job, Note
from interval_planner.wire import PlanRequest

__all__ = ['Outlet', 'PlannerWorker']

#: The configuration and default departure of a request, from the node's parameters now,
#: and (optionally) the defaults of its 3-D fields; PlannerError where they make none.
JobInputs = Callable[[PlanRequest], tuple[PlannerConfig, datetime | None] | tuple[
    PlannerConfig, datetime | None, FlightDefaults | None]]


def _inputs(values: tuple) -> tuple[PlannerConfig, datetime | None, FlightDefaults | None]:
    """A JobInputs answer with its 3-D defaults (None where it gives none)."""
    return (values[0], values[1], values[2] if len(values) > 2 else None)


class Outlet(Protocol):
    """What the worker needs of the node: its reports and its publications."""

    def report(self, level: str, message: str, **values: object) -> None:
        """A status: ``level`` 'ok', 'warn' or 'error'."""

    def publish_error(self, request_id: str, forecast_id: str, message: str) -> None:
        """An error result: the request's answer."""

    def publish_result(self, job: Job, outcome: JobOutcome) -> None:
        """A plan (``outcome.result``): the request's answer."""

    def publish_paths(self, result: TrajectoryInterval) -> None:
        """The paths of the latest forecast's plan."""

    def running(self) -> bool:
        """False once the node shuts down (a failure then is not reported)."""


class PlannerWorker:
    """The worker thread and what it owns: the desk, the input queue, the cluster's jobs.

    Parameters
    ----------
    desk : RequestDesk
    outlet : Outlet
    job_inputs : callable
        ``request -> (config, default departure)``, from the parameters at that moment.
    max_queued : int
        Inputs that may wait (a full queue refuses the next), and jobs that may wait on the
        cluster.
    dask : DaskExecutor or None
        The cluster to plan on; None: here.
    job_timeout_s : float
        How long a job may wait on the cluster for its answer [s].
    fallback : bool
        Plan here a job the cluster lost or did not answer in time (else an error result).
    """

    def __init__(self, desk: RequestDesk, outlet: Outlet, job_inputs: JobInputs,
                 max_queued: int, dask: DaskExecutor | None = None,
                 job_timeout_s: float = 300.0, fallback: bool = True):
        self.desk, self.scheduler, self.outlet = desk, desk.scheduler, outlet
        self._job_inputs, self._fallback = job_inputs, fallback
        self._inputs: queue.Queue = queue.Queue(max_queued)
        self.dask = dask
        self._in_flight = (InFlight(dask, max_queued, job_timeout_s, self._wake)
                           if dask is not None else None)
        self._stop = threading.Event()
        #: A tick waits in the queue: answers that come meanwhile need no other (ticks never
        #: fill the queue that inputs wait in).
        self._tick_queued = threading.Event()
        self._thread = threading.Thread(target=self._work, name='planner', daemon=True)

    @property
    def max_queued(self) -> int:
        return self._inputs.maxsize

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Take no more inputs (a plan in progress completes); callable from any thread."""
        self._stop.set()

    def close(self, timeout_s: float = 30.0) -> None:
        """Stop and wait for the thread; jobs still on the cluster stay unanswered."""
        self._stop.set()
        try:
            self._inputs.put_nowait(('stop', None))
        except queue.Full:
            pass
        self._thread.join(timeout=timeout_s)
        if self.dask is not None:
            self.dask.close()

    def put(self, kind: str, item: Any) -> bool:
        """Queue an input ('intervals', 'ensemble' or 'request'); False when the queue is
        full (the node refuses it)."""
        try:
            self._inputs.put_nowait((kind, item))
            return True
        except queue.Full:
            return False

    def _wake(self) -> None:
        """An answer of the cluster came (a client thread): one tick wakes the worker thread
        (at most one waits in the queue; a full queue wakes it anyway)."""
        if self._tick_queued.is_set():
            return
        self._tick_queued.set()
        if not self.put('tick', None):
            self._tick_queued.clear()

    def _stopping(self) -> bool:
        return self._stop.is_set() or not self.outlet.running()

    def _work(self) -> None:
        scheduler = self.scheduler
        while not self._stop.is_set():
            self._answer_cluster()  # contains its failures, one answer at a time
            deadline = scheduler.wait_deadline
            timeout = 0.1 if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                kind, item = self._inputs.get(timeout=min(timeout, 0.1))
            except queue.Empty:
                kind, item = 'tick', None
            if kind == 'tick':
                self._tick_queued.clear()  # answers that come from now on queue a new one
            if kind == 'stop' or self._stop.is_set():
                break
            try:
                jobs = self.desk.take(kind, item, time.monotonic())
                self._report(scheduler.take_notes())
                self._write_journal()
                for job in jobs:
                    self.plan_job(job)
            except Exception as exc:  # noqa: BLE001 - the worker must survive any input
                if self._stopping():
                    break  # shutting down: the result could not be published anyway
                self.outlet.report('error', f'internal error on {kind}: {exc!r}')

    def _report(self, notes: list[Note]) -> None:
        for note in notes:
            self.outlet.report(note.level, note.message)
            if note.refused is not None:
                self.outlet.publish_error(note.refused.request_id, '', note.message)
                self.desk.refused(note.refused.request_id)

    def _write_journal(self) -> None:
        problem = self.desk.save()
        if problem is not None:
            self.outlet.report('error', problem)

    def plan_job(self, job: Job) -> None:
        """Run ``job`` here, or hand it to the cluster (answered when it completes)."""
        try:
            config, departure, defaults = _inputs(self._job_inputs(job.request))
        except PlannerError as exc:
            self._finish(job, JobOutcome(None, str(exc), 0.0))
            return
        limits = self.scheduler.limits
        if self._in_flight is None:
            self._finish(job, run_job(job.request, job.intervals, job.ensemble, config,
                                      departure, limits, flight_defaults=defaults))
            return
        refused = self._in_flight.submit(job, config, departure, limits, defaults)
        if refused is not None:
            self._finish(job, JobOutcome(None, refused, 0.0))

    def _answer_cluster(self) -> None:
        """Answer the jobs the cluster completed, failed or did not answer in time."""
        if self._in_flight is None:
            return
        for job, outcome, overdue in self._in_flight.answers():
            try:
                if isinstance(outcome, BaseException):
                    outcome = self._after_cluster_failure(job, outcome)
                self._finish(job, outcome)
            except Exception as exc:  # noqa: BLE001 - the worker must survive any result
                if self._stopping():
                    return
                what = 'the expired job' if overdue else 'the result of'
                self.outlet.report('error', f'internal error on {what} '
                                   f'{job.request.request_id}: {exc!r}')

    def _after_cluster_failure(self, job: Job, exc: BaseException) -> JobOutcome:
        """The cluster lost a job: plan it here (``fallback``), or say why not."""
        request = job.request
        if not self._fallback:
            return JobOutcome(None, f'not planned: {exc}', 0.0)
        self.outlet.report('warn', f'{exc}; planning {request.request_id} locally '
                           '(dask_fallback)', request_id=request.request_id)
        try:
            config, departure, defaults = _inputs(self._job_inputs(request))
        except PlannerError as problem:
            return JobOutcome(None, str(problem), 0.0)
        return run_job(request, job.intervals, job.ensemble, config, departure,
                       self.scheduler.limits, flight_defaults=defaults)

    def _finish(self, job: Job, outcome: JobOutcome) -> None:
        """Publish a job's result (or its error result), once; the request is answered."""
        request, iv = job.request, job.intervals
        result = outcome.result
        if result is None:
            self.outlet.report('error', f'request {request.request_id} failed: '
                               f'{outcome.error}', request_id=request.request_id,
                               forecast_id=iv.forecast_id)
            self.outlet.publish_error(request.request_id, iv.forecast_id, str(outcome.error))
            self._answered(request)
            return
        self.scheduler.planned(job)
        self.outlet.publish_result(job, outcome)
        self._answered(request)
        # Jobs on a cluster complete in any order: the latched paths are those of the
        # latest forecast's plans only.
        if iv is self.scheduler.intervals:
            self.outlet.publish_paths(result)
        self.outlet.report('ok', planned_message(request.request_id, iv.forecast_id, result),
                           request_id=request.request_id, forecast_id=iv.forecast_id,
                           compute_s=f'{outcome.compute_s:.3f}', where=outcome.where)

    def _answered(self, request: PlanRequest) -> None:
        """A one-off request got its answer (published): out of the journal."""
        if self.desk.answered(request):
            self._write_journal()
