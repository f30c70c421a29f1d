"""Fleet planning on a Dask cluster: the forecast sent once to every worker (a worker
plugin), batches of flights planned there (:class:`DaskPlanner`)."""

from __future__ import annotations

import os
import time
import uuid
from collections import Counter
from collections.abc import Iterator, Sequence
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np

from grey_quant import WindIntervals
from interval_planner.dask_link import (
    MAX_TIMEOUT_S,
    MIN_TIMEOUT_S,
    DaskUnavailable,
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
from interval_planner.errors import FleetError, ParameterError
from interval_planner.fleet.engine import (
    Engine,
    Outcome,
    _num_threads,
    _Payload,
    _set_threads,
    fleet_planner,
)
from interval_planner.fleet.flights import (
    MAX_BATCH,
    Flight,
)
from interval_planner.fleet.ordering import (
    batches,
)
from interval_planner.planner import (
    PlannerConfig,
)
from interval_planner.wire import error_doc, forecast_info
from msgs_json import encode
from wind_ingest import WindEnsemble

#: Engines built in this process, by forecast key (once per worker and forecast).
BUILDS: Counter = Counter()


def _build(payload: _Payload) -> Engine:
    engine = fleet_planner(payload.intervals, payload.config, payload.ensemble,
                           payload.forecast, payload.flight_fields)
    BUILDS[payload.key] += 1
    return engine


def _worker_planner(key: str) -> Engine:
    """The engine of forecast ``key`` on this worker (:func:`fleet_planner`), built on first
    use (:func:`interval_planner.dask_link.worker_payload`)."""
    try:
        return worker_payload(key, _build)
    except DaskUnavailable as exc:
        raise FleetError(str(exc)) from None


def _builds() -> dict[str, int]:
    return dict(BUILDS)


def _worker_address() -> str:
    from distributed import get_worker
    return str(get_worker().address)


def _plan_batch(key: str, flights: list[Flight], members: bool) -> list[Outcome]:
    """The task: plan a batch on this worker's planner of forecast ``key``."""
    planner = _worker_planner(key)
    _set_threads(worker_payload(key).threads)
    return planner.outcomes(flights, members, worker=_worker_address())


def _warm(key: str) -> tuple[str, int, int]:
    """The task run once per worker by :meth:`DaskPlanner.prepare`: build the planner, load
    the kernels (of a 3-D forecast the 3-D and fuel kernels too, as the planner node loads
    them: :func:`interval_planner.warm.warm_up_all`); returns (worker address, pid, numba
    threads)."""
    from interval_planner.planner import warm_up

    planner = _worker_planner(key)
    payload = worker_payload(key)
    _set_threads(payload.threads)
    if payload.three_d:
        from interval_planner.warm import warm_up_all

        warm_up_all()  # 2-D, in time, and 3-D with an aircraft (OpenAP imported)
    else:
        warm_up()
        if not planner.shares_sweeps:
            _warm_up_in_time()
    return _worker_address(), os.getpid(), _num_threads()


def _warm_up_in_time() -> None:
    """Load (or compile) the kernels of planning in time, on a tiny two-step problem."""
    from interval_planner.timed import plan_in_time

    lat, lon = np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])
    zero, start = np.zeros((2, 2, 3)), datetime(2016, 1, 9, tzinfo=UTC)
    steps = WindIntervals(lat, lon, zero, zero, zero, zero, zero, zero, 'hull', None, 1,
                          (start, start + timedelta(hours=1)))
    plan_in_time(steps, start, (0.0, 0.0), (1.0, 2.0),
                 PlannerConfig(fanout=1, dlat_deg=0.5, dlon_deg=0.5))


