"""A watched directory: the newest complete forecast run among the files a download job writes.

A ground station receives a new run every 6 or 12 hours; a download job writes its files
into a directory. :class:`DirectoryWatch` scans that directory (``scan()``, as often as the
caller likes: a rescan re-reads only files whose size or modification time changed) and says
which run to publish: the newest *complete* run, never one still being written, never one
older than the run it last published.

**Which files.** The names in the directory (not below it) that match the glob ``pattern``
(default ``*``), minus hidden names (``.name``) and names ending in ``.done`` (markers),
``.part``, ``.partial``, ``.tmp`` or ``.download`` (downloads in progress); regular files only,
and only files that resolve (symbolic links followed) inside the directory.

**A run** is the files that share one run (reference) time, read from each file's metadata,
never its name: the GRIB ``dataDate``/``dataTime`` (by :func:`wind_ingest.backends.grib.
scan_grib`, no values decoded), the NetCDF ``forecast_reference_time`` (a variable of that
standard name or named ``forecast_reference_time``, ``reference_time`` or ``reftime``, or a
global attribute in ISO 8601: the NetCDF reader's own rule, by its own functions; a NetCDF
file without one is refused, its run being unknown). A file holding several runs (a
reanalysis) is counted in its newest.
Metadata is read in a child process, as every reader of the package does, and cached per
(path, size, modification time); a read that timed out or crashed (a loaded machine) is not
cached, and is tried again at the next scan.

**Complete** (the rule a downloader follows; ``python -m wind_ingest fetch`` does):

1. *Written.* A file is written when a marker says so, or (``completion='settle'``, the
   default) when its size and modification time have not changed for ``settle_s`` seconds
   (seen unchanged by two scans that far apart, or its modification time that old). A
   *marker* is a file whose name ends in ``.done``, not older than the files it marks:
   ``NAME.done`` that is empty marks the file ``NAME``; a non-empty one marks each file
   named on its lines (names relative to the directory). A marker is read only if it is a
   regular file inside the directory (opened without blocking) of at most
   :data:`MARKER_MAX_BYTES`; any other (a FIFO, a link out of the directory, a longer
   file) marks nothing, with a line. With ``completion='marker'`` only
   marked files count; unmarked ones are downloads in progress and are not read.
   *Downloader's rule:* write each file under a name ending in ``.part`` (or one the pattern
   does not match), rename it into place, and when the last file of the run is in place
   write one marker listing every file of the run, itself written as ``.part`` and renamed,
   so that the whole run appears at once.
2. *Readable.* Every written file's metadata reads. While a file is unreadable (corrupt,
   truncated, empty), or (``settle``) still being written, it might belong to any run
   whose files began arriving before it was last modified: no such run is chosen. A file
   last modified before the first file of a run is an older download's, and holds that run
   back no longer (an old corrupt file, left behind, does not stop the station). A file of
   no forecast format at all (its first bytes are neither GRIB nor NetCDF: a text file) is
   skipped with a line and holds back nothing.
3. *Whole.* Every valid time of the run has the same number of members, at least
   ``expect_steps`` valid times and ``expect_members`` members where those are given (> 0).

**Chosen.** The newest complete run, when it is newer than the published one, or the
published run itself when its files changed (a corrected or extended run). An older run
that appears after a newer one was published is ignored, with a line saying so. A run the
caller could not load (:meth:`DirectoryWatch.failed`) is not chosen again until its files
change. Every problem is one line in :attr:`Scan.lines`, naming the file or run.
"""

from __future__ import annotations

import fnmatch
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from wind_ingest.errors import ForecastFileError, IngestError, ReaderFailedError
from wind_ingest.times import times_listing

__all__ = ['COMPLETIONS', 'IGNORED_SUFFIXES', 'MARKER_SUFFIX', 'DirectoryWatch', 'FileMeta',
           'NotAForecastError', 'Run', 'Scan', 'WatchConfig', 'WatchError', 'file_meta',
           'newest_complete_run', 'READER_RETRY_S']

