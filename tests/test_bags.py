"""Recording and replay: rosbag2-compatible MCAP, recovery, pacing, replay regression."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from grey_quant.node import GreyQuantNode
from interval_planner.node import IntervalPlannerNode
from msgs_json import decode
from ros_common.bag import BagError, BagWriter, TopicQos, bag_info, read_bag, recover
from ros_common.replay import replay
from ros_common.ros import RESULT_QOS, local_ros_env
from tests.ros_helpers import ShmWatch

BAGS = sorted((Path(__file__).resolve().parents[1] / 'bags').glob('*.mcap'))
TIME_RTOL = 1e-9  # replayed times against recorded ones (same code, same inputs: ~exact)


def test_there_are_golden_bags():
    assert BAGS, 'bags/*.mcap: re-record with `make bags`'


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_bags_read_with_rosbags_and_every_payload_validates(bag):
    """rosbags, a reader independent of ours, decodes every message of every bag."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with open(bag, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert all(c.metadata['offered_qos_profiles'] for c in summary.channels.values())
    counts = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        for connection, _, raw in r.messages():
            msg = r.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.msgtype == 'std_msgs/msg/String':
                decode(msg.data)  # schema, version, arrays: everything validated
            elif connection.msgtype == 'nav_msgs/msg/Path':
                assert msg.header.frame_id == 'wgs84' and len(msg.poses) >= 2
    assert counts == bag_info(bag).messages
    for topic in ('/wind/ensemble', '/wind/intervals', '/plan/result'):
        assert counts.get(topic), topic


def result_diff(recorded: dict, new: dict, rtol: float = TIME_RTOL) -> list[str]:
    """What differs between two TrajectoryInterval documents, one readable line each."""
    out = []
    for key in ('status', 'forecast_id', 'coverage'):
        if recorded.get(key) != new.get(key):
            out.append(f'{key}: recorded {recorded.get(key)!r}, now {new.get(key)!r}')
    names = ['lower', 'upper', 'mean', 'no_wind'] + [
        f'members[{i}]' for i in range(len(recorded.get('members', [])))]
    for name in names:
        if name.startswith('members'):
            i = int(name[8:-1])
            a = recorded['members'][i]
            b = new.get('members', [])[i] if i < len(new.get('members', [])) else None
        else:
            a, b = recorded.get(name), new.get(name)
        if b is None:
            out.append(f'{name}: missing now')
            continue
        if abs(a['time_s'] - b['time_s']) > rtol * a['time_s']:
            out.append(f"{name}.time_s: recorded {a['time_s']:.6f}, now {b['time_s']:.6f} "
                       f"({b['time_s'] - a['time_s']:+.6f} s)")
        if a['path'] != b['path']:
            k = next((k for k, (p, q) in enumerate(zip(a['path'], b['path'], strict=False))
                      if p != q), min(len(a['path']), len(b['path'])))
            out.append(f"{name}.path: first differs at node {k}: recorded "
                       f"{a['path'][k] if k < len(a['path']) else None}, now "
                       f"{b['path'][k] if k < len(b['path']) else None}")
    return out


def planner_overrides(default_result: dict) -> list[Parameter]:
    """The planner parameters that reproduce a recorded default result's settings."""
    s = default_result['settings']
    return [
        Parameter('tas_kt', value=float(s['tas_kt'])), Parameter('fanout', value=s['fanout']),
        Parameter('dlat_deg', value=s['dlat_deg']), Parameter('dlon_deg', value=s['dlon_deg']),
        Parameter('default_origin_deg', value=[float(v) for v in s['origin_requested_deg']]),
        Parameter('default_destination_deg',
                  value=[float(v) for v in s['destination_requested_deg']]),
        Parameter('members', value='members' in default_result)]


def test_result_diff_is_readable():
    doc = {'status': 'ok', 'forecast_id': 'f', 'lower': {'time_s': 100.0, 'path': [[1, 2],
                                                                                   [3, 4]]},
           'upper': {'time_s': 200.0, 'path': [[1, 2]]}, 'mean': {'time_s': 1.0, 'path': []},
           'no_wind': {'time_s': 1.0, 'path': []}}
    changed = json.loads(json.dumps(doc))
    changed['lower']['time_s'] = 100.5
    changed['lower']['path'][1] = [3, 5]
    assert result_diff(doc, changed) == [
        'lower.time_s: recorded 100.000000, now 100.500000 (+0.500000 s)',
        'lower.path: first differs at node 1: recorded [3, 4], now [3, 5]']
    assert result_diff(doc, doc) == []


