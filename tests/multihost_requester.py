"""The requester of tests/test_fleet_multihost.py: a ROS program on the "host" namespace.

Usage: ``python tests/multihost_requester.py REQUESTS_JSON TIMEOUT_S [GO_FILE]``, where
REQUESTS_JSON is a list of ``{"id": ..., "origin": [lat, lon], "destination": [lat, lon]}``.
It waits for the planner node (its subscription on /plan/request and its status on
/diagnostics) and for GO_FILE to exist (the test's "the cluster is ready"), sends every
request at once (one-off; each encoded once, so a resend is a duplicate to the
planner), resends the unacknowledged ones every 2 s, and collects every /plan/result and the
planner's /diagnostics until each request has a result, then 1.5 s more (a second result
would show). The last line of stdout is a JSON report; the exit status is 0 when every
request was answered in time, 1 otherwise (the report says what came).

The environment chooses the ROS domain and discovery range (the test sets them).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import encode
from ros_common.ros import DIAGNOSTICS_QOS, REQUEST_QOS, RESULT_QOS

PLANNER = 'interval_planner'
RESEND_S = 2.0  # seconds between resends of an unacknowledged request
SETTLE_S = 1.5  # seconds of listening after the last result


def main(argv: list[str]) -> int:
    specs, timeout_s = json.loads(argv[1]), float(argv[2])
    go = Path(argv[3]) if len(argv) > 3 else None
    started = time.monotonic()
    deadline = started + timeout_s
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = Node('multihost_requester', context=context)
    executor.add_node(node)
    results: list[dict] = []
    acks: dict[str, str] = {}
    statuses: list[dict] = []

    def on_result(msg: String) -> None:
        doc = json.loads(msg.data)
        results.append({k: doc.get(k) for k in ('request_id', 'status', 'error',
                                                'forecast_id')})

    def on_ack(msg: String) -> None:
        doc = json.loads(msg.data)
        acks.setdefault(doc.get('request_id'), doc.get('status'))

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == PLANNER:
                statuses.append({'level': int.from_bytes(status.level, 'little'),
                                 'message': status.message,
                                 'values': {kv.key: kv.value for kv in status.values}})

    node.create_subscription(String, '/plan/result', on_result, RESULT_QOS)
    node.create_subscription(String, '/plan/ack', on_ack, REQUEST_QOS)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, DIAGNOSTICS_QOS)
    publisher = node.create_publisher(String, '/plan/request', REQUEST_QOS)

    def spin_until(predicate, until: float) -> bool:
        while not predicate():
            if time.monotonic() >= until:
                return False
            executor.spin_once(timeout_sec=0.05)
        return True

    def planner_ready() -> bool:  # its request subscription matched, its status arrived
        return bool(statuses) and publisher.get_subscription_count() > 0 and any(
            info.node_name == PLANNER
            for info in node.get_subscriptions_info_by_topic('/plan/request'))

    def ready() -> bool:
        return (go is None or go.exists()) and planner_ready()

    def answered() -> set[str]:
        return {r['request_id'] for r in results}

    report: dict = {'ready_s': None, 'answered_s': None, 'stopped': False}
    ok = False
    try:
        if spin_until(ready, deadline):
            report['ready_s'] = round(time.monotonic() - started, 2)
            texts = {s['id']: encode(request_to_doc(PlanRequest(
                s['id'], tuple(s['origin']), tuple(s['destination']), standing=False)))
                for s in specs}
            ids = set(texts)
            while not ok and time.monotonic() < deadline:
                for rid, text in texts.items():
                    if rid not in acks and rid not in answered():
                        publisher.publish(String(data=text))
                ok = spin_until(lambda: ids <= answered(),
                                min(deadline, time.monotonic() + RESEND_S))
            if ok:
                report['answered_s'] = round(time.monotonic() - started, 2)
                spin_until(lambda: False, time.monotonic() + SETTLE_S)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT, SIGTERM: report so far
        ok, report['stopped'] = False, True
    report.update(results=results, acks=acks, diagnostics=statuses)
    executor.remove_node(node)
    node.destroy_node()
    executor.shutdown()
    context.try_shutdown()
    print(json.dumps(report))
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main(sys.argv))
