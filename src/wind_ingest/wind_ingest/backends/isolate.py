"""The child-process sandbox of the readers: untrusted files opened safely, decoded elsewhere.

Forecast files are untrusted input. Every reader opens only regular files, without blocking
(:func:`open_regular`: a FIFO, a device, a directory or a socket is refused by name), and
decodes them in a child process (:func:`run_isolated`): the decoding libraries (ecCodes,
HDF5) are C, and a corrupt file can make them crash (SIGSEGV, or glibc's ``double free or
corruption`` abort). This module knows no format: a backend hands it a function to run on a
file, the libraries to import once, and optionally a function that warms the helper.

How: a helper process (this interpreter, started on first use, numpy imported, and each
request's libraries once) forks one child per file, or per part of a large file
(:func:`run_isolated_parts`: e.g. runs of GRIB messages, decoded on several cores at once);
the child decodes and answers with a JSON header and raw float64 arrays, nothing that the
parent would execute, and exits. The helper relays each answer as it comes and the parent
reads it straight into its arrays: no process holds a second copy. A child that dies by a
signal, exits without an answer or runs past ``timeout_s`` becomes a
:class:`ReaderFailedError` naming the file; the helper survives it. After a successful read
the helper passes what the child's answer names under ``warm`` to the request's ``warm_up``
function (the GRIB backend loads the ecCodes tables the child needed, from ecCodes' own
samples), so that the next children start warm. (``multiprocessing``'s spawn and forkserver
contexts re-import the parent's ``__main__`` in every child: they fail for scripts read from
stdin, and re-import rclpy for ``python -m wind_ingest.node``.)
"""

from __future__ import annotations

import atexit
import fcntl
import importlib
import json
import os
import select
import signal
import stat
import subprocess
import sys
import termios
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any, BinaryIO

from wind_ingest.backends.frames import (
    _answer,
    _read_frame,
    _receive,
    _Stream,
    _unframe,
    _write_frame,
)
from wind_ingest.errors import (
    ForecastFileError,
    NotAFileError,
    ReaderFailedError,
)

__all__ = ['READ_TIMEOUT_S', 'open_regular', 'run_isolated', 'run_isolated_parts']

#: Longest a child process may take to read one file [s].
READ_TIMEOUT_S = 300.0
#: Time the helper gets beyond ``timeout_s`` to report a child it stopped [s].
_HELPER_SLACK_S = 30.0
#: Imported by the helper process when it starts; each request adds the libraries its
#: children need (``preload``), imported once, so that each reader child starts in
#: milliseconds.
_PRELOAD = ('numpy',)
_KINDS = ((stat.S_ISDIR, 'a directory'), (stat.S_ISFIFO, 'a FIFO (named pipe)'),
          (stat.S_ISCHR, 'a character device'), (stat.S_ISBLK, 'a block device'),
          (stat.S_ISSOCK, 'a socket'))


def _what(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), 'not a regular file')


def open_regular(path: str | os.PathLike, action: str = 'cannot open') -> BinaryIO:
    """Open a forecast file for reading in binary, refusing anything but a regular file.

    The path is checked with ``stat`` before it is opened, then opened with ``O_NONBLOCK``
    (a FIFO swapped in meanwhile does not block) and checked again with ``fstat``.

    Parameters
    ----------
    path : path
        The file.
    action : str
        How the message begins when the file cannot be opened (``'cannot open'``).

    Returns
    -------
    file object
        Open for reading in binary; the caller closes it.

    Raises
    ------
    NotAFileError
        For a directory, FIFO, device or socket: ``PATH: is a FIFO (named pipe), expected a
        regular file``.
    ForecastFileError
        When the path cannot be opened: ``PATH: cannot open (No such file or directory)``.
    """
    path = os.fspath(path)
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise NotAFileError(f'{path}: is {_what(mode)}, expected a regular file')
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        raise ForecastFileError(f'{path}: {action} ({exc.strerror})') from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        raise NotAFileError(f'{path}: is {_what(mode)}, expected a regular file')
    return os.fdopen(fd, 'rb')


