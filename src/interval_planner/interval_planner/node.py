"""interval_planner_node: plans every request on the latest wind intervals.

Subscribes /wind/intervals and /wind/ensemble (latched; the ensemble only serves per-member
baselines) and /plan/request; publishes /plan/result (TrajectoryInterval JSON), /plan/ack,
and the lower, upper and mean paths as nav_msgs/Path on /plan/path/{lower,upper,mean} (in
the 'wgs84' lon/lat convention of :mod:`interval_planner.path_msg`).

Standing requests (the default request from parameters, and every request with
``standing`` true) are planned again whenever new intervals arrive.

Time: intervals of several valid times are planned in time (4-D) from the request's
``departure_time``, else ``default_departure``, else the first valid time; one valid time is
planned on that frozen wind (see :mod:`interval_planner.jobs`).

Executor: with ``executor:=dask`` jobs run on the Dask cluster at ``dask_scheduler``
(:mod:`interval_planner.executor`), each result published once, as it completes. A scheduler
unreachable at start is an ERROR on /diagnostics and the node plans locally (``dask_fallback``
true, the default) or exits 2 with one line (false); a job the cluster loses later is
planned locally, or answered with an error result.

This node is the ROS adapter: its parameters are one table (:mod:`interval_planner.node_params`);
what is planned when is :mod:`interval_planner.scheduler`'s, the planning (in arrival order, on
one thread) :mod:`interval_planner.worker`'s, without ROS. The subscription callbacks only decode
and queue, and contain every failure of their input: it is reported on /diagnostics; a refused
request is answered with an error result when its id can be read (and, with ``trusted_keys``, its
sender proven); nothing a peer publishes ends the node.
"""

from __future__ import annotations

import sys
import time
from collections import OrderedDict
from typing import Any

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from std_msgs.msg import String

from interval_planner import desk, node_params, wire
from interval_planner.dask_link import TlsFiles
from interval_planner.delivery import Journal, ack_doc
from interval_planner.errors import PlannerError
from interval_planner.executor import DaskExecutor, DaskUnavailable, JobOutcome, connect
from interval_planner.intake import Intake
from interval_planner.node_params import PARAMETERS, departure, request_config, start_limits
from interval_planner.path_msg import LatchedPaths
from interval_planner.plan3d import ensemble_of_doc, intervals_of_doc
from interval_planner.planner import TrajectoryInterval
from interval_planner.scheduler import Job, Scheduler
from interval_planner.settings import SETTINGS
from interval_planner.warm import warm_up_all
from interval_planner.worker import PlannerWorker
from msgs_json import MessageError, encode
from ros_common import ros
from ros_common.params import declare_all
from ros_common.trust import TRUST_PARAMETERS, NodeTrust

_LEVELS = {'ok': ros.Diagnostics.OK, 'warn': ros.Diagnostics.WARN,
           'error': ros.Diagnostics.ERROR}


