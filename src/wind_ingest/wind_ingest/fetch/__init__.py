"""Download forecast runs into the watched directory: ``python -m wind_ingest fetch``.

A ground station gets each new run from its source with the source's own, well-kept client,
and fetches only what its plans need: the parameters (u, v and t by default) at the pressure
levels, the steps, the members, by HTTP range requests of the fields an index file lists.

- ``ecmwf`` (IFS, ``oper``) and ``ecmwf-ens`` (ENS, ``enfo``: control 0 and members 1-50):
  ECMWF open data through ``ecmwf-opendata`` (``Client(source=URL)``), which reads the
  ``.index`` file beside each GRIB file (JSON lines with ``_offset``/``_length`` per field)
  and asks for the wanted fields' byte ranges. The data are CC BY 4.0: attribute ECMWF.
- ``gfs`` and ``gefs`` (GEFS: control 0 and members 1-30): NOAA's files through
  ``herbie-data``, which reads the wgrib2 inventory (``.idx``: one line per field with its
  first byte) and asks for the byte ranges of the lines its search matches. The mirror is
  a Herbie model template (``wind_ingest.fetch.clients._herbie_template``): the source's
  own template with its URL moved to the base URL, laid out as the AWS open-data bucket is.

Files arrive whole (global fields: no source crops). With an area, each field is cropped
with ecCodes to the nodes that enclose it, as :func:`wind_ingest.grids.crop_indices` crops
(the reader's own rule), and re-packed (simple packing, the source's bits per value, so a
value moves by at most half the source's packing step): the watched directory then holds
only the area and the ingest decodes a sixteenth of a global field for a North Atlantic
plan. Without an area the fields are kept as the source packed them.

**Atomic runs.** A run is one GRIB file, ``DIR/<source>-<YYYYmmddTHH>Z.grib2``, every step,
member, level and parameter of the plan. It is built in a hidden temporary directory in
``DIR`` (``.wind_ingest-fetch-<pid>-*``), each piece checked as it comes (GRIB, of the run,
the expected fields, once each), checked again whole by the package's reader, then renamed
into place; then the marker ``<file>.done``, listing the file, is written under a hidden
``.part`` name and renamed: the watched directory's rule
(:mod:`wind_ingest.watch`). Anything that goes wrong (an error page instead of GRIB, a
download that stops halfway, a missing step or field, no answer within ``timeout_s``) is one
line naming the run, the step and what came against what was expected; the temporary
directory is removed, and the runs already in ``DIR`` are left as they were: the last good
forecast stays the newest complete one.

The downloads run in a child process with a deadline (the clients set no timeout of their
own), which also keeps their progress bars and banners off the terminal. A lock file keeps
two fetches from writing one directory at once; temporary directories of a fetch that was
killed are removed by the next. After a new run is in place, runs of the same source beyond
the newest ``keep`` are removed (file and marker), never the run just fetched: an older run
asked for by name (``--run``) stays beside the ``keep`` newer ones until the next fetch.

The package: :mod:`~wind_ingest.fetch.plan` (sources, the plan and its parsers, run names),
:mod:`~wind_ingest.fetch.clients` (the two clients behind one interface, and how their
failures are named), :mod:`~wind_ingest.fetch.download` (the download process: pieces
checked, cropped, appended) and this module (the lock, the deadline, the check, the
commit).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from wind_ingest.errors import FetchError, ForecastFileError
from wind_ingest.fetch.plan import (
    DEFAULT_PARAMS,
    LATEST_LOOKBACK_H,
    MARKER_SUFFIX,
    PARAMS,
    SOURCES,
    FetchPlan,
    Source,
    _complete_runs,
    parse_hours,
    parse_levels,
    parse_members,
    parse_run,
    run_file_name,
)
from wind_ingest.times import iso_z

__all__ = ['DEFAULT_KEEP', 'DEFAULT_PARAMS', 'DEFAULT_RETRIES', 'DEFAULT_RETRY_WAIT_S',
           'DEFAULT_TIMEOUT_S', 'LATEST_LOOKBACK_H', 'LOCK_NAME', 'MARKER_SUFFIX', 'PARAMS',
           'SOURCES', 'TEMP_PREFIX', 'FetchPlan', 'FetchResult', 'Source', 'fetch',
           'parse_hours', 'parse_levels', 'parse_members', 'parse_run', 'run_file_name']

#: Longest a whole fetch (every request of a run) may take [s].
DEFAULT_TIMEOUT_S = 3600.0

#: Tries after the first of a piece that failed short of a definite answer (an HTTP error
#: other than 404, a broken connection, an error page).
DEFAULT_RETRIES = 2

#: Wait before each retry [s].
DEFAULT_RETRY_WAIT_S = 30.0

#: Runs of a source kept in the directory; older ones are removed after a new one is in.
DEFAULT_KEEP = 4

#: Prefix of the hidden temporary directories of a fetch in progress.
TEMP_PREFIX = '.wind_ingest-fetch-'

LOCK_NAME = '.wind_ingest-fetch.lock'



@dataclass(frozen=True)
class FetchResult:
    """What a fetch did."""

    #: The run file (whether fetched now or already there); None where nothing was fetched.
    path: Path | None
    marker: Path | None
    run: datetime | None
    n_fields: int = 0
    #: Bytes of GRIB the source sent (before any crop).
    downloaded_bytes: int = 0
    #: Why nothing was fetched (the run is already complete, or older than the newest);
    #: None where a run was fetched.
    skipped: str | None = None
    #: Older runs removed (``keep``).
    removed: tuple[Path, ...] = ()



# -- the parent: lock, child with a deadline, verification, commit -------------------------

def fetch(plan: FetchPlan, directory: str | os.PathLike, *,
          timeout_s: float = DEFAULT_TIMEOUT_S, retries: int = DEFAULT_RETRIES,
          retry_wait_s: float = DEFAULT_RETRY_WAIT_S, keep: int = DEFAULT_KEEP,
          force: bool = False, note: Callable[[str], None] | None = None) -> FetchResult:
    """Download the run a plan names into ``directory``, atomically (see the module).

    Parameters
    ----------
    plan : FetchPlan
        Source, run (None: the newest published with every step), steps, levels,
        parameters, members, area, base URL.
    directory : path
        The watched directory; it must exist and be writable.
    timeout_s : float
        Longest the whole download may take [s]; then it is stopped and nothing is written.
    retries : int
        Tries after the first of a piece that failed short of a definite answer.
    retry_wait_s : float
        Wait before each retry [s].
    keep : int
        Runs of the source kept after a new one is in place; 0 keeps all.
    force : bool
        Fetch even when the run is already complete in the directory.
    note : callable, optional
        Called with a line per piece fetched (progress).

    Returns
    -------
    FetchResult

    Raises
    ------
    FetchError
        One line: the directory unusable or locked by another fetch, no run published, an
        error answer, a download that stopped halfway, a missing step or field, the deadline
        passed. Nothing is left in the directory but what was there.
    """
    directory = Path(directory)
    if not 1.0 <= timeout_s <= 7 * 86400:
        raise FetchError(f'timeout {timeout_s!r} s, expected 1 to 604800 s')
    if not 0 <= retries <= 100 or not 0.0 <= retry_wait_s <= 3600.0:
        raise FetchError(f'retries {retries!r}, retry wait {retry_wait_s!r} s: expected 0..100 '
                         'and 0..3600 s')
    if keep < 0:
        raise FetchError(f'keep {keep!r}, expected >= 0 (0 keeps every run)')
    now = datetime.now(UTC)
    if plan.run is not None and plan.run > now:
        raise FetchError(f'run {iso_z(plan.run)} is in the future (now {iso_z(now)}), expected '
                         'a run already made')
    try:
        st = directory.stat()
    except OSError as exc:
        raise FetchError(f'{directory}: {exc.strerror} (the watched directory must exist)'
                         ) from None
    if not directory.is_dir():
        raise FetchError(f'{directory}: not a directory, expected the watched directory')
    if not os.access(directory, os.W_OK | os.X_OK):
        raise FetchError(f'{directory}: not writable (mode {st.st_mode & 0o777:o})')
    with _locked(directory):
        _sweep(directory)
        temp = Path(tempfile.mkdtemp(prefix=f'{TEMP_PREFIX}{os.getpid()}-', dir=directory))
        try:
            answer = _run_child(plan, directory, temp, timeout_s=timeout_s, retries=retries,
                                retry_wait_s=retry_wait_s, force=force, note=note)
            run = datetime.fromisoformat(answer['run'])
            final = directory / run_file_name(plan.source, run)
            marker = final.with_name(final.name + MARKER_SUFFIX)
            if answer.get('skipped'):
                have = final if final.exists() else None
                return FetchResult(have, marker if have else None, run,
                                   skipped=answer['skipped'])
            built = Path(answer['temp'])
            _verify(built, plan, run, final.name)
            _commit(built, final, marker)
            removed = _prune(directory, plan.source, keep, run)
            return FetchResult(final, marker, run, n_fields=answer['fields'],
                               downloaded_bytes=answer['bytes'], removed=removed)
        finally:
            shutil.rmtree(temp, ignore_errors=True)



@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """Hold ``DIR/.wind_ingest-fetch.lock`` (flock) for the fetch; refuse if another holds
    it."""
    path = directory / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        raise FetchError(f'{path}: cannot open the lock file ({exc.strerror})') from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise FetchError(f'{path}: cannot lock ({exc.strerror})') from None
            holder = os.pread(fd, 32, 0).decode('ascii', 'replace').strip() or '?'
            raise FetchError(f'{directory}: another fetch (pid {holder}) is writing it; try '
                             'again when it is done') from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f'{os.getpid()}\n'.encode(), 0)
        yield
    finally:
        os.close(fd)



def _sweep(directory: Path) -> None:
    """Remove the temporary directories of fetches whose process is gone."""
    for entry in os.scandir(directory):
        if not entry.name.startswith(TEMP_PREFIX):
            continue
        pid = entry.name[len(TEMP_PREFIX):].split('-', 1)[0]
        alive = True
        if pid.isdigit():
            try:
                os.kill(int(pid), 0)
            except ProcessLookupError:
                alive = False
            except PermissionError:
                pass
        if not alive:
            shutil.rmtree(entry.path, ignore_errors=True)



def _run_child(plan: FetchPlan, directory: Path, temp: Path, *, timeout_s: float,
               retries: int, retry_wait_s: float, force: bool,
               note: Callable[[str], None] | None) -> dict:
    """Run :func:`_child` in a forked process; its answer, or a FetchError."""
    from wind_ingest.fetch.download import _child
    ctx = multiprocessing.get_context('fork')
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, name='wind_ingest-fetch', daemon=True,
                        args=(send, plan, str(directory), str(temp), retries, retry_wait_s,
                              force))
    deadline = time.monotonic() + timeout_s
    child.start()
    send.close()
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0 or not receive.poll(left):
                if time.monotonic() < deadline:
                    continue
                raise FetchError(f'{plan.source}: no complete answer within {timeout_s:g} s '
                                 '(timeout); stopped, nothing written')
            try:
                kind, payload = receive.recv()
            except (EOFError, OSError):
                child.join(timeout=10)
                code = child.exitcode
                how = (f'was killed by signal {-code}' if code is not None and code < 0
                       else f'exited with code {code}')
                raise FetchError(f'{plan.source}: the download process {how} before it '
                                 'answered; nothing written') from None
            if kind == 'note':
                if note is not None:
                    note(payload)
            elif kind == 'error':
                raise FetchError(payload)
            else:
                return payload
    finally:
        receive.close()
        if child.is_alive():
            child.kill()
        child.join(timeout=30)



def _verify(path: Path, plan: FetchPlan, run: datetime, name: str) -> None:
    """Read the built file with the package's GRIB reader (in its sandbox): every expected
    field, once, of the run."""
    from wind_ingest.backends.grib import scan_grib
    try:
        fields = scan_grib(path)
    except ForecastFileError as exc:
        raise FetchError(f'{name}: the file built does not read back ({exc})') from None
    seen = set()
    for info in fields:
        if info['run'] != run:
            raise FetchError(f'{name}: a field of run {iso_z(info["run"])}, expected '
                             f'{iso_z(run)}')
        step = int(round((info['valid'] - info['run']).total_seconds() / 3600.0))
        seen.add((info['shortName'], int(info['level']), int(info['number']), step))
    expected = plan.expected()
    if seen != expected or len(fields) != len(expected):
        raise FetchError(f'{name}: the file built holds {len(fields)} fields '
                         f'({len(seen)} distinct), expected the {len(expected)} of the plan')



def _commit(built: Path, final: Path, marker: Path) -> None:
    """Rename the run into place, then its marker (written as a hidden ``.part``)."""
    _fsync(built)
    os.replace(built, final)
    part = final.with_name(f'.{marker.name}.part')
    with open(part, 'w', encoding='utf-8') as f:
        f.write(final.name + '\n')
        f.flush()
        os.fsync(f.fileno())
    os.replace(part, marker)
    _fsync_dir(final.parent)



def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)



def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:  # pragma: no cover - a directory we just wrote into
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse fsync of a directory
        pass
    finally:
        os.close(fd)



def _prune(directory: Path, source: str, keep: int, fetched: datetime) -> tuple[Path, ...]:
    """Remove complete runs of ``source`` beyond the newest ``keep`` (marker first), never
    the run ``fetched`` just now: an older run asked for by name stays, beside the ``keep``
    newer ones, until a newer fetch prunes it."""
    if keep <= 0:
        return ()
    runs = sorted(_complete_runs(directory, source).items())
    removed = []
    for run, path in runs[:-keep]:
        if run == fetched:
            continue
        for victim in (path.with_name(path.name + MARKER_SUFFIX), path):
            with contextlib.suppress(FileNotFoundError):
                victim.unlink()
        removed.append(path)
    return tuple(removed)