def _serve(proto_in: int, proto_out: int):
    """The reader helper's loop: forked children per request, their answers relayed.

    A request is a frame of JSON ``{"func": "wind_ingest.backends.grib:_scan_here", "path":
    ..., "parts": [[args...], ...], "cwd": ..., "timeout_s": ..., "preload": [modules...],
    "warm_up": "module:function" or null, "warm": [...]}`` (``"args": [...]`` stands for one
    part). The ``preload`` modules are imported here (once), ``warm_up`` is called with
    ``warm`` before the children are forked. Each part is decoded by a child of its own, all
    at once. The reply, for each part in order: its answer as frames of bytes relayed as
    they come (an empty frame ends it), then a frame with the child's fate (``exit``: its
    exit code, negative for a signal; ``timed_out``). ``timeout_s`` bounds the whole
    request. After each child that answered and exited cleanly, ``warm_up`` gets the
    ``warm`` items its answer names. The loop ends when the parent closes its end.
    """
    while True:
        try:
            request = json.loads(_read_frame(proto_in))
        except EOFError:
            return  # the parent is gone
        func = _function(request['func'])
        _preload(request.get('preload') or ())
        warm_up = _function(request['warm_up']) if request.get('warm_up') else None
        parts = request['parts'] if 'parts' in request else [request['args']]
        if warm_up is not None and request.get('warm'):  # what the children will need
            warm_up(request['warm'])
        children, error = _fork_children(func, request, parts, proto_in, proto_out)
        if error is not None:  # out of processes or memory: say so, stay up
            _kill(children)
            for _ in parts:
                _write_frame(proto_out, b'')
                _write_frame(proto_out, json.dumps({'exit': None, 'timed_out': False,
                                                    'error': error}).encode())
            continue
        deadline = time.monotonic() + request['timeout_s']
        timed_out = False
        for k, (pid, read_fd) in enumerate(children):
            if timed_out:  # an earlier part ran out of time: so did this one
                fate, head = {'exit': _reap(pid, read_fd), 'timed_out': True}, b''
                _write_frame(proto_out, b'')
            else:
                try:
                    fate, head = _relay(pid, read_fd, proto_in, proto_out, deadline)
                except SystemExit:
                    _kill(children[k + 1:])
                    raise
                timed_out = fate['timed_out']
                if timed_out:
                    _kill(children[k + 1:], reap=False)
            _write_frame(proto_out, json.dumps(fate).encode())
            if warm_up is not None and fate == {'exit': 0, 'timed_out': False}:
                _warm_up(head, warm_up)


def _fork_children(func, request, parts, proto_in, proto_out):
    """One child per part, each answering on a pipe of its own: ([(pid, read_fd)], error)."""
    children: list[tuple[int, int]] = []
    for args in parts:
        try:
            read_fd, write_fd = os.pipe()
        except OSError as exc:
            return children, exc.strerror
        try:
            pid = os.fork()
        except OSError as exc:
            os.close(read_fd)
            os.close(write_fd)
            return children, exc.strerror
        if pid == 0:  # the child: decode, answer, exit without any cleanup
            try:
                for fd in (read_fd, proto_in, proto_out, *(fd for _, fd in children)):
                    os.close(fd)
                try:
                    os.chdir(request['cwd'])  # relative paths resolve as in the parent
                except OSError:
                    pass  # gone: a relative path then fails by its name
                _write_frame(write_fd, _answer(func, request['path'], args))
            finally:
                os._exit(0)
        os.close(write_fd)  # before the next fork: only this child holds its write end
        _widen_pipe(read_fd)
        children.append((pid, read_fd))
    return children, None


#: Capacity asked for the pipes that carry answers [bytes] (Linux allows up to 1 MiB to
#: anyone): fewer, larger relayed frames than the default 64 KiB.
_PIPE_BYTES = 1 << 20


def _widen_pipe(fd: int):
    try:
        fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
    except (AttributeError, OSError):  # not Linux, or a lower limit: the default will do
        pass


