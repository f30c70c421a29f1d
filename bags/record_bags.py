"""Re-record the golden bags on purpose: ``make bags`` (or run this file with the venv,
naming the bags to record; all by default).

Each bag: the pipeline (three node processes) with a small grid, in its own ROS domain on
loopback, with the recorder (started first; the nodes start once it says ready); waits for
the default request's result, sends one more request (so /plan/request is in the bag too) and
waits for its result; stops everything with SIGINT and prints what the bag holds. The replay
regression test then replays the bag's inputs into fresh nodes and expects the recorded
results.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: The planner of every golden bag: a 0.25 x 1 deg grid, K = 5.
PLANNER = ['-p', 'dlat_deg:=0.25', '-p', 'dlon_deg:=1.0', '-p', 'fanout:=5']
#: Each bag: the node parameters and the one extra request.
BAGS = {
    # The paper's case: one valid time, 10 synthetic members. Recorded before the grids'
    # schema version 2: its documents are version 1, the replay test of reading them, so
    # it is re-recorded only when named.
    'default_pipeline.mcap': {
        'only_when_named': True,
        'nodes': {'wind_ingest.node': ['-p', 'synthetic_members:=10'],
                  'grey_quant.node': ['-p', 'c:=2.5'],
                  'interval_planner.node': PLANNER},
        'request': {'request_id': 'westbound-1', 'origin_deg': [55.0, 0.0],
                    'destination_deg': [40.0, -70.0], 'standing': False},
    },
    # In time: 4 valid times 3 h apart; the default request departs at the first, the
    # extra one at 02:00 (between steps).
    'multistep_pipeline.mcap': {
        'nodes': {'wind_ingest.node': ['-p', 'synthetic_members:=10',
                                       '-p', 'synthetic_steps:=4', '-p', 'synthetic_step_h:=3.0'],
                  'grey_quant.node': ['-p', 'c:=2.5'],
                  'interval_planner.node': PLANNER},
        'request': {'request_id': 'westbound-0200', 'origin_deg': [55.0, 0.0],
                    'destination_deg': [40.0, -70.0], 'standing': False,
                    'departure_time': '2016-01-09T02:00:00+00:00'},
    },
}


def main(name: str, domain: int = 61) -> int:
    output = HERE / name
    nodes_params, extra = BAGS[name]['nodes'], BAGS[name]['request']
    request_id = extra['request_id']
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from ros_common.ros import REQUEST_QOS, RESULT_QOS, local_ros_env

    env = local_ros_env(domain)
    import os
    os.environ.update(env)
    recorder = subprocess.Popen([sys.executable, '-m', 'ros_common.recorder', '--ros-args',
                                 '-p', f'output:={output}'], env=env, stderr=subprocess.PIPE,
                                text=True)
    ready = threading.Event()

    def relay() -> None:  # the recorder's stderr goes on to ours; its ready line is noted
        assert recorder.stderr is not None
        for line in recorder.stderr:
            sys.stderr.write(line)
            if line.startswith('recorder: ready:'):
                ready.set()

    threading.Thread(target=relay, daemon=True).start()
    if not ready.wait(60):  # from here on it records every message (ros_common.recording)
        recorder.kill()
        sys.stderr.write('record_bags: error: the recorder did not say ready within 60 s\n')
        return 1
    nodes = [subprocess.Popen([sys.executable, '-m', module, '--ros-args', *params], env=env)
             for module, params in nodes_params.items()]
    rclpy.init()
    node = Node('record_bags')
    results = []
    node.create_subscription(String, '/plan/result',
                             lambda m: results.append(json.loads(m.data)['request_id']),
                             RESULT_QOS)
    requests = node.create_publisher(String, '/plan/request', REQUEST_QOS)
    deadline = time.time() + 60
    while 'default' not in results and time.time() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    requests.publish(String(data=json.dumps({'schema': 'msgs_json/PlanRequest', 'version': 1,
                                             **extra, 'stamp_ns': time.time_ns()})))
    while request_id not in results and time.time() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.time() + 1.5  # let the recorder take the last messages
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    for p in nodes:
        p.send_signal(signal.SIGINT)
    codes = [p.wait(20) for p in nodes]
    recorder.send_signal(signal.SIGINT)
    codes.append(recorder.wait(20))
    if codes != [0, 0, 0, 0] or results[:2] != ['default', request_id]:
        sys.stderr.write(f'record_bags: error: exit codes {codes}, results {results}\n')
        return 1
    from ros_common.bag import main as bag_main
    return bag_main(['info', str(output)])


if __name__ == '__main__':
    names = sys.argv[1:] or [n for n, bag in BAGS.items() if not bag.get('only_when_named')]
    unknown = [n for n in names if n not in BAGS]
    if unknown:
        sys.exit(f'record_bags: error: unknown bag {unknown[0]!r}, expected one of '
                 f'{", ".join(BAGS)}')
    sys.exit(max(main(n, 61 + k) for k, n in enumerate(names)))
