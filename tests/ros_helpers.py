"""In-process ROS test harness: one context and executor per test, as ROS-NOTES describes."""

from __future__ import annotations

import itertools
import json
import os
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

_domains = itertools.count(int(os.environ.get('TEST_ROS_DOMAIN_BASE', '120')))


class RosHarness:
    """Nodes, a probe node for publishing and listening, and spin helpers."""

    def __init__(self, domain_id: int | None = None):
        self.domain_id = next(_domains) % 100 + 100 if domain_id is None else domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain_id)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes = []
        self.probe = self.add(Node('probe', context=self.context))
        self.received: dict[str, list] = {}
        self.diagnostics: list = []
        self.probe.create_subscription(DiagnosticArray, '/diagnostics',
                                       lambda m: self.diagnostics.extend(m.status), 50)

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def listen(self, topic: str, qos, msg_type=String):
        self.received.setdefault(topic, [])
        self.probe.create_subscription(msg_type, topic, self.received[topic].append, qos)
        return self.received[topic]

    def publisher(self, topic: str, qos):
        return self.probe.create_publisher(String, topic, qos)

    def spin_until(self, predicate, timeout_s: float = 20.0) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.05)
        return predicate()

    def spin_for(self, seconds: float):
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def docs(self, topic: str) -> list[dict]:
        return [json.loads(m.data) for m in self.received.get(topic, [])]

    def errors(self, node_name: str) -> list[str]:
        return [s.message for s in self.diagnostics if s.name == node_name and s.level == b'\x02']

    def close(self):
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.shutdown()
