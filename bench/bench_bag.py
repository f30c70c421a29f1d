"""Benchmark: record and replay 1 MB messages (target >= 200 MB/s recording, nothing lost), and
the recorder with our writer against rosbags' rosbag2 MCAP writer, in the same run.

Record: a publisher process sends N incompressible messages of 1 MB back to back; the recorder
process writes them; throughput = bytes / (time of the last write - time of the first
publish). The recorder runs twice per round, alternately: with ``ros_common.bag.BagWriter``
(what it uses) and with ``rosbags.rosbag2.Writer`` (storage plugin mcap, zstd chunks, version 9)
put in its place, the same process otherwise, in ABBA order (ours first in odd rounds, rosbags'
first in even ones); the best of the rounds of each is printed, with
the ratio, and the recorder process's CPU time. Beside them: each writer alone (no ROS) on the
same data, in this process, by the clock and by CPU time (on a busy machine the CPU figure is
the steadier one).
Replay: ``replay --fast`` of our recording in a process of its own; a subscriber here counts
what arrives; throughput = bytes / (last arrival - first arrival).
Run: ``.venv/bin/python bench/bench_bag.py [N] [ROUNDS]`` (default 100 messages, 2 rounds).
"""

from __future__ import annotations

import base64
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MB = 1_000_000
TARGET_MBPS = 200
PUBLISHER = '''
import sys, time, rclpy
from rclpy.node import Node
from std_msgs.msg import String
from ros_common.ros import REQUEST_QOS
rclpy.init(); node = Node('bench_publisher')
pub = node.create_publisher(String, '/bench/blob', REQUEST_QOS)
end = time.time() + 30
while pub.get_subscription_count() == 0 and time.time() < end:
    time.sleep(0.02)
time.sleep(0.5)
import base64, os
payload = base64.b64encode(os.urandom(749_994)).decode()  # incompressible, like arrays
print(time.time_ns(), flush=True)
for i in range(int(sys.argv[1])):
    pub.publish(String(data='%08d' % i + payload))
time.sleep(3.0)
'''
#: The recorder process with rosbags' writer in place of ours (the same node otherwise).
ROSBAGS_RECORDER = '''
import sys
from bench_bag import RosbagsBagWriter
import ros_common.recorder as recorder
recorder.BagWriter = RosbagsBagWriter
sys.exit(recorder.main())
'''


class RosbagsBagWriter:
    """The recorder's writer interface over ``rosbags.rosbag2.Writer`` (storage plugin mcap,
    zstd chunk compression, rosbag2 version 9): a bag directory ``path`` holding
    ``path/<name>.mcap`` and ``metadata.yaml``. rosbags' writer has no chunk size, no flush
    and no CRCs: chunks of 1 MiB stay in memory until full."""

    def __init__(self, path: str | os.PathLike[str], chunk_size: int = 0, **_: object):
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.path = Path(path)
        self.failed: str | None = None
        self.written: dict[str, int] = {}
        self._store = get_typestore(Stores.ROS2_JAZZY)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict = {}

    @property
    def file(self) -> Path:
        return self.path / f'{self.path.name}.mcap'

    def add_topic(self, topic: str, type_name: str, qos) -> int:
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        from ros_common.bag import check_type_name

        check_type_name(type_name)
        infinite = QosTime(2147483647, 4294967295)
        profile = Qos(QosHistory[qos.history.upper()], qos.depth,
                      QosReliability[qos.reliability.upper()],
                      QosDurability[qos.durability.upper()], infinite, infinite,
                      QosLiveliness.AUTOMATIC, infinite, False)
        connection = self._writer.add_connection(topic, type_name, typestore=self._store,
                                                 offered_qos_profiles=[profile])
        self._connections[topic] = connection
        self.written.setdefault(topic, 0)
        return connection.id

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.written[topic] += 1

    def flush(self) -> None:
        """Nothing: rosbags' writer cannot end a chunk early."""

    def close(self) -> None:
        if self._writer.storage is not None:
            self._writer.close()


def writer_alone(kind: str, folder: Path, data: bytes, n: int) -> tuple[float, float]:
    """MB/s of one writer writing ``n`` copies of ``data`` and closing the file, by the clock
    and by this process's CPU time (which other work on the machine does not inflate); opening
    the file and registering the topic are not timed (rosbags builds its type store then)."""
    from ros_common.bag import BagWriter, TopicQos

    writer = (BagWriter(folder / 'alone.mcap') if kind == 'ours'
              else RosbagsBagWriter(folder / 'alone_rosbags'))
    writer.add_topic('/bench/blob', 'std_msgs/msg/String', TopicQos())
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(n):
        writer.write('/bench/blob', data, i + 1)
    writer.close()
    size = n * len(data) / MB
    return size / (time.perf_counter() - start), size / (time.process_time() - cpu)


