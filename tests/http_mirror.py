"""A forecast mirror on loopback for the download tests: files laid out as a source lays them
out, served by ``http.server`` on 127.0.0.1 with HTTP range requests, and faults on demand.

What it does as real servers do: ``HEAD`` and ``GET`` with ``Content-Length`` and
``Accept-Ranges: bytes``; a ``Range`` of one span (``bytes=A-B``, ``A-``, ``-N``) answered
206 with ``Content-Range``; several spans answered 206 ``multipart/byteranges`` (RFC 9110
14.6, as ECMWF's server does; ``multiple_ranges=False`` answers only the first span, as S3
does); a span past the end 416; a missing file 404.

It counts the bytes of file content it sends per path (``served``: the spans' bytes, not
the multipart framing) and logs the requests (``requests``), so a test can check that only
the wanted byte ranges were fetched. Faults, per path (``faults[path] = ...``): ``'html'``
answers every request 200 with an HTML error page, as a proxy or a portal does;
``'truncate'`` sends the headers of the whole answer and half its body, then closes the
connection (a download that stops halfway); ``'truncate-once'`` does so once and then serves
normally; ``'stall'`` answers nothing until the mirror closes (a server that hangs); an int
answers that HTTP status with an HTML body.

:func:`start_mirror` raises ``OSError`` where no loopback socket can be had; the tests turn
that into a skip that gives the reason (:func:`mirror_or_skip`).
"""

from __future__ import annotations

import http.server
import re
import threading
import urllib.parse
from collections import Counter
from pathlib import Path

_RANGE = re.compile(r'^\s*(\d*)\s*-\s*(\d*)\s*$')
HTML_PAGE = (b'<!DOCTYPE html>\n<html><head><title>503 Service Unavailable</title></head>'
             b'<body><h1>Service Unavailable</h1><p>The server is busy. Try again later.</p>'
             b'</body></html>\n')


