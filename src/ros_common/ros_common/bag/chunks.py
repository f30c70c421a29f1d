"""The MCAP layout this package writes and reads, and the decoding of one chunk.

A chunk is checked against its CRC (of the uncompressed records) and its header before its
records are used; what cannot be used raises :class:`_Bad` with the reason and, where the
records could be counted, how many messages the chunk held.
"""

from __future__ import annotations

import struct
import zlib
from datetime import UTC, datetime
from io import BytesIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Schema

#: A chunk whose header claims more uncompressed bytes is refused, not allocated [bytes].
MAX_CHUNK_BYTES = 1 << 31

_MAGIC = b'\x89MCAP0\r\n'
_DEFINITION = 'ros_common.channel'  # Metadata record repeating a channel outside the chunks
_FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary start, summary offset start, CRC
_COMPRESSIONS = (b'', b'zstd', b'lz4')
_PARSE_ERRORS = (McapError, struct.error, ValueError, EOFError, IndexError, KeyError,
                 OverflowError, TypeError, AttributeError)  # a record's bytes can be bad so
_OPCODES = frozenset(int(op) for op in Opcode)


class _Bad(Exception):
    """A chunk that cannot be used: the reason, and its message count if it could be read."""

    def __init__(self, reason: str, count: int | None = None, times=None):
        super().__init__(reason)
        self.count, self.times = count, times


def _stream(data) -> ReadDataStream:
    return ReadDataStream(BytesIO(data))


def _decompress(compression: bytes, data: bytes, size: int, partial: bool = False) -> bytes:
    """The uncompressed records; ``partial`` accepts a cut-off input and returns its prefix."""
    if compression == b'':
        return data
    if compression == b'zstd':
        import zstandard

        if partial:
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        declared = zstandard.frame_content_size(data)
        if declared not in (-1, size):
            raise _Bad(f'its zstd frame holds {declared} bytes, its header says {size}')
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    import lz4.frame

    decompressor = lz4.frame.LZ4FrameDecompressor()
    return decompressor.decompress(data, max_length=size + 1)


def _count_messages(raw: bytes) -> int:
    """Complete message records at the start of a chunk's records (stops at the first bad)."""
    pos = count = 0
    while pos + 9 <= len(raw):
        op, length = struct.unpack_from('<BQ', raw, pos)
        if pos + 9 + length > len(raw):
            break
        count += op == Opcode.MESSAGE
        pos += 9 + length
    return count


def _chunk_records(raw: bytes) -> list:
    records, pos = [], 0
    while pos < len(raw):
        if pos + 9 > len(raw):
            raise _Bad(f'its records end inside a record header at {pos} of {len(raw)} bytes')
        op, length = struct.unpack_from('<BQ', raw, pos)
        end = pos + 9 + length
        if end > len(raw):
            raise _Bad(f'its record at {pos} runs past the chunk ({end} > {len(raw)} bytes)')
        if op == Opcode.MESSAGE:
            if length < 22:
                raise _Bad(f'its message record at {pos} is {length} bytes, fewer than 22')
            channel_id, sequence, log_time, publish_time = struct.unpack_from('<HIQQ', raw,
                                                                              pos + 9)
            records.append(Message(channel_id=channel_id, log_time=log_time,
                                   data=raw[pos + 31:end], publish_time=publish_time,
                                   sequence=sequence))
        elif op == Opcode.SCHEMA:
            records.append(Schema.read(_stream(raw[pos + 9:end])))
        elif op == Opcode.CHANNEL:
            records.append(Channel.read(_stream(raw[pos + 9:end])))
        pos = end
    return records


def _open_chunk(body: bytes) -> tuple[tuple[int, int], list]:
    """The log-time span and the records of a chunk's body, checked against its CRC."""
    if len(body) < 40:
        raise _Bad(f'its header is cut ({len(body)} bytes)')
    t0, t1, size, crc, n = struct.unpack_from('<QQQII', body, 0)
    compression = body[32:32 + n] if n <= 8 else None
    if compression not in _COMPRESSIONS or len(body) < 40 + n:
        raise _Bad('its header is unreadable (compression field)')
    times = (t0, t1)
    (records_length,) = struct.unpack_from('<Q', body, 32 + n)
    data = body[40 + n:]
    if records_length != len(data):
        raise _Bad(f'its header says {records_length} bytes of records, it holds {len(data)}',
                   times=times)
    if size > MAX_CHUNK_BYTES:
        raise _Bad(f'it claims {size} uncompressed bytes, more than {MAX_CHUNK_BYTES}',
                   times=times)
    try:
        raw = _decompress(compression, data, size)
    except _Bad as bad:
        bad.times = times
        raise
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 raise their own classes
        raise _Bad(f'{compression.decode()} decompression failed '
                   f'({type(exc).__name__}: {exc})', times=times) from None
    if len(raw) != size:
        raise _Bad(f'it decompresses to {len(raw)} bytes, its header says {size}',
                   _count_messages(raw), times)
    if crc and zlib.crc32(raw) != crc:
        raise _Bad(f'CRC mismatch (stored {crc:#010x}, computed {zlib.crc32(raw):#010x})',
                   _count_messages(raw), times)
    try:
        return times, _chunk_records(raw)
    except _Bad as bad:
        bad.count, bad.times = _count_messages(raw), times
        raise
    except _PARSE_ERRORS as exc:
        raise _Bad(f'its records are unreadable ({type(exc).__name__}: {exc})',
                   _count_messages(raw), times) from None


def _crc32(buf, start: int, stop: int, step: int = 1 << 24) -> int:
    """CRC-32 of ``buf[start:stop]``, 16 MiB at a time (no copy of a whole file)."""
    crc = 0
    for at in range(start, stop, step):
        crc = zlib.crc32(buf[at:min(at + step, stop)], crc)
    return crc


def _time(ns: int) -> str:
    try:
        return datetime.fromtimestamp(ns / 1e9, UTC).strftime('%Y-%m-%dT%H:%M:%S.%fZ')
    except (OverflowError, OSError, ValueError):
        return f'{ns} ns'
