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
  a Herbie model template of this module (:func:`_herbie_template`): the source's own
  template with its URL moved to the base URL, laid out as the AWS open-data bucket is.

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
the newest ``keep`` are removed (file and marker).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import json
import logging
import multiprocessing
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from wind_ingest.errors import EnsembleError, FetchError, ForecastFileError
from wind_ingest.grids import Area
from wind_ingest.times import iso_z, parse_time

__all__ = ['DEFAULT_KEEP', 'DEFAULT_RETRIES', 'DEFAULT_RETRY_WAIT_S', 'DEFAULT_TIMEOUT_S',
           'MARKER_SUFFIX', 'PARAMS', 'SOURCES', 'FetchPlan', 'FetchResult', 'Source', 'fetch',
           'parse_hours', 'parse_levels', 'parse_members', 'parse_run', 'run_file_name']

#: The watched directory's marker ending (:data:`wind_ingest.watch.MARKER_SUFFIX`).
MARKER_SUFFIX = '.done'
#: Longest a whole fetch (every request of a run) may take [s].
DEFAULT_TIMEOUT_S = 3600.0
#: Tries after the first of a piece that failed short of a definite answer (an HTTP error
#: other than 404, a broken connection, an error page).
DEFAULT_RETRIES = 2
#: Wait before each retry [s].
DEFAULT_RETRY_WAIT_S = 30.0
#: Runs of a source kept in the directory; older ones are removed after a new one is in.
DEFAULT_KEEP = 4
#: How far back ``latest`` looks for a published run [h].
LATEST_LOOKBACK_H = 48
#: Prefix of the hidden temporary directories of a fetch in progress.
TEMP_PREFIX = '.wind_ingest-fetch-'
LOCK_NAME = '.wind_ingest-fetch.lock'
_LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class Source:
    """A forecast source: its client, members, run cycle and longest step."""

    name: str
    #: The package that downloads it: ``ecmwf-opendata`` or ``herbie-data``.
    client: str
    label: str
    #: Member numbers of an ensemble (control 0 first); empty for a deterministic model.
    members: tuple[int, ...]
    #: Hours between runs (runs at 00, 06, 12, 18 UTC).
    cycle_h: int
    max_step_h: int
    #: The default product: ECMWF's resolution, Herbie's product name.
    product: str
    #: The ``stream`` of ECMWF open data; Herbie's model template for NOAA.
    stream: str

    @property
    def ensemble(self) -> bool:
        return bool(self.members)


SOURCES: dict[str, Source] = {s.name: s for s in (
    Source('ecmwf', 'ecmwf-opendata', 'ECMWF IFS open data', (), 6, 360, '0p25', 'oper'),
    Source('ecmwf-ens', 'ecmwf-opendata', 'ECMWF ENS open data', tuple(range(51)), 6, 360,
           '0p25', 'enfo'),
    Source('gfs', 'herbie-data', 'NOAA GFS', (), 6, 384, 'pgrb2.0p25', 'gfs'),
    Source('gefs', 'herbie-data', 'NOAA GEFS', tuple(range(31)), 6, 840, 'atmos.5', 'gefs'),
)}

#: The parameters a plan may ask for: ecCodes/ECMWF short name -> wgrib2 name (NOAA).
PARAMS = {'u': 'UGRD', 'v': 'VGRD', 't': 'TMP', 'gh': 'HGT'}
DEFAULT_PARAMS = ('u', 'v', 't')
#: The AWS open-data buckets of NOAA's models: a mirror's base URL replaces these.
_AWS = {'gfs': 'https://noaa-gfs-bdp-pds.s3.amazonaws.com',
        'gefs': 'https://noaa-gefs-pds.s3.amazonaws.com'}

_HOURS = re.compile(r'^(\d+)(?:-(\d+)(?:/(\d+))?)?$')


def _spans(text: str, what: str, unit: str, example: str) -> list[int]:
    """Integers of ``'0,6,12'``, ``'0-48/6'`` (from, to, by) or a mix, in the given order."""
    values: list[int] = []
    for item in str(text).replace(' ', '').split(','):
        m = _HOURS.match(item)
        if not m:
            raise FetchError(f'{what} {text!r}, expected {unit} as a list or ranges such as '
                             f'{example}')
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        by = int(m.group(3)) if m.group(3) is not None else 1
        if last < first or by < 1:
            raise FetchError(f'{what} {item!r}: a range FROM-TO/BY needs TO >= FROM and BY '
                             '>= 1')
        if (last - first) // by > 10_000:
            raise FetchError(f'{what} {item!r} spans {(last - first) // by + 1} values, '
                             'expected at most 10001')
        values.extend(range(first, last + 1, by))
    return values


