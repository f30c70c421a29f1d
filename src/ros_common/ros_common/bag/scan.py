"""Reading a bag record by record, checking CRCs, so that damage stays local (:func:`scan_bag`).

One damaged chunk costs only its own messages: :func:`scan_bag` returns the intact messages
and one :class:`Damage` per damaged part (which chunk, its byte offset, how many messages were
lost); channels defined only in a damaged chunk are taken from the copy the writer repeats
outside the chunks.
"""

from __future__ import annotations

import base64
import json
import mmap
import os
import stat
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.opcode import Opcode
from mcap.records import Channel, ChunkIndex, Message, MessageIndex, Metadata, Schema, Statistics

from ros_common.bag.chunks import (
    _COMPRESSIONS,
    _DEFINITION,
    _FOOTER_BYTES,
    _MAGIC,
    _OPCODES,
    _PARSE_ERRORS,
    MAX_CHUNK_BYTES,
    _Bad,
    _count_messages,
    _crc32,
    _decompress,
    _open_chunk,
    _stream,
    _time,
)
from ros_common.bag.errors import BagError
from ros_common.bag.qos import TopicQos


@dataclass(frozen=True)
class BagMessage:
    topic: str
    type_name: str
    qos: TopicQos | None
    data: bytes
    log_time_ns: int
    message_encoding: str = 'cdr'


@dataclass(frozen=True)
class Damage:
    """One damaged part of a bag: what it is, where it starts and what it cost."""

    what: str               # 'chunk 3 (log time ...)', 'summary', 'end of file', ...
    offset: int             # byte offset in the file where the damaged part starts
    reason: str             # what is wrong with it
    lost: int | None        # messages lost with it; None where the file cannot tell
    at_least: bool = False  # ``lost`` is a lower bound (a chunk cut off by the file's end)

    def __str__(self) -> str:
        n = ('an unknown number of messages' if self.lost is None else
             f"{'at least ' if self.at_least else ''}{self.lost} "
             f"message{'' if self.lost == 1 else 's'}")
        return f'{self.what} at byte {self.offset}: {self.reason}; {n} lost'


@dataclass
class BagScan:
    """What :func:`scan_bag` found: the intact messages and every damaged part."""

    path: Path
    profile: str
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    records: list[Message]  # intact messages of known channels, in file order
    damage: list[Damage]
    chunks: int             # chunk records met (intact or not)

    @property
    def lost(self) -> int | None:
        """Messages lost in all; None if some damage cannot tell."""
        counts = [d.lost for d in self.damage]
        if any(n is None for n in counts):
            return None
        return sum(n for n in counts if n is not None)

    def messages(self, topics: Collection[str] | None = None) -> list[BagMessage]:
        """The intact messages (optionally of some topics) in log-time order."""
        out, described = [], {}
        for m in self.records:
            channel = self.channels[m.channel_id]
            if topics is not None and channel.topic not in topics:
                continue
            if m.channel_id not in described:
                schema = self.schemas.get(channel.schema_id)
                described[m.channel_id] = (schema.name if schema else '', TopicQos.from_yaml(
                    channel.metadata.get('offered_qos_profiles', '')))
            type_name, qos = described[m.channel_id]
            out.append(BagMessage(channel.topic, type_name, qos, m.data, m.log_time,
                                  channel.message_encoding))
        out.sort(key=lambda m: m.log_time_ns)
        return out



@dataclass
class _Hurt:
    """A damaged chunk while the scan goes on: the message indexes after it count its loss."""

    offset: int
    what: str
    reason: str
    count: int | None
    at_least: bool = False
    indexed: int = 0
    has_index: bool = False


