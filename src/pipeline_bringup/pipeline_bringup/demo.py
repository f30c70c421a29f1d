"""The main job: the whole pipeline end to end on the default synthetic ensemble, in time.

Starts, with the parameters of ``config/demo.yaml``, wind_ingest_node (the synthetic ensemble
at 5 valid times 3 h apart: its jet drifts east and strengthens), grey_quant_node and
interval_planner_node as three processes on loopback (its own ROS domain), waits for the
first /plan/result of the default request (planned in time from the first valid time),
prints the trajectory interval, the same
request planned on the frozen wind of the departure's step (the paper's model, with the
library) beside it, and a timing breakdown, stops the nodes and exits 0 (1 if the pipeline
failed or timed out).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

NODES = ('wind_ingest.node', 'grey_quant.node', 'interval_planner.node')


def config_path() -> str:
    """config/demo.yaml: beside this package in the source tree, else installed (colcon)."""
    here = Path(__file__).resolve().parents[1] / 'config' / 'demo.yaml'
    if here.is_file():
        return str(here)
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory('pipeline_bringup'), 'config', 'demo.yaml')


def _parse(argv):
    parser = argparse.ArgumentParser(prog='demo', description=__doc__.split('\n')[0])
    parser.add_argument('--domain-id', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '42')),
                        help='ROS domain of the demo (default: $ROS_DOMAIN_ID or 42)')
    parser.add_argument('--timeout-s', type=float, default=180.0,
                        help='give up after this long [s] (default %(default)s)')
    parser.add_argument('--output', '-o', help='write the TrajectoryInterval JSON here')
    parser.add_argument('--report', metavar='DIR',
                        help='write the report (figures, GeoJSON, routes, summary) into DIR')
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _parse(argv)
    started = time.time()
    from ros_common.ros import local_ros_env

    env = local_ros_env(args.domain_id)
    os.environ.update(env)  # this process's listener too
    params = ['--ros-args', '--params-file', config_path()]
    procs = [subprocess.Popen([sys.executable, '-m', module, *params], env=env)
             for module in NODES]
    try:
        arrivals, result, ensemble_text = _listen(procs, args.timeout_s)
    except KeyboardInterrupt:
        arrivals, result, ensemble_text = {}, None, None
    finally:
        codes = _stop(procs)
    if result is None:
        sys.stderr.write('demo: error: no plan result within '
                         f'{args.timeout_s:g} s (node exit codes {codes})\n')
        return 1
    doc = json.loads(result)
    _print(doc, arrivals, started, ensemble_text)
    if args.output:
        with open(args.output, 'w', encoding='utf-8') as f:
            json.dump(doc, f, indent=1)
    if args.report and doc['status'] == 'ok':
        from interval_planner.outputs import MeanWind, write_report
        from msgs_json import decode
        from wind_ingest.wire import doc_to_ensemble

        # The map shows the mean wind of the departure's step.
        ensemble = doc_to_ensemble(decode(ensemble_text)) if ensemble_text else None
        files = write_report(doc, args.report,
                             MeanWind.for_result(ensemble, doc) if ensemble else None)
        print(f"report: {', '.join(str(p) for p in files.values())}")
    if any(code != 0 for code in codes):
        sys.stderr.write(f'demo: error: node exit codes {codes}, expected 0\n')
        return 1
    print(f'nodes stopped cleanly (exit codes {codes})')
    return 0


def _listen(procs, timeout_s):
    """Spin a listener until the default request's first result; return arrival times."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from ros_common.ros import LATCHED_QOS, RESULT_QOS

    rclpy.init()
    node = Node('pipeline_demo')
    arrivals: dict[str, tuple[float, float]] = {}
    results: list[str] = []
    ensembles: list[str] = []

    def arrived(topic, keep=False):
        def callback(msg):
            doc = json.loads(msg.data)
            arrivals.setdefault(topic, (time.time(), doc['stamp_ns'] / 1e9))
            if topic == 'ensemble':
                ensembles.append(msg.data)
            if keep and doc['request_id'] == 'default':
                results.append(msg.data)
        return callback

    node.create_subscription(String, '/wind/ensemble', arrived('ensemble'), LATCHED_QOS)
    node.create_subscription(String, '/wind/intervals', arrived('intervals'), LATCHED_QOS)
    node.create_subscription(String, '/plan/result', arrived('result', keep=True), RESULT_QOS)
    deadline = time.time() + timeout_s
    try:
        while not results and time.time() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if any(p.poll() is not None for p in procs):
                break
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return arrivals, (results[0] if results else None), (ensembles[-1] if ensembles else None)


def _stop(procs, timeout_s=15.0):
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout_s))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes


def _print(doc, arrivals, started, ensemble_text):
    from interval_planner.summary import summary

    print(summary(doc))
    if doc['status'] != 'ok':
        return
    if ensemble_text is not None and doc['settings'].get('time_model') == 'in_time':
        _print_frozen_beside(doc, ensemble_text)
    done = arrivals['result'][0]
    e_stamp, i_stamp, r_stamp = (arrivals[k][1] for k in ('ensemble', 'intervals', 'result'))
    print(f'time to result {done - started:.2f} s:')
    print(f'  start-up and synthesis {e_stamp - started:.2f} s')
    print(f'  quantification (transfer, decode, quantify, encode) {i_stamp - e_stamp:.2f} s')
    print(f'  planning (transfer, decode, plan, encode) {r_stamp - i_stamp:.2f} s, of which '
          f"plan compute {doc['compute_s']:.2f} s")
    print(f'  result transfer to a subscriber {done - r_stamp:.3f} s')


def _print_frozen_beside(doc, ensemble_text):
    """The same request on the frozen wind of its departure's step (the paper's model),
    planned here with the library from the published ensemble, beside the plan in time."""
    from grey_quant import quantify
    from interval_planner import PlannerConfig, plan
    from msgs_json import decode
    from wind_ingest.wire import doc_to_ensemble

    settings = doc['settings']
    series = doc_to_ensemble(decode(ensemble_text))
    step = series.at(datetime.fromisoformat(settings['departure_time']))
    config = PlannerConfig(**{k: settings[k] for k in PlannerConfig.__dataclass_fields__})
    frozen = plan(quantify(step, settings['quantifier'], settings['grey_c']),
                  settings['origin_requested_deg'], settings['destination_requested_deg'],
                  config)
    print(f"in time ({len(settings['valid_times'])} valid times from "
          f"{settings['departure_time']}) beside the frozen wind of that step:")
    print(f"  {'path':<8} {'in time [s]':>12} {'frozen [s]':>11} {'frozen - in time':>17}")
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        t4, t3 = doc[name]['time_s'], getattr(frozen, name).time_s
        print(f'  {name:<8} {t4:>12.0f} {t3:>11.0f} {t3 - t4:>+14.0f} s')
    held = [k for k, v in settings.get('held_last_step', {}).items() if v]
    if held:
        print(f"  (outlasted the last valid time, held its wind: {', '.join(held)})")


if __name__ == '__main__':
    sys.exit(main())
