"""The sandbox's wire: length-prefixed JSON headers and float64 arrays between the reader
helper, its children and the caller, every read bounded by a deadline (no format knowledge
here either; for :mod:`wind_ingest.backends.isolate`)."""

from __future__ import annotations

import json
import os
import select
import time
from typing import Any

import numpy as np

from wind_ingest.errors import (
    ForecastFileError,
    NotAFileError,
    ReaderFailedError,
    TruncatedFileError,
)

#: Largest JSON header of an answer, or frame of the protocol [bytes] (a file of 100 000
#: fields lists them in about 40 MB).
_MAX_HEADER_BYTES = 1 << 28
#: The errors a reader may answer with, by name.
_ERRORS = {cls.__name__: cls for cls in (ForecastFileError, NotAFileError, TruncatedFileError,
                                         ReaderFailedError)}


def _frame(header: dict, arrays: dict) -> list:
    """A length-prefixed JSON header and the arrays' float64 bytes, in the header's order: a
    list of buffers to write one after the other (the arrays are not copied into one blob)."""
    parts, listing = [], []
    for name, values in arrays.items():
        values = np.ascontiguousarray(values, dtype='<f8')
        listing.append([name, list(values.shape)])
        parts.append(values.reshape(-1).view(np.uint8).data)
    text = json.dumps({**header, 'arrays': listing}).encode()
    return [len(text).to_bytes(8, 'big') + text, *parts]


def _answer(func, path, args) -> list:
    """``func(path, *args)`` as a framed answer: its arrays, or its error in one line."""
    try:
        meta, arrays = func(path, *args)
        return _frame({'ok': True, 'warm': meta.pop('warm', None), 'meta': meta}, arrays)
    except ForecastFileError as exc:
        return _frame({'ok': False, 'kind': type(exc).__name__, 'error': str(exc)}, {})
    except MemoryError:
        return _frame({'ok': False, 'error': f'{path}: too large to read (out of memory)'}, {})
    except Exception as exc:  # noqa: BLE001 - whatever a hostile file provokes is an answer
        return _frame({'ok': False, 'error': f'{path}: unreadable ({type(exc).__name__})'}, {})


def _write_frame(fd: int, data: bytes | list):
    """``data`` (bytes, or a list of buffers sent as one) after its length in 8 bytes."""
    parts = [data] if isinstance(data, bytes) else data
    total = sum(memoryview(p).nbytes for p in parts)
    for part in (total.to_bytes(8, 'big'), *parts):
        view = memoryview(part).cast('B')
        while view:
            view = view[os.write(fd, view):]


def _read_into(fd: int, view: memoryview, deadline: float | None):
    """Fill ``view`` from ``fd``; EOFError at its end, TimeoutError past ``deadline``."""
    while view:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0 or not select.select([fd], [], [], wait)[0]:
                raise TimeoutError
        n = os.readv(fd, [view[:1 << 20]])
        if not n:
            raise EOFError
        view = view[n:]


def _read_exact(fd: int, n: int, deadline: float | None) -> bytes:
    """``n`` bytes from ``fd``; EOFError at its end, TimeoutError past ``deadline``."""
    buffer = bytearray(n)
    _read_into(fd, memoryview(buffer), deadline)
    return bytes(buffer)


def _read_frame(fd: int, deadline: float | None = None) -> bytes:
    """One frame of the protocol (a request, a fate): its bytes."""
    size = int.from_bytes(_read_exact(fd, 8, deadline), 'big')
    if size > _MAX_HEADER_BYTES:
        raise ValueError(f'a frame of {size} bytes')
    return _read_exact(fd, size, deadline)


class _Stream:
    """A child's answer as the helper relays it: frames of bytes, an empty one at its end.

    ``readinto`` fills a buffer across the frames and returns how many bytes it got (fewer
    only at the end of the answer); ``drain`` reads to the end marker, so that the protocol
    stays in step whatever the answer held.
    """

    def __init__(self, fd: int, deadline: float | None):
        self.fd, self.deadline, self.left, self.done = fd, deadline, 0, False

    def readinto(self, view: memoryview) -> int:
        got = 0
        while got < len(view) and not self.done:
            if not self.left:
                self.left = int.from_bytes(_read_exact(self.fd, 8, self.deadline), 'big')
                self.done = not self.left
                continue
            n = min(self.left, len(view) - got)
            _read_into(self.fd, view[got:got + n], self.deadline)
            got += n
            self.left -= n
        return got

    def read(self, n: int) -> bytes:
        buffer = bytearray(n)
        return bytes(buffer[:self.readinto(memoryview(buffer))])

    def drain(self) -> int:
        """Read to the end of the answer; the number of bytes that were left."""
        skipped, scratch = 0, memoryview(bytearray(1 << 20))
        while not self.done:
            skipped += self.readinto(scratch)
        return skipped


def _receive(stream: _Stream) -> tuple[str, Any]:
    """Read a child's framed answer from the helper straight into its arrays.

    Returns ``('ok', (header, arrays))``, ``('none', None)`` for no answer or one cut short
    (the child died while it answered) and ``('malformed', None)``; the stream is read to its
    end in every case. The arrays are read-only, as ``np.frombuffer`` left them before.
    """
    status, result = 'none', None
    try:
        head = stream.read(16)
        if len(head) == 16:
            total, size = int.from_bytes(head[:8], 'big'), int.from_bytes(head[8:], 'big')
            status, result = _receive_arrays(stream, total, size)
    except (ValueError, KeyError, TypeError, UnicodeDecodeError, MemoryError):
        status, result = 'malformed', None
    if stream.drain() and status == 'ok':
        status, result = 'malformed', None  # more than its header said
    return status, result


def _receive_arrays(stream: _Stream, total: int, size: int):
    if not 8 + size <= total or size > _MAX_HEADER_BYTES:
        raise ValueError('bad header length')
    text = stream.read(size)
    if len(text) < size:
        return 'none', None
    header = json.loads(text)
    left, arrays = total - 8 - size, {}
    for name, shape in header['arrays']:
        if not (isinstance(name, str) and isinstance(shape, list)
                and all(isinstance(n, int) and n >= 0 for n in shape)):
            raise ValueError('bad array listing')
        count = int(np.prod(shape, dtype=np.int64))
        if 8 * count > left:
            raise ValueError('arrays past the end')
        values = np.empty(count, '<f8')
        if stream.readinto(values.view(np.uint8).data) < 8 * count:
            return 'none', None
        values.flags.writeable = False
        arrays[name] = values.reshape(shape)
        left -= 8 * count
    if left or not isinstance(header['ok'], bool):
        raise ValueError('bad length')
    return 'ok', (header, arrays)


def _unframe(received: tuple[str, Any], path: str):
    """The (meta, arrays) of a child's received answer; raise the error it reports."""
    status, result = received
    try:
        if status != 'ok':
            raise ValueError(status)
        header, arrays = result
        if not header['ok']:
            error = _ERRORS.get(header.get('kind'), ForecastFileError)
            raise error(' '.join(str(header['error']).splitlines()))
        return header['meta'], arrays
    except (ValueError, KeyError, TypeError):
        raise ReaderFailedError(f'{path}: the reader process sent a malformed answer') from None