class _Scanner:
    """Reads an MCAP file record by record, so that damage stays local (see scan_bag)."""

    def __init__(self, path: Path, buf):
        self.path, self.buf, self.size = path, buf, len(buf)
        self.profile = ''
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.backup_schemas: dict[int, Schema] = {}
        self.backup_channels: dict[int, Channel] = {}
        self.summary_schemas: dict[int, Schema] = {}
        self.summary_channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.chunk_index: dict[int, ChunkIndex] = {}
        self.messages: list[tuple[int, Message]] = []  # (offset of the record holding it, m)
        self.hurts: list[_Hurt] = []
        self.chunks = 0
        self.data_end = self.size
        self.footer = False

    # -- summary (only where the footer and the summary CRC are intact) --------------------

    def read_summary(self):
        buf, size = self.buf, self.size
        at = size - 8 - _FOOTER_BYTES
        if at < 8 or buf[size - 8:] != _MAGIC:
            return
        op, length, start, _, crc = struct.unpack_from('<BQQQI', buf, at)
        if op != Opcode.FOOTER or length != 20:
            return
        self.footer = True
        if start == 0:
            self.data_end = at
            return
        if not 8 <= start <= at:
            self.hurts.append(_Hurt(at, 'footer', f'its summary offset {start} is outside the '
                                    'file; summary ignored', 0))
            return
        if crc and zlib.crc32(buf[start:at + 25]) != crc:
            self.hurts.append(_Hurt(start, 'summary', 'CRC mismatch; summary ignored', 0))
            return
        pos = start
        try:
            while pos < at:
                op, length = struct.unpack_from('<BQ', buf, pos)
                body = buf[pos + 9:pos + 9 + length]
                if op == Opcode.SCHEMA:
                    s = Schema.read(_stream(body))
                    self.summary_schemas[s.id] = s
                elif op == Opcode.CHANNEL:
                    c = Channel.read(_stream(body))
                    self.summary_channels[c.id] = c
                elif op == Opcode.STATISTICS:
                    self.statistics = Statistics.read(_stream(body))
                elif op == Opcode.CHUNK_INDEX:
                    ci = ChunkIndex.read(_stream(body))
                    self.chunk_index[ci.chunk_start_offset] = ci
                pos += 9 + length
        except _PARSE_ERRORS as exc:
            self.hurts.append(_Hurt(pos, 'summary', f'unreadable record ({exc}); summary '
                                    'ignored', 0))
            self.summary_schemas, self.summary_channels = {}, {}
            self.statistics, self.chunk_index = None, {}
            return
        self.data_end = start

    # -- data section ------------------------------------------------------------------------

    def scan(self):
        buf = self.buf
        if self.size < 8 or buf[:8] != _MAGIC:
            raise BagError(f'{self.path}: not an MCAP file (no MCAP magic at its start)')
        self.read_summary()
        pos, ended, last = 8, False, None  # last: the damaged chunk whose indexes follow
        while pos < self.data_end:
            if pos + 9 > self.data_end:
                self._cut(pos, None, 0)
                ended = True
                break
            op, length = struct.unpack_from('<BQ', buf, pos)
            end = pos + 9 + length
            if op not in _OPCODES or end > self.data_end:
                nxt = self._next_chunk(pos + 1)
                if (nxt is None and not self.footer and end > self.data_end
                        and op in _OPCODES):
                    self._cut(pos, op, length)
                    ended = True
                    break
                self._unreadable(pos, op, length, nxt)
                if nxt is None:
                    ended = True
                    break
                pos, last = nxt, None
                continue
            if op != Opcode.MESSAGE_INDEX:
                last = None
            if op == Opcode.CHUNK:
                last = self._chunk(pos, buf[pos + 9:end])
            elif op == Opcode.MESSAGE_INDEX and last is not None:
                try:
                    last.indexed += len(MessageIndex.read(_stream(buf[pos + 9:end])).records)
                    last.has_index = True
                except _PARSE_ERRORS:
                    pass  # an index only; the loss stays as counted otherwise
            elif op in (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE,
                        Opcode.METADATA):
                self._record(pos, op, buf[pos + 9:end], length)
            elif op == Opcode.DATA_END:
                self._data_end(pos, buf[pos + 9:end])
                ended = True
                break
            elif op == Opcode.FOOTER:
                ended = True
                break
            pos = end
        if not ended:
            self.hurts.append(_Hurt(
                self.size if not self.footer else self.data_end, 'end of file',
                'no data-end record or summary: the recording was cut short (killed, or the '
                'disk was full); messages it had not yet written are not in the file', None))
        return self._result()

    def _record(self, pos, op, body, length):
        try:
            if op == Opcode.HEADER:
                self.profile = _stream(body).read_prefixed_string()
            elif op == Opcode.SCHEMA:
                s = Schema.read(_stream(body))
                self.schemas.setdefault(s.id, s)
            elif op == Opcode.CHANNEL:
                c = Channel.read(_stream(body))
                self.channels.setdefault(c.id, c)
            elif op == Opcode.MESSAGE:
                self.messages.append((pos, Message.read(_stream(body), length)))
            else:
                m = Metadata.read(_stream(body))
                if m.name == _DEFINITION:
                    self._backup(m.metadata)
        except _PARSE_ERRORS as exc:
            lost = 1 if op == Opcode.MESSAGE else 0
            self.hurts.append(_Hurt(pos, f'{Opcode(op).name.lower()} record',
                                    f'unreadable ({type(exc).__name__}: {exc})', lost))

    def _backup(self, d: dict):
        if not isinstance(json.loads(d['metadata']), dict):
            raise ValueError('channel metadata is not a JSON object')
        schema_id = int(d['schema_id'])
        channel = Channel(id=int(d['id']), topic=d['topic'],
                          message_encoding=d['message_encoding'], schema_id=schema_id,
                          metadata={str(k): str(v)
                                    for k, v in json.loads(d['metadata']).items()})
        self.backup_channels.setdefault(channel.id, channel)
        if schema_id:
            self.backup_schemas.setdefault(schema_id, Schema(
                id=schema_id, name=d['schema_name'], encoding=d['schema_encoding'],
                data=base64.b64decode(d['schema_data'], validate=True)))

    def _chunk(self, pos, body) -> _Hurt | None:
        self.chunks += 1
        what = f'chunk {self.chunks}'
        try:
            _, records = _open_chunk(body)
        except _Bad as bad:
            if bad.times:
                what += f' (log time {_time(bad.times[0])} .. {_time(bad.times[1])})'
            hurt = _Hurt(pos, what, str(bad), bad.count)
            self.hurts.append(hurt)
            return hurt
        for r in records:
            if isinstance(r, Message):
                self.messages.append((pos, r))
            elif isinstance(r, Schema):
                self.schemas.setdefault(r.id, r)
            else:
                self.channels.setdefault(r.id, r)
        return None

    def _data_end(self, pos, body):
        if len(body) < 4:
            return
        (crc,) = struct.unpack_from('<I', body, 0)
        if not crc or _crc32(self.buf, 0, pos) == crc:
            return
        if any(h.what.startswith('chunk') for h in self.hurts):
            return  # the damaged chunk explains it
        loose = [m for m in self.messages if self.buf[m[0]] == Opcode.MESSAGE]
        self.messages = [m for m in self.messages if self.buf[m[0]] != Opcode.MESSAGE]
        self.hurts.append(_Hurt(8, 'data section', 'CRC mismatch: bytes outside the chunks '
                                'were altered (messages outside chunks are dropped)',
                                len(loose)))

    def _plausible_chunk(self, p) -> bool:
        if p + 49 > self.data_end:
            return False
        op, length, t0, t1, size, _, n = struct.unpack_from('<BQQQQII', self.buf, p)
        if (op != Opcode.CHUNK or n > 8 or t0 > t1 or size > MAX_CHUNK_BYTES
                or p + 9 + length > self.data_end or p + 49 + n > self.data_end):
            return False
        if self.buf[p + 41:p + 41 + n] not in _COMPRESSIONS:
            return False
        (records_length,) = struct.unpack_from('<Q', self.buf, p + 41 + n)
        return records_length == length - 40 - n

    def _next_chunk(self, start) -> int | None:
        p = start
        while (p := self.buf.find(b'\x06', p, self.data_end)) != -1:
            if self._plausible_chunk(p):
                return p
            p += 1
        return None

    def _indexed_count(self, start, stop) -> int | None:
        """Messages of the chunks that the summary's index puts in [start, stop)."""
        if not self.chunk_index:
            return None
        total = 0
        for offset, ci in self.chunk_index.items():
            if start <= offset < stop:
                for at in ci.message_index_offsets.values():
                    try:
                        op, length = struct.unpack_from('<BQ', self.buf, at)
                        if op != Opcode.MESSAGE_INDEX:
                            return None
                        total += len(MessageIndex.read(
                            _stream(self.buf[at + 9:at + 9 + length])).records)
                    except _PARSE_ERRORS:
                        return None
        return total

    def _unreadable(self, pos, op, length, nxt):
        stop = self.data_end if nxt is None else nxt
        name = Opcode(op).name.lower() if op in _OPCODES else f'{op:#04x}'
        self.hurts.append(_Hurt(pos, 'record', f'unreadable (opcode {name}, length {length}); '
                                f'bytes {pos}..{stop} skipped, up to '
                                + ('the end of the data' if nxt is None else
                                   f'the next chunk at byte {nxt}'),
                                self._indexed_count(pos, stop)))

    def _cut(self, pos, op, length):
        """The file ends inside the record at ``pos``."""
        have = self.size - pos
        if op != Opcode.CHUNK:  # what would have followed is unknown
            message = op == Opcode.MESSAGE
            self.hurts.append(_Hurt(pos, 'last record', f'cut off by the end of the file '
                                    f'({have} bytes left); the recording was cut short',
                                    1 if message else None, at_least=message))
            return
        self.chunks += 1
        what, count = f'chunk {self.chunks}', None
        body = self.buf[pos + 9:]
        if len(body) >= 40:
            t0, t1, size, _, n = struct.unpack_from('<QQQII', body, 0)
            what += f' (log time {_time(t0)} .. {_time(t1)})'
            compression = body[32:32 + n] if n <= 8 else None
            if compression in _COMPRESSIONS and size <= MAX_CHUNK_BYTES:
                try:
                    count = _count_messages(_decompress(compression, body[40 + n:], size,
                                                        partial=True))
                except Exception:  # noqa: BLE001 - a lower bound only
                    count = None
        count = count or None  # "at least 0" says nothing
        self.hurts.append(_Hurt(pos, what, f'cut off by the end of the file ({have} of '
                                f'{9 + length} bytes); the recording was cut short', count,
                                at_least=count is not None))

    # -- result ------------------------------------------------------------------------------

    def _result(self) -> BagScan:
        schemas = {**self.summary_schemas, **self.backup_schemas, **self.schemas}
        channels = {**self.summary_channels, **self.backup_channels, **self.channels}
        records: list = []
        orphans: dict[int, list[int]] = {}
        for pos, m in self.messages:
            if m.channel_id in channels:
                records.append(m)
            else:
                orphans.setdefault(m.channel_id, [pos, 0])[1] += 1
        damage = []
        for h in self.hurts:
            lost: int | None
            if h.has_index:
                lost = h.indexed
            elif h.what.startswith('chunk') and h.offset in self.chunk_index:
                lost = self._indexed_count(h.offset, h.offset + 1)
            else:
                lost = h.count
            damage.append(Damage(h.what, h.offset, h.reason, lost,
                                 h.at_least and not h.has_index))
        for channel_id, (pos, n) in sorted(orphans.items()):
            damage.append(Damage(f'channel {channel_id}', pos, 'no intact record defines it '
                                 '(topic, type): its messages cannot be used', n))
        unknown = [i for i, d in enumerate(damage) if d.lost is None]
        if self.statistics is not None and len(unknown) == 1:
            known = sum(d.lost for d in damage if d.lost is not None)
            missing = self.statistics.message_count - len(records) - known
            if missing >= 0:
                d = damage[unknown[0]]
                damage[unknown[0]] = Damage(d.what, d.offset, d.reason, missing)
        return BagScan(self.path, self.profile, schemas, channels, records, damage,
                       self.chunks)


