"""A watched directory (issue 24, item 2): the newest complete run among the files a download
job writes, never a file still being written, never an older run after a newer one."""

from __future__ import annotations

import json
import os
import threading
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import eccodes
import netCDF4
import pytest

from wind_ingest import write_netcdf
from wind_ingest.errors import ReaderFailedError
from wind_ingest.load import load_forecast
from wind_ingest.synthetic import synthetic_ensemble
from wind_ingest.watch import (
    MARKER_MAX_BYTES,
    READER_RETRY_S,
    DirectoryWatch,
    WatchConfig,
    WatchError,
    file_meta,
    newest_complete_run,
)

DATA = Path(__file__).parent / 'data'
UV4 = DATA / 'ecmwf_oper_uv250_20111215T12_4steps.grib'
ENS4 = DATA / 'ecmwf_ens10_z500_20120920T00_4steps.grib'
RUN_A = datetime(2026, 12, 20, 0, tzinfo=UTC)
RUN_B = datetime(2026, 12, 20, 6, tzinfo=UTC)
STEPS_H = (12, 18, 24, 30)  # the steps of UV4
OLD_S = 3600.0  # an age [s] well past any settle time here


def grib_run(path: Path, run: datetime, steps_h=STEPS_H, source: Path = UV4, add_mps=0.0,
             keep=lambda number, step: True, age_s: float | None = OLD_S) -> Path:
    """A copy of ``source``'s messages of ``steps_h`` as the run ``run`` (``dataDate``/
    ``dataTime`` set, the step kept), ``add_mps`` added to every value; its modification
    time ``age_s`` in the past (None: now). Written as ``.part`` and renamed into place."""
    out = []
    with open(source, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            step, number = eccodes.codes_get(h, 'step'), eccodes.codes_get(h, 'number')
            if step in steps_h and keep(number, step):
                c = eccodes.codes_clone(h)
                eccodes.codes_set(c, 'dataDate', int(f'{run:%Y%m%d}'))
                eccodes.codes_set(c, 'dataTime', int(f'{run:%H%M}'))
                eccodes.codes_set(c, 'step', step)
                if add_mps:  # values read before the packing changes
                    values = eccodes.codes_get_double_array(c, 'values')
                    eccodes.codes_set(c, 'bitsPerValue', 12)
                    eccodes.codes_set_double_array(c, 'values', values + add_mps)
                out.append(eccodes.codes_get_message(c))
                eccodes.codes_release(c)
            eccodes.codes_release(h)
    part = path.with_name(path.name + '.part')
    part.write_bytes(b''.join(out))
    if age_s is not None:
        when = time.time() - age_s
        os.utime(part, (when, when))
    part.rename(path)
    return path


def valid(run: datetime, steps_h=STEPS_H) -> tuple[datetime, ...]:
    return tuple(run + timedelta(hours=h) for h in steps_h)


class Clock:
    """Wall-clock time that a test advances; starts at the real time (files' mtimes)."""

    def __init__(self):
        self.now = time.time()

    def __call__(self) -> float:
        return self.now


class Counted:
    """``file_meta`` that counts its reads per path."""

    def __init__(self):
        self.reads: dict[str, int] = {}

    def __call__(self, path):
        self.reads[path] = self.reads.get(path, 0) + 1
        return file_meta(path)


def watch(tmp_path, **kwargs):
    clock, reader = Clock(), Counted()
    return DirectoryWatch(WatchConfig(str(tmp_path), **kwargs), reader, clock), clock, reader


def test_an_empty_directory_publishes_nothing_with_one_line(tmp_path):
    w, _, _ = watch(tmp_path, pattern='*.grib')
    (tmp_path / 'notes.txt').write_text('not a forecast')  # does not match the pattern
    scan = w.scan()
    assert scan.run is None and scan.newest is None
    assert scan.lines == (f"{tmp_path}: no file matches '*.grib'",)


def test_a_run_is_read_from_metadata_not_the_name(tmp_path):
    # The name claims another date: the run time is the file's dataDate/dataTime.
    grib_run(tmp_path / 'gfs.20991231.t18z.grib', RUN_A)
    w, _, reader = watch(tmp_path)
    scan = w.scan()
    assert scan.run is not None and scan.run.run_time == RUN_A
    assert scan.run.valid_times == valid(RUN_A) and scan.run.n_members == 1
    assert scan.run.paths == (str(tmp_path / 'gfs.20991231.t18z.grib'),)
    w.published(scan.run)
    again = w.scan()  # nothing new, and the file is not read again (cached)
    assert again.run is None and again.newest == scan.run
    assert reader.reads == {str(tmp_path / 'gfs.20991231.t18z.grib'): 1}


def test_files_of_one_run_group_and_the_newest_run_wins(tmp_path):
    for h in STEPS_H:  # run A one file per step, run B in one file
        grib_run(tmp_path / f'a_{h:03d}.grib', RUN_A, steps_h=(h,))
    grib_run(tmp_path / 'b.grib', RUN_B)
    w, _, _ = watch(tmp_path)
    scan = w.scan()
    assert scan.run.run_time == RUN_B and scan.run.paths == (str(tmp_path / 'b.grib'),)
    (tmp_path / 'b.grib').unlink()
    w2, _, _ = watch(tmp_path)
    run = w2.scan().run
    assert run.run_time == RUN_A and len(run.paths) == 4 and run.valid_times == valid(RUN_A)


def test_a_file_being_written_is_not_read_until_its_size_settles(tmp_path):
    whole = grib_run(tmp_path / 'src.grib', RUN_A).read_bytes()
    (tmp_path / 'src.grib').unlink()
    target = tmp_path / 'run.grib'
    w, clock, reader = watch(tmp_path, settle_s=5.0)
    target.write_bytes(whole[:len(whole) // 3])  # a download in progress: mtime now
    scan = w.scan()
    assert scan.run is None and scan.waiting
    assert scan.lines == (f'{target}: still being written ({len(whole) // 3} bytes; waiting '
                          'until it is unchanged for 5 s or marked)',)
    clock.now += 4.0
    with open(target, 'ab') as f:  # it grows: the settle time starts again
        f.write(whole[len(whole) // 3:])
    os.utime(target, (clock.now, clock.now))  # written at the test's time
    assert w.scan().run is None
    clock.now += 4.0  # 4 s unchanged (and mtime 4 s old): not yet
    assert w.scan().run is None and reader.reads == {}
    clock.now += 1.5
    scan = w.scan()
    assert scan.run is not None and scan.run.run_time == RUN_A and not scan.waiting
    assert reader.reads == {str(target): 1}


def test_a_pending_file_holds_back_every_run(tmp_path):
    # It might be the newest run's: nothing is chosen while it is written.
    grib_run(tmp_path / 'a.grib', RUN_A)
    (tmp_path / 'b.grib').write_bytes(b'GRIB')
    w, clock, _ = watch(tmp_path, settle_s=10.0)
    assert w.scan().run is None
    grib_run(tmp_path / 'b.grib', RUN_B, age_s=None)  # finished (renamed into place) now
    assert w.scan().run is None
    clock.now += 10.0
    assert w.scan().run.run_time == RUN_B


def test_a_marker_listing_the_run_makes_it_complete_at_once(tmp_path):
    w, clock, reader = watch(tmp_path, completion='marker', settle_s=3600.0)
    first = grib_run(tmp_path / 'b_012.grib', RUN_B, steps_h=(12, 18), age_s=None)
    scan = w.scan()  # marker mode: unmarked files are downloads in progress, never read
    assert scan.run is None and reader.reads == {}
    assert scan.lines == (f'{tmp_path}: no file is marked complete yet (1 waiting for their '
                          '.done marker)',)
    second = grib_run(tmp_path / 'b_024.grib', RUN_B, steps_h=(24, 30), age_s=None)
    marker = tmp_path / 'run.done.part'
    marker.write_text(f'{first.name}\n{second.name}\n')
    marker.rename(tmp_path / 'run.done')
    scan = w.scan()
    assert scan.run.run_time == RUN_B and scan.run.valid_times == valid(RUN_B)
    assert scan.run.paths == (str(first), str(second))


def test_an_empty_marker_marks_its_namesake_and_a_stale_one_nothing(tmp_path):
    w, _, _ = watch(tmp_path, completion='marker')
    path = grib_run(tmp_path / 'a.grib', RUN_A)
    (tmp_path / 'a.grib.done').touch()
    scan = w.scan()
    assert scan.run.run_time == RUN_A
    w.published(scan.run)
    grib_run(tmp_path / 'a.grib', RUN_B, age_s=None)  # rewritten after its marker
    old = time.time() - 2 * OLD_S
    os.utime(tmp_path / 'a.grib.done', (old, old))
    assert w.scan().run is None
    (tmp_path / 'a.grib.done').touch()
    assert w.scan().run.paths == (str(path),)


def test_a_marker_counts_at_once_in_settle_mode_too(tmp_path):
    w, _, _ = watch(tmp_path, settle_s=3600.0)
    grib_run(tmp_path / 'a.grib', RUN_A, age_s=None)
    assert w.scan().run is None
    (tmp_path / 'a.grib.done').touch()
    assert w.scan().run.run_time == RUN_A


def test_an_older_run_after_a_newer_one_is_ignored(tmp_path):
    w, _, _ = watch(tmp_path)
    grib_run(tmp_path / 'b.grib', RUN_B)
    w.published(w.scan().run)
    grib_run(tmp_path / 'a.grib', RUN_A)  # a late download of the previous run
    scan = w.scan()
    assert scan.run is None and scan.newest.run_time == RUN_B
    assert scan.lines == ('run 2026-12-20 00:00 UTC ignored: older than the published run '
                          '2026-12-20 06:00 UTC',)
    assert w.scan().lines == ()  # said once
    (tmp_path / 'b.grib').unlink()  # even with the newer one gone: never back
    assert w.scan().run is None and w.current.run_time == RUN_B


def test_a_newer_run_replaces_the_published_and_a_changed_run_is_republished(tmp_path):
    w, _, _ = watch(tmp_path)
    grib_run(tmp_path / 'a.grib', RUN_A)
    w.published(w.scan().run)
    run_c = RUN_B + timedelta(hours=6)
    grib_run(tmp_path / 'c.grib', run_c)
    scan = w.scan()
    assert scan.run.run_time == run_c
    w.published(scan.run)
    grib_run(tmp_path / 'c.grib', run_c, add_mps=1.0)  # corrected in place
    again = w.scan()
    assert again.run.run_time == run_c and again.run.fingerprint != scan.run.fingerprint


def test_a_corrupt_file_publishes_nothing_and_keeps_the_last_run(tmp_path):
    w, _, _ = watch(tmp_path)
    grib_run(tmp_path / 'a.grib', RUN_A)
    published = w.scan().run
    w.published(published)
    bad = tmp_path / 'b.grib'
    bad.write_bytes(grib_run(tmp_path / 'x', RUN_B).read_bytes()[:5000])  # truncated
    (tmp_path / 'x').unlink()
    old = time.time() - OLD_S
    os.utime(bad, (old, old))
    scan = w.scan()
    assert scan.run is None and w.current == published
    assert len(scan.lines) == 1 and scan.lines[0].startswith(f'{bad}: ')
    assert scan.lines[0].endswith('(no run whose files began arriving before it is published '
                                  'while it is unreadable)')
    assert 'truncated' in scan.lines[0] or 'unreadable' in scan.lines[0]
    bad.write_bytes(b'')  # empty: a download about to start, perhaps
    os.utime(bad, (old, old))
    assert w.scan().lines == (f'{bad}: empty file, expected GRIB or NetCDF (no run whose files '
                              'began arriving before it is published while it is unreadable)',)
    bad.unlink()
    assert w.scan().run is None and w.scan().lines == ()


def test_a_corrupt_file_holds_back_only_the_runs_it_may_belong_to(tmp_path):
    """Written after run B's first file began arriving, it may be B's: B waits. Left behind
    from before (older than every file of B), it is an older download's: B is published
    with the line still there."""
    w, _, _ = watch(tmp_path)
    bad = tmp_path / 'a-left-behind.grib'
    bad.write_bytes(b'GRIB' + bytes(100))  # a truncated download of some earlier run
    grib_run(tmp_path / 'b.grib', RUN_B)  # written (aged) OLD_S ago
    newer = time.time()
    os.utime(bad, (newer, newer))  # the corrupt file is younger than B's file
    assert w.scan().run is None
    older = os.stat(tmp_path / 'b.grib').st_mtime - 60.0
    os.utime(bad, (older, older))  # now a minute older than B's file
    scan = w.scan()
    assert scan.run is not None and scan.run.run_time == RUN_B
    assert [line for line in scan.lines if line.startswith(f'{bad}: ')] != []


def test_a_file_of_no_forecast_format_is_skipped_and_holds_back_nothing(tmp_path):
    w, _, _ = watch(tmp_path)
    notes = tmp_path / 'README'
    notes.write_text('downloads land here')
    old = time.time() - OLD_S
    os.utime(notes, (old, old))
    grib_run(tmp_path / 'a.grib', RUN_A)
    scan = w.scan()
    assert scan.run.run_time == RUN_A and not scan.trouble
    assert scan.lines == (f'{notes}: neither GRIB nor NetCDF (it starts with text): skipped, '
                          'not a forecast file (a pattern can leave it out)',)


def test_missing_steps_or_members_are_one_line_and_nothing_published(tmp_path):
    grib_run(tmp_path / 'a.grib', RUN_A, steps_h=(12, 18, 24))
    w, _, _ = watch(tmp_path, expect_steps=4)
    scan = w.scan()
    assert scan.run is None
    assert scan.lines == (f'run 2026-12-20 00:00 UTC ({tmp_path / "a.grib"}): 3 valid time(s) '
                          '(2026-12-20T12:00Z, 2026-12-20T18:00Z, 2026-12-21T00:00Z), expected 4: '
                          'steps missing; not published',)
    (tmp_path / 'a.grib').unlink()
    # ENS4: members 0..9 at steps 96..114; member 9 missing at step 108.
    grib_run(tmp_path / 'e.grib', RUN_A, steps_h=(96, 102, 108, 114), source=ENS4,
             keep=lambda number, step: not (number == 9 and step == 108))
    scan = w.scan()
    assert scan.run is None
    assert scan.lines[0].endswith('9 member(s) valid at 2026-12-24T12:00Z but 10 at '
                                  '2026-12-24T00:00Z: members missing; not published')
    (tmp_path / 'e.grib').unlink()
    grib_run(tmp_path / 'e.grib', RUN_A, steps_h=(96, 102, 108, 114), source=ENS4)
    w2, _, _ = watch(tmp_path, expect_steps=4, expect_members=11)
    assert w2.scan().lines[0].endswith('10 member(s), expected 11: members missing; '
                                       'not published')
    w3, _, _ = watch(tmp_path, expect_steps=4, expect_members=10)
    assert w3.scan().run.n_members == 10


def test_a_run_that_failed_to_load_waits_for_its_files_to_change(tmp_path):
    w, _, _ = watch(tmp_path)
    grib_run(tmp_path / 'a.grib', RUN_A)
    run = w.scan().run
    w.failed(run)
    scan = w.scan()
    assert scan.run is None
    assert scan.lines == ('run 2026-12-20 00:00 UTC: could not be loaded; waiting for its '
                          'files to change',)
    grib_run(tmp_path / 'a.grib', RUN_A, add_mps=1.0)
    assert w.scan().run.run_time == RUN_A


def test_hidden_partial_and_escaping_files_are_skipped(tmp_path):
    outside = grib_run(tmp_path.parent / f'{tmp_path.name}-outside.grib', RUN_B)
    watched = tmp_path / 'w'
    watched.mkdir()
    grib_run(watched / 'a.grib', RUN_A)
    grib_run(watched / '.b.grib', RUN_B)
    grib_run(watched / 'c.grib.part', RUN_B)  # renamed by grib_run: write it by hand
    (watched / 'c.grib.part').write_bytes((watched / 'a.grib').read_bytes())
    (watched / 'sub').mkdir()
    (watched / 'link.grib').symlink_to(outside)
    w, _, _ = watch(watched)
    scan = w.scan()
    assert scan.run.run_time == RUN_A and scan.run.paths == (str(watched / 'a.grib'),)
    assert scan.lines == (f'{watched / "link.grib"}: resolves outside the watched directory '
                          f'({outside}), skipped',)


def test_netcdf_runs_come_from_forecast_reference_time(tmp_path):
    path = tmp_path / 'f.nc'
    write_netcdf(synthetic_ensemble(), path)
    old = time.time() - OLD_S
    os.utime(path, (old, old))
    w, _, _ = watch(tmp_path)
    assert w.scan().lines == (f'{path}: no forecast_reference_time (a variable of that '
                              'standard_name or named forecast_reference_time, '
                              'reference_time, reftime, or a global attribute): its run is '
                              'unknown, so it cannot be watched (no run whose files began '
                              'arriving before it is published while it is unreadable)',)
    with netCDF4.Dataset(path, 'a') as ds:
        ds.forecast_reference_time = '2026-12-20T06:00Z'
    os.utime(path, (old, old))
    run = w.scan().run
    assert run.run_time == RUN_B and run.n_members == synthetic_ensemble().n_members


def test_a_cf_forecast_reference_time_variable_dates_a_netcdf_run(tmp_path):
    path = tmp_path / 'f.nc'
    write_netcdf(synthetic_ensemble(), path)
    with netCDF4.Dataset(path, 'a') as ds:
        var = ds.createVariable('reference_time', 'f8', ())
        var.standard_name = 'forecast_reference_time'
        var.units = 'hours since 2026-12-19 00:00:00'
        var[...] = 30.0  # 2026-12-20 06:00
    old = time.time() - OLD_S
    os.utime(path, (old, old))
    assert file_meta(str(path)).runs == (RUN_B,)


def test_a_netcdf_run_named_reftime_is_watched_with_the_readers_run(tmp_path):
    # A scalar ``reftime`` without a standard_name: the reader dates the run by the name,
    # and the watch follows the reader's own rule.
    path = tmp_path / 'f.nc'
    write_netcdf(synthetic_ensemble(), path)
    with netCDF4.Dataset(path, 'a') as ds:
        var = ds.createVariable('reftime', 'f8', ())
        var.units = 'hours since 2016-01-07 00:00:00'
        var[...] = 36.0  # 2016-01-08 12:00 (hand-worked), before the valid time 01-09 00:00
    run = datetime(2016, 1, 8, 12, tzinfo=UTC)
    old = time.time() - OLD_S
    os.utime(path, (old, old))
    loaded = load_forecast([str(path)])
    assert loaded.attributes['run'] == run.isoformat()  # the reader's run
    w, _, _ = watch(tmp_path)
    scan = w.scan()
    assert scan.lines == ()
    assert scan.run.run_time == run and scan.run.paths == (str(path),)
    assert scan.run.n_members == loaded.n_members


def run_with_deadline(fn, timeout_s=30.0):
    """``fn()`` in a thread; its result, or a failure (not a hang) past ``timeout_s``."""
    out: dict = {}

    def target():
        try:
            out['value'] = fn()
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            out['error'] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout_s)
    assert not thread.is_alive(), f'no answer within {timeout_s} s (a hang)'
    if 'error' in out:
        raise out['error']
    return out['value']


def test_a_fifo_marker_is_refused_without_blocking(tmp_path):
    grib_run(tmp_path / 'a.grib', RUN_A)
    os.mkfifo(tmp_path / 'a.grib.done')  # opened for reading, it would block for a writer
    w, _, _ = watch(tmp_path, completion='marker')
    scan = run_with_deadline(w.scan)
    assert scan.run is None
    assert scan.lines == (f'{tmp_path / "a.grib.done"}: is a FIFO (named pipe), expected a '
                          'regular file; a marker must be a regular file, it marks nothing',)


def test_a_marker_linked_to_dev_zero_or_too_long_marks_nothing(tmp_path):
    grib_run(tmp_path / 'a.grib', RUN_A)
    # st_size 0, endless when read: refused by where it resolves, never read.
    (tmp_path / 'a.grib.done').symlink_to('/dev/zero')
    w, _, _ = watch(tmp_path, completion='marker')
    scan = run_with_deadline(w.scan)
    assert scan.run is None
    assert scan.lines == (f'{tmp_path / "a.grib.done"}: a marker that resolves outside the '
                          'watched directory (/dev/zero), expected a file in it; it marks '
                          'nothing',)
    # A regular marker one byte over the cap: read up to the cap and one byte, refused.
    (tmp_path / 'a.grib.done').unlink()
    (tmp_path / 'a.grib.done').write_bytes(b'a.grib\n' * (MARKER_MAX_BYTES // 7 + 1))
    scan = run_with_deadline(w.scan)
    assert scan.run is None
    assert scan.lines == (f'{tmp_path / "a.grib.done"}: a marker of more than 1048576 bytes, '
                          'expected at most 1048576 (one name a line); it marks nothing',)
    (tmp_path / 'a.grib.done').write_text('a.grib\n')
    assert run_with_deadline(w.scan).run.run_time == RUN_A


def test_a_reader_that_failed_transiently_is_asked_again(tmp_path):
    path = grib_run(tmp_path / 'a.grib', RUN_A)
    calls = []

    def flaky(p):
        calls.append(p)
        if len(calls) == 1:
            raise ReaderFailedError(f'{p}: the reader ran past its time limit of 60 s')
        return file_meta(p)

    clock = Clock()
    w = DirectoryWatch(WatchConfig(str(tmp_path)), flaky, clock)
    first = w.scan()
    assert first.run is None
    assert first.lines == (f'{path}: the reader ran past its time limit of 60 s (no run whose '
                           'files began arriving before it is published while it is '
                           'unreadable)',)
    assert w.scan().run is None and len(calls) == 1  # not at every scan: it may stall again
    clock.now += READER_RETRY_S
    second = w.scan()  # the file has not changed: read again all the same, after the wait
    assert second.run.run_time == RUN_A and calls == [str(path), str(path)]
    w.published(second.run)
    assert w.scan().run is None and len(calls) == 2  # a good answer is cached


@pytest.mark.parametrize('kwargs, match', [
    ({'directory': ''}, 'directory is empty'),
    ({'directory': 'd', 'pattern': 'a/*.grib'}, "pattern 'a/\\*.grib': expected a glob"),
    ({'directory': 'd', 'settle_s': -1.0}, 'settle_s=-1.0: expected 0..86400 s'),
    ({'directory': 'd', 'completion': 'size'}, "completion 'size': expected one of settle, "
                                               'marker'),
    ({'directory': 'd', 'expect_steps': -2}, 'expect_steps=-2: expected >= 0'),
], ids=['no-directory', 'pattern-with-dir', 'negative-settle', 'unknown-completion',
        'negative-steps'])
def test_bad_configuration_is_one_line(kwargs, match):
    with pytest.raises(WatchError, match=match):
        WatchConfig(**kwargs)


def test_a_missing_directory_or_a_file_is_one_line(tmp_path):
    with pytest.raises(WatchError, match=f"directory '{tmp_path}/none' does not exist"):
        DirectoryWatch(WatchConfig(str(tmp_path / 'none'))).scan()
    (tmp_path / 'f').write_text('x')
    with pytest.raises(WatchError, match=f"'{tmp_path}/f' is not a directory"):
        DirectoryWatch(WatchConfig(str(tmp_path / 'f'))).scan()


def test_newest_complete_run_waits_for_a_file_being_written(tmp_path):
    grib_run(tmp_path / 'a.grib', RUN_A)
    grib_run(tmp_path / 'b.grib', RUN_B, age_s=None)
    clock = Clock()
    slept = []

    def sleep(s):
        slept.append(s)
        clock.now += s

    run = newest_complete_run(WatchConfig(str(tmp_path), settle_s=3.0), timeout_s=10.0,
                              clock=clock, sleep=sleep)
    assert run.run_time == RUN_B and sum(slept) == pytest.approx(3.0)
    with pytest.raises(WatchError, match='still being written'):
        newest_complete_run(WatchConfig(str(tmp_path), settle_s=30.0), timeout_s=2.0,
                            clock=clock, sleep=sleep)
    empty = tmp_path / 'empty'
    empty.mkdir()
    with pytest.raises(WatchError, match=f"{empty}: no complete run to plan on "
                                         f"\\({empty}: no file matches '\\*'\\)"):
        newest_complete_run(WatchConfig(str(empty)))


# -- python -m interval_planner plan --input DIR ---------------------------------------------

PLAN = ['--level', '250', '--origin', '45,-30', '--destination', '55,0', '--dlat', '1',
        '--dlon', '2', '--fanout', '3', '--tas-kt', '450', '--quiet']


def test_plan_on_a_directory_plans_on_its_newest_complete_run(tmp_path, capsys):
    from interval_planner.cli import main

    incoming = tmp_path / 'incoming'
    incoming.mkdir()
    grib_run(incoming / 'b.grib', RUN_B, steps_h=(12, 18))
    grib_run(incoming / 'a.grib', RUN_A, steps_h=(12, 18))
    grib_run(incoming / 'c.grib', RUN_B + timedelta(hours=6), steps_h=(12,))  # partial
    (incoming / 'notes.txt').write_text('not matched')
    out = tmp_path / 'plan.json'
    assert main(['plan', '--input', str(incoming), '--pattern', '*.grib', '--expect-steps',
                 '2', *PLAN, '-o', str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc['forecast_id'].startswith('b.grib:20261220T06')
    assert doc['forecast']['source'] == str(incoming / 'b.grib')
    capsys.readouterr()
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert main(['plan', '--input', str(empty), *PLAN]) == 2
    assert capsys.readouterr().err == (f'interval_planner: error: {empty}: no complete run to '
                                       f"plan on ({empty}: no file matches '*')\n")
    assert main(['plan', '--input', str(empty), str(incoming / 'a.grib'), *PLAN]) == 2
    assert 'a directory is given alone' in capsys.readouterr().err
