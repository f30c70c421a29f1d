"""The recorder's "ready" and its counts (issue items 6): a request sent the moment the
recorder says ready is in the bag, /plan/ack is recorded by default, and the report says
what it cannot know instead of claiming nothing was lost."""

import json
import signal
import subprocess
import sys
import threading

from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from interval_planner.client import PlanClient
from interval_planner.node import IntervalPlannerNode
from ros_common.bag import read_bag
from ros_common.bag.tally import Tally, TopicTally
from ros_common.recorder import Recorder
from ros_common.recording import PARAMETERS, PIPELINE_TOPICS
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, local_ros_env
from tests.test_delivery import intervals_text, one_off
from tests.test_robustness import SMALL


def tally_of(seqs, publishers=1):
    t = TopicTally()
    for s in seqs:
        t.on_message(s, publishers)
    return t


def test_one_publishers_sequence_numbers_tell_what_was_missed():
    # Hand-worked: numbers 3, 4, 6 of one publisher: 1 and 2 were sent before the first
    # arrival, 5 is missing between; 3 received.
    t = tally_of([3, 4, 6])
    assert (t.received, t.before, t.gaps, t.known) == (3, 2, 1, True)
    assert (tally_of([1, 2, 3]).before, tally_of([1, 2, 3]).gaps) == (0, 0)


def test_what_cannot_be_known_is_not_claimed():
    several = tally_of([1, 1, 2], publishers=2)  # two publishers: their numbers interleave
    restarted = tally_of([5, 6, 1])               # numbers went back: another publisher
    empty = TopicTally()                          # nothing arrived: nothing to count from
    for t in (several, restarted, empty):
        assert (t.known, t.before, t.gaps) == (False, None, None)
    tally = Tally({'/a': several, '/b': restarted, '/c': empty, '/d': tally_of([2, 3])})
    line = tally.report({'/a': 3, '/b': 3, '/d': 2})
    assert line == ('/a 3, /b 3, /c 0, /d 2; written = received on every topic: True; '
                    'missed, by publication sequence number: /d 1 sent before the recorder '
                    'matched; what was missed cannot be known on /a (2 publishers), /b '
                    '(sequence numbers not from one publisher), /c (nothing received)')
    assert tally.not_written({'/a': 2, '/b': 3, '/d': 2}) == {'/a': 1}
    assert 'written = received on every topic: False' in tally.report({'/a': 2})
    assert Tally({'/x': tally_of([1, 2, 4])}).lost() == {'/x': 1}


def test_plan_ack_is_recorded_by_default():
    default = {p.name: p.default for p in PARAMETERS}['topics']
    assert '/plan/ack' in default and '/plan/request' in default
    assert set(default) == set(PIPELINE_TOPICS)


CLIENT = '''
import sys, rclpy
from rclpy.node import Node
from interval_planner.client import PlanClient
from tests.test_delivery import one_off
rclpy.init(); node = Node('late_client')
print(PlanClient(node).plan(one_off(sys.argv[1]), timeout_s=60.0)['status'])
'''


class Lines(threading.Thread):
    """Reads a process's stderr; ``ready`` is set at its 'recorder: ready:' line."""

    def __init__(self, stream):
        super().__init__(daemon=True)
        self.stream, self.lines, self.ready = stream, [], threading.Event()

    def run(self):
        for line in self.stream:
            self.lines.append(line.rstrip('\n'))
            if line.startswith('recorder: ready:'):
                self.ready.set()


