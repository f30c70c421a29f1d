"""Damaged recordings, unwritable outputs and refused message types (issue 12, items 5 and 7).

Every expected count is computed independently of ``ros_common.bag``'s scanner: the messages
each chunk holds are read with the mcap library itself from the intact file, before the
damage is made.
"""

import importlib
import io
import os
import random
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from mcap.writer import Writer
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from ros_common import bag as bagmod
from ros_common.bag import (
    ALLOWED_PACKAGES,
    BagError,
    BagWriter,
    TopicQos,
    TypeRefused,
    check_type_name,
    message_definition,
    read_bag,
    recover,
    scan_bag,
    write_recovered,
)
from ros_common.recorder import Recorder, message_class
from ros_common.replay import replay
from ros_common.ros import RESULT_QOS, Diagnostics, local_ros_env

N_MESSAGES = 60


def payload(i: int, rng=None) -> str:
    """Message ``i``: its number, then random hex (zstd stores it mostly as literals)."""
    rng = rng or random.Random(i)
    return f'{i:04d}' + rng.randbytes(100).hex()


def write_bag(path, n=N_MESSAGES, chunk_size=2000, compression='zstd', topic='/x'):
    writer = BagWriter(path, chunk_size=chunk_size, compression=compression)
    writer.add_topic(topic, 'std_msgs/msg/String', TopicQos())
    for i in range(n):
        writer.write(topic, serialize_message(String(data=payload(i))), int(1e9 * (100 + i)))
    writer.close()
    return path


def chunk_layout(path):
    """[(offset, length, [message payload numbers])] of every chunk, read with mcap itself."""
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        layout = []
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset)
            raw = f.read(ci.chunk_length)
            chunk = Chunk.read(ReadDataStream(io.BytesIO(raw[9:])))
            numbers = [int(deserialize_message(r.data, String).data[:4])
                       for r in breakup_chunk(chunk, validate_crc=True)
                       if isinstance(r, Message)]
            layout.append((ci.chunk_start_offset, ci.chunk_length, numbers))
    return layout


def numbers(scan) -> list[int]:
    return sorted(int(deserialize_message(m.data, String).data[:4]) for m in scan.messages())


def flip(path, out, offset, mask=0xFF):
    data = bytearray(Path(path).read_bytes())
    data[offset] ^= mask
    Path(out).write_bytes(bytes(data))
    return out


@pytest.fixture
def bag(tmp_path):
    path = write_bag(tmp_path / 'good.mcap')
    layout = chunk_layout(path)
    assert len(layout) >= 5 and sum(len(n) for _, _, n in layout) == N_MESSAGES
    return path, layout


def test_intact_bag_scans_clean(bag):
    path, layout = bag
    scan = scan_bag(path)
    assert scan.damage == [] and scan.chunks == len(layout)
    assert numbers(scan) == list(range(N_MESSAGES))
    assert [deserialize_message(m.data, String).data for m in read_bag(path)] == [
        payload(i) for i in range(N_MESSAGES)]


@pytest.mark.parametrize('compression', ['zstd', 'none'])
@pytest.mark.parametrize('which', [0, 2, -1], ids=['first', 'middle', 'last'])
def test_flipped_byte_in_a_chunk_loses_that_chunk_only(tmp_path, compression, which):
    path = write_bag(tmp_path / 'good.mcap', compression=compression)
    layout = chunk_layout(path)
    offset, length, lost = layout[which]
    damaged = flip(path, tmp_path / 'flipped.mcap', offset + length - 40)
    scan = scan_bag(damaged)
    assert len(scan.damage) == 1, scan.damage
    d = scan.damage[0]
    k = which % len(layout) + 1
    assert d.what.startswith(f'chunk {k} ') and d.offset == offset and d.lost == len(lost)
    if compression == 'none':
        assert d.reason.startswith('CRC mismatch')
    assert numbers(scan) == sorted(set(range(N_MESSAGES)) - set(lost))
    line = str(d)
    assert f'chunk {k}' in line and f'at byte {offset}' in line and f'{len(lost)} messages' in line
    with pytest.raises(BagError, match='flipped.mcap: 1 damaged part'):
        list(read_bag(damaged))


