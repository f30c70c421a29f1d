"""Where the planner node's jobs run: in its own process, or on a Dask cluster (no ROS).

Both run :func:`interval_planner.jobs.plan_request`, so a request gets the same result
either way. :class:`DaskExecutor` reaches the cluster through
:mod:`interval_planner.dask_link` (the fleet's one too: every wait has a deadline, the
connection included) and sends each forecast to every worker once (a worker plugin, so a
worker that joins later gets it too), not once per request, and keeps a planner cache per
worker process; each submitted job's future completes once, with the plan or with the
reason it was refused (a refusal is a result, not a failure, so the engine never retries
it). A task whose worker died is re-run by the scheduler on another worker.

3-D jobs take the same path: a forecast of several levels (a
:class:`~interval_planner.plan3d.LevelStack` of intervals, and one of ensembles) is the
payload sent once, whole, every level in it; the request carries its own flight fields and
each job the node's 3-D defaults (:class:`~interval_planner.plan3d.FlightDefaults`), so a
worker plans in 3-D exactly as :func:`run_job` does here. :meth:`DaskExecutor.warm` loads
the workers' kernels (the 3-D and fuel ones too, on request) before the first job.
:class:`InFlight` is the planner node's account of the jobs it handed to the cluster: each
is answered once, when it completes or when it is overdue.
"""

from __future__ import annotations

import functools
import itertools
import queue
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from grey_quant import WindIntervals
from interval_planner.dask_link import (
    MAX_TIMEOUT_S,
    MIN_TIMEOUT_S,
    TlsFiles,
    drop_forecast,
    first_line,
    open_client,
    scheduler_address_problem,
    send_forecast,
    transport_problem,
    with_deadline,
    worker_payload,
)
from interval_planner.dask_link import cancel as cancel_future
from interval_planner.errors import DaskUnavailable, PlannerError
from interval_planner.jobs import PlannerCache, plan_request
from interval_planner.plan3d import FlightDefaults
from interval_planner.planner import PlannerConfig, TrajectoryInterval
from interval_planner.scheduler import Job, Limits
from interval_planner.wire import PlanRequest
from wind_ingest import WindEnsemble

__all__ = ['MAX_TIMEOUT_S', 'MIN_TIMEOUT_S', 'DaskExecutor', 'DaskUnavailable', 'InFlight',
           'JobOutcome', 'connect', 'run_job', 'scheduler_address_problem']

#: The planners of this process (a Dask worker's, or the node's own).
_PLANNERS = PlannerCache()


@dataclass(frozen=True)
class JobOutcome:
    """What became of one job: a plan, or the reason it was refused."""

    result: TrajectoryInterval | None
    error: str | None
    compute_s: float
    #: Where it ran: 'local', or the Dask worker's address.
    where: str = 'local'


def run_job(request: PlanRequest, intervals: WindIntervals, ensemble: WindEnsemble | None,
            config: PlannerConfig, default_departure: datetime | None, limits: Limits | None,
            where: str = 'local', flight_defaults: FlightDefaults | None = None
            ) -> JobOutcome:
    """Plan one job in this process: the outcome, refusals and failures included (it
    never raises). ``intervals`` may be a forecast of several levels (a LevelStack),
    ``flight_defaults`` the 3-D fields of requests that leave them out."""
    started = time.perf_counter()
    try:
        result = plan_request(request, intervals, config, ensemble, _PLANNERS,
                              default_departure, limits, flight_defaults=flight_defaults)
    except PlannerError as exc:
        return JobOutcome(None, str(exc), time.perf_counter() - started, where)
    except Exception as exc:  # noqa: BLE001 - a job's failure is its answer, never a crash
        return JobOutcome(None, f'internal error: {type(exc).__name__}: {first_line(exc)}',
                          time.perf_counter() - started, where)
    return JobOutcome(result, None, time.perf_counter() - started, where)


