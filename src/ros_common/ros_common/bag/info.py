"""Topics, types, counts and span of a bag, from its summary (:func:`bag_info`)."""

from __future__ import annotations

import mmap
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

from ros_common.bag.chunks import _MAGIC, _PARSE_ERRORS, _stream
from ros_common.bag.errors import BagError
from ros_common.bag.scan import _map, _Scanner


@dataclass
class BagInfo:
    path: Path
    profile: str = ''
    messages: dict[str, int] = field(default_factory=dict)
    types: dict[str, str] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    bytes: int = 0


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """Topics, types, counts and span of a bag, from its summary (chunks are not read)."""
    path = Path(path)
    buf = _map(path)
    try:
        scanner = _Scanner(path, buf)
        if len(buf) < 8 or buf[:8] != _MAGIC:
            raise BagError(f'{path}: not an MCAP file (no MCAP magic at its start)')
        scanner.read_summary()
        try:
            _, length = struct.unpack_from('<BQ', buf, 8)
            profile = _stream(buf[17:17 + length]).read_prefixed_string()
        except _PARSE_ERRORS:
            profile = ''
        info = BagInfo(path, profile, bytes=len(buf))
    finally:
        if isinstance(buf, mmap.mmap):
            buf.close()
    stats = scanner.statistics
    if stats is None:
        raise BagError(f'{path}: no intact summary (a killed recording?); check it with '
                       '`python -m ros_common.bag check`, or recover it')
    for cid, channel in scanner.summary_channels.items():
        info.messages[channel.topic] = stats.channel_message_counts.get(cid, 0)
        schema = scanner.summary_schemas.get(channel.schema_id)
        info.types[channel.topic] = schema.name if schema else ''
    info.start_ns, info.end_ns = stats.message_start_time, stats.message_end_time
    return info