def parse_hours(text: str) -> tuple[int, ...]:
    """Forecast steps [h] from ``'0,6,12'`` or ``'0-48/6'`` (or ``'0-24/3,30-48/6'``):
    sorted, each once."""
    return tuple(sorted(set(_spans(text, 'steps', 'hours', '0-48/6 or 0,6,12'))))


def parse_levels(text: str) -> tuple[int, ...]:
    """Pressure levels [hPa] from ``'250,300'`` (or ranges): sorted, each once."""
    return tuple(sorted(set(_spans(text, 'levels', 'hPa', '200,250,300'))))


def parse_members(text: str) -> tuple[int, ...] | None:
    """Member numbers from ``'all'`` (None), ``'0-10'`` or ``'0,3,7'`` (0 is the control)."""
    if str(text).strip().lower() == 'all':
        return None
    return tuple(sorted(set(_spans(text, 'members', 'member numbers', '0-10 or all'))))


def parse_run(text: str | datetime | None) -> datetime | None:
    """A run (reference) time from ISO 8601 (UTC without a zone), or None for ``latest``."""
    if text is None or (isinstance(text, str) and text.strip().lower() == 'latest'):
        return None
    try:
        return parse_time(text, 'run')
    except EnsembleError as exc:
        raise FetchError(f'{exc} (or latest)') from None


@dataclass(frozen=True)
class FetchPlan:
    """What to fetch: a source's run, its steps, levels, parameters, members, area.

    Validated on creation; every problem is a :class:`FetchError` of one line.
    """

    #: A key of :data:`SOURCES`.
    source: str
    #: The steps [h] (from the run).
    steps_h: tuple[int, ...]
    #: Pressure levels [hPa].
    levels_hpa: tuple[int, ...]
    #: The run (reference) time, UTC; None: the newest the source has published with every
    #: step of the plan.
    run: datetime | None = None
    #: Short names, of :data:`PARAMS`.
    params: tuple[str, ...] = DEFAULT_PARAMS
    #: Member numbers of an ensemble (0 the control); None: all of the source's.
    members: tuple[int, ...] | None = None
    #: Crop every field to the nodes enclosing this area; None: whole fields.
    area: Area | None = None
    #: A mirror (or the test server) laid out as the source is; None: the source itself.
    base_url: str | None = None
    #: The source's product (ECMWF resolution, Herbie product); None: :attr:`Source.product`.
    product: str | None = None

    def __post_init__(self):
        spec = SOURCES.get(self.source)
        if spec is None:
            raise FetchError(f'source {self.source!r}, expected one of {", ".join(SOURCES)}')
        if not self.steps_h:
            raise FetchError('no steps, expected at least one forecast step [h]')
        bad = [s for s in self.steps_h if not 0 <= s <= spec.max_step_h]
        if bad:
            raise FetchError(f'step {bad[0]} h, expected 0..{spec.max_step_h} h for '
                             f'{self.source}')
        if not self.levels_hpa:
            raise FetchError('no levels, expected at least one pressure level [hPa]')
        bad = [v for v in self.levels_hpa if not 1 <= v <= 1100]
        if bad:
            raise FetchError(f'level {bad[0]} hPa, expected 1..1100 hPa')
        if not self.params:
            raise FetchError(f'no parameters, expected some of {", ".join(PARAMS)}')
        bad_p = [p for p in self.params if p not in PARAMS]
        if bad_p:
            raise FetchError(f'parameter {bad_p[0]!r}, expected some of {", ".join(PARAMS)}')
        if self.members is not None:
            if not spec.ensemble:
                raise FetchError(f'{self.source} is not an ensemble: --members is for '
                                 f'{", ".join(n for n, s in SOURCES.items() if s.ensemble)}')
            bad = [m for m in self.members if m not in spec.members]
            if bad or not self.members:
                raise FetchError(f'member {bad[0] if bad else "(none)"}, expected '
                                 f'{spec.members[0]}..{spec.members[-1]} for {self.source} '
                                 '(0 is the control)')
        if self.run is not None:
            run = self.run
            if run.tzinfo is None:
                raise FetchError(f'run {run.isoformat()} has no time zone, expected UTC')
            if run.minute or run.second or run.microsecond or run.hour % spec.cycle_h:
                hours = ', '.join(f'{h:02d}' for h in range(0, 24, spec.cycle_h))
                raise FetchError(f'run {iso_z(run)}: {self.source} runs at {hours} UTC')
        if self.base_url is not None and not re.match(r'^https?://[^\s/]+', self.base_url):
            raise FetchError(f'base URL {self.base_url!r}, expected http://HOST[:PORT][/PATH] '
                             'or https://...')

    @property
    def spec(self) -> Source:
        return SOURCES[self.source]

    @property
    def member_numbers(self) -> tuple[int, ...]:
        """The members fetched: ``(0,)`` for a deterministic model (ecCodes' number)."""
        if not self.spec.ensemble:
            return (0,)
        return self.members if self.members is not None else self.spec.members

    def expected(self) -> set[tuple[str, int, int, int]]:
        """Every field of a run: (short name, level [hPa], member, step [h])."""
        return {(p, lev, m, s) for p in self.params for lev in self.levels_hpa
                for m in self.member_numbers for s in self.steps_h}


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