def test_a_request_sent_the_moment_the_recorder_is_ready_is_in_the_bag(ros, tmp_path):
    """The planner and a client run before the recorder starts; the client sends the
    instant the recorder prints its ready line, and a client process started after that
    sends as soon as it sees the planner: both requests and both acks are in the bag. A
    publisher that sent two messages before the recorder existed and three after is
    reported as such."""
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=intervals_text()))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False)]))
    spin = lambda t: ros.executor.spin_once(timeout_sec=t)  # noqa: E731
    first = PlanClient(ros.probe, spin=spin)
    first.wait_for_planner(60.0)
    early = ros.publisher('/probe/early', REQUEST_QOS)
    for i in range(2):  # nobody subscribes yet: lost, but numbered 1 and 2
        early.publish(String(data=f'early {i}'))
    out, env = tmp_path / 'ready.mcap', local_ros_env(ros.domain_id)
    topics = ','.join([*PIPELINE_TOPICS, '/probe/early'])
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'ros_common.recorder', '--ros-args', '-p', f'output:={out}',
         '-p', f'topics:=[{topics}]'], env=local_ros_env(ros.domain_id),
        stderr=subprocess.PIPE, text=True)
    lines = Lines(recorder.stderr)
    lines.start()
    try:
        assert ros.spin_until(lines.ready.is_set, timeout_s=60), lines.lines
        assert first.plan(one_off('at-ready'), timeout_s=60.0)['status'] == 'ok'
        late = subprocess.Popen([sys.executable, '-c', CLIENT, 'after-ready'], env=env,
                                stdout=subprocess.PIPE, text=True)  # a participant of its own
        assert ros.spin_until(lambda: late.poll() is not None, timeout_s=90)
        assert late.stdout.read().strip() == 'ok'
        for i in range(3):
            early.publish(String(data=f'late {i}'))
        ros.spin_for(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        code = recorder.wait(30)
        lines.join(10)
    assert code == 0, lines.lines
    docs: dict[str, list] = {}
    for m in read_bag(out, ['/plan/request', '/plan/ack', '/probe/early']):
        docs.setdefault(m.topic, []).append(deserialize_message(m.data, String).data)
    requests = [json.loads(d)['request_id'] for d in docs['/plan/request']]
    assert 'at-ready' in requests and 'after-ready' in requests
    acks = {json.loads(d)['request_id'] for d in docs['/plan/ack']}
    assert {'at-ready', 'after-ready'} <= acks
    assert docs['/probe/early'] == ['late 0', 'late 1', 'late 2']
    report = [line for line in lines.lines if line.startswith('recorder: wrote ')]
    assert len(report) == 1, lines.lines
    assert 'written = received on every topic: True' in report[0]
    assert '/probe/early 2 sent before the recorder matched' in report[0]
    assert '/plan/request (2 publishers)' in report[0]  # two clients: not countable


def test_a_publisher_it_cannot_match_is_named_and_ready_comes_as_a_warning(ros, tmp_path):
    """A best-effort publisher on /plan/request (the recorder subscribes reliable, the
    pipeline's QoS): an ERROR naming it, and ready after ready_timeout_s as a WARN that
    says which publisher is not matched; the report does not claim that topic's counts."""
    best_effort = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT)
    ros.publisher('/plan/request', best_effort)
    recorder = ros.add(Recorder(context=ros.context, parameter_overrides=[
        Parameter('topics', value=['/plan/request']), Parameter('output', value=str(
            tmp_path / 'x.mcap')), Parameter('discovery_s', value=0.5),
        Parameter('ready_timeout_s', value=3.0)]))
    assert ros.spin_until(lambda: recorder.ready, timeout_s=30)
    assert ros.spin_until(lambda: ros.errors('recorder'), timeout_s=10)
    assert ros.errors('recorder')[0].startswith(
        "not recording a publisher of /plan/request: its QoS does not match the recorder's "
        '(reliable, volatile; policy RELIABILITY')

    def warnings():
        return [s.message for s in ros.diagnostics if s.name == 'recorder' and s.level == b'\x01']

    assert ros.spin_until(warnings, timeout_s=10)
    assert warnings()[0].startswith('ready: recording 1 topics to ')
    assert warnings()[0].endswith('; not matched: /plan/request (0 of 1 publishers)')
    assert recorder.tally.report(recorder.writer.written).endswith(
        'what was missed cannot be known on /plan/request (nothing received)')


def test_pipeline_topics_state_the_qos_the_nodes_publish_with():
    """recording.py may not import rclpy, so it restates the publishers' QoS (ros.py); this
    pins the two together."""
    from rclpy.qos import QoSDurabilityPolicy, QoSReliabilityPolicy

    from ros_common import ros

    profiles = {'/wind/ensemble': ros.LATCHED_QOS, '/wind/intervals': ros.LATCHED_QOS,
                '/plan/request': ros.REQUEST_QOS, '/plan/ack': ros.REQUEST_QOS,
                '/plan/result': ros.RESULT_QOS, '/plan/path/lower': ros.LATCHED_QOS,
                '/plan/path/upper': ros.LATCHED_QOS, '/plan/path/mean': ros.LATCHED_QOS,
                '/diagnostics': ros.DIAGNOSTICS_QOS}
    assert set(profiles) == set(PIPELINE_TOPICS)
    for topic, profile in profiles.items():
        qos = PIPELINE_TOPICS[topic][1]
        assert qos.depth == profile.depth, topic
        assert (qos.durability == 'transient_local') == (
            profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL), topic
        assert (qos.reliability == 'reliable') == (
            profile.reliability == QoSReliabilityPolicy.RELIABLE), topic