class Mirror:
    """A directory served on ``http://127.0.0.1:PORT/`` until :meth:`close`."""

    def __init__(self, root: Path, multiple_ranges: bool = True):
        self.root = Path(root)
        self.multiple_ranges = multiple_ranges
        self.served: Counter = Counter()
        self.requests: list[tuple[str, str, str | None]] = []
        self.faults: dict[str, object] = {}
        self._lock = threading.Lock()
        self._closing = threading.Event()
        #: Set when a request meets a ``'stall'`` fault (a test waits for it).
        self.stalled = threading.Event()
        mirror = self

        class Handler(http.server.BaseHTTPRequestHandler):
            protocol_version = 'HTTP/1.1'

            def log_message(self, format, *args):  # noqa: A002 - the base class's name
                pass

            def do_HEAD(self):
                self._answer(body=False)

            def do_GET(self):
                self._answer(body=True)

            def _answer(self, body: bool):
                path = urllib.parse.unquote(urllib.parse.urlsplit(self.path).path)
                with mirror._lock:
                    mirror.requests.append((self.command, path, self.headers.get('Range')))
                    fault = mirror.faults.get(path)
                    if fault == 'truncate-once' and body:
                        mirror.faults.pop(path)
                        fault = 'truncate'
                if fault == 'stall':
                    mirror.stalled.set()
                    mirror._closing.wait()
                    return
                if fault == 'html' or isinstance(fault, int):
                    status = 200 if fault == 'html' else int(fault)  # type: ignore[call-overload]
                    self._send(status, {'Content-Type': 'text/html; charset=utf-8'},
                               HTML_PAGE, body, path)
                    return
                file = (mirror.root / path.lstrip('/')).resolve()
                if mirror.root.resolve() not in file.parents or not file.is_file():
                    self._send(404, {'Content-Type': 'text/html'}, b'<html>404</html>', body,
                               path)
                    return
                data = file.read_bytes()
                spec = self.headers.get('Range')
                if not spec:
                    self._send(200, {'Content-Type': 'application/octet-stream'}, data, body,
                               path, truncate=fault == 'truncate', content=len(data))
                    return
                spans = _spans(spec, len(data))
                if not spans:
                    self._send(416, {'Content-Range': f'bytes */{len(data)}'}, b'', body, path)
                    return
                if len(spans) == 1 or not mirror.multiple_ranges:
                    a, b = spans[0]
                    self._send(206, {'Content-Type': 'application/octet-stream',
                                     'Content-Range': f'bytes {a}-{b}/{len(data)}'},
                               data[a:b + 1], body, path, truncate=fault == 'truncate',
                               content=b + 1 - a)
                    return
                boundary = 'wind_ingest_mirror_boundary'
                parts = []
                for a, b in spans:
                    parts.append(f'--{boundary}\r\nContent-Type: application/octet-stream\r\n'
                                 f'Content-Range: bytes {a}-{b}/{len(data)}\r\n\r\n'.encode())
                    parts.append(data[a:b + 1] + b'\r\n')
                parts.append(f'--{boundary}--\r\n'.encode())
                self._send(206, {'Content-Type': f'multipart/byteranges; boundary={boundary}'},
                           b''.join(parts), body, path, truncate=fault == 'truncate',
                           content=sum(b + 1 - a for a, b in spans))

            def _send(self, status, headers, payload, body, path, truncate=False, content=0):
                """Answer; count ``content`` bytes of the file as served (half of them when
                the body is cut off halfway)."""
                self.send_response(status)
                for key, value in headers.items():
                    self.send_header(key, value)
                self.send_header('Accept-Ranges', 'bytes')
                self.send_header('Content-Length', str(len(payload)))
                if truncate:
                    self.send_header('Connection', 'close')
                self.end_headers()
                if not body:
                    return
                sent = payload[:len(payload) // 2] if truncate else payload
                try:
                    self.wfile.write(sent)
                    self.wfile.flush()
                except OSError:
                    return
                with mirror._lock:
                    mirror.served[path] += content // 2 if truncate else content
                if truncate:
                    self.close_connection = True
                    try:
                        self.connection.shutdown(2)
                    except OSError:
                        pass

        class Server(http.server.ThreadingHTTPServer):
            def handle_error(self, request, client_address):
                pass  # a client that hangs up early (the tests' own faults) is no news

        self.server = Server(('127.0.0.1', 0), Handler)
        self.server.daemon_threads = True
        self.port = self.server.server_address[1]
        self.url = f'http://127.0.0.1:{self.port}'
        self._thread = threading.Thread(target=self.server.serve_forever,
                                        kwargs={'poll_interval': 0.05}, daemon=True)
        self._thread.start()

    def data_bytes(self) -> int:
        """Bytes served of files that are not index files."""
        return sum(n for p, n in self.served.items() if not p.endswith(('.index', '.idx')))

    def close(self):
        self._closing.set()
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=30)


def _spans(spec: str, size: int) -> list[tuple[int, int]]:
    """The (first, last) byte spans of a ``Range`` header that lie in a file of ``size``
    bytes; empty where none does or the header is not ``bytes=...``."""
    unit, _, ranges = spec.partition('=')
    if unit.strip().lower() != 'bytes':
        return []
    spans = []
    for item in ranges.split(','):
        m = _RANGE.match(item)
        if not m or (not m.group(1) and not m.group(2)):
            return []
        if not m.group(1):
            n = int(m.group(2))
            a, b = max(size - n, 0), size - 1
        else:
            a = int(m.group(1))
            b = min(int(m.group(2)), size - 1) if m.group(2) else size - 1
        if a >= size or b < a:
            continue
        spans.append((a, b))
    return spans


def start_mirror(root: Path, multiple_ranges: bool = True) -> Mirror:
    """A :class:`Mirror` of ``root``; raises OSError where no loopback socket can be had."""
    return Mirror(root, multiple_ranges)


def mirror_or_skip(root: Path, multiple_ranges: bool = True) -> Mirror:
    """:func:`start_mirror`, or skip the test with the reason the server could not start."""
    import pytest
    try:
        return start_mirror(root, multiple_ranges)
    except OSError as exc:
        pytest.skip(f'cannot start the loopback HTTP server on 127.0.0.1 '
                    f'({type(exc).__name__}: {exc})')