def run_file_name(source: str, run: datetime) -> str:
    """``gfs-20261219T00Z.grib2``: the file of a run in the watched directory."""
    return f'{source}-{run.astimezone(UTC):%Y%m%dT%H}Z.grib2'


_RUN_NAME = re.compile(r'^(?P<source>[a-z-]+)-(?P<run>\d{8}T\d{2})Z\.grib2$')


def _complete_runs(directory: Path, source: str) -> dict[datetime, Path]:
    """The runs of ``source`` in ``directory`` that have their marker."""
    runs = {}
    for entry in os.scandir(directory):
        m = _RUN_NAME.match(entry.name)
        if m and m.group('source') == source and (directory /
                                                  (entry.name + MARKER_SUFFIX)).is_file():
            runs[datetime.strptime(m.group('run'), '%Y%m%dT%H').replace(tzinfo=UTC)] = \
                directory / entry.name
    return runs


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
            removed = _prune(directory, plan.source, keep)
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


def _prune(directory: Path, source: str, keep: int) -> tuple[Path, ...]:
    """Remove complete runs of ``source`` beyond the newest ``keep`` (marker first)."""
    if keep <= 0:
        return ()
    runs = sorted(_complete_runs(directory, source).items())
    removed = []
    for _, path in runs[:-keep]:
        for victim in (path.with_name(path.name + MARKER_SUFFIX), path):
            with contextlib.suppress(FileNotFoundError):
                victim.unlink()
        removed.append(path)
    return tuple(removed)


# -- the child: resolve the run, download piece by piece, check, crop -----------------------

class _Piece:
    """One request of a client: a step's fields of some members."""

    def __init__(self, label: str, step: int, members: tuple[int, ...], **request: Any):
        self.label, self.step, self.members, self.request = label, step, members, request


class _Failure(Exception):
    """A piece that failed: the line to report, and whether another try may succeed."""

    def __init__(self, text: str, transient: bool):
        super().__init__(text)
        self.transient = transient


def _child(send, plan: FetchPlan, directory: str, temp: str, retries: int,
           retry_wait_s: float, force: bool) -> None:
    """The download process: answers ``('done', {...})`` or ``('error', line)``."""
    import sys
    import warnings
    sys.stdout = sys.stderr = io.StringIO()  # the clients' banners and progress bars
    logging.disable(logging.CRITICAL)
    warnings.simplefilter('ignore')
    parent = os.getppid()

    def note(text: str) -> None:
        if os.getppid() != parent:  # the fetch that started us is gone: stop
            os._exit(1)
        send.send(('note', text))

    try:
        answer = _fetch_in_child(plan, Path(directory), Path(temp), retries, retry_wait_s,
                                 force, note)
        send.send(('done', answer))
    except FetchError as exc:
        send.send(('error', str(exc)))
    except Exception as exc:  # noqa: BLE001 - a client's own failure, reported in one line
        send.send(('error', f'{plan.source}: {type(exc).__name__}: {_first_line(exc)}'))
    finally:
        send.close()


def _first_line(exc: BaseException, most: int = 300) -> str:
    text = str(exc).strip().splitlines()
    line = text[0] if text else ''
    return line if len(line) <= most else line[:most] + '...'


