"""In-process ROS test harness: one context and executor per test, as ROS-NOTES describes."""

from __future__ import annotations

import fcntl
import itertools
import json
import os
import re
import tempfile
import threading
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import String

# -- ROS domains: each test takes one nobody else on the machine uses ----------------------

#: Domains tests take (Fast DDS accepts 0 .. 232); below 100 are the demo's, the benchmarks'
#: and the shells' own.
DOMAINS = range(100, 233)
_LOCKS = Path(tempfile.gettempdir()) / f'ros-test-domains-{os.getuid()}'
_next = itertools.count(os.getpid())


def _udp_ports_in_use() -> set[int]:
    ports = set()
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        ports.update(int(line.split()[1].rsplit(':', 1)[1], 16) for line in lines)
    return ports


def domain_in_use(domain_id: int, ports: set[int] | None = None) -> bool:
    """Whether any participant on this machine has bound a port of the domain (RTPS: ports
    7400 + 250 * domain .. + 249)."""
    base = 7400 + 250 * domain_id
    ports = _udp_ports_in_use() if ports is None else ports
    return any(base <= p < base + 250 for p in ports)


class Domain:
    """A ROS domain held by this process (an flock on a file of its own, so concurrent test
    runs, xdist workers included, never take the same one) that no participant on the
    machine was using when it was taken. ``release()`` (or the end of the process) frees it."""

    def __init__(self) -> None:
        self.id, self._fd = -1, None
        _LOCKS.mkdir(mode=0o700, exist_ok=True)
        ports = _udp_ports_in_use()
        for _ in DOMAINS:
            domain_id = DOMAINS[next(_next) % len(DOMAINS)]
            if domain_in_use(domain_id, ports):
                continue
            fd = os.open(_LOCKS / f'{domain_id}.lock', os.O_RDWR | os.O_CREAT, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            if domain_in_use(domain_id):  # taken between the look and the lock
                os.close(fd)
                continue
            self.id, self._fd = domain_id, fd
            return
        raise RuntimeError(f'every ROS domain of {DOMAINS} is in use on this machine')

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# -- Fast DDS shared memory: the files a process owns ----------------------------------------

SHM = Path('/dev/shm')


def fastdds_files_owned_by(pids) -> dict[str, int]:
    """The Fast DDS files in /dev/shm that processes ``pids`` own now, with their inodes.
    Fast DDS names a segment ``fastrtps_<hex>`` and a port ``fastrtps_port<N>`` (numbers not
    tied to the domain: the 7000s go to the first free one), each with a ``<name>_el`` lock
    file its owner holds an flock on, and ``sem.<name>_mutex`` for a port: /proc/locks names
    the holder of each lock."""
    pids = {str(p) for p in pids}
    held = set()
    try:
        lines = Path('/proc/locks').read_text().splitlines()
    except OSError:
        return {}
    for line in lines:
        fields = line.split()
        if len(fields) > 1 and fields[1] == '->':  # a waiter: not a holder
            continue
        if len(fields) >= 6 and fields[4] in pids:
            held.add(int(fields[5].rsplit(':', 1)[1]))
    owned = {}
    for path in SHM.glob('fastrtps_*_el'):
        try:
            if path.stat().st_ino not in held:
                continue
            base = path.name[:-len('_el')]
            for name in (base, path.name, f'sem.{base}_mutex'):
                owned[name] = (SHM / name).stat().st_ino
        except OSError:  # removed meanwhile
            continue
    return owned


def process_group_pids(pgid: int) -> list[int]:
    """The processes of process group ``pgid`` now."""
    pids = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid:  # after the name: state, ppid, pgrp
            pids.append(int(stat.parent.name))
    return pids


def _inodes() -> dict[str, int]:
    """The Fast DDS files in /dev/shm now, with their inodes."""
    inodes = {}
    for path in [*SHM.glob('fastrtps_*'), *SHM.glob('sem.fastrtps_*')]:
        try:
            inodes[path.name] = path.stat().st_ino
        except OSError:
            continue
    return inodes


def _port_of(name: str) -> str | None:
    """'fastrtps_port7001' for that port's file and its mutex; None for any other file."""
    match = re.fullmatch(r'(?:sem\.)?(fastrtps_port\d+)(?:_mutex)?', name)
    return match.group(1) if match else None


def _same_file(name: str, inode: int) -> bool:
    try:
        return (SHM / name).stat().st_ino == inode
    except OSError:
        return False


def remove_fastdds_files(owned: dict[str, int]) -> None:
    """Remove these Fast DDS files (name: inode, the leftovers of processes killed with
    SIGKILL) where they are still the same files, and only those: ``fastdds shm clean``
    would remove every unlocked file on the machine."""
    for name, inode in owned.items():
        if _same_file(name, inode):
            (SHM / name).unlink(missing_ok=True)


class ShmWatch:
    """Collects, every ``period_s`` while it runs, the Fast DDS files that the processes
    ``pids()`` returns own (see :func:`fastdds_files_owned_by`) and made: files that were
    there before the watch began (the same inode) are not theirs, even where they took
    them over (a stale port of a killed process, which the last user does not remove).
    ``left()``: those files still in /dev/shm, the same files. A name alone says little:
    another process takes a freed port number, and a peer that sends to a port whose owner
    has gone creates it again (Fast DDS senders open ports with open-or-create)."""

    def __init__(self, pids, period_s: float = 0.05) -> None:
        self.seen: dict[str, int] = {}
        #: The process that owned each file of ``seen``.
        self.owner: dict[str, int] = {}
        self.before = _inodes()
        self._pids, self._period_s = pids, period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.sample()
            self._stop.wait(self._period_s)

    def sample(self) -> None:
        for pid in self._pids():
            for name, inode in fastdds_files_owned_by([pid]).items():
                if self.before.get(name) != inode and name not in self.seen:
                    self.seen[name], self.owner[name] = inode, pid

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def left(self) -> dict[str, int]:
        return {name: inode for name, inode in self.seen.items() if _same_file(name, inode)}

    def left_by_owners(self) -> dict[str, int]:
        """What :meth:`left` holds that the owners themselves left: their lock files, their
        segments, and a port with its lock file. A port without its lock file stayed open in
        a peer that wrote to it after its owner had gone (Fast DDS: the last user of a port
        removes it), which the owner's clean exit does not prevent."""
        left = self.left()
        return {name: inode for name, inode in left.items()
                if _port_of(name) is None or f'{_port_of(name)}_el' in left}

    def remove_left(self) -> dict[str, int]:
        """Remove what is left of the watched processes' files (a process killed with
        SIGKILL leaves its own), and only that."""
        left = self.left()
        remove_fastdds_files(left)
        return left


# -- the harness ----------------------------------------------------------------------------

class RosHarness:
    """Nodes, a probe node for publishing and listening, and spin helpers, in a domain of
    the test's own (taken here unless given, freed by ``close()``)."""

    def __init__(self, domain_id: int | None = None):
        self._domain = Domain() if domain_id is None else None
        self.domain_id = self._domain.id if self._domain is not None else domain_id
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
        if self._domain is not None:
            self._domain.release()
