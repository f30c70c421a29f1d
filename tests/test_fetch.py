"""Downloads into the watched directory (issue 24 item 3): ``wind_ingest.fetch`` and
``python -m wind_ingest fetch``, with ecmwf-opendata and herbie-data, against a mirror on
loopback that lays its files out as each source does (:mod:`tests.fetch_sources`) and
serves range requests (:mod:`tests.http_mirror`). Nothing here reaches beyond 127.0.0.1: the
command-line tests run under an audit hook that records every connection elsewhere.
"""

from __future__ import annotations

import dataclasses
import errno
import fcntl
import http.server
import os
import subprocess
import sys
import textwrap
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from tests.fetch_sources import (
    STEP_DEG,
    ecmwf_tree,
    field_values,
    noaa_tree,
    packing_step,
)
from tests.http_mirror import mirror_or_skip
from wind_ingest.cli import main
from wind_ingest.errors import FetchError
from wind_ingest.fetch import (
    LOCK_NAME,
    TEMP_PREFIX,
    FetchPlan,
    fetch,
    parse_hours,
    parse_members,
    run_file_name,
)
from wind_ingest.grids import Area
from wind_ingest.load import load_forecast

ROOT = Path(__file__).resolve().parents[1]


def yesterday(hour: int = 0) -> datetime:
    """A run of yesterday at ``hour`` UTC: in the past (Herbie refuses future runs), after
    ECMWF's 2026-05-12 layout change."""
    today = datetime.now(UTC).replace(hour=0, minute=0, second=0, microsecond=0)
    return today - timedelta(days=1) + timedelta(hours=hour)


RUN = yesterday(0)


@pytest.fixture
def mirror_root(tmp_path):
    root = tmp_path / 'mirror'
    root.mkdir()
    return root


@pytest.fixture
def watched(tmp_path):
    out = tmp_path / 'watched'
    out.mkdir()
    return out


@pytest.fixture
def serve(mirror_root):
    started = []

    def start(multiple_ranges=True):
        m = mirror_or_skip(mirror_root, multiple_ranges)
        started.append(m)
        return m

    yield start
    for m in started:
        m.close()