@pytest.mark.parametrize('bag', BAGS, ids=[b.name for b in BAGS])
def test_replayed_inputs_reproduce_the_recorded_results(ros, bag):
    """The bag's ensemble and requests, replayed into fresh grey_quant and planner nodes,
    give the recorded /plan/result again. Re-record on purpose with `make bags`."""
    recorded = {}
    intervals = None
    for m in read_bag(bag, ['/plan/result', '/wind/intervals']):
        doc = json.loads(decode_string(m.data))
        if m.topic == '/wind/intervals':
            intervals = doc
        else:
            recorded[doc['request_id']] = doc
    ros.add(GreyQuantNode(context=ros.context, parameter_overrides=[
        Parameter('method', value=intervals['method']),
        *([Parameter('c', value=float(intervals['c']))] if intervals['c'] else [])]))
    ros.add(IntervalPlannerNode(context=ros.context,
                                parameter_overrides=planner_overrides(recorded['default'])))
    results = ros.listen('/plan/result', RESULT_QOS)
    counts = replay(ros.probe, bag, ['/wind/ensemble', '/plan/request'], rate=0.0,
                    wait_s=5.0, spin=lambda t: ros.executor.spin_once(timeout_sec=t))
    assert counts == {'/wind/ensemble': 1, '/plan/request': len(recorded) - 1}
    assert ros.spin_until(lambda: len(results) >= len(recorded), timeout_s=60)
    new = {d['request_id']: d for d in ros.docs('/plan/result')}
    diffs = [f'{rid}: {line}' for rid, doc in recorded.items()
             for line in result_diff(doc, new.get(rid, {}))]
    assert not diffs, 'replay differs from the recording (re-record on purpose with ' \
                      '`make bags`):\n' + '\n'.join(diffs)


def test_the_golden_bags_cover_both_grid_versions_and_planning_in_time():
    """default_pipeline.mcap holds version-1 grids (written before the time axis: the
    replay above reads them); multistep_pipeline.mcap a forecast of 4 valid times, planned in
    time from two departures."""
    bags = {b.name: b for b in BAGS}
    docs = {name: {m.topic: json.loads(decode_string(m.data))  # one of each per bag
                   for m in read_bag(bags[name], ['/wind/ensemble', '/wind/intervals'])}
            for name in ('default_pipeline.mcap', 'multistep_pipeline.mcap')}
    assert docs['default_pipeline.mcap']['/wind/ensemble']['version'] == 1
    assert docs['default_pipeline.mcap']['/wind/intervals']['version'] == 1
    ensemble = docs['multistep_pipeline.mcap']['/wind/ensemble']
    assert ensemble['version'] == 2 and len(ensemble['valid_times']) == 4
    results = {d['request_id']: d for d in (
        json.loads(decode_string(m.data))
        for m in read_bag(bags['multistep_pipeline.mcap'], ['/plan/result']))}
    assert {r['settings']['time_model'] for r in results.values()} == {'in_time'}
    assert results['westbound-0200']['settings']['departure_time'] == \
        '2016-01-09T02:00:00+00:00'
    assert results['default']['settings']['departure_time'] == ensemble['valid_times'][0]


def decode_string(cdr: bytes) -> str:
    from rclpy.serialization import deserialize_message

    return deserialize_message(cdr, String).data


def small_bag(path, times_s, topic='/x', payload_bytes=10):
    writer = BagWriter(path)
    writer.add_topic(topic, 'std_msgs/msg/String', TopicQos())
    for i, t in enumerate(times_s):
        msg = String(data=f'{i:04d}' + 'x' * payload_bytes)
        writer.write(topic, serialize_message(msg), int(1e9 * (100 + t)))
    writer.close()
    return path


