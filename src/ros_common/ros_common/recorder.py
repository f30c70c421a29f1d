"""recorder: records the pipeline's topics into a rosbag2-compatible MCAP file.

Raw subscriptions (the CDR bytes go to the file untouched) with a history of ``depth``
messages; the pipeline's own topics (:data:`ros_common.recording.PIPELINE_TOPICS`) are
subscribed at once, any other when a publisher of it is discovered, with that publisher's
QoS. Types outside the pipeline's packages are refused unimported, once. What "ready" means
(the ``recorder: ready:`` line), the loss bound of the chunks and the report at exit:
:mod:`ros_common.recording` and docs/ground-station.md ("Recording and replay"). A file
that cannot be written ends the recorder with a one-line error, an ERROR on /diagnostics
and exit status 1.
"""

from __future__ import annotations

import functools
import sys
import time
from datetime import UTC, datetime
from typing import Any, NoReturn

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
    qos_policy_name_from_kind,
)
from rclpy.subscription import Subscription

from ros_common.bag import BagError, BagWriter, TopicQos, TypeRefused
from ros_common.bag.tally import Tally
from ros_common.params import declare_all
from ros_common.recording import PARAMETERS, PIPELINE_TOPICS, message_class
from ros_common.ros import Diagnostics, run_nodes

#: How long a failing recorder waits for a /diagnostics subscriber to match before it exits,
#: so that a monitor sees the error [s].
FAIL_NOTICE_S = 2.0
#: ... and how often it then repeats the error, 0.2 s apart.
FAIL_REPEATS = 5


