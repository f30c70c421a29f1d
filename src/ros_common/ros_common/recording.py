"""What the recorder records, when it is ready, and its parameters (no rclpy here).

The recorder (:mod:`ros_common.recorder`) subscribes with ``raw=True`` (the CDR bytes go to
the file untouched) and a history of ``depth`` messages so that a burst loses nothing. The
pipeline's own topics (``PIPELINE_TOPICS``: their types and the QoS their publishers offer
are the pipeline's contract) are subscribed at once, before any publisher is seen; any
other topic of the list when a publisher of it is discovered, with that publisher's QoS (a
latched topic is recorded latched, and its QoS stored for replay). A topic whose type is
outside the message packages the pipeline uses (``ros_common.bag.ALLOWED_PACKAGES``) is
refused, never imported, and reported once; so is a publisher whose QoS the recorder's
subscription cannot match.

**Ready.** The recorder says ``recorder: ready: ...`` (stderr, flushed) and ``ready: recording to
PATH`` on /diagnostics once every topic of the list that it can subscribe is subscribed, at
least ``discovery_s`` has passed since it started (the publishers that were already there
are discovered by then), its subscriptions have matched every publisher the graph shows
on their topics (or after ``ready_timeout_s``, with a WARN naming the ones not matched), and
``match_settle_s`` has passed since the last of those matches: a match has two sides, and a
volatile publisher delivers only to the readers it has matched itself, which the recorder
cannot see; the two sides learn of each other from the same discovery exchange, so the
publisher's side follows within that margin (without it, a suite run on a loaded 2-core
machine once lost a request sent the instant the recorder was ready).
From then on it records every message of those publishers. A publisher that appears later
is recorded from the moment it has matched the recorder: what it publishes before is not
delivered to the recorder (volatile topics keep nothing for a late reader), so a program
that must have its message recorded waits until its publisher's matched subscriptions
include the recorder's, as ``PlanClient`` does.

Chunks of at most ``chunk_size_bytes`` go to the operating system as they fill, and at
least every ``flush_period_s``, so a killed recorder loses at most that much. On exit it
reports, per topic, what it wrote and whether that is everything its subscriptions
received, and, from the publishers' sequence numbers (:mod:`ros_common.bag.tally`), what it
missed where that can be known; a message received and not written, or a gap in a
publisher's numbers, is an error on /diagnostics and in the log. A file that cannot be
written (no such directory, no permission, a full disk) ends the recorder with a one-line
error, an ERROR on /diagnostics and exit status 1.
"""

from __future__ import annotations

import importlib

from ros_common.bag import DEFAULT_CHUNK_BYTES, TopicQos, TypeRefused, check_type_name
from ros_common.params import Param

__all__ = ['PARAMETERS', 'PIPELINE_TOPICS', 'message_class']

_STRING, _PATH = 'std_msgs/msg/String', 'nav_msgs/msg/Path'
_LATCHED = TopicQos(durability='transient_local', depth=1)
#: The pipeline's topics, their types and the QoS their publishers offer (ros_common.ros).
PIPELINE_TOPICS: dict[str, tuple[str, TopicQos]] = {
    '/wind/ensemble': (_STRING, _LATCHED), '/wind/intervals': (_STRING, _LATCHED),
    '/plan/request': (_STRING, TopicQos(depth=1000)),
    '/plan/ack': (_STRING, TopicQos(depth=1000)),
    '/plan/result': (_STRING, TopicQos(durability='transient_local', depth=100)),
    '/plan/path/lower': (_PATH, _LATCHED), '/plan/path/upper': (_PATH, _LATCHED),
    '/plan/path/mean': (_PATH, _LATCHED),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', TopicQos(depth=10))}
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
    Param('discovery_s', 'double', 2.0, 'Ready no earlier than this long after the start [s], '
          'so that the publishers already running are discovered and matched first.',
          range=(0.0, 60.0)),
    Param('match_settle_s', 'double', 1.0, 'Ready no earlier than this long after the last '
          "publisher matched [s]: the publisher's side of a match, which the recorder cannot "
          'see, completes about when its own does, not before.', range=(0.0, 60.0)),
    Param('ready_timeout_s', 'double', 10.0, 'Ready after this long [s] even if a publisher '
          'on the graph is not matched (a WARN names it).', range=(0.0, 3600.0)),
)