def _fetch_in_child(plan: FetchPlan, directory: Path, temp: Path, retries: int,
                    retry_wait_s: float, force: bool, note: Callable[[str], None]) -> dict:
    client: _Client = (_Ecmwf(plan, temp) if plan.spec.client == 'ecmwf-opendata'
                       else _Noaa(plan, temp))
    run = plan.run
    complete = _complete_runs(directory, plan.source)
    if run is None:
        run = client.latest()
        newest = max(complete, default=None)
        if newest is not None and run < newest and not force:
            return {'run': run.isoformat(), 'skipped':
                    f'the newest run {plan.source} has published with steps up to '
                    f'{max(plan.steps_h)} h ({iso_z(run)}) is older than the newest in '
                    f'{directory} ({iso_z(newest)}); nothing fetched'}
    if run in complete and not force:
        have = _fields_of(complete[run])
        if have == plan.expected():
            return {'run': run.isoformat(), 'skipped':
                    f'{complete[run].name} is complete with the {len(have)} fields of the '
                    'plan; nothing fetched (--force fetches again)'}
    out_path = temp / run_file_name(plan.source, run)
    expected = plan.expected()
    done: set = set()
    downloaded = 0
    with open(out_path, 'wb') as out:
        for k, piece in enumerate(client.pieces(run)):
            wanted = {key for key in expected if key[3] == piece.step
                      and key[2] in piece.members}
            where = f'{plan.source} run {iso_z(run)} {piece.label}'
            target = temp / f'piece-{k}.grib2'
            for attempt in range(retries + 1):
                start = out.tell()
                try:
                    target.unlink(missing_ok=True)
                    url = client.download(piece, run, target)
                    size = target.stat().st_size if target.exists() else 0
                    got = _copy_fields(target, out, wanted, run, plan.area, url)
                    break
                except _Failure as exc:
                    out.seek(start)
                    out.truncate()
                    if not exc.transient or attempt == retries:
                        tries = f' (after {attempt + 1} tries)' if attempt else ''
                        raise FetchError(f'{where}: {exc}{tries}') from None
                    time.sleep(retry_wait_s)
            target.unlink(missing_ok=True)
            done |= got
            downloaded += size
            note(f'{where}: {len(got)} fields, {size} bytes from {url}')
        missing = expected - done
        if missing:  # pragma: no cover - every piece checks its own fields
            raise FetchError(f'{plan.source} run {iso_z(run)}: {len(missing)} fields missing')
        out.flush()
        os.fsync(out.fileno())
    return {'run': run.isoformat(), 'temp': str(out_path), 'fields': len(done),
            'bytes': downloaded}


def _describe_missing(missing: set, total: int) -> str:
    first = sorted(missing, key=lambda k: (k[3], k[2], k[1], k[0]))[0]
    name, level, member, _ = first
    more = f' and {len(missing) - 1} more' if len(missing) > 1 else ''
    who = f' of member {member}' if member else ''
    return (f'no {name} at {level} hPa{who}{more}: got {total - len(missing)} of the '
            f'{total} fields the plan asks for')


def _grib_messages(path: Path) -> Iterator[Any]:
    """ecCodes handles of the messages of ``path`` (released by the caller's loop)."""
    import eccodes
    with open(path, 'rb') as f:
        while True:
            try:
                h = eccodes.codes_grib_new_from_file(f)
            except eccodes.CodesInternalError as exc:
                raise _Failure(f'the GRIB data stop halfway or are corrupt ({exc}); a '
                               'download that stopped halfway', True) from None
            if h is None:
                return
            try:
                yield h
            finally:
                eccodes.codes_release(h)


def _field_key(h) -> tuple[tuple[str, int, int, int], datetime]:
    import eccodes
    get = eccodes.codes_get
    ref = datetime.strptime(f'{get(h, "dataDate"):08d}{get(h, "dataTime"):04d}',
                            '%Y%m%d%H%M').replace(tzinfo=UTC)
    valid = datetime.strptime(f'{get(h, "validityDate"):08d}{get(h, "validityTime"):04d}',
                              '%Y%m%d%H%M').replace(tzinfo=UTC)
    number = get(h, 'number') if eccodes.codes_is_defined(h, 'number') else 0
    step = int(round((valid - ref).total_seconds() / 3600.0))
    level = get(h, 'level') if get(h, 'typeOfLevel') == 'isobaricInhPa' else -1
    return (str(get(h, 'shortName')), int(level), int(number or 0), step), ref


def _fields_of(path: Path) -> set:
    """The field keys of a run file already in the directory (ours): empty if unreadable."""
    try:
        return {_field_key(h)[0] for h in _grib_messages(path)}
    except (_Failure, OSError, ValueError):
        return set()