def _reap(pid: int, read_fd: int) -> int:
    os.close(read_fd)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def _kill(children, reap: bool = True):
    """SIGKILL children (and, with ``reap``, wait for them and close their pipes)."""
    for pid, read_fd in children:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:  # pragma: no cover - it just exited and was reaped
            pass
        if reap:
            _reap(pid, read_fd)


def _function(qualified: str) -> Callable:
    """The function ``module:name`` of a request (of a ``wind_ingest`` module only)."""
    module, _, name = qualified.partition(':')
    if not module.startswith('wind_ingest.'):
        raise SystemExit(f'refused reader function {qualified!r}')
    return getattr(importlib.import_module(module), name)


def _preload(modules):
    """Import ``modules`` in the helper (the children forked later find them loaded)."""
    for name in modules:
        if name not in sys.modules:
            try:
                importlib.import_module(name)
            except ImportError:  # pragma: no cover - a reader without its library reports it
                pass


def _warm_up(head: bytes, warm_up: Callable):
    """Pass ``warm_up`` (in the helper) the items a child's answer names under ``warm``, so
    that the next children, forked from it, start warm. The items are the child's word (JSON
    values): the function checks them, and loads what it warms from its own library's
    data, never from the file."""
    try:
        size = int.from_bytes(head[8:16], 'big')
        items = json.loads(head[16:16 + min(size, 1 << 24)]).get('warm') or []
    except (ValueError, TypeError, AttributeError):
        return
    if items:
        warm_up(items)


def _relay(pid: int, read_fd: int, proto_in: int, proto_out: int, deadline: float):
    """Relay a child's answer to the parent as it comes, until the child closes its pipe, or
    kill it at ``deadline``: (fate, the answer's first bytes, up to its JSON header)."""
    head, want, timed_out = bytearray(), 16, False
    while True:
        wait = deadline - time.monotonic()
        ready = select.select([read_fd, proto_in], [], [], wait)[0] if wait > 0 else []
        if not ready:
            timed_out = True
            os.kill(pid, signal.SIGKILL)
            break
        if proto_in in ready:  # the parent closed its end: it is gone
            os.kill(pid, signal.SIGKILL)
            _reap(pid, read_fd)
            raise SystemExit(0)
        if len(head) >= want and _splice(read_fd, proto_out):
            continue  # past the header: the bytes went from pipe to pipe, not through here
        chunk = os.read(read_fd, 1 << 20)
        if not chunk:
            break
        taken = 0
        while len(head) < want and taken < len(chunk):
            n = want - len(head)
            head += chunk[taken:taken + n]
            taken += n
            if want == 16 and len(head) == 16:  # now the header's length is known
                want += min(int.from_bytes(head[8:16], 'big'), 1 << 24)
        _write_frame(proto_out, chunk)
    _write_frame(proto_out, b'')
    return {'exit': _reap(pid, read_fd), 'timed_out': timed_out}, bytes(head)


def _splice(read_fd: int, proto_out: int) -> bool:
    """Relay, as one frame, what the child's pipe holds now by ``splice`` (Linux: the kernel
    moves the pipe's pages to the parent's pipe; the global bench's 395 MB of crops were
    otherwise copied in and out of this process). False where nothing is pending (the end
    of the answer, which the caller reads) or splice is unavailable: the caller then reads
    and writes as ever."""
    try:
        pending = int.from_bytes(fcntl.ioctl(read_fd, termios.FIONREAD, bytes(4)), sys.byteorder)
    except (AttributeError, OSError):
        return False
    if pending <= 0 or not hasattr(os, 'splice'):
        return False
    os.write(proto_out, pending.to_bytes(8, 'big'))  # the frame's length, then its bytes
    while pending:
        moved = os.splice(read_fd, proto_out, pending)
        if not moved:  # (it was pending: cannot happen) the frame cannot be completed
            raise OSError('the reader child\'s pipe ended inside a frame')
        pending -= moved
    return True