def listing(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def check_values(ens, short_field: str, level: int, steps, members, tol: float):
    """The loaded winds equal the fields the mirror's files were made of, to ``tol``."""
    short = {'east_mps': 'u', 'north_mps': 'v'}[short_field]
    lat, lon = ens.lat_deg[:, None], ens.lon_deg[None, :]
    values = getattr(ens, short_field)
    assert values.shape[:2] == (len(steps), len(members))
    for k, step in enumerate(steps):
        for j, member in enumerate(members):
            expected = field_values(short, level, step, member, lat, lon)
            np.testing.assert_allclose(values[k, j], expected, rtol=0, atol=tol)


def wanted_bytes(layout, run, keys_in_order) -> bytes:
    return b''.join(layout.messages[(run, key)] for key in keys_in_order)


# -- what is fetched -----------------------------------------------------------------------

def test_ecmwf_fetches_only_the_wanted_byte_ranges(mirror_root, serve, watched):
    layout = ecmwf_tree(mirror_root, RUN, [0, 6, 12], [1000, 500, 250])
    mirror = serve()
    plan = FetchPlan('ecmwf', (0, 6), (250, 500), run=RUN, base_url=mirror.url)
    result = fetch(plan, watched, retries=0)
    name = run_file_name('ecmwf', RUN)
    assert result.path == watched / name and result.run == RUN and result.n_fields == 12
    assert listing(watched) == sorted([LOCK_NAME, name, name + '.done'])
    assert (watched / (name + '.done')).read_text() == name + '\n'
    # The file holds exactly the wanted messages, as the source packed them, in the order
    # step, level, parameter of the source's files (the index order).
    keys = [(p, lev, 0, s) for s in (0, 6) for lev in (500, 250) for p in ('t', 'u', 'v')]
    assert result.path.read_bytes() == wanted_bytes(layout, RUN, keys)
    # Only their bytes were served, and each step's index once.
    assert mirror.data_bytes() == layout.lengths([(RUN, k) for k in keys])
    assert result.downloaded_bytes == mirror.data_bytes()
    indexes = [p for method, p, _ in mirror.requests if p.endswith('.index')]
    assert sorted(indexes) == sorted({p.replace('.grib2', '.index') for p in layout.fields
                                      if '-0h-' in p or '-6h-' in p})
    # ECMWF's grid runs 180..175 E (from -180): the reader puts it on -180..175.
    ens = load_forecast(result.path, 250)
    assert ens.lon_deg[0] == -180.0 and ens.lon_deg[-1] == 180.0 - STEP_DEG
    tol = packing_step(layout.messages[(RUN, ('u', 250, 0, 0))])
    check_values(ens, 'east_mps', 250, (0, 6), (0,), tol)
    check_values(ens, 'north_mps', 250, (0, 6), (0,), tol)
    assert [t - RUN for t in ens.valid_times] == [timedelta(0), timedelta(hours=6)]


@pytest.mark.parametrize('multiple_ranges', [True, False], ids=['multipart', 's3-like'])
def test_ecmwf_ens_members_cropped_across_greenwich(mirror_root, serve, watched,
                                                    multiple_ranges):
    layout = ecmwf_tree(mirror_root, RUN, [0, 6], [500, 250], stream='enfo',
                        members=range(5))
    mirror = serve(multiple_ranges)
    area = Area(30, 60, -20, 20)
    plan = FetchPlan('ecmwf-ens', (0, 6), (250,), run=RUN, members=(0, 2, 3),
                     params=('u', 'v'), area=area, base_url=mirror.url)
    result = fetch(plan, watched, retries=0)
    assert result.n_fields == 2 * 3 * 2
    wanted = [(RUN, (p, 250, m, s)) for s in (0, 6) for m in (0, 2, 3) for p in ('u', 'v')]
    assert mirror.data_bytes() == layout.lengths(wanted)
    ens = load_forecast(result.path, 250)
    # The crop is the nodes enclosing the area, as the reader crops (5 deg nodes).
    assert list(ens.lat_deg) == [30, 35, 40, 45, 50, 55, 60]
    assert list(ens.lon_deg) == [-20, -15, -10, -5, 0, 5, 10, 15, 20]
    # Re-packed: within the source's packing step (half its step from the source's packing,
    # at most half again from the crop's).
    tol = packing_step(layout.messages[wanted[0]])
    check_values(ens, 'east_mps', 250, (0, 6), (0, 2, 3), tol)
    check_values(ens, 'north_mps', 250, (0, 6), (0, 2, 3), tol)
    # The ingest's own crop of the file gives the same nodes.
    again = load_forecast(result.path, 250, area)
    np.testing.assert_array_equal(again.east_mps, ens.east_mps)


def test_gfs_cropped_across_the_antimeridian(mirror_root, serve, watched):
    layout = noaa_tree(mirror_root, 'gfs', RUN, [0, 3, 6], [850, 500, 250])
    mirror = serve()
    plan = FetchPlan('gfs', (0, 6), (250, 850), run=RUN, area=Area(30, 50, 170, 190),
                     base_url=mirror.url)
    result = fetch(plan, watched, retries=0)
    assert result.n_fields == 2 * 2 * 3
    wanted = [(RUN, (p, lev, 0, s)) for s in (0, 6) for lev in (850, 250)
              for p in ('t', 'u', 'v')]
    assert mirror.data_bytes() == layout.lengths(wanted)
    assert not any('f003' in p for _, p, _ in mirror.requests)
    ens = load_forecast(result.path, 850)
    assert list(ens.lon_deg) == [170, 175, 180, 185, 190]
    assert list(ens.lat_deg) == [30, 35, 40, 45, 50]
    tol = packing_step(layout.messages[wanted[0]])
    check_values(ens, 'east_mps', 850, (0, 6), (0,), tol)


def test_gefs_members_whole_fields(mirror_root, serve, watched):
    layout = noaa_tree(mirror_root, 'gefs', RUN, [0, 6], [500, 250], members=range(4))
    mirror = serve()
    plan = FetchPlan('gefs', (6,), (250,), run=RUN, members=(0, 1, 3), base_url=mirror.url)
    result = fetch(plan, watched, retries=0)
    keys = [(p, 250, m, 6) for m in (0, 1, 3) for p in ('t', 'u', 'v')]
    assert result.path.read_bytes() == wanted_bytes(layout, RUN, keys)
    assert mirror.data_bytes() == len(result.path.read_bytes())
    assert not any('gep02' in p for _, p, _ in mirror.requests)
    ens = load_forecast(result.path, 250)
    assert ens.east_mps.shape == (1, 3, 37, 72)
    check_values(ens, 'east_mps', 250, (6,), (0, 1, 3),
                 packing_step(layout.messages[(RUN, keys[1])]))


# -- bad answers: one line, nothing published, the last good run kept ----------------------

def good_then_failing(mirror_root, serve, watched, source):
    """A good older run fetched into ``watched``, and a newer run on the mirror; returns
    (mirror, plan of the newer run, the directory's listing after the good run)."""
    older = RUN - timedelta(hours=6)
    if source == 'ecmwf':
        for run in (older, RUN):
            ecmwf_tree(mirror_root, run, [0, 6], [250])
    else:
        for run in (older, RUN):
            noaa_tree(mirror_root, 'gfs', run, [0, 6], [250])
    mirror = serve()
    fetch(FetchPlan(source, (0, 6), (250,), run=older, base_url=mirror.url), watched,
          retries=0)
    before = {p.name: p.read_bytes() for p in watched.iterdir()}
    return mirror, FetchPlan(source, (0, 6), (250,), run=RUN, base_url=mirror.url), before


def paths_of_run(mirror_root: Path, run: datetime, pattern: str):
    return ['/' + str(p.relative_to(mirror_root)) for p in sorted(mirror_root.rglob(pattern))
            if (f'{run:%Y%m%d}{run:%H}0000' in p.name or f't{run:%H}z' in p.name)
            and f'{run:%Y%m%d}' in str(p)]


def assert_unchanged(watched: Path, before: dict):
    assert {p.name: p.read_bytes() for p in watched.iterdir()} == before
    assert not any(p.name.startswith(TEMP_PREFIX) for p in watched.iterdir())


@pytest.mark.parametrize('source', ['ecmwf', 'gfs'])
@pytest.mark.parametrize('where', ['everything', 'data'])
def test_an_error_page_instead_of_grib(mirror_root, serve, watched, source, where):
    mirror, plan, before = good_then_failing(mirror_root, serve, watched, source)
    for path in paths_of_run(mirror_root, RUN, '*'):
        if where == 'everything' or not path.endswith(('.index', '.idx')):
            mirror.faults[path] = 'html'
    with pytest.raises(FetchError) as caught:
        fetch(plan, watched, retries=0)
    text = str(caught.value)
    assert '\n' not in text
    assert f'{source} run {RUN:%Y-%m-%dT%H:%M}Z step 0 h' in text
    assert 'HTML page' in text, text
    assert ('expected GRIB' in text) == (where == 'data'), text
    assert_unchanged(watched, before)


@pytest.mark.parametrize('source', ['ecmwf', 'gfs'])
def test_a_download_that_stops_halfway(mirror_root, serve, watched, source):
    mirror, plan, before = good_then_failing(mirror_root, serve, watched, source)
    data = [p for p in paths_of_run(mirror_root, RUN, '*')
            if not p.endswith(('.index', '.idx')) and ('6h' in p or 'f006' in p)]
    assert len(data) == 1
    mirror.faults[data[0]] = 'truncate'
    with pytest.raises(FetchError, match=f'{source} run .* step 6 h: .*stopped halfway') as e:
        fetch(plan, watched, retries=1, retry_wait_s=0)
    assert '(after 2 tries)' in str(e.value) and '\n' not in str(e.value)
    assert_unchanged(watched, before)
    # Once only: the retry gets it whole.
    mirror.faults[data[0]] = 'truncate-once'
    result = fetch(plan, watched, retries=1, retry_wait_s=0)
    assert result.n_fields == 2 * 3 and load_forecast(result.path, 250).east_mps.shape[0] == 2


@pytest.mark.parametrize('source', ['ecmwf', 'gefs'])
def test_a_missing_step(mirror_root, serve, watched, source):
    if source == 'ecmwf':
        ecmwf_tree(mirror_root, RUN, [0, 6], [250])
    else:
        noaa_tree(mirror_root, 'gefs', RUN, [0, 6], [250], members=range(2))
    mirror = serve()
    kwargs = {'members': (0, 1)} if source == 'gefs' else {}
    plan = FetchPlan(source, (0, 6, 12), (250,), run=RUN, base_url=mirror.url, **kwargs)
    with pytest.raises(FetchError, match=r'step 12 h.*not on the server \(HTTP 404\)') as e:
        fetch(plan, watched, retries=3, retry_wait_s=0)
    assert 'tries' not in str(e.value)  # a 404 is an answer: no retry
    assert listing(watched) == [LOCK_NAME]


@pytest.mark.parametrize('source', ['ecmwf-ens', 'gfs'])
def test_a_missing_field(mirror_root, serve, watched, source):
    if source == 'gfs':
        noaa_tree(mirror_root, 'gfs', RUN, [0], [500, 250])
    else:
        ecmwf_tree(mirror_root, RUN, [0], [500, 250], stream='enfo', members=range(3))
    mirror = serve()
    kwargs = {'members': (0, 1)} if source == 'ecmwf-ens' else {}
    plan = FetchPlan(source, (0,), (250, 300), run=RUN, base_url=mirror.url, **kwargs)
    with pytest.raises(FetchError, match=r'step 0 h.*: no t at 300 hPa and 2 more: got 3 of '
                                         r'the 6 fields') as e:
        fetch(plan, watched, retries=0)
    assert '\n' not in str(e.value)
    assert listing(watched) == [LOCK_NAME]


def test_a_file_of_another_run_is_refused(mirror_root, serve, watched):
    """A mirror that serves yesterday's file under today's name (a stale copy)."""
    other = RUN - timedelta(days=1)
    noaa_tree(mirror_root, 'gfs', other, [0], [250])
    (mirror_root / f'gfs.{other:%Y%m%d}').rename(mirror_root / f'gfs.{RUN:%Y%m%d}')
    mirror = serve()
    with pytest.raises(FetchError, match=rf'gfs run {RUN:%Y-%m-%dT%H}:00Z step 0 h: t at 250 '
                                         rf'hPa is of run {other:%Y-%m-%dT%H}:00Z, expected '
                                         rf'{RUN:%Y-%m-%dT%H}:00Z'):
        fetch(FetchPlan('gfs', (0,), (250,), run=RUN, base_url=mirror.url), watched,
              retries=2, retry_wait_s=0)
    assert listing(watched) == [LOCK_NAME]
    assert len([r for r in mirror.requests if r[0] == 'GET' and r[2]]) == 1  # not retried


def test_herbie_leaves_out_a_last_field_and_the_check_names_it(mirror_root, serve, watched):
    """herbie-data 2026.10.0: the inventory's last line has no end byte, and a run of wanted
    fields that ends with it stops at the field before; real NOAA files end with fields no
    plan asks for (fetch_sources puts one there too), this one does not."""
    noaa_tree(mirror_root, 'gfs', RUN, [0], [250], params=('t', 'u', 'v'), tail=False)
    mirror = serve()
    with pytest.raises(FetchError, match=r'step 0 h: no v at 250 hPa: got 2 of the 3 fields'):
        fetch(FetchPlan('gfs', (0,), (250,), run=RUN, base_url=mirror.url), watched,
              retries=0)
    assert listing(watched) == [LOCK_NAME]


def test_a_stalled_server_is_stopped_at_the_deadline(mirror_root, serve, watched):
    ecmwf_tree(mirror_root, RUN, [0], [250])
    mirror = serve()
    for path in paths_of_run(mirror_root, RUN, '*'):
        mirror.faults[path] = 'stall'
    start = time.monotonic()
    with pytest.raises(FetchError, match=r'no complete answer within 2 s \(timeout\)'):
        fetch(FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url), watched,
              timeout_s=2, retries=0)
    assert time.monotonic() - start < 60
    assert listing(watched) == [LOCK_NAME]