def _copy_fields(piece: Path, out, wanted: set, run: datetime, area: Area | None,
                 url: str) -> set:
    """Check a downloaded piece and append its wanted fields (cropped) to ``out``.

    Raises _Failure: not GRIB (an HTML page, text, nothing), GRIB that stops halfway, a field
    of another run, a field twice, wanted fields missing.
    """
    import eccodes
    try:
        with open(piece, 'rb') as f:
            head = f.read(512)
    except FileNotFoundError:
        head = b''
    if not head.startswith(b'GRIB'):
        raise _Failure(_not_grib(head, url), True)
    got: set = set()
    for h in _grib_messages(piece):
        try:
            key, ref = _field_key(h)
            if key not in wanted:
                continue
            if ref != run:
                raise _Failure(f'{key[0]} at {key[1]} hPa is of run {iso_z(ref)}, expected '
                               f'{iso_z(run)} (from {url})', False)
            if key in got:
                raise _Failure(f'{key[0]} at {key[1]} hPa, member {key[2]}, comes twice '
                               f'(from {url})', False)
            got.add(key)
            out.write(_crop_message(eccodes, h, area) if area is not None
                      else eccodes.codes_get_message(h))
        except (eccodes.CodesInternalError, ValueError) as exc:
            raise _Failure(f'GRIB message {len(got) + 1} from {url} is unreadable '
                           f'({type(exc).__name__}: {_first_line(exc, 160)})', True) from None
    missing = wanted - got
    if missing:
        raise _Failure(f'{_describe_missing(missing, len(wanted))}; the index of {url} does '
                       'not list the others', False)
    return got


def _not_grib(head: bytes, url: str) -> str:
    if not head:
        return f'nothing came from {url}, expected GRIB'
    text = head.lstrip().lower()
    if text.startswith((b'<!doctype html', b'<html', b'<?xml', b'<')):
        return f'{url} answered an HTML page, expected GRIB'
    kind = ('text' if all(32 <= b < 127 or b in b'\t\n\r' for b in head[:64])
            else 'binary data')
    return f'{url} answered {kind} that is not GRIB, expected GRIB'


def _crop_message(eccodes, h, area: Area) -> bytes:
    """The message ``h`` cropped to the nodes enclosing ``area``, rows south to north,
    simple packing with the source's bits per value."""
    import numpy as np

    from wind_ingest.grids import crop_indices
    get = eccodes.codes_get
    if get(h, 'gridType') != 'regular_ll':
        raise _Failure(f"grid type {get(h, 'gridType')!r}, expected 'regular_ll' to crop", False)
    ni, nj = get(h, 'Ni'), get(h, 'Nj')
    lat0 = get(h, 'latitudeOfFirstGridPointInDegrees')
    lat1 = get(h, 'latitudeOfLastGridPointInDegrees')
    lon0 = get(h, 'longitudeOfFirstGridPointInDegrees')
    lon1 = get(h, 'longitudeOfLastGridPointInDegrees')
    values = eccodes.codes_get_values(h)
    if values.size != ni * nj:
        raise _Failure(f'{values.size} values for a grid of {nj} x {ni}', False)
    data = values.reshape(ni, nj).T if get(h, 'jPointsAreConsecutive') else \
        values.reshape(nj, ni)
    if get(h, 'iScansNegatively'):
        data, (lon0, lon1) = data[:, ::-1], (lon1, lon0)
    if lon1 < lon0:
        lon1 += 360.0
    lat = np.linspace(lat0, lat1, nj)
    if lat.size > 1 and lat[0] > lat[-1]:
        lat, data = lat[::-1], data[::-1]
    lon = np.linspace(lon0, lon1, ni)
    try:
        rows, cols, new_lat, new_lon = crop_indices(lat, lon, area)
    except EnsembleError as exc:
        raise _Failure(f'{exc} (a {nj} x {ni} grid)', False) from None
    cut = data[rows][:, cols]
    bits = get(h, 'bitsPerValue') or 16
    c = eccodes.codes_clone(h)
    try:
        eccodes.codes_set(c, 'packingType', 'grid_simple')
        for key, value in (('Ni', int(new_lon.size)), ('Nj', int(new_lat.size)),
                           ('iScansNegatively', 0), ('jScansPositively', 1),
                           ('jPointsAreConsecutive', 0),
                           ('latitudeOfFirstGridPointInDegrees', float(new_lat[0])),
                           ('latitudeOfLastGridPointInDegrees', float(new_lat[-1])),
                           ('longitudeOfFirstGridPointInDegrees', float(new_lon[0] % 360.0)),
                           ('longitudeOfLastGridPointInDegrees', float(new_lon[-1] % 360.0)),
                           ('bitsPerValue', int(bits))):
            eccodes.codes_set(c, key, value)
        eccodes.codes_set_values(c, np.ascontiguousarray(cut).ravel())
        return eccodes.codes_get_message(c)
    finally:
        eccodes.codes_release(c)