#: The helper process: this interpreter with the parent's ``sys.path``; the protocol runs on
#: its stdin and stdout pipes (moved off fds 0 and 1 at once).
_BOOT = ('import json, os, sys; sys.path[:] = json.loads(sys.argv[1]); '
         'from wind_ingest.backends.isolate import _helper_main; _helper_main()')


def _helper_main():
    """Entry of the helper process: keep the protocol off fds 0-2, preload, serve."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    proto_in, proto_out = os.dup(0), os.dup(1)
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):  # C libraries print: never into the protocol or the caller's
        os.dup2(devnull, fd)  # output and one-line errors
    _preload(_PRELOAD)
    _serve(proto_in, proto_out)


class _Helper:
    """The parent's handle on its reader helper, started on first use, restarted after a
    failure (a helper that dies or stops answering is killed with its children)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.process = None
        self.owner = os.getpid()

    def start(self):
        if self.owner != os.getpid():  # a forked copy of the parent: the helper is not ours
            self.process, self.owner = None, os.getpid()
        if self.process is not None and self.process.poll() is None:
            return self.process
        self.process = subprocess.Popen(
            [sys.executable, '-c', _BOOT, json.dumps(sys.path)], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0, close_fds=True,
            start_new_session=True)  # its own group: a terminal's Ctrl-C goes to the parent
        if self.process.stdout is not None:
            _widen_pipe(self.process.stdout.fileno())
        return self.process

    def stop(self):
        if self.owner != os.getpid():
            return
        process, self.process = self.process, None
        if process is not None and process.poll() is None:
            try:
                os.killpg(process.pid, signal.SIGKILL)
            except ProcessLookupError:  # pragma: no cover - it just exited
                pass
            process.wait()
        if process is not None:
            process.stdin.close()
            process.stdout.close()

    def call(self, func, path, parts, timeout_s, preload=(), warm_up=None, warm=()):
        """Send one request and wait for each part's (fate, received answer); a helper that
        died before it answered (it had died since the last call) is replaced and the
        request sent once more."""
        request = json.dumps({'func': _qualified(func), 'path': path,
                              'parts': [list(args) for args in parts], 'cwd': os.getcwd(),
                              'timeout_s': float(timeout_s), 'preload': list(preload),
                              'warm_up': None if warm_up is None else _qualified(warm_up),
                              'warm': list(warm)}).encode()
        with self.lock:
            for attempt in (1, 2):
                try:
                    process = self.start()
                except OSError as exc:  # no memory or processes left
                    raise ReaderFailedError(f'{path}: cannot start the reader process '
                                            f'({exc.strerror})') from None
                deadline = time.monotonic() + timeout_s + _HELPER_SLACK_S
                try:
                    _write_frame(process.stdin.fileno(), request)
                    replies = []
                    for _ in parts:
                        received = _receive(_Stream(process.stdout.fileno(), deadline))
                        fate = json.loads(_read_frame(process.stdout.fileno(), deadline))
                        replies.append((fate, received))
                    return replies
                except TimeoutError:
                    self.stop()
                    raise ReaderFailedError(
                        f'{path}: reading took longer than {timeout_s:g} s; the reader was '
                        'stopped') from None
                except (EOFError, OSError, ValueError):
                    self.stop()
                    if attempt == 2:
                        raise ReaderFailedError(
                            f'{path}: the reader process failed') from None
                except BaseException:  # KeyboardInterrupt: stop the read, let it through
                    self.stop()
                    raise
        raise AssertionError('unreachable')  # pragma: no cover


_helper = _Helper()
atexit.register(_helper.stop)


def _qualified(func: Callable) -> str:
    return f'{func.__module__}:{func.__qualname__}'