def test_a_download_process_that_dies_is_one_line(mirror_root, serve, watched, monkeypatch):
    """The download runs in a forked child: one that dies (ecCodes crashing on a corrupt
    answer, the OOM killer) is named with its signal, and nothing is written."""
    import signal

    import wind_ingest.fetch.download as fetch_module

    def crash(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGKILL)

    monkeypatch.setattr(fetch_module, '_fetch_in_child', crash)  # the fork inherits it
    with pytest.raises(FetchError, match=r'^ecmwf: the download process was killed by '
                                         r'signal 9 before it answered; nothing written$'):
        fetch(FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url='http://127.0.0.1:9'),
              watched)
    assert listing(watched) == [LOCK_NAME]


def test_sigterm_stops_the_command_and_cleans_up(mirror_root, serve, watched, tmp_path):
    """systemd's stop (SIGTERM) in the middle of a download: exit 130, one line, no
    temporary directory left, the lock free for the next fetch."""
    import signal
    ecmwf_tree(mirror_root, RUN, [0], [250])
    mirror = serve()
    index = [p for p in paths_of_run(mirror_root, RUN, '*') if p.endswith('.index')][0]
    mirror.faults[index] = 'stall'
    args = ['fetch', 'ecmwf', '--run', f'{RUN:%Y-%m-%dT%H}Z', '--steps', '0', '--levels',
            '250', '-o', str(watched), '--base-url', mirror.url, '--retries', '0']
    home = tmp_path / 'home'
    home.mkdir()
    env = {**os.environ, 'HOME': str(home), 'GUARD_LOG': str(tmp_path / 'guard.log')}
    proc = subprocess.Popen([sys.executable, '-c', GUARD, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        assert mirror.stalled.wait(timeout=120), 'the command never asked for the index'
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert out == '' and err == 'wind_ingest fetch: interrupted; nothing written\n'
    assert listing(watched) == [LOCK_NAME]
    mirror.faults.clear()
    assert fetch(FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url), watched,
                 retries=0).n_fields == 3


def test_a_server_that_cannot_start_skips_with_the_reason(monkeypatch, tmp_path):
    class Refusing(http.server.ThreadingHTTPServer):
        def __init__(self, *args, **kwargs):
            raise OSError(errno.EADDRNOTAVAIL, 'Cannot assign requested address')

    monkeypatch.setattr(http.server, 'ThreadingHTTPServer', Refusing)
    with pytest.raises(pytest.skip.Exception,
                       match=r'cannot start the loopback HTTP server on 127\.0\.0\.1 '
                             r'\(OSError: .*Cannot assign requested address\)'):
        mirror_or_skip(tmp_path)


# -- runs in the directory: latest, up to date, keep, lock, leftovers ----------------------

@pytest.mark.parametrize('source', ['ecmwf', 'gfs'])
def test_latest_is_the_newest_run_with_every_step(mirror_root, serve, watched, source):
    now = datetime.now(UTC)
    newest = now.replace(minute=0, second=0, microsecond=0, hour=now.hour - now.hour % 6)
    runs = [newest - timedelta(hours=h) for h in (18, 12, 6)]
    tree = (lambda run, steps: ecmwf_tree(mirror_root, run, steps, [250])) \
        if source == 'ecmwf' else (lambda run, steps: noaa_tree(mirror_root, 'gfs', run,
                                                                 steps, [250]))
    tree(runs[0], [0, 6])
    tree(runs[1], [0, 6])
    tree(runs[2], [0])        # the newest run: step 6 not published yet
    mirror = serve()
    plan = FetchPlan(source, (0, 6), (250,), base_url=mirror.url, params=('u', 'v'))
    first = fetch(plan, watched, retries=0, keep=1)
    assert first.run == runs[1] and first.skipped is None
    again = fetch(plan, watched, retries=0, keep=1)
    assert again.skipped and 'is complete with the 4 fields' in again.skipped
    assert again.path == first.path
    tree(runs[2], [6])        # step 6 of the newest run arrives
    third = fetch(plan, watched, retries=0, keep=1)
    assert third.run == runs[2] and third.removed == (first.path,)
    name = run_file_name(source, runs[2])
    assert listing(watched) == sorted([LOCK_NAME, name, name + '.done'])
    forced = fetch(plan, watched, retries=0, keep=1, force=True)
    assert forced.skipped is None and forced.run == runs[2]


def test_an_explicit_run_that_is_complete_is_not_fetched_again(mirror_root, serve, watched):
    ecmwf_tree(mirror_root, RUN, [0], [250])
    mirror = serve()
    plan = FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url)
    fetch(plan, watched, retries=0)
    served = sum(mirror.served.values())
    assert fetch(plan, watched, retries=0).skipped
    assert sum(mirror.served.values()) == served
    # A plan with more fields is fetched again.
    more = FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url,
                     params=('u', 'v', 't', 'gh'))
    assert fetch(more, watched, retries=0).n_fields == 4