def _map(path: Path):
    """The file's bytes (memory-mapped); only regular files are opened, never blocking."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror or exc})') from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise BagError(f'{path}: not a regular file')
        if info.st_size == 0:
            return b''
        return mmap.mmap(fd, 0, access=mmap.ACCESS_READ)
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror or exc})') from None
    finally:
        os.close(fd)


def scan_bag(path: str | os.PathLike[str]) -> BagScan:
    """Read a bag record by record, checking CRCs: the intact messages and the damage.

    Every chunk whose CRC (of its uncompressed records) matches is kept, also in a file that
    has no summary or footer (a killed recording); a damaged chunk is reported with its byte
    offset and the number of messages it held (from the message indexes or the summary),
    and the scan goes on with the next record, or with the next chunk it can find when the
    damage broke the record structure.

    Raises
    ------
    BagError
        if the file cannot be read or is not MCAP at all.
    """
    path = Path(path)
    buf = _map(path)
    try:
        return _Scanner(path, buf).scan()
    finally:
        if isinstance(buf, mmap.mmap):
            buf.close()


def read_bag(path: str | os.PathLike[str],
             topics: Collection[str] | None = None) -> Iterator[BagMessage]:
    """Yield the :class:`BagMessage` of an intact bag in log-time order (optionally some
    topics); a damaged or cut-off bag raises :class:`BagError` naming its first damage."""
    scan = scan_bag(path)
    if scan.damage:
        raise BagError(f'{scan.path}: {len(scan.damage)} damaged part(s), the first: '
                       f'{scan.damage[0]}; what is intact can be recovered with: '
                       f'python -m ros_common.bag recover {scan.path} OUT')
    yield from scan.messages(topics)
