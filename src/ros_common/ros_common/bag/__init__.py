"""rosbag2-compatible MCAP files: write, read, check, inspect and recover (no rclpy here).

Files follow what rosbag2's MCAP storage writes: profile ``ros2``, one schema per message type
with encoding ``ros2msg`` (the .msg text followed by every type it uses, each after a line of
80 ``=`` and ``MSG: pkg/Type``), channels with ``message_encoding`` ``cdr`` and the publisher's
QoS in the ``offered_qos_profiles`` metadata, chunked and compressed. The CDR bytes are what
``rclpy.serialization.serialize_message`` gives, so a recorder writes what it receives and a
replayer publishes what it reads, untouched.

Reading checks every chunk against its CRC (of the uncompressed records) and the data section
against its CRC where the writer stored one, record by record, so that one damaged chunk costs
only its own messages: :func:`scan_bag` returns the intact messages and one :class:`Damage`
per damaged part (which chunk, its byte offset, how many messages were lost). The writer also
repeats every channel's definition outside the chunks (a Metadata record named
``ros_common.channel``), so messages stay readable when the chunk that defined their channel is
the damaged one.

Command line: ``python -m ros_common.bag info BAG``, ``check BAG`` and ``recover BAG OUT``.

One module per idea: :mod:`~ros_common.bag.definitions` (allowed types, ``ros2msg``
definitions), :mod:`~ros_common.bag.qos` (``offered_qos_profiles``),
:mod:`~ros_common.bag.writer`, :mod:`~ros_common.bag.chunks` (the MCAP layout, one chunk's
decoding), :mod:`~ros_common.bag.scan` (reading with damage reports),
:mod:`~ros_common.bag.info`, :mod:`~ros_common.bag.recovery` and :mod:`~ros_common.bag.cli`.
Every public name is importable from ``ros_common.bag`` itself.
"""

from ros_common.bag.chunks import MAX_CHUNK_BYTES
from ros_common.bag.cli import main
from ros_common.bag.definitions import (
    ALLOWED_PACKAGES,
    MAX_DEFINITION_DEPTH,
    check_type_name,
    message_definition,
)
from ros_common.bag.errors import BagError, TypeRefused
from ros_common.bag.info import BagInfo, bag_info
from ros_common.bag.qos import MAX_QOS_BYTES, TopicQos
from ros_common.bag.recovery import recover, write_recovered
from ros_common.bag.scan import BagMessage, BagScan, Damage, read_bag, scan_bag
from ros_common.bag.writer import DEFAULT_CHUNK_BYTES, BagWriter

__all__ = ['ALLOWED_PACKAGES', 'DEFAULT_CHUNK_BYTES', 'MAX_CHUNK_BYTES', 'MAX_DEFINITION_DEPTH',
           'MAX_QOS_BYTES', 'BagError', 'BagInfo', 'BagMessage', 'BagScan', 'BagWriter',
           'Damage', 'TopicQos', 'TypeRefused', 'bag_info', 'check_type_name', 'main',
           'message_definition', 'read_bag', 'recover', 'scan_bag', 'write_recovered']