def test_an_older_run_fetched_by_name_is_not_pruned_by_its_own_fetch(mirror_root, serve,
                                                                    watched):
    old, middle, new = yesterday(0), yesterday(6), yesterday(12)
    for run in (old, middle, new):
        ecmwf_tree(mirror_root, run, [0], [250])
    mirror = serve()

    def plan(run):
        return FetchPlan('ecmwf', (0,), (250,), run=run, base_url=mirror.url,
                         params=('u', 'v'))

    fetch(plan(new), watched, retries=0, keep=1)
    # An explicit run older than the kept window: fetched, kept, reported, nothing removed.
    back = fetch(plan(old), watched, retries=0, keep=1)
    old_name, new_name = run_file_name('ecmwf', old), run_file_name('ecmwf', new)
    assert back.skipped is None and back.run == old and back.removed == ()
    assert back.path == watched / old_name and back.path.is_file()
    assert (watched / (old_name + '.done')).read_text() == old_name + '\n'
    assert listing(watched) == sorted([LOCK_NAME, old_name, old_name + '.done', new_name,
                                       new_name + '.done'])
    # The next fetch prunes it as any run beyond the newest ``keep`` (it keeps its own).
    later = fetch(plan(middle), watched, retries=0, keep=1)
    middle_name = run_file_name('ecmwf', middle)
    assert later.removed == (watched / old_name,)
    assert listing(watched) == sorted([LOCK_NAME, middle_name, middle_name + '.done',
                                       new_name, new_name + '.done'])