def run_isolated(func: Callable[..., tuple[dict, dict]], path: str, *args: Any,
                 timeout_s: float = READ_TIMEOUT_S, isolated: bool = True,
                 preload: Sequence[str] = (), warm_up: Callable[[list], None] | None = None
                 ) -> tuple[dict, dict]:
    """Call ``func(path, *args)`` in a child process and return its ``(meta, arrays)``.

    The child is forked from a helper process (started on first use with this interpreter,
    numpy and the ``preload`` libraries imported once), so each call starts in milliseconds
    and inherits no state of this process (threads, ROS). Only JSON and raw float64 bytes
    come back, read straight into the arrays (no copy of the whole answer).

    Parameters
    ----------
    func : callable
        A function of a ``wind_ingest`` module, returning ``(meta, arrays)``: a JSON dict
        and a dict of name -> numpy array (sent as float64); it raises ForecastFileError on a
        bad file. Its arguments must be JSON values.
    path : str
        The file it reads, named by every error (relative paths resolve in this process's
        working directory).
    timeout_s : float
        Longest the child may take [s]; then it is killed.
    isolated : bool
        False calls ``func`` in this process (trusted files only: a C library crash then
        takes the process with it).
    preload : sequence of str
        Modules (the decoding library) the helper imports once, before it forks the child.
    warm_up : callable, optional
        A function of a ``wind_ingest`` module that the helper calls with the list that
        ``func``'s meta names under ``warm`` (the key is taken out of the meta), after a
        child that answered; it loads, in the helper, what the next children would each
        load again (decoding tables), checks the items itself and must not raise.

    Returns
    -------
    (dict, dict)
        ``meta`` and the arrays (read-only).

    Raises
    ------
    ForecastFileError
        What ``func`` raised, or a one-line message for any other exception in the child.
    ReaderFailedError
        When the child died by a signal (``PATH: the reader process died of SIGSEGV ...``),
        exited without an answer, or ran past ``timeout_s``.
    """
    return run_isolated_parts(func, path, [args], timeout_s=timeout_s, isolated=isolated,
                              preload=preload, warm_up=warm_up)[0]


def run_isolated_parts(func: Callable[..., tuple[dict, dict]], path: str,
                       parts: Sequence[Sequence[Any]], *, timeout_s: float = READ_TIMEOUT_S,
                       isolated: bool = True, preload: Sequence[str] = (),
                       warm_up: Callable[[list], None] | None = None, warm: Sequence[Any] = ()
                       ) -> list[tuple[dict, dict]]:
    """Call ``func(path, *args)`` for each ``args`` of ``parts``, each in a child process of
    its own, all at once (the parts of one file on several cores); as :func:`run_isolated`.

    Parameters
    ----------
    parts : sequence of argument lists
        One child each; their answers come back in this order.
    func, path, isolated, preload, warm_up
        As :func:`run_isolated`; without isolation the parts run one after the other here.
    timeout_s : float
        Longest all the children together may take [s]; then they are killed.
    warm : sequence of JSON values
        Passed to ``warm_up`` in the helper before it forks the children, so that they do
        not each load what it loads (the GRIB backend: ``(edition, centre)`` pairs).

    Returns
    -------
    list of (dict, dict)
        ``(meta, arrays)`` of each part.

    Raises
    ------
    ForecastFileError, ReaderFailedError
        As :func:`run_isolated`, for the first part (in order) that failed.
    """
    if not parts:
        return []
    if not isolated:
        return [func(path, *args) for args in parts]
    results = []
    for fate, received in _helper.call(func, path, parts, timeout_s, preload, warm_up, warm):
        code = fate.get('exit')
        if fate.get('error'):
            raise ReaderFailedError(
                f'{path}: cannot start the reader process ({fate["error"]})')
        if fate.get('timed_out'):
            raise ReaderFailedError(
                f'{path}: reading took longer than {timeout_s:g} s; the reader was stopped')
        if isinstance(code, int) and code < 0:
            raise ReaderFailedError(
                f'{path}: the reader process died of {_signal_name(-code)} (a corrupt file '
                'crashed the decoding library)')
        if code != 0 or received[0] == 'none':
            raise ReaderFailedError(
                f'{path}: the reader process exited with status {code} without an answer')
        results.append(_unframe(received, path))
    return results


def _signal_name(number: int) -> str:
    try:
        return signal.Signals(number).name
    except ValueError:
        return f'signal {number}'