#: How a file is known to be written: its size unchanged for ``settle_s`` (or a marker), or
#: only a marker.
COMPLETIONS = ('settle', 'marker')
#: The name ending of a completion marker.
MARKER_SUFFIX = '.done'
#: Name endings never read as forecast files: markers and downloads in progress.
IGNORED_SUFFIXES = (MARKER_SUFFIX, '.part', '.partial', '.tmp', '.download')
#: How long a file the reader failed on (timed out, crashed) waits before it is read again
#: [s].
READER_RETRY_S = 60.0
#: Largest marker read [bytes]; a longer one marks nothing.
MARKER_MAX_BYTES = 1 << 20


class WatchError(IngestError):
    """A watched directory that cannot be used (missing, not a directory, unreadable)."""


class NotAForecastError(ForecastFileError):
    """A file of no forecast format (its first bytes): skipped, it holds back nothing."""


@dataclass(frozen=True)
class WatchConfig:
    """What to watch and when a run is complete (see the module)."""

    #: The watched directory.
    directory: str
    #: Glob pattern of the forecast files' names (e.g. ``*.grib2``).
    pattern: str = '*'
    #: How long a file's size and modification time must stay unchanged to count as
    #: written [s].
    settle_s: float = 10.0
    #: ``'settle'`` or ``'marker'`` (see :data:`COMPLETIONS`).
    completion: str = 'settle'
    #: Valid times a complete run has at least; 0: not checked.
    expect_steps: int = 0
    #: Members a complete run has at least at every valid time; 0: not checked.
    expect_members: int = 0

    def __post_init__(self):
        if not self.directory:
            raise WatchError('directory is empty, expected the path of the watched directory')
        if not self.pattern or os.sep in self.pattern:
            raise WatchError(f'pattern {self.pattern!r}: expected a glob of file names '
                             '(e.g. *.grib2), without a directory')
        if not 0.0 <= self.settle_s <= 86400.0:
            raise WatchError(f'settle_s={self.settle_s!r}: expected 0..86400 s')
        if self.completion not in COMPLETIONS:
            raise WatchError(f'completion {self.completion!r}: expected one of '
                             f'{", ".join(COMPLETIONS)}')
        for name in ('expect_steps', 'expect_members'):
            if getattr(self, name) < 0:
                raise WatchError(f'{name}={getattr(self, name)}: expected >= 0 (0: not checked)')


@dataclass(frozen=True)
class FileMeta:
    """What a file holds, as far as runs go: its run times and its fields' valid times and
    members (``fields``: valid time -> member ids)."""

    runs: tuple[datetime, ...]
    fields: dict[datetime | None, frozenset] = field(default_factory=dict)

    @property
    def run_time(self) -> datetime:
        return max(self.runs)


@dataclass(frozen=True)
class Run:
    """One run's files, in name order, and what they hold."""

    run_time: datetime
    paths: tuple[str, ...]
    valid_times: tuple[datetime | None, ...]
    n_members: int
    #: ``(path, size, mtime_ns)`` of every file: a run whose files change is another.
    fingerprint: tuple = ()

    @property
    def label(self) -> str:
        return f'run {self.run_time:%Y-%m-%d %H:%M} UTC'


@dataclass(frozen=True)
class Scan:
    """The outcome of a scan: the run to publish now (None: nothing new), the newest
    complete run (published or not), and one line per problem or wait."""

    run: Run | None
    newest: Run | None
    lines: tuple[str, ...] = ()
    #: Whether something is still being written (a line says what).
    waiting: bool = False
    #: Whether a line says more than that files are being written (a problem to look at).
    trouble: bool = False


def _grib_meta(path: str, timeout_s: float) -> FileMeta:
    from wind_ingest.backends.grib import scan_grib

    fields: dict = {}
    runs = set()
    for info in scan_grib(path, timeout_s=timeout_s):
        runs.add(info['run'])
        fields.setdefault(info['valid'], set()).add(info['number'])
    return FileMeta(tuple(sorted(runs)), {t: frozenset(m) for t, m in fields.items()})