def _run_on_worker(key: str, request: PlanRequest, config: PlannerConfig,
                   default_departure: datetime | None, limits: Limits | None,
                   with_members: bool, flight_defaults: FlightDefaults | None = None
                   ) -> JobOutcome:
    """The Dask task: :func:`run_job` on the worker's copy of forecast ``key``."""
    from distributed import get_worker

    try:
        intervals, ensemble = worker_payload(key)
    except DaskUnavailable as exc:
        return JobOutcome(None, f'internal error: {exc}', 0.0, str(get_worker().address))
    return run_job(request, intervals, ensemble if with_members else None, config,
                   default_departure, limits, str(get_worker().address), flight_defaults)


def _warm_worker(three_d: bool) -> tuple[str, list[str]]:
    """The task of :meth:`DaskExecutor.warm`: this worker's kernels loaded (compiled where
    numba's cache lacks them) as the node loads its own; (worker address, kernels compiled
    now)."""
    from distributed import get_worker

    from interval_planner.warm import warm_up_all

    return str(get_worker().address), warm_up_all(three_d=three_d)


class _Task:
    """A job handed to :class:`DaskExecutor`: its Dask future once sent; one cancelled
    before that is never sent."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.future: Any = None
        self.cancelled = False


class DaskExecutor:
    """Jobs on an existing Dask cluster.

    Parameters
    ----------
    scheduler : str
        ``tcp://HOST:PORT`` of a running scheduler.
    timeout_s : float
        How long to try to reach it, and to wait for it to take a forecast [s].
    tls : TlsFiles, optional
        The CA, certificate and key of a ``tls://`` scheduler.
    allow_plain_tcp : bool
        Take a ``tcp://`` scheduler off loopback.
    keep_forecasts : int
        Forecasts kept on the workers (a forecast with and without its ensemble counts
        twice); scattering one more releases the oldest.

    Raises
    ------
    DaskUnavailable
        The address is malformed, or the scheduler cannot be reached in time (one line).
    """

    def __init__(self, scheduler: str, timeout_s: float = 10.0, keep_forecasts: int = 4,
                 tls: TlsFiles | None = None, allow_plain_tcp: bool = False):
        problem = (scheduler_address_problem(scheduler)
                   or transport_problem(scheduler, tls, allow_plain_tcp,
                                        ('dask_tls_ca/dask_tls_cert/dask_tls_key',
                                         'dask_allow_plain_tcp')))
        if problem is not None:
            raise DaskUnavailable(f'dask_scheduler {scheduler!r}: {problem}')
        self.client = open_client(scheduler, timeout_s, None if tls is None else tls.security())
        self.address = scheduler
        self.timeout_s = timeout_s
        self._sender = ThreadPoolExecutor(max_workers=1, thread_name_prefix='dask-send')
        self.keep_forecasts = max(1, keep_forecasts)
        #: Forecasts on the workers, oldest first: (intervals, ensemble, key).
        self._forecasts: list[tuple[WindIntervals, WindEnsemble | None, str]] = []
        #: The warm-up tasks of :meth:`warm` (a future dropped is a task cancelled).
        self._warming: list[Any] = []

    def warm(self, three_d: bool = False) -> list[Any]:
        """Load the planner's kernels on every worker of the cluster now, as the node loads
        its own (:func:`interval_planner.warm.warm_up_all`; ``three_d``: the 3-D and fuel
        kernels too, OpenAP imported), so a worker's first job does not pay for it: a task
        per worker, not waited for (a job sent meanwhile waits behind it on a worker of one
        thread). A worker that joins later loads them with its first job. Returns the
        futures, each of (worker address, kernels compiled now); none where the scheduler
        does not say its workers within the timeout (the jobs will say what is wrong)."""
        try:
            info = with_deadline(self.client.scheduler_info, self.timeout_s,
                                 'asking the Dask scheduler its workers')
            tag = uuid.uuid4().hex[:12]
            futures = [self.client.submit(_warm_worker, three_d, workers=[w],
                                          allow_other_workers=False, pure=False,
                                          key=f'interval_planner-warm-{tag}-{w}')
                       for w in info['workers']]
        except Exception:  # noqa: BLE001 - a warm-up is a courtesy: the jobs report failures
            return []
        self._warming = futures
        return futures

    def _forecast(self, intervals: WindIntervals, ensemble: WindEnsemble | None) -> str:
        """The key of this forecast on the workers, sent once (DaskUnavailable if the
        cluster does not take it within the timeout)."""
        for iv, ens, key in self._forecasts:
            if iv is intervals and ens is ensemble:
                return key
        key = f'{intervals.forecast_id}-{uuid.uuid4().hex[:12]}'
        send_forecast(self.client, key, (intervals, ensemble), self.timeout_s)
        self._forecasts.append((intervals, ensemble, key))
        while len(self._forecasts) > self.keep_forecasts:
            drop_forecast(self.client, self._forecasts.pop(0)[2], self.timeout_s)
        return key

    def submit(self, request: PlanRequest, intervals: WindIntervals,
               ensemble: WindEnsemble | None, config: PlannerConfig,
               default_departure: datetime | None, limits: Limits | None,
               done: Callable[[JobOutcome | BaseException], None],
               flight_defaults: FlightDefaults | None = None) -> Any:
        """Plan one job on the cluster; ``done`` is called once, from a thread of the client
        or of this executor, with its outcome, or with the exception where the cluster
        failed it (a lost scheduler, a task that failed on every worker it was given, a
        cancelled one:
        :class:`DaskUnavailable`). Returns at once (the sending is done by a thread of this
        executor: a hung worker holds up a scatter, never the caller), with the task, for
        :meth:`cancel`."""
        task = _Task()
        try:
            self._sender.submit(self._send, task, request, intervals, ensemble, config,
                                default_departure, limits, done, flight_defaults)
        except RuntimeError as exc:  # closed
            done(DaskUnavailable(f'the Dask executor is closed ({first_line(exc)})'))
        return task

    def _send(self, task: _Task, request: PlanRequest, intervals: WindIntervals,
              ensemble: WindEnsemble | None, config: PlannerConfig,
              default_departure: datetime | None, limits: Limits | None,
              done: Callable[[JobOutcome | BaseException], None],
              flight_defaults: FlightDefaults | None = None) -> None:
        """:meth:`submit`'s work, on the sender thread."""
        if task.cancelled:
            done(DaskUnavailable('cancelled before it was sent to the Dask cluster'))
            return
        try:
            # The ensemble is sent with the intervals (they belong together); a job without
            # members leaves it unused on the worker.
            forecast = self._forecast(intervals, ensemble)
            future = self.client.submit(_run_on_worker, forecast, request, config,
                                        default_departure, limits, ensemble is not None,
                                        flight_defaults, pure=False)
        except Exception as exc:  # noqa: BLE001 - a cluster that went away: the caller decides
            done(DaskUnavailable(f'the Dask scheduler at {self.address} did not take the job '
                                 f'({type(exc).__name__}: {first_line(exc)})'))
            return

        def finished(f: Any) -> None:
            try:
                outcome = f.result() if f.status == 'finished' else f.exception()
            except BaseException as exc:  # noqa: BLE001 - cancelled, lost: handed over
                outcome = exc
            if not isinstance(outcome, JobOutcome):
                outcome = DaskUnavailable(f'the Dask cluster failed the job '
                                          f'({type(outcome).__name__}: '
                                          f'{first_line(outcome)})')
            done(outcome)

        future.add_done_callback(finished)
        with task.lock:
            task.future = future
            if task.cancelled:
                cancel_future(future)

    def cancel(self, task: _Task) -> None:
        """Cancel a task of :meth:`submit`, sent or not (its ``done`` is still called once,
        with the cancellation)."""
        with task.lock:
            task.cancelled = True
            if task.future is not None:
                cancel_future(task.future)

    def close(self) -> None:
        """Stop: jobs not yet sent are dropped (their ``done`` is not called; the one being
        sent gets its error), and this executor's forecasts are removed from the workers (a
        cluster outlives its clients)."""
        self._sender.shutdown(wait=False, cancel_futures=True)
        self._warming = []
        for _, _, key in self._forecasts:
            drop_forecast(self.client, key, min(self.timeout_s, 5.0))
        self._forecasts.clear()
        try:
            self.client.close()
        except Exception:  # noqa: BLE001 - closing what may be gone already
            pass