# -- the clients ---------------------------------------------------------------------------

class _Client:
    def __init__(self, plan: FetchPlan, temp: Path):
        self.plan, self.temp = plan, temp

    def latest(self) -> datetime:  # pragma: no cover - abstract
        raise NotImplementedError

    def pieces(self, run: datetime) -> list[_Piece]:  # pragma: no cover - abstract
        raise NotImplementedError

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        raise NotImplementedError  # pragma: no cover - abstract


def _http_failure(exc: BaseException, url: str | None = None) -> _Failure | None:
    """A requests/urllib3 error as a _Failure (None for other errors)."""
    import requests
    response = getattr(exc, 'response', None)
    request = getattr(exc, 'request', None)
    where = getattr(response, 'url', None) or getattr(request, 'url', None) or url or '?'
    if isinstance(exc, requests.HTTPError) and response is not None:
        code = response.status_code
        if code == 404:
            return _Failure(f'{where} is not on the server (HTTP 404): not published (yet)',
                            False)
        return _Failure(f'{where} answered HTTP {code} {response.reason}, expected 200 or '
                        '206', code >= 500 or code in (408, 429))
    if isinstance(exc, (requests.ConnectionError, requests.exceptions.ChunkedEncodingError,
                        requests.Timeout)):
        return _Failure(f'{where} broke off {_broken(exc)}: a download that stopped halfway',
                        True)
    return None


def _broken(exc: BaseException) -> str:
    """How a connection broke off: ``after 256 of 512 bytes`` where urllib3 says so."""
    m = re.search(r'IncompleteRead\((\d+) bytes read, (\d+) more expected\)', str(exc))
    if m:
        got, more = int(m.group(1)), int(m.group(2))
        return f'after {got} of {got + more} bytes'
    return f'({_first_line(exc, 160)})'


def _probe(url: str, expected: str) -> str | None:
    """What ``url`` answers (one small range request), to name a client's failure against
    what was ``expected`` (``'GRIB'``): an HTTP status, an HTML page, a connection that
    breaks off; None when it answers data."""
    import requests
    try:
        with contextlib.closing(requests.get(url, headers={'Range': 'bytes=0-511'},
                                             timeout=30, stream=True)) as r:
            if r.status_code == 404:
                return f'{url} is not on the server (HTTP 404): not published (yet)'
            if r.status_code not in (200, 206):
                return f'{url} answered HTTP {r.status_code} {r.reason}, expected {expected}'
            head = next(r.iter_content(512), b'')
            if 'html' in r.headers.get('Content-Type', '') or head.lstrip().startswith(b'<'):
                return f'{url} answered an HTML page, expected {expected}'
            if r.status_code == 200 and int(r.headers.get('Content-Length', '0') or 0) > 512:
                return (f'{url} ignores byte ranges (HTTP 200 to a range request), expected '
                        f'206 and {expected}')
    except requests.RequestException as exc:
        return f'{url} broke off {_broken(exc)}: a download that stopped halfway'
    return None