class Recorder(Node):
    NODE_NAME = 'recorder'
    PARAMETERS = PARAMETERS

    def __init__(self, **kwargs: Any):
        super().__init__(self.NODE_NAME, **kwargs)
        declare_all(self, self.PARAMETERS)
        self.diagnostics = Diagnostics(self)
        self.failed: str | None = None
        self._close_failed = False
        self.tally = Tally()
        self._recorded: dict[str, Subscription | None] = {}  # None: not recorded
        self._started = time.monotonic()
        #: The publishers matched per topic when last looked at, and since when.
        self._matched: tuple[int, ...] = ()
        self._matched_since = self._started
        self.ready = False
        path = self.get_parameter('output').value or datetime.now(UTC).strftime(
            'recording_%Y%m%dT%H%M%SZ.mcap')
        try:
            self.writer: BagWriter | None = BagWriter(
                path, chunk_size=self.get_parameter('chunk_size_bytes').value)
        except BagError as exc:
            self.writer = None
            self._fail(str(exc))
        for topic in self.get_parameter('topics').value:
            if topic in PIPELINE_TOPICS:
                self._subscribe(topic, *PIPELINE_TOPICS[topic])
        self.diagnostics.report(Diagnostics.OK, f'starting: recording to {path}')
        self._discover()
        self.create_timer(0.05, self._discover)
        self.create_timer(self.get_parameter('flush_period_s').value, self._flush)

    @property
    def received(self) -> dict[str, int]:
        return {t: n.received for t, n in self.tally.topics.items()}

    def _discover(self):
        for topic in self.get_parameter('topics').value:
            if topic in self._recorded:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            latched = any(p.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
                          for p in publishers)
            reliable = all(p.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE
                           for p in publishers)
            self._subscribe(topic, publishers[0].topic_type, TopicQos(
                reliability='reliable' if reliable else 'best_effort',
                durability='transient_local' if latched else 'volatile',
                depth=max(1, publishers[0].qos_profile.depth)))
        if not self.ready:
            self._check_ready()

    def _subscribe(self, topic: str, type_name: str, qos: TopicQos) -> None:
        profile = QoSProfile(
            depth=self.get_parameter('depth').value, history=QoSHistoryPolicy.KEEP_LAST,
            reliability=(QoSReliabilityPolicy.RELIABLE if qos.reliability == 'reliable'
                         else QoSReliabilityPolicy.BEST_EFFORT),
            durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL
                        if qos.durability == 'transient_local' else QoSDurabilityPolicy.VOLATILE))
        try:
            cls = message_class(type_name)  # refuses other packages before any import
            self._bag().add_topic(topic, type_name, qos)
        except (ImportError, TypeRefused) as exc:
            self.diagnostics.report(Diagnostics.ERROR, f'not recording {topic}: {exc}')
            self._recorded[topic] = None  # said once
            return
        except BagError as exc:
            self._fail(str(exc))
        self.tally.add(topic)
        events = SubscriptionEventCallbacks(incompatible_qos=lambda info: self.diagnostics.report(
            Diagnostics.ERROR, f'not recording a publisher of {topic}: its QoS does not match '
            f"the recorder's ({qos.reliability}, {qos.durability}; policy "
            f'{qos_policy_name_from_kind(info.last_policy_kind)})'))  # type: ignore[attr-defined]
        self._recorded[topic] = self.create_subscription(
            cls, topic, functools.partial(self._on_message, topic), profile, raw=True,
            event_callbacks=events)
        self.get_logger().info(f'recording {topic} ({type_name}, {qos.durability})')

    def unmatched(self) -> dict[str, tuple[int, int]]:
        """Topics whose subscription has matched fewer publishers than the graph shows:
        (matched, on the graph)."""
        out = {}
        for topic, sub in self._recorded.items():
            if sub is not None:
                matched, graph = sub.get_publisher_count(), self.count_publishers(topic)
                self.tally.topics[topic].saw_publishers(matched)
                if matched < graph:
                    out[topic] = (matched, graph)
        return out

    def _check_ready(self) -> None:
        waited = time.monotonic() - self._started
        if waited < self.get_parameter('discovery_s').value:
            return
        unmatched = self.unmatched()
        if unmatched and waited < self.get_parameter('ready_timeout_s').value:
            return
        now, matched_now = time.monotonic(), tuple(
            sub.get_publisher_count() for sub in self._recorded.values() if sub is not None)
        if matched_now != self._matched:
            self._matched, self._matched_since = matched_now, now
        if (now - self._matched_since < self.get_parameter('match_settle_s').value
                and waited < self.get_parameter('ready_timeout_s').value):
            return
        self.ready = True
        topics = [t for t, sub in self._recorded.items() if sub is not None]
        matched = {t: self._recorded[t].get_publisher_count() for t in topics}  # type: ignore[union-attr]
        line = (f'ready: recording {len(topics)} topics to {self._bag().path}; matched '
                'publishers: ' + ', '.join(f'{t} {n}' for t, n in matched.items()))
        if unmatched:
            line += '; not matched: ' + ', '.join(
                f'{t} ({m} of {g} publishers)' for t, (m, g) in unmatched.items())
        self.diagnostics.report(Diagnostics.WARN if unmatched else Diagnostics.OK, line,
                                **{f'publishers {t}': n for t, n in matched.items()})
        sys.stderr.write(f'recorder: {line}\n')
        sys.stderr.flush()

    def _on_message(self, topic: str, data: bytes, info: dict):
        sub = self._recorded[topic]
        self.tally.topics[topic].on_message(info.get('publication_sequence_number'),
                                            sub.get_publisher_count() if sub else 0)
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
        written = self.writer.written
        not_written, lost = self.tally.not_written(written), self.tally.lost()
        if not_written:
            self.diagnostics.report(Diagnostics.ERROR, f'received, not written: {not_written}')
        if lost:
            self.diagnostics.report(Diagnostics.ERROR, f'lost while recording: {lost}')
        sys.stderr.write(f'recorder: wrote {self.writer.path}: {self.tally.report(written)}\n')
        return not (not_written or lost)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()
        if self._close_failed:
            sys.exit(1)  # the error line is written; exit status 1


def main(args: list[str] | None = None) -> int:
    return run_nodes([Recorder], args)


if __name__ == '__main__':
    sys.exit(main())