def test_the_marker_is_the_watchs_and_written_as_the_docs_say(tmp_path, monkeypatch):
    from wind_ingest import watch
    from wind_ingest.fetch import _commit, plan
    assert plan.MARKER_SUFFIX is watch.MARKER_SUFFIX  # one constant, not a copy
    built, final = tmp_path / 'built.grib2', tmp_path / 'ecmwf-20261219T00Z.grib2'
    built.write_bytes(b'GRIB')
    marker = final.with_name(final.name + watch.MARKER_SUFFIX)
    renamed = []
    real_replace = os.replace

    def replace(src, dst):
        renamed.append((Path(src).name, Path(dst).name))
        real_replace(src, dst)

    monkeypatch.setattr(os, 'replace', replace)
    _commit(built, final, marker)
    # The marker is written under a hidden .part name (the watch never reads it), then renamed.
    assert renamed == [('built.grib2', final.name),
                       (f'.{final.name}.done.part', f'{final.name}.done')]
    assert marker.read_text() == final.name + '\n'
    doc = (ROOT / 'docs' / 'ground-station.md').read_text()
    assert 'the hidden `.RUN.done.part`, renamed to\n`RUN.done`' in doc
    assert '(as `RUN.done.part`' not in doc


def test_a_second_fetch_into_the_directory_is_refused(mirror_root, serve, watched):
    ecmwf_tree(mirror_root, RUN, [0], [250])
    mirror = serve()
    fd = os.open(watched / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        os.write(fd, b'4242\n')
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(FetchError, match=r'another fetch \(pid 4242\) is writing it'):
            fetch(FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url), watched)
    finally:
        os.close(fd)
    assert mirror.requests == []