class _Ecmwf(_Client):
    """ECMWF open data through ``ecmwf-opendata``."""

    def __init__(self, plan: FetchPlan, temp: Path):
        super().__init__(plan, temp)
        from ecmwf.opendata import Client
        # One try per request: the retries are this module's, per piece (the client's own
        # default is 500 tries two minutes apart).
        self.client = Client(source=plan.base_url or 'ecmwf', model='ifs',
                             resol=plan.product or plan.spec.product, maximum_retries=1,
                             retry_after=0)

    def _request(self, **extra) -> dict:
        p = self.plan
        return dict(stream=p.spec.stream, param=list(p.params),
                    levelist=[str(v) for v in p.levels_hpa], levtype='pl', **extra)

    def latest(self) -> datetime:
        kind = 'cf' if self.plan.spec.ensemble else 'fc'
        try:
            when = self.client.latest(self._request(type=kind, step=list(self.plan.steps_h)))
        except ValueError:
            raise FetchError(f'{self.plan.source}: no run with every step of the plan (up to '
                             f'{max(self.plan.steps_h)} h) at {self.client.url} in the last '
                             f'{LATEST_LOOKBACK_H} h') from None
        except Exception as exc:  # noqa: BLE001
            failure = _http_failure(exc)
            raise FetchError(f'{self.plan.source}: cannot find the latest run: '
                             f'{failure or _first_line(exc)}') from None
        return when.replace(tzinfo=UTC)

    def pieces(self, run: datetime) -> list[_Piece]:
        out = []
        members = self.plan.member_numbers
        for step in self.plan.steps_h:
            if not self.plan.spec.ensemble:
                out.append(_Piece(f'step {step} h', step, (0,), type='fc'))
                continue
            if 0 in members:
                out.append(_Piece(f'step {step} h, control', step, (0,), type='cf'))
            perturbed = tuple(m for m in members if m)
            if perturbed:
                out.append(_Piece(f'step {step} h, members {_span(perturbed)}', step,
                                  perturbed, type='pf', number=[str(m) for m in perturbed]))
        return out

    def _data_url(self, piece: _Piece, run: datetime) -> str:
        try:  # the client's own URL rule, for the message only
            urls = self.client._get_urls(date=f'{run:%Y%m%d}', time=run.hour,
                                         **self._request(step=piece.step, **piece.request)
                                         ).urls
            return str(urls[0])
        except Exception:  # noqa: BLE001
            return self.client.url

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        try:
            result = self.client.retrieve(date=f'{run:%Y%m%d}', time=run.hour,
                                          target=str(target),
                                          **self._request(step=piece.step, **piece.request))
        except Exception as exc:  # noqa: BLE001 - the client's many kinds, named below
            url = self._data_url(piece, run)
            index = url.rsplit('.', 1)[0] + '.index'
            failure = _http_failure(exc, url)
            if failure is not None and 'broke off' not in str(failure):
                raise failure from None
            for candidate, what in ((index, 'an index of JSON lines'), (url, 'GRIB')):
                problem = _probe(candidate, what)
                if problem and not (failure is not None and 'broke off' in problem):
                    raise _Failure(problem, '404' not in problem) from None
            if failure is not None:
                raise failure from None
            if isinstance(exc, json.JSONDecodeError):
                raise _Failure(f'{index} is not an index of JSON lines ({exc})', True) from None
            if isinstance(exc, ValueError) and 'Cannot find index entries' in str(exc):
                raise _Failure(f'{index} lists none of the fields of the plan', False) from None
            if isinstance(exc, AssertionError):
                raise _Failure(f'the answer from {url} is not the byte ranges asked for '
                               f'({_first_line(exc) or "short or unexpected answer"}): a '
                               'download that stopped halfway', True) from None
            raise _Failure(f'{type(exc).__name__}: {_first_line(exc)} ({url})', True) from None
        urls = result.urls
        first = urls[0][0] if urls and isinstance(urls[0], tuple) else (urls[0] if urls
                                                                        else '?')
        return str(first)


def _span(numbers: Sequence[int]) -> str:
    if len(numbers) > 2 and list(numbers) == list(range(numbers[0], numbers[-1] + 1)):
        return f'{numbers[0]}-{numbers[-1]}'
    return ','.join(str(n) for n in numbers)


_HERBIE_CONFIG = """# written by wind_ingest.fetch: Herbie's defaults, no user templates
[default]
model = "gfs"
fxx = 0
save_dir = "{save_dir}"
overwrite = true
verbose = false
"""


def _import_herbie(temp: Path):
    """Import Herbie with a configuration directory of its own under ``temp`` (Herbie writes
    one on first import, prints a banner, and imports a ``custom_template.py`` it finds
    there): nothing of the user's ``~/.config/herbie`` is read or written. No network."""
    import sys
    if 'herbie' not in sys.modules:
        config = temp / 'herbie-config'
        config.mkdir(parents=True, exist_ok=True)
        (config / 'config.toml').write_text(
            _HERBIE_CONFIG.format(save_dir=str(temp / 'herbie')), encoding='utf-8')
        os.environ['HERBIE_CONFIG_PATH'] = str(config)
        os.environ.pop('HERBIE_SAVE_DIR', None)
    import herbie
    import herbie.models
    return herbie


def _herbie_template(herbie_models, model: str):
    """A Herbie model template (the class ``herbie.models`` holds for each model): the
    source's own template, with its URL on the AWS bucket moved to the base URL that the
    Herbie object carries (``mirror_url``)."""
    base_template = getattr(herbie_models, model)
    aws = _AWS[model]

    class template:  # noqa: N801 - Herbie calls ``<model>.template(self)``
        @staticmethod
        def template(self):
            base_template.template(self)
            url = self.SOURCES['aws']
            self.SOURCES = {'mirror': self.mirror_url.rstrip('/') + url[len(aws):]}
            self.LOCALFILE = url.rsplit('/', 1)[-1]

    return template


