"""The download process (forked by :func:`wind_ingest.fetch.fetch`): resolve the run, fetch
piece by piece, check each piece (GRIB, of the run, the wanted fields once each), crop it
with ecCodes, append it to the run file in the temporary directory."""

from __future__ import annotations

import io
import logging
import os
import time
from collections.abc import Callable, Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from wind_ingest.errors import EnsembleError, FetchError
from wind_ingest.fetch.clients import _Client, _Ecmwf, _Failure, _first_line, _Noaa
from wind_ingest.fetch.plan import FetchPlan, _complete_runs, run_file_name
from wind_ingest.grids import Area
from wind_ingest.times import iso_z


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