def record(kind: str, folder: Path, env: dict, n: int) -> tuple[Path, int, float, float]:
    """Run the recorder (with our writer or rosbags') on ``n`` published messages of 1 MB:
    the MCAP file, the messages written, the throughput [MB/s] and the recorder process's
    CPU time [s] (start-up included)."""
    from ros_common.bag import bag_info, read_bag

    folder.mkdir()
    params = ['--ros-args', '-p', 'topics:=[/bench/blob]']
    if kind == 'ours':
        out = folder / 'blob.mcap'
        command = [sys.executable, '-m', 'ros_common.recorder', *params, '-p', f'output:={out}']
    else:
        out = folder / 'blob_rosbags' / 'blob_rosbags.mcap'
        command = [sys.executable, '-c', ROSBAGS_RECORDER, *params, '-p',
                   f'output:={out.parent}']
    run_env = {**env, 'PYTHONPATH': os.pathsep.join(
        [str(Path(__file__).resolve().parent), env.get('PYTHONPATH', '')])}
    recorder = subprocess.Popen(command, env=run_env, stderr=subprocess.PIPE, text=True)
    pub = subprocess.run([sys.executable, '-c', PUBLISHER, str(n)], env=env,
                         capture_output=True, text=True, check=True, timeout=120)
    first_publish_ns = int(pub.stdout.split()[0])
    recorder.send_signal(signal.SIGINT)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)  # the publisher is reaped already
    _, err = recorder.communicate(timeout=60)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    if recorder.returncode != 0 or not out.is_file():
        raise SystemExit(f'recorder ({kind}) failed ({recorder.returncode}): {err[-2000:]}')
    written = bag_info(out).messages.get('/bench/blob', 0)
    last_ns = max(m.log_time_ns for m in read_bag(out))
    return out, written, n * MB / ((last_ns - first_publish_ns) / 1e9) / MB, cpu_s


def replay_throughput(bag: Path, env: dict, written: int) -> tuple[int, float]:
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from ros_common.ros import REQUEST_QOS

    rclpy.init()
    node = Node('bench_listener')
    arrivals: list[tuple[float, int]] = []
    node.create_subscription(String, '/bench/blob',
                             lambda m: arrivals.append((time.perf_counter(), len(m.data))),
                             REQUEST_QOS)
    player = subprocess.Popen([sys.executable, '-m', 'ros_common.replay', str(bag), '--fast',
                               '--wait-s', '10', '--linger-s', '3'], env=env,
                              stdout=subprocess.DEVNULL)
    deadline = time.time() + 120
    while len(arrivals) < written and time.time() < deadline and player.poll() is None:
        rclpy.spin_once(node, timeout_sec=0.05)
    while len(arrivals) < written and time.time() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if player.poll() is not None and not rclpy.ok():
            break
    player.wait(60)
    node.destroy_node()
    rclpy.try_shutdown()
    span = arrivals[-1][0] - arrivals[0][0] if len(arrivals) > 1 else float('nan')
    return len(arrivals), sum(size for _, size in arrivals) / span / MB


def main(n: int = 100, rounds: int = 2) -> None:
    from ros_common.ros import local_ros_env

    env = local_ros_env(int(os.environ.get('BENCH_ROS_DOMAIN', '87')))
    os.environ.update(env)
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    kinds = {'ours': 'ros_common.bag.BagWriter', 'rosbags': 'rosbags.rosbag2.Writer (mcap)'}
    print(f'load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)')
    with tempfile.TemporaryDirectory() as tmp:
        data = serialize_message(String(data=base64.b64encode(os.urandom(750_000)).decode()))
        alone = {kind: writer_alone(kind, Path(tmp), data, n) for kind in kinds}
        runs: dict[str, list[tuple[int, float, float]]] = {kind: [] for kind in kinds}
        bag = None
        for r in range(rounds):
            for kind in (list(kinds) if r % 2 == 0 else list(kinds)[::-1]):  # ABBA order
                out, written, mbps, cpu_s = record(kind, Path(tmp) / f'{kind}{r}', env, n)
                runs[kind].append((written, mbps, cpu_s))
                bag = out if kind == 'ours' else bag
                print(f'  round {r + 1}: recorder with {kind:7s} writer: {written}/{n} written, '
                      f'{mbps:.0f} MB/s, recorder CPU {cpu_s:.2f} s', flush=True)
        best = {kind: max(runs[kind], key=lambda x: x[1]) for kind in kinds}
        for kind, label in kinds.items():
            written, mbps, _ = best[kind]
            cpu = min(c for _, _, c in runs[kind])
            print(f'record, {label}: {written}/{n} messages of 1 MB written, {mbps:.0f} MB/s '
                  f'(best of {rounds}) [target >= {TARGET_MBPS} MB/s], recorder CPU {cpu:.2f} '
                  f's; writer alone {alone[kind][0]:.0f} MB/s ({alone[kind][1]:.0f} MB/s of CPU)')
        print(f'ratio rosbags / ours: recorder x{best["rosbags"][1] / best["ours"][1]:.2f}; '
              f'writers alone x{alone["rosbags"][0] / alone["ours"][0]:.2f} '
              f'(CPU x{alone["rosbags"][1] / alone["ours"][1]:.2f})')
        print(f'load average after: {os.getloadavg()[0]:.2f}')
        assert bag is not None
        received, replayed = replay_throughput(bag, env, best['ours'][0])
        print(f'replay: {received}/{best["ours"][0]} messages received, {replayed:.0f} MB/s  '
              f'[target >= 20 MB/s]')


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main(*(int(a) for a in sys.argv[1:3]))
