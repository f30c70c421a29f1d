"""interval_planner_node: plans every request on the latest wind intervals.

Subscribes /wind/intervals and /wind/ensemble (latched; the ensemble only serves per-member
baselines) and /plan/request; publishes /plan/result (TrajectoryInterval JSON) and the
lower, upper and mean paths as nav_msgs/Path on /plan/path/{lower,upper,mean}.

Path convention: ``header.frame_id = 'wgs84'``; each pose has ``position.x`` = longitude
[deg east], ``position.y`` = latitude [deg north], ``position.z`` = 0, and an orientation
whose yaw is the direction of the next leg on the lon/lat plane (ENU: 0 = east,
counter-clockwise positive).

Standing requests (the default request from parameters, and every request with
``standing`` true) are planned again whenever new intervals arrive.

Time: intervals of several valid times are planned in time (4-D) from the request's
``departure_time``, else ``default_departure``, else the first valid time; one valid time is
planned on that frozen wind (see :mod:`interval_planner.jobs`).

Executor: with ``executor:=dask`` the jobs run on the Dask cluster at ``dask_scheduler``
(:mod:`interval_planner.executor`) and each result is published once, as it completes, while
the node keeps serving. A scheduler that cannot be reached at start is an ERROR on
/diagnostics and the node plans locally (``dask_fallback`` true, the default) or exits 2
with one line (false); a job the cluster loses later is planned locally, or answered with an
error result.

What is planned when is decided by :mod:`interval_planner.scheduler` (no ROS there); this
node decodes, feeds it and publishes. Threading: the subscription callbacks only decode and
queue; one worker thread takes the queue in arrival order, runs the scheduler and plans. So
a long plan (members) never blocks the executor (the diagnostics keep coming), every
forecast gets its results in order (on a Dask cluster: as they complete, the latched paths
those of the latest forecast), and a burst of requests is answered one by one, each tied to
its request id. Every callback contains every failure of its input: it is reported
on /diagnostics (and a refused request is answered with an error result when its id can be
read); nothing a peer publishes ends the node.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import queue
import sys
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from datetime import datetime
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path as PathMsg
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from std_msgs.msg import String

from grey_quant.wire import doc_to_interval_series
from interval_planner.delivery import Journal, SeenRequests, ack_doc
from interval_planner.errors import PlannerError
from interval_planner.executor import (
    MAX_TIMEOUT_S,
    MIN_TIMEOUT_S,
    DaskExecutor,
    DaskUnavailable,
    JobOutcome,
    run_job,
)
from interval_planner.planner import Path, PlannerConfig, TrajectoryInterval, warm_up
from interval_planner.scheduler import Job, Limits, Scheduler
from interval_planner.settings import SETTINGS, config_kwargs
from interval_planner.wire import (
    PlanRequest,
    encode_result,
    error_doc,
    forecast_info,
    parse_departure,
    request_from_doc,
)
from msgs_json import DEFAULT_MAX_BYTES, MessageError, decode, encode
from ros_common.ros import (
    LATCHED_QOS,
    LATCHED_SUB_QOS,
    REQUEST_QOS,
    RESULT_QOS,
    Diagnostics,
    choices_guard,
    declare,
    run_nodes,
)
from ros_common.trust import NodeTrust
from wind_ingest.wire import doc_to_series

EXECUTORS = ('local', 'dask')
#: Largest PlanRequest read [bytes]: a request is a few hundred bytes; the grids' limit
#: (max_message_bytes, hundreds of MiB) would let one request cost gigabytes of objects.
MAX_REQUEST_BYTES = 1 << 20


class IntervalPlannerNode(Node):
    def __init__(self, **kwargs: Any):
        super().__init__('interval_planner', **kwargs)
        for setting in SETTINGS:  # the planner's knobs: one declaration, in settings.py
            unit = f' [{setting.unit}]' if setting.unit else ''
            declare(self, setting.name, setting.default, f'Default {setting.help}{unit}.',
                    range_=setting.range, choices=setting.choices)
        declare(self, 'default_origin_deg', [30.0, -90.0], 'Default request origin [lat, lon].')
        declare(self, 'default_destination_deg', [60.0, 10.0],
                'Default request destination [lat, lon].')
        declare(self, 'default_departure', '',
                'Departure of requests without departure_time (ISO 8601, e.g. '
                '2016-01-09T03:00Z); empty: the forecast\'s first valid time.')
        declare(self, 'plan_default', True,
                'Plan the default request as soon as intervals arrive.')
        declare(self, 'members', True,
                'Plan every ensemble member too (the probability-method baseline).')
        declare(self, 'members_wait_s', 3.0,
                'How long new intervals wait for their ensemble when members are asked for '
                '[s]; after it they are planned without members.', range_=(0.0, 600.0))
        limits = Limits()
        declare(self, 'max_standing_requests', limits.max_standing,
                'Standing requests kept (oldest dropped first); also the one-off requests '
                'that may wait for intervals.', range_=(1, 100000))
        declare(self, 'max_queued_jobs', 10000,
                'Inputs waiting for the planner before new ones are refused.',
                range_=(1, 1_000_000))
        declare(self, 'max_message_bytes', DEFAULT_MAX_BYTES,
                'Largest input document accepted [bytes].', range_=(1024, 2**31 - 1))
        declare(self, 'max_members', limits.max_members,
                'Largest ensemble accepted [members].', range_=(1, 100000))
        declare(self, 'max_wind_nodes', limits.max_wind_nodes,
                'Largest wind grid accepted [lat x lon nodes].', range_=(4, 2**31 - 1))
        declare(self, 'max_grid_nodes', limits.max_grid_nodes,
                'Largest planning grid of a job [nodes].', range_=(4, 2**31 - 1))
        declare(self, 'max_job_mb', limits.max_job_bytes // 2**20,
                'Largest estimated memory of a job [MiB].', range_=(1, 2**20))
        declare(self, 'executor', 'local', 'Where plans run: "local" (this process) or '
                '"dask" (the cluster at dask_scheduler).', choices=EXECUTORS, read_only=True)
        declare(self, 'dask_scheduler', '', 'Address of the Dask scheduler, tcp://HOST:PORT '
                '(executor "dask").', read_only=True)
        declare(self, 'dask_timeout_s', 10.0, 'How long to try to reach the Dask scheduler '
                'at start [s].', range_=(MIN_TIMEOUT_S, MAX_TIMEOUT_S), read_only=True)
        declare(self, 'dask_job_timeout_s', 300.0, 'Longest a job may wait on the Dask cluster '
                'for its answer; then it is planned locally (dask_fallback) or answered with '
                'an error, and a late answer is dropped [s].', range_=(1.0, 86400.0),
                read_only=True)
        declare(self, 'dask_fallback', True, 'Plan locally when the Dask scheduler cannot be '
                'reached (true), or exit at start (false).', read_only=True)
        declare(self, 'state_file', '',
                'Journal of standing and unanswered requests, so they survive a restart '
                '(a JSON file); empty: none.', read_only=True)
        self.add_on_set_parameters_callback(choices_guard(
            {s.name: s.choices for s in SETTINGS if s.choices}))
        self.add_on_set_parameters_callback(_departure_guard)
        self.diagnostics = Diagnostics(self)
        self.trust = NodeTrust(self)
        #: Per forecast: the verified signer of its ensemble, as the verified intervals say.
        self._forecast_signers: OrderedDict[str, dict] = OrderedDict()
        param = self._param
        # State below belongs to the worker thread.
        self.scheduler = Scheduler(
            members_default=param('members'), members_wait_s=param('members_wait_s'),
            limits=Limits(max_members=param('max_members'),
                          max_wind_nodes=param('max_wind_nodes'),
                          max_grid_nodes=param('max_grid_nodes'),
                          max_job_bytes=param('max_job_mb') * 2**20,
                          max_standing=param('max_standing_requests'),
                          max_pending=param('max_standing_requests')))
        #: One-off requests taken and not answered yet (journaled), and requests seen.
        self._unanswered: OrderedDict[str, PlanRequest] = OrderedDict()
        self._seen = SeenRequests()
        self._journal = Journal(param('state_file')) if param('state_file') else None
        if param('plan_default'):
            try:
                default = PlanRequest('default', tuple(param('default_origin_deg')),
                                      tuple(param('default_destination_deg')))
            except (PlannerError, ValueError) as exc:  # stops the node: one line, exit 2
                raise ParameterException(f'default request: {exc}',
                                         ['default_origin_deg']) from None
            self.scheduler.on_request(default, time.monotonic())
            self.scheduler.take_notes()  # "waits for intervals": said once below
        self._default_departure()  # a bad start value stops the node: one line, exit 2
        self.dask: DaskExecutor | None = None
        #: Jobs on the cluster, by token: each is answered once, when it completes.
        self._in_flight: dict[int, Job] = {}
        #: When each of them is due (monotonic s) and its task, in submission order.
        self._due: dict[int, tuple[float, Any]] = {}
        self._tokens = itertools.count()
        self._completed: queue.SimpleQueue = queue.SimpleQueue()
        dask_problem = self._start_dask() if param('executor') == 'dask' else None
        restored = self._restore()
        self.result_pub = self.create_publisher(String, '/plan/result', RESULT_QOS)
        self.ack_pub = self.create_publisher(String, '/plan/ack', REQUEST_QOS)
        # Paths are built only for topics someone listens to (the nav_msgs/Path of 401 poses
        # cost as much as the plan); a subscriber that comes later gets the latest at once.
        self._paths_lock = threading.Lock()
        self._latest_result: TrajectoryInterval | None = None
        self._unsent_paths: set[str] = set()
        self.path_pubs = {name: self.create_publisher(
            PathMsg, f'/plan/path/{name}', LATCHED_QOS,
            event_callbacks=PublisherEventCallbacks(
                matched=functools.partial(self._on_path_matched, name)))
            for name in ('lower', 'upper', 'mean')}
        self._jobs: queue.Queue = queue.Queue(param('max_queued_jobs'))
        self._handlers: dict[str, Callable[[Any, float], list[Job]]] = {
                          'intervals': self.scheduler.on_intervals,
                          'ensemble': self.scheduler.on_ensemble,
                          'request': self.scheduler.on_request}
        self._stop = threading.Event()
        self._worker = threading.Thread(target=self._work, name='planner', daemon=True)
        self.create_subscription(String, '/wind/intervals', self.on_intervals, LATCHED_SUB_QOS)
        self.create_subscription(String, '/wind/ensemble', self.on_ensemble, LATCHED_SUB_QOS)
        self.create_subscription(String, '/plan/request', self.on_request, REQUEST_QOS)
        warm_up()  # load the numba kernels before the first intervals arrive
        self.context.on_shutdown(self._stop.set)  # SIGINT: finish the current job, no more
        self._worker.start()
        where = (f'; planning on the Dask cluster at {self.dask.address}'
                 if self.dask is not None else '')
        if dask_problem is not None:
            self.diagnostics.report(Diagnostics.ERROR, f'{dask_problem}; planning locally '
                                    '(dask_fallback)')
        else:
            self.diagnostics.report(Diagnostics.OK, 'waiting for /wind/intervals' + where
                                    + (f'; {restored} requests restored from '
                                       f"{param('state_file')}" if restored else ''))

    def _start_dask(self) -> str | None:
        """Connect to the cluster: None, or the reason it failed (with ``dask_fallback``;
        without it the node stops: one line, exit 2)."""
        try:
            address = self._param('dask_scheduler')
            if not address:
                raise DaskUnavailable('executor "dask" needs dask_scheduler '
                                      '(tcp://HOST:PORT)')
            self.dask = DaskExecutor(address, self._param('dask_timeout_s'))
            return None
        except DaskUnavailable as exc:
            if not self._param('dask_fallback'):
                raise ParameterException(f'{exc} (dask_fallback is false)',
                                         ['dask_scheduler']) from None
            return str(exc)

    def _default_departure(self) -> datetime | None:
        text = self._param('default_departure')
        if not text:
            return None
        try:
            return parse_departure(text)
        except PlannerError as exc:
            raise ParameterException(str(exc), ['default_departure']) from None

    def _restore(self) -> int:
        """Standing and unanswered requests of the journal, back in the scheduler."""
        if self._journal is None:
            return 0
        requests, problems = self._journal.load()
        for problem in problems:
            self.get_logger().warning(problem)
        for request in requests:
            if not request.standing:
                self._unanswered[request.request_id] = request
            self.scheduler.on_request(request, time.monotonic())
        self.scheduler.take_notes()
        return len(requests)

    def _write_journal(self):
        if self._journal is None:
            return
        try:
            self._journal.write([r for r in [*self.scheduler.standing.values(),
                                             *self._unanswered.values()]
                                 if r.request_id != 'default'])
        except OSError as exc:
            self.diagnostics.report(Diagnostics.ERROR,
                                    f'cannot write {self._journal.path}: {exc}')

    def _param(self, name: str):
        return self.get_parameter(name).value

    # -- inputs (executor thread): decode, convert, queue ---------------------------------

    def _decode(self, msg: String, schema: str, topic: str, convert,
                max_bytes: int | None = None):
        """The model of a message, or None after reporting why it was refused. Contains
        every failure: a callback that raised would end the executor, and the node."""
        self.diagnostics.counts['received'] += 1
        limit = self._param('max_message_bytes')
        try:
            doc = decode(msg.data, schema, limit if max_bytes is None else min(limit, max_bytes))
            self.trust.verify(msg.data, doc)  # TrustError (a MessageError) if refused
            return convert(doc)
        except MessageError as exc:
            error = exc
        except Exception as exc:  # noqa: BLE001 - no input may end the node
            error = MessageError(f'cannot be read ({type(exc).__name__}: {exc})')
        self.diagnostics.rejected(f'{topic} message', error)
        if topic == '/plan/request':
            self._refuse_request(msg.data, f'rejected request: {error}')
        return None

    def _queue(self, kind: str, item, topic: str) -> bool:
        try:
            self._jobs.put_nowait((kind, item))
            return True
        except queue.Full:
            reason = f'{self._jobs.maxsize} inputs already wait for the planner'
            self.diagnostics.rejected(f'{topic} message', MessageError(reason))
            if kind == 'request':
                self._publish(error_doc(item.request_id, '', f'refused: {reason}'))
            return False

    def _refuse_request(self, text, reason: str):
        """Answer a refused request with an error result, if its id can be read at all."""
        request_id = readable_request_id(text)
        if request_id is not None:
            self._publish(error_doc(request_id, '', reason))

    def on_intervals(self, msg: String) -> None:
        taken = self._decode(msg, 'msgs_json/WindIntervalGrid', '/wind/intervals',
                             lambda doc: (doc_to_interval_series(doc),
                                          doc.get('forecast_signer')))
        if taken is None:
            return
        intervals, signer = taken
        if signer is not None and self.trust.verifier is not None:
            self._forecast_signers[intervals.forecast_id] = signer
            while len(self._forecast_signers) > 16:
                self._forecast_signers.popitem(last=False)
        self._queue('intervals', intervals, '/wind/intervals')

    def on_ensemble(self, msg: String) -> None:
        ensemble = self._decode(msg, 'msgs_json/EnsembleWindGrid', '/wind/ensemble',
                                doc_to_series)
        if ensemble is not None:
            self._queue('ensemble', ensemble, '/wind/ensemble')

    def on_request(self, msg: String) -> None:
        taken = self._decode(msg, 'msgs_json/PlanRequest', '/plan/request',
                             lambda doc: (request_from_doc(doc), doc.get('stamp_ns', 0)),
                             MAX_REQUEST_BYTES)
        if taken is None:
            return
        request, stamp_ns = taken
        if not self._seen.add(request.request_id, stamp_ns):
            self._ack(request.request_id, stamp_ns, 'duplicate')
            return
        if self._queue('request', request, '/plan/request'):
            self._ack(request.request_id, stamp_ns, 'accepted')

    def _ack(self, request_id: str, stamp_ns: int, status: str):
        ack = ack_doc(request_id, stamp_ns, status, self.get_fully_qualified_name())
        self.ack_pub.publish(String(data=self.trust.sign(encode(ack))))

    # -- the worker thread ----------------------------------------------------------------

    def _work(self):
        scheduler = self.scheduler
        while not self._stop.is_set():
            self._finish_completed()  # contains its failures, one completion at a time
            self._expire_in_flight(time.monotonic())
            deadline = scheduler.wait_deadline
            timeout = 0.1 if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                kind, item = self._jobs.get(timeout=min(timeout, 0.1))
            except queue.Empty:
                kind, item = 'tick', None
            if kind == 'stop' or self._stop.is_set():
                break
            try:
                now = time.monotonic()
                if kind == 'request' and not item.standing:
                    self._unanswered[item.request_id] = item
                jobs = [] if kind == 'tick' else self._handlers[kind](item, now)
                jobs += scheduler.on_tick(now)
                self._report(scheduler.take_notes())
                self._write_journal()
                for job in jobs:
                    self.plan_job(job)
            except Exception as exc:  # noqa: BLE001 - the worker must survive any input
                if self._stop.is_set() or not self.context.ok():
                    break  # shutting down: the result could not be published anyway
                self.diagnostics.report(Diagnostics.ERROR, f'internal error on {kind}: {exc!r}')

    def _report(self, notes):
        levels = {'ok': Diagnostics.OK, 'warn': Diagnostics.WARN, 'error': Diagnostics.ERROR}
        for note in notes:
            self.diagnostics.report(levels[note.level], note.message)
            if note.refused is not None:
                self._publish(error_doc(note.refused.request_id, '', note.message))
                self._unanswered.pop(note.refused.request_id, None)

    def destroy_node(self) -> None:
        """Stop the worker (a plan in progress completes first), then the node. Jobs still
        on the cluster stay unanswered (and journaled, with ``state_file``)."""
        self._stop.set()
        try:
            self._jobs.put_nowait(('stop', None))
        except queue.Full:
            pass
        self._worker.join(timeout=30.0)
        if self.dask is not None:
            self.dask.close()
        super().destroy_node()

    # -- planning -------------------------------------------------------------------------

    def _config(self, request: PlanRequest) -> PlannerConfig:
        values = {s.name: self._param(s.name) for s in SETTINGS}
        config = PlannerConfig(**config_kwargs(values))
        return dataclasses.replace(
            config, tas_mps=request.tas_mps if request.tas_mps is not None else config.tas_mps,
            ground_speed=request.ground_speed or config.ground_speed)

    def plan_job(self, job: Job) -> None:
        """Run ``job`` here, or hand it to the cluster (answered when it completes)."""
        request = job.request
        try:
            config = self._config(request)
            departure = self._default_departure()
        except (PlannerError, ParameterException) as exc:
            self._finish(job, JobOutcome(None, str(exc), 0.0))
            return
        limits = self.scheduler.limits
        if self.dask is None:
            self._finish(job, run_job(request, job.intervals, job.ensemble, config, departure,
                                      limits))
            return
        if len(self._in_flight) >= self._jobs.maxsize:
            self._finish(job, JobOutcome(None, f'refused: {len(self._in_flight)} jobs already '
                                         'wait on the Dask cluster (max_queued_jobs)', 0.0))
            return
        token = next(self._tokens)
        self._in_flight[token] = job
        task = self.dask.submit(request, job.intervals, job.ensemble, config, departure,
                                limits, functools.partial(self._on_completed, token))
        self._due[token] = (time.monotonic() + self._param('dask_job_timeout_s'), task)

    def _on_completed(self, token: int, outcome: JobOutcome | BaseException) -> None:
        """A job of the cluster completed (a client thread): the worker thread answers it,
        woken by a tick (a full queue wakes it anyway)."""
        self._completed.put((token, outcome))
        try:
            self._jobs.put_nowait(('tick', None))
        except queue.Full:
            pass

    def _finish_completed(self) -> None:
        while True:
            try:
                token, outcome = self._completed.get_nowait()
            except queue.Empty:
                return
            job = self._in_flight.pop(token, None)
            self._due.pop(token, None)
            if job is None:  # answered already (or given up on): a result goes out once
                continue
            try:
                if isinstance(outcome, BaseException):
                    outcome = self._after_cluster_failure(job, outcome)
                self._finish(job, outcome)
            except Exception as exc:  # noqa: BLE001 - the worker must survive any result
                if self._stop.is_set() or not self.context.ok():
                    return
                self.diagnostics.report(Diagnostics.ERROR, f'internal error on the result of '
                                        f'{job.request.request_id}: {exc!r}')

    def _expire_in_flight(self, now: float) -> None:
        """Jobs the cluster did not answer in time (a hung worker, a scheduler that lost
        them): cancelled there, planned here or answered with the error; a late answer
        finds its token gone and is dropped."""
        while self._due:
            token, (due, task) = next(iter(self._due.items()))
            if due > now:  # submission order, one timeout: the others are due later
                return
            self._finish_completed()  # answers that came while the last one was planned
            if token not in self._due:
                continue
            del self._due[token]
            job = self._in_flight.pop(token, None)
            if job is None:
                continue
            assert self.dask is not None
            self.dask.cancel(task)
            timeout = self._param('dask_job_timeout_s')
            try:
                self._finish(job, self._after_cluster_failure(job, DaskUnavailable(
                    f'the Dask cluster did not answer within {timeout:g} s '
                    '(dask_job_timeout_s)')))
            except Exception as exc:  # noqa: BLE001 - the worker must survive any job
                if self._stop.is_set() or not self.context.ok():
                    return
                self.diagnostics.report(Diagnostics.ERROR, f'internal error on the expired '
                                        f'job {job.request.request_id}: {exc!r}')

    def _after_cluster_failure(self, job: Job, exc: BaseException) -> JobOutcome:
        """The cluster lost a job: plan it here (``dask_fallback``), or say why not."""
        request = job.request
        if not self._param('dask_fallback'):
            return JobOutcome(None, f'not planned: {exc}', 0.0)
        self.diagnostics.report(Diagnostics.WARN, f'{exc}; planning {request.request_id} '
                                'locally (dask_fallback)', request_id=request.request_id)
        try:
            config, departure = self._config(request), self._default_departure()
        except (PlannerError, ParameterException) as problem:
            return JobOutcome(None, str(problem), 0.0)
        return run_job(request, job.intervals, job.ensemble, config, departure,
                       self.scheduler.limits)

    def _finish(self, job: Job, outcome: JobOutcome) -> None:
        """Publish a job's result (or its error result), once; the request is answered."""
        request, iv, ensemble = job.request, job.intervals, job.ensemble
        result = outcome.result
        if result is None:
            self.diagnostics.report(Diagnostics.ERROR,
                                    f'request {request.request_id} failed: {outcome.error}',
                                    request_id=request.request_id, forecast_id=iv.forecast_id)
            self._publish(error_doc(request.request_id, iv.forecast_id, str(outcome.error)))
            self._answered(request)
            return
        self.scheduler.planned(job)
        signer = self._forecast_signers.get(iv.forecast_id)
        self._publish_text(encode_result(
            result, request.request_id, forecast_info(ensemble or iv), outcome.compute_s,
            {'forecast_signer': signer} if signer is not None else None))
        self._answered(request)
        # Jobs on a cluster complete in any order: the latched paths are those of the
        # latest forecast's plans only.
        if iv is self.scheduler.intervals:
            self._publish_paths(result)
        coverage = result.coverage
        self.diagnostics.report(
            Diagnostics.OK,
            f'planned {request.request_id} on {iv.forecast_id}: T_lo {result.lower.time_s:.0f} s,'
            f' T_hi {result.upper.time_s:.0f} s'
            + (f', {coverage[0]}/{coverage[1]} members inside' if coverage else '')
            + (f' ({result.settings["time_model"]}, from {result.settings["departure_time"]})'
               if result.settings.get('time_model') == 'in_time' else ''),
            request_id=request.request_id, forecast_id=iv.forecast_id,
            compute_s=f'{outcome.compute_s:.3f}', where=outcome.where)

    def _answered(self, request: PlanRequest) -> None:
        """A one-off request got its answer (published): out of the journal."""
        if self._unanswered.pop(request.request_id, None) is not None:
            self._write_journal()

    def _publish(self, doc: dict):
        self._publish_text(encode(doc))

    def _publish_text(self, text: str):
        self.result_pub.publish(String(data=self.trust.sign(text)))
        self.diagnostics.counts['published'] += 1

    def _publish_paths(self, result: TrajectoryInterval) -> None:
        with self._paths_lock:
            self._latest_result = result
            self._unsent_paths = set(self.path_pubs)
            for name, pub in self.path_pubs.items():
                if pub.get_subscription_count() > 0:
                    self._send_path(name)

    def _send_path(self, name: str) -> None:  # with _paths_lock held
        assert self._latest_result is not None
        path = path_message(getattr(self._latest_result, name),
                            self.get_clock().now().to_msg())
        self.path_pubs[name].publish(path)
        self._unsent_paths.discard(name)

    def _on_path_matched(self, name: str, status: Any) -> None:
        if status.current_count_change > 0:
            with self._paths_lock:
                if name in self._unsent_paths and self._latest_result is not None:
                    self._send_path(name)