class DaskPlanner:
    """Plans on a Dask cluster: an existing one (``scheduler``), or a local cluster of worker
    processes on 127.0.0.1 (``workers``).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, ``tcp://HOST:PORT``.
    workers : int, optional
        Without ``scheduler``: start a LocalCluster of this many worker processes (one task
        thread each) on 127.0.0.1, closed with this object.
    threads_per_worker : int, optional
        Numba threads of each worker's plans (None: numba's default, every core; a local
        cluster's workers get ``NUMBA_NUM_THREADS`` set to it).
    timeout_s : float
        How long to try to reach the scheduler, and to wait for it to take a forecast, warm
        the workers or answer a question [s] (:mod:`interval_planner.dask_link`).
    retries : int
        Re-runs of a task that raised (a task of a lost worker is re-run by the scheduler
        anyway, up to its ``allowed-failures``).
    keep_forecasts : int
        Forecasts kept on the workers; preparing one more releases the oldest.
    tls : TlsFiles, optional
        The CA, certificate and key of a ``tls://`` scheduler. A local cluster always uses
        TLS, with a key made for this run (``Security.temporary``).
    allow_plain_tcp : bool
        Take a ``tcp://`` scheduler off loopback (whoever reaches it runs code here).
    task_timeout_s : float
        Longest wait for the next batch to complete [s]; then the batches still out are
        cancelled and their flights answered with errors.

    Raises
    ------
    FleetError
        The scheduler cannot be reached, or the cluster cannot be started (one line).
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 threads_per_worker: int | None = None, timeout_s: float = 10.0,
                 retries: int = 2, keep_forecasts: int = 2, tls: TlsFiles | None = None,
                 allow_plain_tcp: bool = False, task_timeout_s: float = 900.0):
        if (scheduler is None) == (workers is None):
            raise ParameterError('DaskPlanner needs a scheduler address or a number of '
                                 'workers, not both')
        if scheduler is None and tls is not None:
            raise ParameterError('TLS files are for a scheduler (--scheduler); a local cluster '
                                 'makes its own key')
        if workers is not None and workers < 1:
            raise ParameterError(f'workers={workers}, expected >= 1')
        if threads_per_worker is not None and threads_per_worker < 1:
            raise ParameterError(f'threads_per_worker={threads_per_worker}, expected >= 1')
        if not MIN_TIMEOUT_S <= timeout_s <= MAX_TIMEOUT_S:
            raise ParameterError(f'timeout_s={timeout_s!r}, expected {MIN_TIMEOUT_S:g} to '
                                 f'{MAX_TIMEOUT_S:g} s')
        import logging

        from distributed import LocalCluster
        from distributed.security import Security

        if not 1.0 <= task_timeout_s <= 86400.0:  # NaN too
            raise ParameterError(f'task_timeout_s={task_timeout_s!r}, expected 1 to 86400 s')
        self.threads_per_worker = threads_per_worker
        self.task_timeout_s = task_timeout_s
        self.retries = retries
        self.keep_forecasts = max(1, keep_forecasts)
        self.cluster: Any = None
        self._forecasts: list[str] = []
        self._configs: dict[str, PlannerConfig] = {}
        #: Forecast key -> its flights planned one by one (in time, or in 3-D): a task each.
        self._alone: dict[str, bool] = {}
        self.forecast_id = ''
        self.startup_s = 0.0
        started = time.perf_counter()
        security: Any = None
        if scheduler is None:
            env = ({'NUMBA_NUM_THREADS': str(threads_per_worker)}
                   if threads_per_worker is not None else {})
            # TLS on loopback too: a key of this run only, so no other local user's process
            # can drive the cluster (or run code in this one through its pickles).
            security = Security.temporary()
            try:
                self.cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    host='127.0.0.1', dashboard_address='127.0.0.1:0', env=env,
                    silence_logs=logging.ERROR, security=security, protocol='tls://')
            except (OSError, TimeoutError, RuntimeError) as exc:  # Runtime: a worker failed
                raise FleetError(f'cannot start a local Dask cluster of {workers} workers: '
                                 f'{type(exc).__name__}: {first_line(exc)}') from None
            address = str(self.cluster.scheduler_address)
        else:
            problem = (scheduler_address_problem(scheduler)
                       or transport_problem(scheduler, tls, allow_plain_tcp))
            if problem is not None:
                raise FleetError(f'--scheduler {scheduler!r}: {problem}')
            address = scheduler
            security = None if tls is None else tls.security()
        self._address = address
        self.timeout_s = timeout_s
        try:
            self.client = open_client(address, timeout_s, security)
        except DaskUnavailable as exc:
            self.close()
            raise FleetError(str(exc)) from None
        if workers is not None:
            wait_s = max(60.0, timeout_s)
            try:
                with_deadline(lambda: self.client.wait_for_workers(workers, timeout=wait_s),
                              wait_s + 1.0, f'the local Dask cluster of {workers} workers')
            except DaskUnavailable as exc:
                self.close()
                raise FleetError(f'the local Dask cluster did not start {workers} workers: '
                                 f'{str(exc).split(": ", 1)[-1]}') from None
        self.startup_s = time.perf_counter() - started

    @property
    def address(self) -> str:
        """The scheduler's address."""
        return self._address

    def _ask(self, call: Any, what: str) -> Any:
        """``call()`` on the client within the timeout; FleetError (one line) otherwise."""
        try:
            return with_deadline(call, self.timeout_s, what)
        except DaskUnavailable as exc:
            raise FleetError(str(exc)) from None

    def worker_pids(self) -> dict[str, int]:
        """Process id of each worker, by worker address."""
        pids = self._ask(lambda: self.client.run(os.getpid), 'asking the workers their pids')
        return {str(k): int(v) for k, v in pids.items()}

    def worker_builds(self) -> dict[str, dict[str, int]]:
        """Planners each worker built, by forecast key (1 each: once per forecast)."""
        builds = self._ask(lambda: self.client.run(_builds), 'asking the workers their builds')
        return {str(k): v for k, v in builds.items()}

    def n_workers(self) -> int:
        """Workers the scheduler knows now."""
        info = self._ask(self.client.scheduler_info, 'asking the scheduler its workers')
        return len(info['workers'])

    def prepare(self, intervals: WindIntervals, config: PlannerConfig | None = None,
                ensemble: WindEnsemble | None = None, forecast: dict | None = None,
                warm: bool = True, flight_fields: dict | None = None) -> str:
        """Send a forecast to every worker (once each; workers that join later get it when
        they join) and, with ``warm``, build its planner and load the kernels on each worker
        now; return its key (new plans use the forecast prepared last).

        A forecast of several valid times is planned in time (:class:`TimedFleetPlanner`),
        one of one valid time with shared sweeps (:func:`fleet_planner`). A forecast of
        several levels (a :class:`~interval_planner.plan3d.LevelStack` of intervals, and of
        ensembles) or ``flight_fields`` (the run's flight options) plan every flight in 3-D,
        flying its ``aircraft`` cell, as in-process; such flights are planned one by one,
        a task each.
        """
        config = PlannerConfig() if config is None else config
        if forecast is None:
            forecast = forecast_info(ensemble if ensemble is not None else intervals)
        key = f'{intervals.forecast_id}-{uuid.uuid4().hex[:12]}'
        payload = _Payload(intervals, config, ensemble, forecast, self.threads_per_worker, key,
                           None if flight_fields is None else dict(flight_fields))
        try:
            send_forecast(self.client, key, payload, self.timeout_s)
        except DaskUnavailable as exc:
            raise FleetError(str(exc)) from None
        self._forecasts.append(key)
        self._configs[key] = config
        self._alone[key] = intervals.n_steps > 1 or payload.three_d
        self.forecast_id = intervals.forecast_id
        while len(self._forecasts) > self.keep_forecasts:
            self.release(self._forecasts[0])
        if warm:
            self.warm(key)
        return key

    def warm(self, key: str | None = None) -> list[tuple[str, int, int]]:
        """Build the planner of forecast ``key`` on every worker now; (address, pid, numba
        threads) of each."""
        key = key or self._forecasts[-1]
        workers = self._ask(self.client.scheduler_info, 'asking the scheduler its workers')
        futures = [self.client.submit(_warm, key, workers=[w], allow_other_workers=False,
                                      pure=False, key=f'warm-{key}-{w}')
                   for w in workers['workers']]
        # Loading or compiling the kernels takes up to a minute on a cold cache.
        wait_s = max(120.0, self.timeout_s)
        try:
            return list(with_deadline(lambda: self.client.gather(futures), wait_s,
                                      f'warming forecast {key} on the workers'))
        except DaskUnavailable as exc:
            raise FleetError(str(exc)) from None

    def release(self, key: str) -> None:
        """Remove forecast ``key`` from the workers."""
        if key in self._forecasts:
            self._forecasts.remove(key)
            self._configs.pop(key, None)
            self._alone.pop(key, None)
            drop_forecast(self.client, key, self.timeout_s)

    def _key(self, key: str | None) -> str:
        if key is None:
            if not self._forecasts:
                raise ParameterError('no forecast prepared: call prepare() first')
            return self._forecasts[-1]
        return key

    def submit_batch(self, flights: list[Flight], members: bool = False,
                     key: str | None = None) -> Any:
        """Submit one batch of flights; a Dask future of its list of :class:`Outcome`."""
        return self.client.submit(_plan_batch, self._key(key), flights, members,
                                  pure=False, retries=self.retries)

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 batch_size: int = MAX_BATCH, key: str | None = None
                 ) -> Iterator[list[Outcome]]:
        """Plan flights in batches on the cluster; yield each batch's outcomes as it
        completes (a batch whose task failed for good gives an error outcome per flight).
        A forecast in time, or in 3-D, shares no sweeps: each flight is a task of its own.

        The wait has a deadline: when no batch completes within ``task_timeout_s`` (a
        scheduler gone silent, every worker hung), the batches still out are cancelled and
        each of their flights gets an error outcome saying so."""
        from distributed import as_completed

        key = self._key(key)
        alone = self._alone.get(key, False)  # nothing to share: a task per flight
        todo = batches(flights, 1 if alone else batch_size, shared=not alone)
        futures = {self.submit_batch(b, members, key): b for b in todo}
        done = as_completed(list(futures), loop=self.client.loop)
        while futures:
            try:
                future = with_deadline(lambda: next(done), self.task_timeout_s,
                                       'waiting for a batch')
            except DaskUnavailable:
                message = (f'the Dask cluster completed no batch within '
                           f'{self.task_timeout_s:g} s (--task-timeout); cancelled')
                for future, batch in futures.items():
                    cancel_future(future)
                    yield self._failed(batch, message)
                return
            batch = futures.pop(future)
            if future.status == 'finished':
                yield future.result()
            else:
                exc = None if future.status == 'cancelled' else future.exception()
                reason = (f'{type(exc).__name__}: {exc}' if exc is not None
                          else f'it was {future.status} on the cluster (no error of its own)')
                yield self._failed(batch, f'the planning task failed: {reason}')
            future.release()

    def _failed(self, batch: Sequence[Flight], message: str) -> list[Outcome]:
        return [Outcome(f.index, f.line, f.flight_id, 'error',
                        encode(error_doc(f.flight_id, self.forecast_id, message)), message)
                for f in batch]

    def close(self) -> None:
        """Remove this planner's forecasts from the workers (a cluster outlives its
        clients), close the client and, if this object started it, the local cluster."""
        client = getattr(self, 'client', None)
        if client is not None:
            for key in list(getattr(self, '_forecasts', [])):
                if self.cluster is None:  # a local cluster goes whole
                    drop_forecast(client, key, min(self.timeout_s, 5.0))
            self._forecasts = []
            try:
                client.close()
            except Exception:  # noqa: BLE001 - closing what may be gone already
                pass
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def __enter__(self) -> DaskPlanner:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
