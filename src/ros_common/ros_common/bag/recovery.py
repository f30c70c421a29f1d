"""Saving what is intact of a damaged or cut-off bag into a new, valid one."""

from __future__ import annotations

import os
from pathlib import Path

from ros_common.bag.errors import BagError
from ros_common.bag.scan import BagScan, scan_bag
from ros_common.bag.writer import BagWriter


def write_recovered(scan: BagScan, dst: str | os.PathLike[str]) -> int:
    """Write the intact messages of ``scan`` into a new, valid bag; return their number."""
    dst = Path(dst)
    if dst.exists() and dst.resolve() == scan.path.resolve():
        raise BagError(f'{dst}: the output is the input; write the recovered bag elsewhere')
    writer = BagWriter(dst, library='ros_common.bag recover')
    try:
        ids = {}
        for cid, c in sorted(scan.channels.items()):
            schema = scan.schemas.get(c.schema_id)
            ids[cid] = writer.add_channel(
                c.topic, c.message_encoding, schema.name if schema else '',
                schema.encoding if schema else '', schema.data if schema else b'', c.metadata)
        for m in scan.records:
            writer.write_channel(ids[m.channel_id], m.data, m.log_time, m.publish_time,
                                 m.sequence)
    finally:
        writer.close()
    return len(scan.records)


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> int:
    """Copy every intact message of a damaged or cut-off bag into a valid new file; return
    the number of messages saved. Raises :class:`BagError` when nothing can be saved."""
    scan = scan_bag(src)
    if not scan.records and scan.damage:
        raise BagError(f'{scan.path}: nothing to recover: ' + '; '.join(map(str, scan.damage)))
    return write_recovered(scan, dst)
