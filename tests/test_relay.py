"""The reader sandbox's wire: a child's answer relayed by the helper and received by the
caller (wind_ingest.backends.isolate._relay, frames._receive), in this process."""

import json
import os
import threading
import time

import numpy as np

from wind_ingest.backends import isolate
from wind_ingest.backends.frames import _frame, _receive, _Stream, _unframe, _write_frame

#: What one read of a pipe can return at most (Linux's default capacity).
PIPE_CAPACITY = 65536


def _relayed(monkeypatch, header, arrays):
    """A forked child answers ``(header, arrays)``; _relay passes it on as the helper does
    (in a thread, while this thread receives it): (fate, received, splice calls)."""
    calls = []
    real = getattr(os, 'splice', None)
    if real is not None:
        monkeypatch.setattr(os, 'splice', lambda *args: calls.append(args[2]) or real(*args))
    child_r, child_w = os.pipe()
    out_r, out_w = os.pipe()
    proto_r, proto_w = os.pipe()  # the parent's requests: nothing comes, it stays open
    pid = os.fork()
    if pid == 0:  # the child: answer, exit
        try:
            os.close(child_r)
            _write_frame(child_w, _frame(header, arrays))
        finally:
            os._exit(0)
    os.close(child_w)
    fates = []
    relay = threading.Thread(target=lambda: fates.append(
        isolate._relay(pid, child_r, proto_r, out_w, time.monotonic() + 60.0)))
    relay.start()
    try:
        received = _receive(_Stream(out_r, time.monotonic() + 60.0))
    finally:
        relay.join(60.0)
        for fd in (out_r, out_w, proto_r, proto_w):
            os.close(fd)
    return fates[0][0], received, calls


def test_a_large_answer_is_relayed_pipe_to_pipe_and_received_exactly(monkeypatch):
    """2.4 MB of arrays, past the pipes' capacity: past its header the answer moves from
    the child's pipe to the caller's by splice (Linux), and arrives to the bit, read-only."""
    arrays = {'0.lat': np.linspace(20.0, 70.0, 600), '0.values':
              np.arange(300_000.0).reshape(600, 500) * np.pi,
              '1.values': -np.arange(6.0).reshape(2, 3)}
    fate, received, calls = _relayed(monkeypatch, {'ok': True, 'meta': {'fields': 2}}, arrays)
    assert fate == {'exit': 0, 'timed_out': False}
    meta, got = _unframe(received, 'answer')
    assert meta == {'fields': 2}
    for name, values in arrays.items():
        np.testing.assert_array_equal(got[name], values)
        assert got[name].shape == values.shape and not got[name].flags.writeable
    if hasattr(os, 'splice'):
        # The bytes went by splice, but those of the first read, which takes the header and
        # whatever else the child's pipe held by then (its capacity at most: on a loaded
        # machine the child is ahead of the relay).
        total = sum(v.nbytes for v in arrays.values())
        assert sum(calls) >= total - PIPE_CAPACITY


def test_an_answer_listing_more_than_it_holds_is_malformed():
    """A header that lists more values than the answer's bytes hold is refused as malformed,
    and one that lists fewer too."""
    for listed, held in ((10 ** 12, 2), (10, 2), (1, 2)):
        text = json.dumps({'ok': True, 'meta': {}, 'arrays': [['a', [listed]]]}).encode()
        body = len(text).to_bytes(8, 'big') + text + np.zeros(held).tobytes()
        read_fd, write_fd = os.pipe()
        try:
            _write_frame(write_fd, len(body).to_bytes(8, 'big') + body)  # as the helper relays
            _write_frame(write_fd, b'')  # the end of the answer
            assert _receive(_Stream(read_fd, time.monotonic() + 10.0)) == ('malformed', None)
        finally:
            os.close(read_fd)
            os.close(write_fd)