def _netcdf_meta_here(path):
    """The run times, valid times and member count of a NetCDF file, in this process (the
    child), by the reader's own rules (:mod:`wind_ingest.backends.netcdf`: its time and
    member dimension names, ``_valid_times`` and ``_run_times``)."""
    from wind_ingest.backends import netcdf

    ds = netcdf.open_dataset(path)
    try:
        with ds:
            time_dim = next((d for d in netcdf._TIME_NAMES if d in ds.dimensions
                             and len(ds.dimensions[d]) > 1), None)
            if time_dim is not None:
                valid = netcdf._valid_times(ds, path, time_dim)
            else:
                valid = [netcdf._valid_time(ds)]
            runs = netcdf._run_times(ds, path, time_dim, len(valid))
            if not runs or any(r is None for r in runs):
                raise ForecastFileError(
                    f'{path}: no forecast_reference_time (a variable of that standard_name '
                    f'or named {", ".join(netcdf._RUN_NAMES)}, or a global attribute): its '
                    'run is unknown, so it cannot be watched')
            member_dim = next((d for d in netcdf._MEMBER_NAMES if d in ds.dimensions), None)
            members = len(ds.dimensions[member_dim]) if member_dim else 1
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, OverflowError,
            AttributeError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    return {'runs': [r.isoformat() for r in runs],
            'valid': [None if t is None else t.isoformat() for t in valid],
            'members': members}, {}


def _netcdf_meta(path: str, timeout_s: float) -> FileMeta:
    from wind_ingest.backends.isolate import run_isolated
    from wind_ingest.backends.netcdf import _LIBRARIES

    meta, _ = run_isolated(_netcdf_meta_here, path, timeout_s=timeout_s, preload=_LIBRARIES)
    try:
        runs = tuple(sorted(datetime.fromisoformat(t) for t in meta['runs']))
        name = os.path.basename(path)  # NetCDF members stack in file order: ids per file
        ids = frozenset((name, k) for k in range(int(meta['members'])))
        fields = {None if t is None else datetime.fromisoformat(t): ids for t in meta['valid']}
    except (KeyError, TypeError, ValueError):
        raise ForecastFileError(f'{path}: the NetCDF reader sent a malformed answer') from None
    return FileMeta(runs, fields)


def file_meta(path: str, timeout_s: float = 60.0) -> FileMeta:
    """The runs, valid times and members of a forecast file, by the backend of its format
    (its first bytes), decoded in a child process.

    Raises
    ------
    NotAForecastError
        The file is not empty and of no known format (a text file, say).
    ForecastFileError
        One line naming the file: unreadable, truncated, empty, no run time.
    """
    from wind_ingest.backends import BACKENDS, SIGNATURE_BYTES, backend
    from wind_ingest.backends.isolate import open_regular

    with open_regular(path) as f:
        try:
            head = f.read(SIGNATURE_BYTES)
        except OSError as exc:
            raise ForecastFileError(f'{path}: cannot read ({exc.strerror})') from None
    if head and not any(entry.detect(head) for entry in BACKENDS):
        try:
            backend(path)  # its one line: neither GRIB nor NetCDF (it starts with text)
        except ForecastFileError as exc:
            raise NotAForecastError(str(exc)) from None
    name = backend(path).name
    return (_grib_meta if name == 'grib' else _netcdf_meta)(path, timeout_s)


def _utc(when: datetime) -> datetime:
    return when.replace(tzinfo=UTC) if when.tzinfo is None else when.astimezone(UTC)


def _when(run: datetime) -> str:
    return f'{run:%Y-%m-%d %H:%M} UTC'