def unchecked_texts(path) -> list[str] | None:
    """What the mcap library's reader returns without CRC checks (None if it fails)."""
    try:
        with open(path, 'rb') as f:
            return [deserialize_message(m.data, String).data
                    for _, _, m in make_reader(f).iter_messages()]
    except Exception:  # noqa: BLE001 - any failure: not the case looked for
        return None


def test_altered_message_that_decompresses_is_caught_by_the_crc(tmp_path):
    """Most single-bit flips in a zstd chunk still decompress (zstd frames carry no checksum
    here): the mcap reader without CRC checks returns the altered text; the CRC refuses it."""
    path = write_bag(tmp_path / 'good.mcap')
    offset, length, lost = chunk_layout(path)[1]
    written = [payload(i) for i in range(N_MESSAGES)]
    damaged = tmp_path / 'altered.mcap'
    for where in range(offset + 60, offset + length):  # the compressed records
        flip(path, damaged, where, mask=0x01)
        texts = unchecked_texts(damaged)
        if texts is not None and len(texts) == N_MESSAGES and texts != written:
            break
    else:
        pytest.fail('no flip that decompresses')
    scan = scan_bag(damaged)
    assert [d.reason.split(' (')[0] for d in scan.damage] == ['CRC mismatch']
    assert scan.damage[0].lost == len(lost)
    assert numbers(scan) == sorted(set(range(N_MESSAGES)) - set(lost))
    assert all(deserialize_message(m.data, String).data == payload(
        int(deserialize_message(m.data, String).data[:4])) for m in scan.messages())


def test_killed_recording_keeps_every_complete_chunk(bag, tmp_path):
    """A file cut after chunk k (no summary, no footer): every message of chunks 1..k."""
    path, layout = bag
    k = 3
    cut = tmp_path / 'killed.mcap'
    cut.write_bytes(Path(path).read_bytes()[:layout[k][0]])
    expected = sorted(n for _, _, ns in layout[:k] for n in ns)
    scan = scan_bag(cut)
    assert numbers(scan) == expected
    assert [d.what for d in scan.damage] == ['end of file']
    assert scan.damage[0].lost is None and 'cut short' in scan.damage[0].reason
    out = tmp_path / 'recovered.mcap'
    assert recover(cut, out) == len(expected)
    again = scan_bag(out)
    assert again.damage == [] and numbers(again) == expected
    from rosbags.highlevel import AnyReader

    with AnyReader([out]) as r:
        assert sum(1 for _ in r.messages()) == len(expected)