class IntervalPlannerNode(Node):
    NODE_NAME = 'interval_planner'
    PARAMETERS = (*PARAMETERS, *TRUST_PARAMETERS)

    def __init__(self, **kwargs: Any):
        super().__init__(self.NODE_NAME, **kwargs)
        start = declare_all(self, self.PARAMETERS)  # the start values
        self.diagnostics = ros.Diagnostics(self)
        self.trust = NodeTrust(self, f'{start["state_file"]}.replay.json'
                               if start['state_file'] else '')
        #: Per forecast: the verified signer of its ensemble, as the verified intervals say.
        self._forecast_signers: OrderedDict[str, dict] = OrderedDict()
        self.scheduler = Scheduler(members_default=start['members'],
                                   members_wait_s=start['members_wait_s'],
                                   limits=start_limits(start))
        state_file = start['state_file']
        self.desk = desk.RequestDesk(self.scheduler, Journal(state_file) if state_file else None)
        self.intake = Intake(self.trust, self.scheduler.limits, self.desk.seen)
        if start['plan_default']:
            try:
                default = wire.PlanRequest('default', tuple(start['default_origin_deg']),
                                      tuple(start['default_destination_deg']))
            except (PlannerError, ValueError) as exc:  # stops the node: one line, exit 2
                raise ParameterException(f'default request: {exc}',
                                         ['default_origin_deg']) from None
            self.scheduler.on_request(default, time.monotonic())
            self.scheduler.take_notes()  # "waits for intervals": said once below
        self.dask, dask_problem = (self._start_dask(start) if start['executor'] == 'dask'
                                   else (None, None))
        self.worker = PlannerWorker(self.desk, self, self._job_inputs,
                                    start['max_queued_jobs'], self.dask,
                                    start['dask_job_timeout_s'], start['dask_fallback'])
        restored, problems = self.desk.restore(time.monotonic())
        for problem in problems:
            self.get_logger().warning(problem)
        self.result_pub = self.create_publisher(String, '/plan/result', ros.RESULT_QOS)
        self.ack_pub = self.create_publisher(String, '/plan/ack', ros.REQUEST_QOS)
        self.paths = LatchedPaths(self, ros.LATCHED_QOS)
        for topic, callback, qos in (('/wind/intervals', self.on_intervals, ros.LATCHED_SUB_QOS),
                                     ('/wind/ensemble', self.on_ensemble, ros.LATCHED_SUB_QOS),
                                     ('/plan/request', self.on_request, ros.REQUEST_QOS)):
            self.create_subscription(String, topic, callback, qos)
        three_d = bool(self.get_parameter('aircraft').value)
        if self.dask is not None:  # the cluster's workers load theirs meanwhile
            self.dask.warm(three_d)
        warm_up_all(three_d=three_d)  # see warm.py
        self.context.on_shutdown(self.worker.stop)  # SIGINT: finish the current job, no more
        self.worker.start()
        if dask_problem is not None:
            self.report('error', f'{dask_problem}; planning locally (dask_fallback)')
        else:
            where = (f'; planning on the Dask cluster at {self.dask.address}'
                     if self.dask is not None else '')
            self.report('ok', 'waiting for /wind/intervals' + where + (
                f'; {restored} requests restored from {state_file}' if restored else ''))

    def _start_dask(self, start: dict[str, Any]) -> tuple[DaskExecutor | None, str | None]:
        """The cluster, or None and the reason it failed (with ``dask_fallback``; without it
        the node stops: one line, exit 2)."""
        try:
            tls = TlsFiles.given(start['dask_tls_ca'], start['dask_tls_cert'],
                                 start['dask_tls_key'])
            return connect(start['dask_scheduler'], start['dask_timeout_s'], tls,
                           start['dask_allow_plain_tcp']), None
        except DaskUnavailable as exc:
            if not start['dask_fallback']:
                raise ParameterException(f'{exc} (dask_fallback is false)',
                                         ['dask_scheduler']) from None
            return None, str(exc)

    def _job_inputs(self, request: wire.PlanRequest) -> tuple:
        """A request's configuration, default departure and 3-D defaults, from the
        parameters now."""
        names = [s.name for s in SETTINGS] + [p.name for p in node_params.FLIGHT_PARAMETERS]
        values = {name: self.get_parameter(name).value for name in names}
        return (request_config(values, request), departure(self.get_parameter(
            'default_departure').value), node_params.flight_defaults(values))

    def destroy_node(self) -> None:
        """Stop the worker (a plan in progress completes first), then the node. Jobs still
        on the cluster stay unanswered (and journaled, with ``state_file``)."""
        self.worker.close()
        super().destroy_node()

    # -- inputs (executor thread): decode, convert, queue ---------------------------------

    def _decode(self, msg: String, schema: str, topic: str, convert,
                max_bytes: int | None = None):
        """The model of a message (:class:`interval_planner.intake.Intake`), or None after
        reporting why it was refused (and answering a refused request whose sender is
        proven)."""
        self.diagnostics.counts['received'] += 1
        limit = self.get_parameter('max_message_bytes').value
        model, refusal = self.intake.take(msg.data, schema, topic, convert,
                                          limit if max_bytes is None else min(limit, max_bytes))
        if refusal is None:
            return model
        request_id = refusal.request_id
        if request_id is not None and not refusal.answer:
            self.diagnostics.counts['rejected'] += 1
            self.report('warn', f'rejected /plan/request message claiming request_id '
                        f'{request_id!r}, not answered (its sender is not proven): '
                        f'{refusal.error}', request_id=request_id)
            return None
        self.diagnostics.rejected(f'{topic} message', refusal.error)
        if request_id is not None:  # a refused request is answered, if its id can be read
            self.publish_error(request_id, '', f'rejected request: {refusal.error}')
        return None

    def _queue(self, kind: str, item, topic: str) -> bool:
        if self.worker.put(kind, item):
            return True
        reason = f'{self.worker.max_queued} inputs already wait for the planner'
        self.diagnostics.rejected(f'{topic} message', MessageError(reason))
        if kind == 'request':
            self.publish_error(item.request_id, '', f'refused: {reason}')
        return False

    def on_intervals(self, msg: String) -> None:
        taken = self._decode(msg, 'msgs_json/WindIntervalGrid', '/wind/intervals',
                             lambda doc: (intervals_of_doc(doc),
                                          doc.get('forecast_signer')))
        if taken is None:
            return
        intervals, signer = taken
        if signer is not None and self.trust.verifier is not None:
            self._forecast_signers[intervals.forecast_id] = signer
            while len(self._forecast_signers) > 16:
                self._forecast_signers.popitem(last=False)
        else:  # no verified signer for these intervals: none from an earlier one of that id
            self._forecast_signers.pop(intervals.forecast_id, None)
        self._queue('intervals', intervals, '/wind/intervals')

    def on_ensemble(self, msg: String) -> None:
        ensemble = self._decode(msg, 'msgs_json/EnsembleWindGrid', '/wind/ensemble',
                                ensemble_of_doc)
        if ensemble is not None:
            self._queue('ensemble', ensemble, '/wind/ensemble')

    def on_request(self, msg: String) -> None:
        taken = self._decode(msg, 'msgs_json/PlanRequest', '/plan/request',
                             lambda doc: (wire.request_from_doc(doc), doc.get('stamp_ns', 0)),
                             desk.MAX_REQUEST_BYTES)
        if taken is None:
            return
        request, stamp_ns = taken
        if not self.desk.seen.add(request.request_id, stamp_ns):
            self._ack(request.request_id, stamp_ns, 'duplicate')
        elif self._queue('request', request, '/plan/request'):
            self._ack(request.request_id, stamp_ns, 'accepted')

    def _ack(self, request_id: str, stamp_ns: int, status: str):
        ack = ack_doc(request_id, stamp_ns, status, self.get_fully_qualified_name())
        self.ack_pub.publish(String(data=self.trust.sign(encode(ack))))

    # -- outputs: the worker's Outlet (worker thread) -------------------------------------

    def report(self, level: str, message: str, **values: object) -> None:
        self.diagnostics.report(_LEVELS[level], message, **values)

    def running(self) -> bool:
        return self.context.ok()

    def publish_error(self, request_id: str, forecast_id: str, message: str) -> None:
        self._publish_text(encode(wire.error_doc(request_id, forecast_id, message)))

    def publish_result(self, job: Job, outcome: JobOutcome) -> None:
        assert outcome.result is not None
        signer = self._forecast_signers.get(job.intervals.forecast_id)
        forecast = wire.forecast_info(job.ensemble or job.intervals)
        self._publish_text(wire.encode_result(
            outcome.result, job.request.request_id, forecast, outcome.compute_s,
            {'forecast_signer': signer} if signer is not None else None))

    def _publish_text(self, text: str):
        self.result_pub.publish(String(data=self.trust.sign(text)))
        self.diagnostics.counts['published'] += 1

    def publish_paths(self, result: TrajectoryInterval) -> None:
        self.paths.publish(result)


def main(args: list[str] | None = None) -> int:
    return ros.run_nodes([IntervalPlannerNode], args)


if __name__ == '__main__':
    sys.exit(main())
