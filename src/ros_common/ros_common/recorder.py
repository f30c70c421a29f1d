"""recorder: records the pipeline's topics into a rosbag2-compatible MCAP file.

Subscribes with ``raw=True`` (the CDR bytes go to the file untouched), with each topic's
publisher QoS (a latched topic is recorded latched, and its QoS stored for replay) and a
history of ``depth`` messages so that a burst loses nothing. Topics that appear later are
picked up as they are discovered; a topic whose type is outside the message packages the
pipeline uses (``ros_common.bag.ALLOWED_PACKAGES``) is refused, never imported, and reported
once. Chunks of at most ``chunk_size_bytes`` go to the operating system as they fill, and at
least every ``flush_period_s``, so a killed recorder loses at most that much. On exit it
reports, per topic, what it received and what it wrote; any gap is an error on /diagnostics
and in the log. A file that cannot be written (no such directory, no permission, a full disk)
ends the recorder with a one-line error, an ERROR on /diagnostics and exit status 1.
"""

from __future__ import annotations

import functools
import importlib
import sys
import time
from datetime import UTC, datetime
from typing import Any, NoReturn

from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.subscription import Subscription

from ros_common.bag import (
    DEFAULT_CHUNK_BYTES,
    BagError,
    BagWriter,
    TopicQos,
    TypeRefused,
    check_type_name,
)
from ros_common.params import Param, declare_all
from ros_common.ros import Diagnostics, run_nodes

PIPELINE_TOPICS = ['/wind/ensemble', '/wind/intervals', '/plan/request', '/plan/result',
                   '/plan/path/lower', '/plan/path/upper', '/plan/path/mean', '/diagnostics']
#: How long a failing recorder waits for a /diagnostics subscriber to match before it exits,
#: so that a monitor sees the error [s].
FAIL_NOTICE_S = 2.0
#: ... and how often it then repeats the error, 0.2 s apart.
FAIL_REPEATS = 5


def message_class(type_name: str) -> type:
    """The Python class of ``pkg/msg/Type``, for the packages the pipeline uses only.

    Raises
    ------
    TypeRefused
        for any other package or a malformed name: nothing is imported then.
    ImportError
        if an allowed package is not installed.
    """
    pkg, name = check_type_name(type_name)
    cls = getattr(importlib.import_module(f'{pkg}.msg'), name, None)
    if not (isinstance(cls, type) and hasattr(cls, 'get_fields_and_field_types')):
        raise TypeRefused(f'type {type_name!r} refused: {pkg} has no message {name}')
    return cls


PARAMETERS = (
    Param('topics', 'string[]', tuple(PIPELINE_TOPICS), 'Topics to record.'),
    Param('output', 'string', '', 'MCAP file to write; empty: recording_<UTC time>.mcap in '
          'the working directory.'),
    Param('depth', 'integer', 1000, 'Subscription history per topic (messages).',
          range=(1, 1_000_000)),
    Param('chunk_size_bytes', 'integer', DEFAULT_CHUNK_BYTES, 'MCAP chunk size [bytes]: a '
          'killed recorder loses at most one chunk.', range=(1024, 1 << 30)),
    Param('flush_period_s', 'double', 1.0, 'A chunk that is not full goes to the file after '
          'this long [s]: a killed recorder loses at most this much.', range=(0.01, 3600.0)),
)