class DirectoryWatch:
    """The state of a watched directory between scans (see the module).

    Parameters
    ----------
    config : WatchConfig
    read_meta : callable, optional
        ``read_meta(path) -> FileMeta`` (default :func:`file_meta`); raises
        ForecastFileError for a file it cannot read.
    clock : callable, optional
        Wall-clock time [s since the epoch] (default :func:`time.time`), the clock of the
        files' modification times.
    """

    def __init__(self, config: WatchConfig,
                 read_meta: Callable[[str], FileMeta] = file_meta,
                 clock: Callable[[], float] = time.time):
        self.config = config
        self._read_meta = read_meta
        self._clock = clock
        self._cache: dict[tuple, FileMeta | IngestError] = {}
        #: When the reader last failed on a file (timed out or crashed), by item.
        self._failed_at: dict[tuple, float] = {}
        self._since: dict[str, tuple[tuple[int, int], float]] = {}
        self._failed: set[tuple] = set()
        #: The run last published (:meth:`published`), None before.
        self.current: Run | None = None
        self._known: set[tuple] = set()

    def published(self, run: Run) -> None:
        """Record that ``run`` was published: no older run is chosen from now on."""
        self.current = run
        self._known = {run.fingerprint}

    def failed(self, run: Run) -> None:
        """Record that ``run`` could not be loaded: not chosen again until its files change."""
        self._failed.add(run.fingerprint)

    def _list(self) -> tuple[list[tuple[str, int, int]], set[str], list[str]]:
        """``(path, size, mtime_ns)`` of the candidate files, in name order; every name in
        the directory; a line per file skipped."""
        directory = self.config.directory
        try:
            entries = sorted(os.scandir(directory), key=lambda e: e.name)
        except FileNotFoundError:
            raise WatchError(f'directory {directory!r} does not exist') from None
        except NotADirectoryError:
            raise WatchError(f'{directory!r} is not a directory') from None
        except OSError as exc:
            raise WatchError(f'directory {directory!r}: cannot list ({exc.strerror})') from None
        root = os.path.realpath(directory)
        lines: list[str] = []
        found = []
        for entry in entries:
            name = entry.name
            if name.startswith('.') or name.endswith(IGNORED_SUFFIXES) \
                    or not fnmatch.fnmatchcase(name, self.config.pattern):
                continue
            real = os.path.realpath(entry.path)
            if os.path.commonpath([real, root]) != root:
                lines.append(f'{entry.path}: resolves outside the watched directory '
                                   f'({real}), skipped')
                continue
            try:
                st = os.stat(entry.path)
            except OSError:
                continue  # removed since the listing
            if not entry.is_file():
                continue
            found.append((entry.path, st.st_size, st.st_mtime_ns))
        return found, {e.name for e in entries}, lines

    def _marked(self, files, names, lines: list[str]) -> set[str]:
        """The paths of ``files`` that a marker among ``names`` marks (see the module); a
        marker that is not a regular file inside the directory, or is longer than
        :data:`MARKER_MAX_BYTES`, marks nothing and is a line in ``lines``."""
        from wind_ingest.backends.isolate import open_regular

        mtimes = {os.path.basename(p): m for p, _, m in files}
        root = os.path.realpath(self.config.directory)
        marked = set()
        for name in sorted(names):
            if not name.endswith(MARKER_SUFFIX) or name.startswith('.'):
                continue
            path = os.path.join(self.config.directory, name)
            real = os.path.realpath(path)
            if os.path.commonpath([real, root]) != root:
                lines.append(f'{path}: a marker that resolves outside the watched directory '
                             f'({real}), expected a file in it; it marks nothing')
                continue
            try:  # regular files only, opened without blocking (a FIFO, a device: refused)
                with open_regular(path, 'cannot open the marker') as f:
                    st = os.fstat(f.fileno())
                    data = f.read(MARKER_MAX_BYTES + 1)
            except ForecastFileError as exc:  # NotAFileError included
                if os.path.lexists(path):  # not merely removed since the listing
                    lines.append(f'{exc}; a marker must be a regular file, it marks nothing')
                continue
            except OSError as exc:
                lines.append(f'{path}: cannot read the marker ({exc.strerror}); it marks '
                             'nothing')
                continue
            if len(data) > MARKER_MAX_BYTES:
                lines.append(f'{path}: a marker of more than {MARKER_MAX_BYTES} bytes, '
                             f'expected at most {MARKER_MAX_BYTES} (one name a line); it '
                             'marks nothing')
                continue
            text = data.decode('utf-8', errors='replace')
            listed = ([line.strip() for line in text.splitlines() if line.strip()]
                      if text.strip() else [name[:-len(MARKER_SUFFIX)]])
            for target in listed:
                if target in mtimes and st.st_mtime_ns >= mtimes[target]:
                    marked.add(target)
        return {p for p, _, _ in files if os.path.basename(p) in marked}

    def _written(self, files, marked, now) -> tuple[list, list]:
        """Split ``files`` into written and still being written (see the module)."""
        written, pending = [], []
        for item in files:
            path, size, mtime_ns = item
            state = (size, mtime_ns)
            seen = self._since.get(path)
            if seen is None or seen[0] != state:
                self._since[path] = seen = (state, now)
            if path in marked:
                written.append(item)
            elif self.config.completion == 'settle' and (
                    now - seen[1] >= self.config.settle_s
                    or now - mtime_ns / 1e9 >= self.config.settle_s):
                written.append(item)
            else:
                pending.append(item)
        for path in set(self._since) - {p for p, _, _ in files}:
            del self._since[path]
        return written, pending

    def _meta(self, item) -> FileMeta | IngestError:
        """The metadata of ``item`` (or why it does not read), cached per (path, size,
        mtime); a reader that timed out or crashed (:class:`ReaderFailedError`: a loaded
        machine, say) is kept for :data:`READER_RETRY_S` only, then the file is read again
        (not at every scan: a file that always times out would stall every scan)."""
        cached = self._cache.get(item)
        if cached is not None and not (isinstance(cached, ReaderFailedError) and self._clock()
                                       - self._failed_at.get(item, 0.0) >= READER_RETRY_S):
            return cached
        try:
            meta: FileMeta | IngestError = self._read_meta(item[0])
        except ReaderFailedError as exc:
            self._failed_at[item] = self._clock()
            meta = exc
        except IngestError as exc:
            meta = exc
        self._cache[item] = meta
        return meta

    def scan(self) -> Scan:
        """Scan the directory once: the run to publish now, if any (see the module).

        Raises
        ------
        WatchError
            The directory is missing, not a directory or cannot be listed.
        """
        cfg = self.config
        files, names, lines = self._list()
        now = self._clock()
        written, pending = self._written(files, self._marked(files, names, lines), now)
        live = set(files)
        self._cache = {k: v for k, v in self._cache.items() if k in live}
        metas = {item: self._meta(item) for item in written}
        bad = {item: m for item, m in metas.items()
               if isinstance(m, IngestError) and not isinstance(m, NotAForecastError)}
        lines.extend(f'{m} (no run whose files began arriving before it is published while '
                     'it is unreadable)' for m in bad.values())
        trouble = bool(lines)
        lines.extend(f'{m}: skipped, not a forecast file (a pattern can leave it out)'
                     for m in metas.values() if isinstance(m, NotAForecastError))
        if cfg.completion == 'settle':
            lines.extend(f'{p}: still being written ({size} bytes; waiting until it is '
                         f'unchanged for {cfg.settle_s:g} s or marked)' for p, size, _ in pending)
        if not files:
            lines.append(f'{cfg.directory}: no file matches {cfg.pattern!r}')
            trouble = True
        elif not written and not lines:
            lines.append(f'{cfg.directory}: no file is marked complete yet '
                         f'({len(pending)} waiting for their {MARKER_SUFFIX} marker)')
        runs = self._runs({item: m for item, m in metas.items() if isinstance(m, FileMeta)})
        trouble = trouble or any(problem for _, problem in runs)
        complete = []
        for run, problem in runs:
            if problem:
                lines.append(f'{run.label} ({", ".join(run.paths)}): {problem}; not published')
            elif run.fingerprint in self._failed:
                lines.append(f'{run.label}: could not be loaded; waiting for its files to '
                             'change')
                trouble = True
            else:
                complete.append(run)
        newest = max(complete, key=lambda r: r.run_time, default=None)
        # A file that is unreadable or (settle) still being written may belong to any run
        # whose files began arriving before it was last written: it holds those back. One
        # written before the newest run's first file is an older run's, and holds back
        # nothing newer (an old corrupt file does not stop the station).
        holding = [*bad, *(pending if cfg.completion == 'settle' else [])]
        blocked = newest is not None and any(
            mtime_ns >= min(m for _, _, m in newest.fingerprint) for _, _, mtime_ns in holding)
        chosen = None
        current = self.current
        if newest is not None and not blocked:
            if current is None or newest.run_time > current.run_time or (
                    newest.run_time == current.run_time
                    and newest.fingerprint != current.fingerprint):
                chosen = newest
        if current is not None:
            for run in complete:
                if run.run_time < current.run_time and run.fingerprint not in self._known:
                    lines.append(f'{run.label} ignored: older than the published '
                                 f'{current.label}')
                    trouble = True
                    self._known.add(run.fingerprint)
        return Scan(chosen, newest, tuple(lines), waiting=bool(pending), trouble=trouble)

    def _runs(self, metas: dict) -> list[tuple[Run, str]]:
        """The runs of the readable files, oldest first, each with its problem ('' when
        whole)."""
        cfg = self.config
        by_run: dict[datetime, list] = {}
        for item, meta in metas.items():
            by_run.setdefault(_utc(meta.run_time), []).append((item, meta))
        out = []
        for run_time in sorted(by_run):
            group = sorted(by_run[run_time])
            fields: dict = {}
            for _, meta in group:
                for t, members in meta.fields.items():
                    fields.setdefault(t, set()).update(members)
            times = sorted(fields, key=lambda t: (t is not None, t))
            counts = {t: len(fields[t]) for t in times}
            run = Run(run_time, tuple(p for (p, _, _), _ in group), tuple(times),
                      min(counts.values(), default=0), tuple(item for item, _ in group))
            problem = ''
            if len(set(counts.values())) > 1:
                least = min(times, key=lambda t: counts[t])
                most = max(times, key=lambda t: counts[t])
                problem = (f'{counts[least]} member(s) valid at {times_listing([least])} but '
                           f'{counts[most]} at {times_listing([most])}: members missing')
            elif cfg.expect_steps and len(times) < cfg.expect_steps:
                problem = (f'{len(times)} valid time(s) ({times_listing(times)}), expected '
                           f'{cfg.expect_steps}: steps missing')
            elif cfg.expect_members and run.n_members < cfg.expect_members:
                problem = (f'{run.n_members} member(s), expected {cfg.expect_members}: '
                           'members missing')
            out.append((run, problem))
        return out


def newest_complete_run(config: WatchConfig, *, timeout_s: float = 0.0,
                        read_meta: Callable[[str], FileMeta] = file_meta,
                        clock: Callable[[], float] = time.time,
                        sleep: Callable[[float], None] = time.sleep,
                        waiting: Callable[[str], None] | None = None) -> Run:
    """The newest complete run in a directory now (``python -m interval_planner plan
    --input DIR``): one scan; where files are still being written, scans again every
    second for up to ``timeout_s`` (telling ``waiting`` once, with the scan's lines).

    Raises
    ------
    WatchError
        One line: the directory is unusable, or holds no complete run (the scan's lines say
        why).
    """
    watch = DirectoryWatch(config, read_meta, clock)
    deadline = clock() + timeout_s
    while True:
        scan = watch.scan()
        if scan.run is not None:
            return scan.run
        if not scan.waiting or clock() >= deadline:
            break
        if waiting is not None:
            waiting('; '.join(scan.lines))
            waiting = None
        sleep(min(1.0, max(0.0, deadline - clock())))
    why = '; '.join(scan.lines) or 'no complete run'
    raise WatchError(f'{config.directory}: no complete run to plan on ({why})')