def test_leftovers_of_a_killed_fetch_are_removed(mirror_root, serve, watched):
    ecmwf_tree(mirror_root, RUN, [0], [250])
    mirror = serve()
    gone = subprocess.Popen([sys.executable, '-c', 'pass'])
    gone.wait()
    stale = watched / f'{TEMP_PREFIX}{gone.pid}-x1'
    stale.mkdir()
    (stale / 'piece-0.grib2').write_bytes(b'GRIB')
    live = watched / f'{TEMP_PREFIX}{os.getpid()}-x2'  # a fetch still running: kept
    live.mkdir()
    fetch(FetchPlan('ecmwf', (0,), (250,), run=RUN, base_url=mirror.url), watched,
          retries=0)
    assert not stale.exists() and live.is_dir()


def test_a_run_in_the_future_is_refused(watched):
    later = datetime.now(UTC).replace(minute=0, second=0, microsecond=0) + timedelta(days=1)
    later -= timedelta(hours=later.hour % 6)
    with pytest.raises(FetchError, match=rf'run {later:%Y-%m-%dT%H}:00Z is in the future '
                                         r'\(now .*Z\), expected a run already made'):
        fetch(FetchPlan('gfs', (0,), (250,), run=later, base_url='http://127.0.0.1:9'),
              watched)


def test_the_directory_must_exist(tmp_path):
    plan = FetchPlan('gfs', (0,), (250,), run=RUN, base_url='http://127.0.0.1:9')
    with pytest.raises(FetchError, match=r'nope: No such file or directory \(the watched '
                                         r'directory must exist\)'):
        fetch(plan, tmp_path / 'nope')


# -- the plan and the command line ---------------------------------------------------------

def test_steps_and_members_parse():
    assert parse_hours('0-12/6,3,24') == (0, 3, 6, 12, 24)
    assert parse_hours('6') == (6,)
    assert parse_members('all') is None
    assert parse_members('0-2,7') == (0, 1, 2, 7)


def cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(('argv', 'message'), [
    (['gfs', '--steps', 'six'], "steps 'six', expected hours as a list or ranges such as "
                                '0-48/6 or 0,6,12'),
    (['gfs', '--steps', '48-0'], "steps '48-0': a range FROM-TO/BY needs TO >= FROM"),
    (['gfs', '--steps', '400'], 'step 400 h, expected 0..384 h for gfs'),
    (['gfs', '--levels', ''], "levels '', expected hPa"),
    (['gfs', '--members', '1'], 'gfs is not an ensemble: --members is for ecmwf-ens, gefs'),
    (['ecmwf-ens', '--members', '0-51'], 'member 51, expected 0..50 for ecmwf-ens'),
    (['gfs', '--run', '2026-12-19T03:00Z'], 'run 2026-12-19T03:00Z: gfs runs at 00, 06, 12, '
                                            '18 UTC'),
    (['gfs', '--run', 'yesterday'], "run 'yesterday', expected ISO 8601 such as "
                                    '2016-01-09T03:00Z (or latest)'),
    (['gfs', '--area', '30,60,-20'], "area '30,60,-20', expected LAT_MIN,LAT_MAX,LON_MIN,"
                                     'LON_MAX in degrees'),
    (['gfs', '--params', 'u,w'], "parameter 'w', expected some of u, v, t, gh"),
    (['gfs', '--base-url', 'ftp://mirror'], "base URL 'ftp://mirror', expected http://"),
], ids=['steps-text', 'steps-backwards', 'step-too-long', 'no-levels', 'members-of-gfs',
        'member-51', 'run-off-cycle', 'run-text', 'area-short', 'param-unknown', 'base-ftp'])
def test_bad_options_are_one_line(argv, message, capsys, tmp_path):
    base = {'--steps': '0', '--levels': '250', '-o': str(tmp_path)}
    for i in range(1, len(argv), 2):
        base.pop(argv[i], None)
    full = ['fetch', argv[0], *[x for kv in base.items() for x in kv], *argv[1:]]
    code, out, err = cli(full, capsys)
    assert code == 2 and out == ''
    assert err.count('\n') == 1 and err.startswith('wind_ingest fetch: error: '), err
    assert message in err, err


def test_fetch_help_imports_no_client():
    code = textwrap.dedent("""
        import sys
        from wind_ingest.cli import main
        try:
            main(['fetch', '--help'])
        except SystemExit as exc:
            print('exit', exc.code)
        print(sorted(m for m in ('herbie', 'ecmwf.opendata', 'requests', 'eccodes')
                     if m in sys.modules))
    """)
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert 'usage: wind_ingest fetch' in proc.stdout
    assert proc.stdout.rstrip().splitlines()[-2:] == ['exit 0', '[]']


#: Run the command line under an audit hook that records (in GUARD_LOG) every connection
#: and name lookup that is not on loopback, and refuses it.
GUARD = textwrap.dedent("""
    import os, sys
    LOG = os.environ['GUARD_LOG']
    LOOPBACK = ('127.0.0.1', 'localhost', '::1')

    def hook(event, args):
        host = None
        if event == 'socket.connect' and isinstance(args[1], tuple):
            host = args[1][0]
        elif event in ('socket.getaddrinfo', 'socket.gethostbyname'):
            host = args[0]
        if host is not None and str(host) not in LOOPBACK and not str(host).startswith('/'):
            with open(LOG, 'a') as f:
                f.write(f'{event} {host}\\n')
            raise OSError('a test may not leave loopback')

    sys.addaudithook(hook)
    from wind_ingest.cli import main
    sys.exit(main(sys.argv[1:]))
""")


def run_cli(args, tmp_path: Path) -> subprocess.CompletedProcess:
    home = tmp_path / 'home'
    home.mkdir(exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith(('HERBIE_', 'ECMWF_'))}
    env.update(HOME=str(home), GUARD_LOG=str(tmp_path / 'guard.log'))
    return subprocess.run([sys.executable, '-c', GUARD, *args], capture_output=True,
                          text=True, env=env, timeout=300, cwd=ROOT)


