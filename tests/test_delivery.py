"""The request delivery contract: whichever process starts first, across planner restarts,
every request gets exactly one result, and the client can tell it was taken."""

import json
import os
import signal
import subprocess
import sys
import threading
import time

from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.wire import intervals_to_doc
from interval_planner.client import PlanClient
from interval_planner.delivery import Journal, SeenRequests
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS, local_ros_env
from tests.ros_helpers import RosHarness, ShmWatch
from tests.test_robustness import SMALL, ensemble_doc
from wind_ingest.wire import doc_to_ensemble

PLANNER_ARGS = ['-p', 'plan_default:=false', '-p', 'members:=false', '-p', 'fanout:=3',
                '-p', 'dlat_deg:=0.25', '-p', 'dlon_deg:=0.5']


def intervals_text(forecast_id='f'):
    ens = doc_to_ensemble(decode(encode(ensemble_doc(1, forecast_id))))
    return encode(intervals_to_doc(quantify(ens)))


def one_off(request_id):
    return PlanRequest(request_id, (41.0, -10.0), (43.5, -5.0), standing=False)


def test_seen_requests_and_journal_round_trip(tmp_path):
    seen = SeenRequests(capacity=2)
    assert seen.add('a', 1) and not seen.add('a', 1) and seen.add('a', 2)
    assert seen.add('b', 1) and seen.add('a', 1)  # ('a', 1) fell out of the window
    assert seen.stamp('a') == 1 and seen.stamp('b') == 1 and seen.stamp('c') == 0
    journal = Journal(tmp_path / 'state.json')
    journal.write([one_off('x'), PlanRequest('s', (1.0, 2.0), (3.0, 4.0), tas_mps=200.0)],
                  {'x': 42})
    reader = Journal(tmp_path / 'state.json')
    again, problems = reader.load()
    assert problems == []
    assert again == [one_off('x'), PlanRequest('s', (1.0, 2.0), (3.0, 4.0), tas_mps=200.0)]
    assert reader.stamp('x') == 42 and reader.stamp('s') == 0  # the stamp each came with
    (tmp_path / 'bad.json').write_text('[{"schema": "msgs_json/PlanRequest"}, 7]')
    requests, problems = Journal(tmp_path / 'bad.json').load()
    assert requests == [] and len(problems) == 2 and 'entry 0 skipped' in problems[0]


def test_client_waits_for_the_planner_not_for_any_subscriber(ros):
    """A recorder-like subscriber is up first; the planner comes a second later."""
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=intervals_text()))
    recorder_like = ros.listen('/plan/request', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    client = PlanClient(ros.probe, spin=lambda t: ros.executor.spin_once(timeout_sec=t))
    ros.spin_for(0.3)
    assert not client.planner_ready()  # a subscriber exists, but not the planner

    def start_planner():
        time.sleep(1.0)
        ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
            *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False)]))

    threading.Thread(target=start_planner).start()
    doc = client.plan(one_off('early'), timeout_s=60.0)
    assert doc['request_id'] == 'early' and doc['status'] == 'ok'
    assert recorder_like  # the recorder saw it too
    assert [d['request_id'] for d in ros.docs('/plan/result')].count('early') == 1


def test_a_resent_request_is_acknowledged_as_duplicate_and_planned_once(ros):
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=intervals_text()))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False)]))
    acks = ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    assert ros.spin_until(lambda: requests.get_subscription_count() > 0)
    text = encode(request_to_doc(one_off('twice')))
    requests.publish(String(data=text))
    requests.publish(String(data=text))
    assert ros.spin_until(lambda: len(acks) == 2)
    assert [json.loads(a.data)['status'] for a in acks] == ['accepted', 'duplicate']
    assert ros.spin_until(lambda: ros.docs('/plan/result'))
    ros.spin_for(1.0)
    assert [d['request_id'] for d in ros.docs('/plan/result')] == ['twice']


def test_requests_survive_a_planner_killed_before_it_answered(tmp_path, ros_domain):
    """A one-off and a standing request taken before any intervals; the planner is killed
    (SIGKILL); a new planner on the same state_file answers both, once each."""
    env = local_ros_env(ros_domain)
    state = tmp_path / 'state.json'
    cmd = [sys.executable, '-m', 'interval_planner.node', '--ros-args', *PLANNER_ARGS,
           '-p', f'state_file:={state}']
    ros = RosHarness(domain_id=ros_domain)
    planner = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL)
    killed = planner
    watch = ShmWatch(lambda: [killed.pid] if killed.poll() is None else [])
    try:
        client = PlanClient(ros.probe, spin=lambda t: ros.executor.spin_once(timeout_sec=t))
        client.wait_for_planner(60.0)
        acks = ros.listen('/plan/ack', REQUEST_QOS)
        pub = ros.publisher('/plan/request', REQUEST_QOS)
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
        pub.publish(String(data=encode(request_to_doc(one_off('in-flight')))))
        pub.publish(String(data=encode(request_to_doc(
            PlanRequest('standing-1', (41.0, -10.0), (43.5, -5.0))))))
        assert ros.spin_until(lambda: len(acks) == 2, 30.0)
        assert ros.spin_until(lambda: state.exists() and len(json.loads(state.read_text()))
                              == 2, 10.0)
        watch.sample()
        planner.send_signal(signal.SIGKILL)
        planner.wait(10)
        watch.stop()
        watch.remove_left()  # the killed planner's Fast DDS files, only those
        results = ros.listen('/plan/result', RESULT_QOS)
        ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=intervals_text()))
        planner = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL)
        assert ros.spin_until(lambda: len(results) >= 2, 60.0)
        ros.spin_for(1.0)
        ids = sorted(json.loads(m.data)['request_id'] for m in results)
        assert ids == ['in-flight', 'standing-1']
        assert all(json.loads(m.data)['status'] == 'ok' for m in results)
        # Answered: the one-off leaves the journal; the standing request stays.
        assert ros.spin_until(lambda: [d['request_id'] for d in json.loads(
            state.read_text())] == ['standing-1'], 10.0)
    finally:
        if planner.poll() is None:
            planner.send_signal(signal.SIGINT)
            planner.wait(20)
        ros.close()
        watch.stop()
        watch.remove_left()
    assert not [p for p in os.listdir(tmp_path) if p.startswith('.journal-')]