class Recorder(Node):
    NODE_NAME = 'recorder'
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs: Any):
        super().__init__(self.NODE_NAME, **kwargs)
        declare_all(self, self.PARAMETERS)
        self.diagnostics = Diagnostics(self)
        self.failed: str | None = None
        self._close_failed = False
        self.received: dict[str, int] = {}
        self._recorded: dict[str, Subscription | None] = {}  # None: not recorded
        path = self.get_parameter('output').value or datetime.now(UTC).strftime(
            'recording_%Y%m%dT%H%M%SZ.mcap')
        try:
            self.writer: BagWriter | None = BagWriter(
                path, chunk_size=self.get_parameter('chunk_size_bytes').value)
        except BagError as exc:
            self.writer = None
            self._fail(str(exc))
        self._discover()
        self.create_timer(0.2, self._discover)
        self.create_timer(self.get_parameter('flush_period_s').value, self._flush)
        self.diagnostics.report(Diagnostics.OK, f'recording to {path}')

    def _discover(self):
        for topic in self.get_parameter('topics').value:
            if topic in self._recorded:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            type_name = publishers[0].topic_type
            offered = publishers[0].qos_profile
            latched = any(p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
                          for p in publishers)
            reliable = all(p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
                           for p in publishers)
            qos = TopicQos(reliability='reliable' if reliable else 'best_effort',
                           durability='transient_local' if latched else 'volatile',
                           depth=max(1, offered.depth))
            profile = QoSProfile(
                depth=self.get_parameter('depth').value, history=QoSHistoryPolicy.KEEP_LAST,
                reliability=(QoSReliabilityPolicy.RELIABLE if reliable
                             else QoSReliabilityPolicy.BEST_EFFORT),
                durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
                            else QoSDurabilityPolicy.VOLATILE))
            try:
                cls = message_class(type_name)  # refuses other packages before any import
            except (ImportError, BagError) as exc:
                self.diagnostics.report(Diagnostics.ERROR, f'not recording {topic}: {exc}')
                self._recorded[topic] = None  # said once
                continue
            try:
                self._bag().add_topic(topic, type_name, qos)
            except TypeRefused as exc:
                self.diagnostics.report(Diagnostics.ERROR, f'not recording {topic}: {exc}')
                self._recorded[topic] = None
                continue
            except BagError as exc:
                self._fail(str(exc))
            self.received[topic] = 0
            self._recorded[topic] = self.create_subscription(
                cls, topic, functools.partial(self._on_message, topic), profile, raw=True)
            self.get_logger().info(f'recording {topic} ({type_name}, {qos.durability})')

    def _on_message(self, topic: str, data: bytes):
        self.received[topic] += 1
        if self.failed:  # reported once; the process is ending
            return
        try:
            self._bag().write(topic, data, time.time_ns())
        except BagError as exc:
            self._fail(str(exc))

    def _flush(self):
        if self.failed:  # reported once; the process is ending
            return
        try:
            self._bag().flush()
        except BagError as exc:
            self._fail(str(exc))

    def _bag(self) -> BagWriter:
        assert self.writer is not None  # a recorder without a file has failed (_fail)
        return self.writer

    def _fail(self, reason: str) -> NoReturn:
        """Stop recording: an ERROR on /diagnostics (seen by a monitor that matches within
        FAIL_NOTICE_S), then end the process with a one-line error (exit status 1)."""
        self.failed = reason
        written = sum(self.writer.written.values()) if self.writer else 0
        message = (f'recording failed: {reason}' + (
            f' ({written} messages written before; `python -m ros_common.bag recover` '
            'saves what the file holds)' if written else ''))
        self.diagnostics.report(Diagnostics.ERROR, message)
        deadline = time.monotonic() + FAIL_NOTICE_S
        while self.count_subscribers('/diagnostics') == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        for _ in range(FAIL_REPEATS):  # /diagnostics keeps nothing for a reader that matches
            time.sleep(0.2)            # late: say it again while the match completes
            self.diagnostics.republish()
        raise SystemExit(f'recorder: error: {message}')

    def close(self) -> bool:
        """Finish the file; report received and written per topic; True if nothing is lost."""
        if self.writer is None:
            return False
        if self.failed:
            self.writer.close()  # what failed was reported; nothing claims success
            return False
        try:
            self.writer.close()
        except BagError as exc:
            self.failed, self._close_failed = str(exc), True
            self.diagnostics.report(Diagnostics.ERROR, f'recording failed: {exc}')
            sys.stderr.write(f'recorder: error: recording failed: {exc}\n')
            return False
        gaps = {t: n - self.writer.written.get(t, 0) for t, n in self.received.items()
                if n != self.writer.written.get(t, 0)}
        summary = ', '.join(f'{t} {n}' for t, n in sorted(self.writer.written.items()))
        if gaps:
            self.diagnostics.report(Diagnostics.ERROR, f'lost messages: {gaps}')
        sys.stderr.write(f'recorder: wrote {self.writer.path}: {summary or "nothing"}; '
                         f'received = written on every topic: {not gaps}\n')
        return not gaps

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()
        if self._close_failed:
            sys.exit(1)  # the error line is written; exit status 1


def main(args: list[str] | None = None) -> int:
    return run_nodes([Recorder], args)


if __name__ == '__main__':
    sys.exit(main())