class _Noaa(_Client):
    """NOAA GFS/GEFS through ``herbie-data``."""

    def __init__(self, plan: FetchPlan, temp: Path):
        super().__init__(plan, temp)
        herbie = _import_herbie(temp)
        self.herbie = herbie
        self.model = f'wind_ingest_{plan.spec.stream}'
        setattr(herbie.models, self.model, _herbie_template(herbie.models, plan.spec.stream))
        self.base = (plan.base_url or _AWS[plan.spec.stream]).rstrip('/')
        names = '|'.join(PARAMS[p] for p in plan.params)
        levels = '|'.join(str(v) for v in plan.levels_hpa)
        self.search = f':(?:{names}):(?:{levels}) mb:'

    def _herbie(self, run: datetime, step: int, member: int | None):
        kwargs: dict[str, Any] = {}
        if member is not None:
            kwargs['member'] = member
        return self.herbie.Herbie(run.astimezone(UTC).replace(tzinfo=None), model=self.model,
                                  product=self.plan.product or self.plan.spec.product,
                                  fxx=step, mirror_url=self.base, priority=['mirror'],
                                  save_dir=str(self.temp / 'herbie'), overwrite=True,
                                  verbose=False, **kwargs)

    def latest(self) -> datetime:
        cycle = self.plan.spec.cycle_h
        now = datetime.now(UTC)
        start = now.replace(minute=0, second=0, microsecond=0,
                            hour=now.hour - now.hour % cycle)
        member = self.plan.member_numbers[0] if self.plan.spec.ensemble else None
        for k in range(LATEST_LOOKBACK_H // cycle + 1):
            run = start - timedelta(hours=k * cycle)
            try:
                h = self._herbie(run, max(self.plan.steps_h), member)
            except AssertionError:  # Herbie's 'date cannot be in the future', at the hour
                continue
            except Exception as exc:  # noqa: BLE001
                raise FetchError(f'{self.plan.source}: cannot find the latest run: '
                                 f'{type(exc).__name__}: {_first_line(exc)}') from None
            if h.grib is not None and h.idx is not None:
                return run
        raise FetchError(f'{self.plan.source}: no run with every step of the plan (up to '
                         f'{max(self.plan.steps_h)} h) at {self.base} in the last '
                         f'{LATEST_LOOKBACK_H} h')

    def pieces(self, run: datetime) -> list[_Piece]:
        out = []
        for step in self.plan.steps_h:
            if not self.plan.spec.ensemble:
                out.append(_Piece(f'step {step} h', step, (0,)))
                continue
            for m in self.plan.member_numbers:
                out.append(_Piece(f'step {step} h, member {m}', step, (m,), member=m))
        return out

    def download(self, piece: _Piece, run: datetime, target: Path) -> str:
        member = piece.request.get('member')
        try:
            h = self._herbie(run, piece.step, member)
        except Exception as exc:  # noqa: BLE001
            raise _Failure(f'herbie: {type(exc).__name__}: {_first_line(exc)}', False
                           ) from None
        url = str(self.base_url_of(h))
        if h.grib is None or h.idx is None:
            absent, kind = ((url, 'GRIB') if h.grib is None else (url + '.idx',
                                                                  'a wgrib2 index'))
            problem = _probe(absent, kind) or f'{absent} is not on the server (Herbie)'
            raise _Failure(problem, 'not on the server' not in problem)
        try:
            path = h.download(self.search, errors='raise', overwrite=True, verbose=False)
        except Exception as exc:  # noqa: BLE001 - the client's many kinds, named below
            failure = _http_failure(exc.__cause__ or exc, url)
            if failure is None or 'broke off' in str(failure):
                for candidate, what in ((str(h.idx), 'a wgrib2 index'), (url, 'GRIB')):
                    found = _probe(candidate, what)
                    if found and not (failure is not None and 'broke off' in found):
                        raise _Failure(found, '404' not in found) from None
            if failure is not None:
                raise failure from None
            text = _first_line(exc)
            if 'Processing failed' in text or 'Range request' in text:
                raise _Failure(f'{url}: {text}: a download that stopped halfway', True
                               ) from None
            raise _Failure(f'{type(exc).__name__}: {text} ({url})', True) from None
        if path is None or not Path(path).exists():
            raise _Failure(f'{h.idx} lists none of the fields of the plan '
                           f'(search {self.search!r})', False)
        os.replace(path, target)
        return url

    @staticmethod
    def base_url_of(h) -> str:
        return str(h.SOURCES.get('mirror', h.grib))