@pytest.mark.parametrize('source', ['ecmwf', 'gfs'])
def test_command_line_stays_on_loopback(mirror_root, serve, watched, tmp_path, source):
    if source == 'ecmwf':
        ecmwf_tree(mirror_root, RUN, [0, 6], [250])
    else:
        noaa_tree(mirror_root, 'gfs', RUN, [0, 6], [250])
    mirror = serve()
    args = ['fetch', source, '--run', f'{RUN:%Y-%m-%dT%H}Z', '--steps', '0-6/6', '--levels',
            '250', '--area', '40,50,-10,10', '-o', str(watched), '--base-url', mirror.url]
    proc = run_cli(args, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ''
    name = run_file_name(source, RUN)
    assert proc.stdout.count('\n') == 1
    assert proc.stdout.startswith(f'wind_ingest fetch: {watched / name}: run '
                                  f'{RUN:%Y-%m-%dT%H}:00Z, 6 fields (2 steps, 1 member, 1 '
                                  'level, 3 parameters)')
    assert ('CC BY 4.0' in proc.stdout) == (source == 'ecmwf')
    assert not (tmp_path / 'guard.log').exists()
    # The clients wrote nothing in the user's home (Herbie's config went to the temporary
    # directory, and went with it).
    assert list((tmp_path / 'home').iterdir()) == []
    assert listing(watched) == sorted([LOCK_NAME, name, name + '.done'])
    # A failing one: one line on stderr, exit code 1.
    for path in paths_of_run(mirror_root, RUN, '*'):
        mirror.faults[path] = 503
    proc = run_cli([*args, '--force', '--retries', '0'], tmp_path)
    assert proc.returncode == 1 and proc.stdout == ''
    assert proc.stderr.count('\n') == 1 and 'HTTP 503' in proc.stderr, proc.stderr
    assert not (tmp_path / 'guard.log').exists()


def test_herbie_is_imported_offline_without_touching_home(tmp_path):
    code = GUARD.replace('from wind_ingest.cli import main\nsys.exit(main(sys.argv[1:]))', '')
    code += textwrap.dedent("""
        from pathlib import Path
        from wind_ingest.fetch.clients import _herbie_template, _import_herbie
        temp = Path(sys.argv[1])
        herbie = _import_herbie(temp)
        herbie.models.wind_ingest_gfs = _herbie_template(herbie.models, 'gfs')
        print('config', os.environ['HERBIE_CONFIG_PATH'])
    """)
    home = tmp_path / 'home'
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith('HERBIE_')}
    env.update(HOME=str(home), GUARD_LOG=str(tmp_path / 'guard.log'))
    proc = subprocess.run([sys.executable, '-c', code, str(tmp_path / 'temp')],
                          capture_output=True, text=True, env=env, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f'config {tmp_path / "temp" / "herbie-config"}'
    assert not (tmp_path / 'guard.log').exists()
    assert list(home.iterdir()) == []
    assert 'config.toml' in listing(tmp_path / 'temp' / 'herbie-config')


# -- with the watched directory's own rule -------------------------------------------------

def test_the_watch_sees_whole_runs_only(mirror_root, serve, watched):
    """wind_ingest.watch with completion='marker' (what the docs advise for this fetch):
    a fetched run is chosen; while a newer one downloads, and after it failed, nothing new;
    once it is in, the newer one."""
    import threading

    from wind_ingest.watch import DirectoryWatch, WatchConfig
    older = RUN - timedelta(hours=6)
    for run in (older, RUN):
        ecmwf_tree(mirror_root, run, [0, 6], [250])
    mirror = serve()
    plan = FetchPlan('ecmwf', (0, 6), (250,), base_url=mirror.url, params=('u', 'v'))
    first = fetch(dataclasses.replace(plan, run=older), watched, retries=0)
    watch = DirectoryWatch(WatchConfig(str(watched), pattern='ecmwf-*.grib2',
                                       completion='marker', expect_steps=2))
    scan = watch.scan()
    assert scan.run is not None and scan.run.paths == (str(first.path),) and scan.lines == ()
    assert scan.run.run_time == older and len(scan.run.valid_times) == 2
    watch.published(scan.run)
    # The newer run's step 6 hangs: the fetch has written its step 0 into its hidden
    # temporary directory meanwhile.
    step6 = [p for p in paths_of_run(mirror_root, RUN, '*-6h-*.index')]
    mirror.faults[step6[0]] = 'stall'
    failed = []
    worker = threading.Thread(target=lambda: failed.append(pytest.raises(
        FetchError, fetch, dataclasses.replace(plan, run=RUN), watched, timeout_s=15,
        retries=0)))
    worker.start()
    try:
        assert mirror.stalled.wait(timeout=120)
        assert any(p.name.startswith(TEMP_PREFIX) for p in watched.iterdir())
        during = watch.scan()
        assert during.run is None and during.newest.run_time == older and not during.lines
    finally:
        worker.join(timeout=120)
    assert 'no complete answer within 15 s' in str(failed[0].value)
    after = watch.scan()
    assert after.run is None and after.newest.run_time == older
    mirror.faults.clear()
    second = fetch(dataclasses.replace(plan, run=RUN), watched, retries=0)
    scan = watch.scan()
    assert scan.run is not None and scan.run.run_time == RUN
    assert scan.run.paths == (str(second.path),)