def test_truncated_single_chunk_bag_recovers_nothing_and_says_so(tmp_path, capsys):
    path = write_bag(tmp_path / 'one.mcap', n=5, chunk_size=1 << 20)
    (offset, length, written), = chunk_layout(path)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(Path(path).read_bytes()[:offset + length // 2])
    scan = scan_bag(cut)
    assert scan.records == [] and len(scan.damage) == 1
    d = scan.damage[0]
    assert d.what.startswith('chunk 1 ') and d.offset == offset and 'cut off' in d.reason
    assert d.lost is None or (d.at_least and 0 < d.lost <= len(written))
    with pytest.raises(BagError, match='nothing to recover'):
        recover(cut, tmp_path / 'never.mcap')
    out = tmp_path / 'out.mcap'
    assert bagmod.main(['recover', str(cut), str(out)]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith(f'ros_common.bag: damage: {cut}: chunk 1 ')
    assert err[-1].startswith('ros_common.bag: error: nothing to recover')
    assert not out.exists()


def test_damaged_chunk_that_defined_the_channel(bag, tmp_path):
    """Chunk 1 holds the schema and channel records; in a killed file (no summary) the later
    chunks still decode, from the definition repeated outside the chunks."""
    path, layout = bag
    cut = bytearray(Path(path).read_bytes()[:layout[-1][0]])
    offset, length, lost = layout[0]
    cut[offset + length - 40] ^= 0xFF
    damaged = tmp_path / 'first.mcap'
    damaged.write_bytes(bytes(cut))
    scan = scan_bag(damaged)
    expected = sorted(n for _, _, ns in layout[1:-1] for n in ns)
    assert numbers(scan) == expected
    assert {m.topic for m in scan.messages()} == {'/x'}
    assert {m.type_name for m in scan.messages()} == {'std_msgs/msg/String'}
    assert [d.what.split(' (')[0] for d in scan.damage] == ['chunk 1', 'end of file']
    assert scan.damage[0].offset == offset and scan.damage[0].lost == len(lost)


def test_broken_record_length_skips_to_the_next_chunk(bag, tmp_path):
    path, layout = bag
    offset, _, lost = layout[2]
    damaged = flip(path, tmp_path / 'length.mcap', offset + 6, mask=0x10)  # length field
    scan = scan_bag(damaged)
    assert len(scan.damage) == 1, scan.damage
    d = scan.damage[0]
    assert d.offset == offset and f'next chunk at byte {layout[3][0]}' in d.reason
    assert d.lost == len(lost)  # from the summary's chunk and message indexes
    assert numbers(scan) == sorted(set(range(N_MESSAGES)) - set(lost))


def test_data_section_crc_guards_messages_outside_chunks(tmp_path):
    path = tmp_path / 'flat.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f, use_chunking=False, enable_data_crcs=True)
        writer.start(profile='ros2')
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data\n')
        channel = writer.register_channel('/x', 'cdr', schema)
        for i in range(5):
            writer.add_message(channel, 100 + i, serialize_message(String(data=payload(i))),
                               100 + i)
        writer.finish()
    assert numbers(scan_bag(path)) == list(range(5)) and scan_bag(path).damage == []
    raw = path.read_bytes()
    altered = flip(path, tmp_path / 'altered.mcap', raw.find(payload(2)[8:20].encode()), 0x01)
    scan = scan_bag(altered)
    assert [(d.what, d.lost) for d in scan.damage] == [('data section', 5)]
    assert scan.records == []


def test_recover_and_check_report_one_line_per_damaged_chunk(bag, tmp_path, capsys):
    path, layout = bag
    data = bytearray(Path(path).read_bytes())
    for k in (1, 3):
        data[layout[k][0] + layout[k][1] - 40] ^= 0xFF
    damaged = tmp_path / 'two.mcap'
    damaged.write_bytes(bytes(data))
    lost = len(layout[1][2]) + len(layout[3][2])
    assert bagmod.main(['check', str(damaged)]) == 1
    out = capsys.readouterr()
    lines = out.err.splitlines()
    assert [line.split(': ')[3].split(' (')[0] for line in lines] == ['chunk 2', 'chunk 4']
    assert f'{N_MESSAGES - lost} intact messages, 2 damaged part(s), {lost} messages lost' \
        in out.out
    fixed = tmp_path / 'fixed.mcap'
    assert bagmod.main(['recover', str(damaged), str(fixed)]) == 0
    out = capsys.readouterr()
    assert len(out.err.splitlines()) == 2
    assert out.out.startswith(f'recovered {N_MESSAGES - lost} messages')
    assert bagmod.main(['check', str(fixed)]) == 0
    assert bagmod.main(['recover', str(fixed), str(fixed)]) == 2  # never over its input
    assert 'Traceback' not in capsys.readouterr().err


@pytest.mark.parametrize('case', ['empty', 'text', 'magic-only', 'directory', 'fifo'])
def test_not_a_bag_is_one_error(tmp_path, case, capsys):
    path = tmp_path / 'x.mcap'
    if case == 'empty':
        path.write_bytes(b'')
    elif case == 'text':
        path.write_text('hello\n' * 100)
    elif case == 'magic-only':
        path.write_bytes(b'\x89MCAP0\r\n')
    elif case == 'directory':
        path.mkdir()
    else:
        os.mkfifo(path)
    if case == 'magic-only':  # an MCAP start and nothing else: nothing to recover
        assert bagmod.main(['recover', str(path), str(tmp_path / 'o.mcap')]) == 1
    else:
        with pytest.raises(BagError, match='x.mcap: '):
            scan_bag(path)
        assert bagmod.main(['recover', str(path), str(tmp_path / 'o.mcap')]) == 2
    assert 'Traceback' not in capsys.readouterr().err


@pytest.mark.slow  # 300 damaged bags scanned: about 5 s
def test_fuzz_flips_and_cuts_never_let_an_altered_message_through(bag, tmp_path):
    """Seeded: 300 random damages (byte flips anywhere, cuts anywhere). The scan raises only
    BagError; every message it returns is one that was written, unaltered; returned + lost =
    written wherever the damage says how many were lost; the recovered file is clean."""
    path, layout = bag
    good = Path(path).read_bytes()
    written = {payload(i) for i in range(N_MESSAGES)}
    rng = random.Random(1234)
    target, fixed = tmp_path / 'fuzz.mcap', tmp_path / 'fixed.mcap'
    for _ in range(300):
        data = bytearray(good)
        if rng.random() < 0.7:
            for _ in range(rng.randint(1, 3)):
                data[rng.randrange(len(data))] ^= rng.randrange(1, 256)
        else:
            data = data[:rng.randrange(len(data))]
        target.write_bytes(bytes(data))
        try:
            scan = scan_bag(target)
        except BagError:
            continue
        texts = [deserialize_message(m.data, String).data for m in scan.messages()]
        assert set(texts) <= written and len(texts) == len(set(texts))
        if not scan.damage:
            assert len(texts) == N_MESSAGES
        elif scan.lost is not None and not any(d.at_least for d in scan.damage):
            assert len(texts) + scan.lost == N_MESSAGES, scan.damage
        if texts:  # what recover writes is a clean bag of exactly those messages
            assert write_recovered(scan, fixed) == len(texts)
            again = scan_bag(fixed)
            assert again.damage == [] and [m.data for m in again.messages()] == [
                m.data for m in scan.messages()]


# -- type allow-list (item 7) ---------------------------------------------------------------

def spy_imports(monkeypatch) -> list[str]:
    """The module names passed to importlib.import_module from now on."""
    imported = []
    real = importlib.import_module

    def spy(name, package=None):
        imported.append(name)
        return real(name, package)

    monkeypatch.setattr(importlib, 'import_module', spy)
    return imported


REFUSED = ['os/msg/system', 'subprocess/msg/Popen', 'sensor_msgs/msg/Imu', '../etc/msg/passwd',
           'std_msgs/msg/__class__', 'std_msgs/msg/String; import os', 'std_msgs/String', '']


@pytest.mark.parametrize('type_name', REFUSED)
def test_types_outside_the_pipeline_packages_are_refused_unimported(type_name, monkeypatch):
    imported = spy_imports(monkeypatch)
    for refuse in (check_type_name, message_class, message_definition):
        with pytest.raises(TypeRefused, match='refused'):
            refuse(type_name)
    assert imported == []
    assert message_class('std_msgs/msg/String') is String
    assert 'std_msgs.msg' in imported
    assert {'std_msgs', 'nav_msgs', 'diagnostic_msgs'} <= ALLOWED_PACKAGES


def bag_with_types(path, types):
    writer = BagWriter(path)
    for i, type_name in enumerate(types):
        topic = f'/t{i}'
        writer.add_channel(topic, 'cdr', type_name, 'ros2msg', b'string data\n',
                           {'offered_qos_profiles': TopicQos().to_yaml()})
        for j in range(3):
            writer.write(topic, serialize_message(String(data=f'{j}')), int(1e9 * (1 + j)))
    writer.close()
    return path


def test_replay_skips_refused_types_without_importing(ros, tmp_path, monkeypatch):
    path = bag_with_types(tmp_path / 'evil.mcap', ['os/msg/system', 'std_msgs/msg/String',
                                                   'subprocess/msg/Popen'])
    imported = spy_imports(monkeypatch)
    got = ros.listen('/t1', 10)
    problems = []
    counts = replay(ros.probe, path, rate=0.0, wait_s=3.0, problems=problems,
                    spin=lambda t: ros.executor.spin_once(timeout_sec=t))
    assert counts == {'/t1': 3}
    assert ros.spin_until(lambda: len(got) == 3)
    assert problems == [
        f"skipping /t0: type 'os/msg/system' refused: package 'os' is not one the pipeline "
        f"uses ({', '.join(sorted(ALLOWED_PACKAGES))})",
        f"skipping /t2: type 'subprocess/msg/Popen' refused: package 'subprocess' is not one "
        f"the pipeline uses ({', '.join(sorted(ALLOWED_PACKAGES))})"]
    assert 'std_msgs.msg' in imported
    assert not [n for n in imported if n.split('.')[0] in ('os', 'subprocess')]
    assert 'os.msg' not in sys.modules and 'subprocess.msg' not in sys.modules


def test_recorder_refuses_a_discovered_type_outside_the_packages_once(ros, tmp_path,
                                                                       monkeypatch):
    from sensor_msgs.msg import Imu

    evil = ros.probe.create_publisher(Imu, '/evil', 10)  # the test's own import, before
    imported = spy_imports(monkeypatch)
    reports = []
    real_report = Diagnostics.report
    monkeypatch.setattr(Diagnostics, 'report', lambda self, level, msg, **v: reports.append(
        msg) or real_report(self, level, msg, **v))
    out = tmp_path / 'rec.mcap'
    recorder = ros.add(Recorder(context=ros.context, parameter_overrides=[
        Parameter('topics', value=['/evil', '/ok']), Parameter('output', value=str(out))]))
    ok = ros.publisher('/ok', RESULT_QOS)
    assert ros.spin_until(lambda: len(recorder._recorded) == 2 and recorder.received)
    assert ros.spin_until(lambda: ok.get_subscription_count() == 1)
    evil.publish(Imu())
    ok.publish(String(data='fine'))
    assert ros.spin_until(lambda: recorder.received.get('/ok') == 1)
    ros.spin_for(1.0)  # five more discovery rounds
    refused = [r for r in reports if '/evil' in r]
    assert refused == ["not recording /evil: type 'sensor_msgs/msg/Imu' refused: package "
                       f"'sensor_msgs' is not one the pipeline uses "
                       f"({', '.join(sorted(ALLOWED_PACKAGES))})"]
    assert 'sensor_msgs.msg' not in imported and 'std_msgs.msg' in imported
    assert recorder._recorded['/evil'] is None


# -- recorder outputs that cannot be written (item 5) ---------------------------------------

@pytest.mark.parametrize('case', ['missing-directory', 'a-directory', 'full-disk'])
def test_unwritable_output_is_one_error_line_and_a_diagnostic(ros, tmp_path, case):
    output = {'missing-directory': tmp_path / 'no' / 'such' / 'x.mcap',
              'a-directory': tmp_path, 'full-disk': Path('/dev/full')}[case]
    reason = {'missing-directory': 'No such file or directory', 'a-directory':
              'Is a directory', 'full-disk': 'No space left on device'}[case]
    cwd = tmp_path / 'cwd'
    cwd.mkdir()
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, '-m', 'ros_common.recorder', '--ros-args', '-p', f'output:={output}',
         '-p', 'topics:=[/nothing]'], env=local_ros_env(ros.domain_id), cwd=cwd,
        capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1
    assert time.monotonic() - start < 20
    errors = [line for line in proc.stderr.splitlines() if line.startswith('recorder: error:')]
    assert errors == [f'recorder: error: recording failed: {output}: cannot write ({reason})']
    assert 'Traceback' not in proc.stderr and 'wrote' not in proc.stderr
    assert ros.spin_until(lambda: ros.errors('recorder'), timeout_s=10)
    assert ros.errors('recorder')[0] == errors[0].removeprefix('recorder: error: ')
    assert list(cwd.iterdir()) == []


def test_disk_full_while_recording_stops_with_an_error(ros, tmp_path, capfd):
    out = tmp_path / 'rec.mcap'
    recorder = ros.add(Recorder(context=ros.context, parameter_overrides=[
        Parameter('topics', value=['/x']), Parameter('output', value=str(out)),
        Parameter('chunk_size_bytes', value=1024)]))
    pub = ros.publisher('/x', RESULT_QOS)
    assert ros.spin_until(lambda: pub.get_subscription_count() == 1)
    for i in range(3):
        pub.publish(String(data=payload(i) * 10))  # each fills a chunk: written at once
    assert ros.spin_until(lambda: recorder.writer.written.get('/x') == 3)
    recorder.writer._file._f.close()
    recorder.writer._file._f = open('/dev/full', 'wb')  # noqa: SIM115 - the disk fills up
    pub.publish(String(data=payload(3) * 10))
    with pytest.raises(SystemExit, match='recorder: error: recording failed: .*rec.mcap: '
                       r'cannot write \(No space left on device\) \(3 messages written'):
        ros.spin_until(lambda: False, timeout_s=10)
    assert ros.spin_until(lambda: ros.errors('recorder'))
    assert 'No space left on device' in ros.errors('recorder')[-1]
    ros.executor.remove_node(recorder)
    ros.nodes.remove(recorder)
    recorder.destroy_node()
    assert 'written = received' not in capfd.readouterr().err
    # What reached the disk before is intact: the three complete chunks.
    scan = scan_bag(out)
    assert numbers(scan) == [0, 1, 2]
    assert [d.what for d in scan.damage] == ['end of file']


def test_replay_of_a_damaged_bag_replays_the_rest_and_exits_1(ros, bag, tmp_path):
    path, layout = bag
    offset, length, lost = layout[1]
    damaged = flip(path, tmp_path / 'damaged.mcap', offset + length - 40)
    got = ros.listen('/x', 200)
    proc = subprocess.run(
        [sys.executable, '-m', 'ros_common.replay', str(damaged), '--fast', '--wait-s', '5',
         '--linger-s', '1'], env=local_ros_env(ros.domain_id), capture_output=True, text=True,
        timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert [line.split(': ')[:2] for line in proc.stderr.splitlines()
            if line.startswith('replay:')] == [['replay', 'damage']]
    assert 'chunk 2 (log time' in proc.stderr and f'{len(lost)} messages lost' in proc.stderr
    assert 'Traceback' not in proc.stderr
    assert proc.stdout.strip() == f'replayed /x {N_MESSAGES - len(lost)}'
    assert ros.spin_until(lambda: len(got) == N_MESSAGES - len(lost))
    assert sorted(int(m.data[:4]) for m in got) == sorted(set(range(N_MESSAGES)) - set(lost))


def test_unreadable_bag_makes_replay_start_nothing(ros, tmp_path):
    path = tmp_path / 'junk.mcap'
    path.write_bytes(b'not a bag at all')
    proc = subprocess.run([sys.executable, '-m', 'ros_common.replay', str(path)],
                          env=local_ros_env(ros.domain_id),
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f'replay: error: {path}: not an MCAP file (no MCAP magic '
                                   'at its start)')