def test_replay_pacing_selection_and_remapping(ros, tmp_path):
    bag = small_bag(tmp_path / 'paced.mcap', [0.0, 0.5, 1.0])
    got = ros.listen('/y', 10)
    spin = lambda t: ros.executor.spin_once(timeout_sec=t)  # noqa: E731
    start = time.monotonic()
    counts = replay(ros.probe, bag, remap={'/x': '/y'}, rate=1.0, wait_s=5.0, spin=spin)
    paced = time.monotonic() - start
    assert counts == {'/y': 3}
    assert ros.spin_until(lambda: len(got) == 3)
    assert [m.data[:4] for m in got] == ['0000', '0001', '0002']
    assert paced >= 0.95  # never ahead of the recorded schedule (1 s)
    start = time.monotonic()
    replay(ros.probe, bag, remap={'/x': '/y'}, rate=4.0, spin=spin)
    assert 0.24 <= time.monotonic() - start < paced
    assert replay(ros.probe, bag, topics=['/other'], spin=spin) == {}


PUBLISHER = '''
import sys, time, rclpy
from rclpy.node import Node
from std_msgs.msg import String
from ros_common.ros import REQUEST_QOS
topic, count, size, pause = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
from rclpy.duration import Duration
rclpy.init(); node = Node('publisher'); pub = node.create_publisher(String, topic, REQUEST_QOS)
end = time.time() + 60
while pub.get_subscription_count() == 0 and time.time() < end:
    time.sleep(0.05)
# Matched here; the recorder's side of the match (a volatile reader drops what comes before
# it) is not seen from here: a grace, generous for a loaded machine.
time.sleep(2.0)
for i in range(count):
    pub.publish(String(data='%04d' % i + 'y' * size))
    time.sleep(pause)
assert pub.wait_for_all_acked(Duration(seconds=60)), 'the recorder did not take them all'
time.sleep(3.0)  # the recorder writes what it took
'''


def publish_burst(env, topic, count, size, pause_s=0.0):
    """A process that publishes ``count`` messages of ``size`` bytes once matched."""
    subprocess.run([sys.executable, '-c', PUBLISHER, topic, str(count), str(size),
                    str(pause_s)], env=env, check=True, timeout=180)


def test_killed_recorder_leaves_a_recoverable_file(tmp_path, ros_domain):
    env = local_ros_env(ros_domain)
    out = tmp_path / 'killed.mcap'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'ros_common.recorder', '--ros-args', '-p', 'topics:=[/blob]',
         '-p', f'output:={out}', '-p', 'chunk_size_bytes:=20000'], env=env,
        stderr=subprocess.DEVNULL)
    watch = ShmWatch(lambda: [recorder.pid] if recorder.poll() is None else [])
    try:
        publish_burst(env, '/blob', 60, 5000, pause_s=0.01)
        watch.sample()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(10)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.wait(10)
        watch.stop()
        watch.remove_left()  # a killed Fast DDS participant leaves its files behind
    with pytest.raises(BagError, match='killed.mcap: .*recover'):
        list(read_bag(out))
    saved = recover(out, tmp_path / 'recovered.mcap')
    # Every complete 20 kB chunk survived: at most one chunk (< 5 messages) is lost.
    assert 55 <= saved <= 60
    data = [decode_string(m.data)[:4] for m in read_bag(tmp_path / 'recovered.mcap')]
    assert data == [f'{i:04d}' for i in range(saved)]
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / 'recovered.mcap']) as r:
        assert sum(1 for _ in r.messages()) == saved


def test_recorder_keeps_a_burst(tmp_path, ros_domain):
    """200 messages of 50 kB published back to back: every one is written."""
    env = local_ros_env(ros_domain)
    out = tmp_path / 'burst.mcap'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'ros_common.recorder', '--ros-args', '-p', 'topics:=[/burst]',
         '-p', f'output:={out}'], env=env, stderr=subprocess.PIPE, text=True)
    publish_burst(env, '/burst', 200, 50000)
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(20) == 0
    report = recorder.stderr.read()
    assert 'written = received on every topic: True' in report
    assert 'missed, by publication sequence number: none' in report  # matched, then sent
    assert bag_info(out).messages == {'/burst': 200}