def connect(address: str, timeout_s: float, tls: TlsFiles | None = None,
            allow_plain_tcp: bool = False) -> DaskExecutor:
    """The executor of the cluster at ``address`` (the node's ``dask_scheduler``, over TLS
    with ``tls``); DaskUnavailable (one line) where there is none, its transport is refused
    (:func:`interval_planner.dask_link.transport_problem`) or it cannot be reached."""
    if not address:
        raise DaskUnavailable('executor "dask" needs dask_scheduler (tls://HOST:PORT)')
    return DaskExecutor(address, timeout_s, tls=tls, allow_plain_tcp=allow_plain_tcp)


class InFlight:
    """The jobs handed to a :class:`DaskExecutor` and not answered yet (no ROS).

    The node's worker thread submits and takes the answers; the client's threads only queue
    them and call ``wake``. Each job is answered once: with its outcome, or, for a job the
    cluster failed or did not answer within ``timeout_s`` (then cancelled there), with the
    exception; an answer that comes after that is dropped.

    Parameters
    ----------
    dask : DaskExecutor
    max_jobs : int
        Jobs that may wait on the cluster at once; one more is refused.
    timeout_s : float
        How long a job may wait for its answer [s].
    wake : callable
        Called (from a client thread) after an answer came, to wake the worker thread.
    clock : callable
        Monotonic time [s].
    """

    def __init__(self, dask: DaskExecutor, max_jobs: int, timeout_s: float,
                 wake: Callable[[], None], clock: Callable[[], float] = time.monotonic):
        self.dask, self.max_jobs, self.timeout_s = dask, max_jobs, timeout_s
        self._wake, self._clock = wake, clock
        #: Jobs on the cluster, by token: each is answered once, when it completes.
        self._jobs: dict[int, Job] = {}
        #: When each of them is due (monotonic s) and its task, in submission order.
        self._due: dict[int, tuple[float, Any]] = {}
        self._tokens = itertools.count()
        self._completed: queue.SimpleQueue = queue.SimpleQueue()

    def __len__(self) -> int:
        return len(self._jobs)

    def submit(self, job: Job, config: PlannerConfig, default_departure: datetime | None,
               limits: Limits | None, flight_defaults: FlightDefaults | None = None
               ) -> str | None:
        """Hand ``job`` to the cluster; None, or why it is refused (too many wait)."""
        if len(self._jobs) >= self.max_jobs:
            return (f'refused: {len(self._jobs)} jobs already wait on the Dask cluster '
                    '(max_queued_jobs)')
        token = next(self._tokens)
        self._jobs[token] = job
        request = job.request
        task = self.dask.submit(request, job.intervals, job.ensemble, config,
                                default_departure, limits,
                                functools.partial(self._on_completed, token), flight_defaults)
        self._due[token] = (self._clock() + self.timeout_s, task)
        return None

    def _on_completed(self, token: int, outcome: JobOutcome | BaseException) -> None:
        self._completed.put((token, outcome))
        self._wake()

    def completed(self) -> Iterator[tuple[Job, JobOutcome | BaseException]]:
        """The answers that came, each job once, in the order they came."""
        while True:
            try:
                token, outcome = self._completed.get_nowait()
            except queue.Empty:
                return
            job = self._jobs.pop(token, None)
            self._due.pop(token, None)
            if job is not None:  # None: answered already (or given up on)
                yield job, outcome

    def answers(self) -> Iterator[tuple[Job, JobOutcome | BaseException, bool]]:
        """``(job, outcome or exception, overdue)`` for every job to answer now: those that
        completed, then those overdue (cancelled on the cluster; the answers that came while
        the one before was being answered are taken first). Answer each before taking the
        next: the clock is read as they are taken."""
        for job, outcome in self.completed():
            yield job, outcome, False
        now = self._clock()
        while self._due:
            token, (due, task) = next(iter(self._due.items()))
            if due > now:  # submission order, one timeout: the others are due later
                return
            for job, outcome in self.completed():
                yield job, outcome, False
            if token not in self._due:
                continue
            del self._due[token]
            late = self._jobs.pop(token, None)
            if late is None:
                continue
            self.dask.cancel(task)
            yield late, DaskUnavailable(f'the Dask cluster did not answer within '
                                       f'{self.timeout_s:g} s (dask_job_timeout_s)'), True

    def close(self) -> None:
        """Close the executor: jobs still on the cluster stay unanswered."""
        self.dask.close()


