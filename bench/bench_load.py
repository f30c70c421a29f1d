"""Benchmark: a burst of 200 plan requests to a planner process (paper grid, no members).

The planner runs as its own process on loopback; this process publishes the synthetic
intervals, then 200 requests back to back, and times each result from its request's
publication. Prints throughput and latency percentiles, and checks that every request got
exactly one result. The baseline beside it is the same 200 plans through the library in
this process (``plan()`` with a reused Planner), the floor the node adds its overhead to.
Run: ``.venv/bin/python bench/bench_load.py [N]``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np


def main(n: int = 200):
    from ros_common.ros import local_ros_env

    env = local_ros_env(int(os.environ.get('BENCH_ROS_DOMAIN', '86')))
    os.environ.update(env)
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from grey_quant import quantify
    from grey_quant.wire import intervals_to_doc
    from interval_planner import Planner, PlannerConfig, plan
    from interval_planner.wire import PlanRequest, request_to_doc
    from msgs_json import encode
    from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
    from wind_ingest import synthetic_ensemble

    rng = np.random.default_rng(1)
    routes = [((float(rng.uniform(30, 45)), -90.0), (float(rng.uniform(45, 70)), 10.0))
              for _ in range(n)]
    intervals = quantify(synthetic_ensemble())
    planner = Planner(intervals.lat_deg, intervals.lon_deg, PlannerConfig())
    plan(intervals, *routes[0], planner=planner)
    start = time.perf_counter()
    for o, d in routes:
        plan(intervals, o, d, planner=planner)
    library_s = time.perf_counter() - start

    proc = subprocess.Popen([sys.executable, '-m', 'interval_planner.node', '--ros-args', '-p',
                             'members:=false', '-p', 'plan_default:=false'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    rclpy.init()
    node = Node('bench_load')
    sent, got = {}, {}
    node.create_subscription(String, '/plan/result', lambda m: got.setdefault(
        json.loads(m.data)['request_id'], []).append(time.perf_counter()), RESULT_QOS)
    node.create_publisher(String, '/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(intervals_to_doc(intervals))))
    requests = node.create_publisher(String, '/plan/request', REQUEST_QOS)
    deadline = time.time() + 60
    while requests.get_subscription_count() == 0 and time.time() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.time() + 3  # the planner builds its tables on the intervals first
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    texts = [encode(request_to_doc(PlanRequest(f'load-{i:03d}', o, d, standing=False)))
             for i, (o, d) in enumerate(routes)]
    first = time.perf_counter()
    for i, text in enumerate(texts):
        sent[f'load-{i:03d}'] = time.perf_counter()
        requests.publish(String(data=text))
    deadline = time.time() + 120
    while len(got) < n and time.time() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    proc.send_signal(signal.SIGINT)
    proc.wait(30)
    last = max(t for times in got.values() for t in times)
    latency = np.array([got[k][0] - sent[k] for k in sent if k in got])
    duplicates = sum(len(v) - 1 for v in got.values())
    print(f'{len(got)}/{n} requests answered, {duplicates} duplicates, '
          f'{n - len(got)} lost')
    print(f'throughput {n / (last - first):.1f} plans/s; latency median {np.median(latency):.2f}'
          f' s, p95 {np.percentile(latency, 95):.2f} s, max {latency.max():.2f} s (a burst: '
          f'the last waits for all before it)')
    print(f'baseline: the same {n} plans through the library in one process: '
          f'{n / library_s:.1f} plans/s (node overhead x{(last - first) / library_s:.2f})')


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