def _departure_guard(params: list) -> Any:
    """Refuse a run-time ``default_departure`` that is no ISO 8601 time."""
    from rcl_interfaces.msg import SetParametersResult

    for param in params:
        if param.name == 'default_departure' and param.value:
            try:
                parse_departure(param.value)
            except PlannerError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
    return SetParametersResult(successful=True)


def readable_request_id(text: object) -> str | None:
    """The ``request_id`` of a request text that could not be decoded, where one can be read
    safely (a JSON object with a short string id); None otherwise."""
    if not isinstance(text, str) or len(text) > MAX_REQUEST_BYTES:
        return None
    try:
        doc = json.loads(text)
    except Exception:  # noqa: BLE001 - any way the text is bad: no id
        return None
    request_id = doc.get('request_id') if isinstance(doc, dict) else None
    if isinstance(request_id, str) and 0 < len(request_id) <= 256:
        try:
            request_id.encode('utf-8')
        except UnicodeEncodeError:  # lone surrogates cannot be published
            return None
        return request_id
    return None


def path_message(path: Path, stamp: Time) -> PathMsg:
    """A planned path as nav_msgs/Path in the 'wgs84' lon/lat convention of this module."""
    msg = PathMsg()
    msg.header.frame_id = 'wgs84'
    msg.header.stamp = stamp
    lats, lons = path.lat_deg, path.lon_deg
    for k, (lat, lon) in enumerate(zip(lats, lons, strict=True)):
        pose = PoseStamped()
        pose.header = msg.header
        pose.pose.position.x, pose.pose.position.y = float(lon), float(lat)
        nxt = min(k + 1, len(lats) - 1)
        prv = nxt - 1
        yaw = math.atan2(lats[nxt] - lats[prv], lons[nxt] - lons[prv])
        pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        msg.poses.append(pose)
    return msg


def main(args: list[str] | None = None) -> int:
    return run_nodes([IntervalPlannerNode], args)


if __name__ == '__main__':
    sys.exit(main())
