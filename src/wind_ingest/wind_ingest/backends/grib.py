"""Read ensemble winds from GRIB1/GRIB2 with ecCodes (its wheel bundles the C library).

Handles what operational files do: NCEP GRIB2 that packs u and v into one message (read with
multi-field support), ECMWF ENS that splits the control (``cf``, number 0) from the perturbed
members (``pf``, 1..50), several files whose members are stacked by member number, scanning
modes, and geopotential (``z``, or ``gh`` in gpm) when winds are to be derived
(geostrophic); air temperature (``t``, paramId 130, in K) at the level where the files have
it. Files are decoded in a child process (see :mod:`wind_ingest.backends.isolate`),
so that a corrupt file that crashes ecCodes is an error, not the end of the caller.

The backend of GRIB in :mod:`wind_ingest.backends`: :func:`detect`, :func:`open_steps`, and
:func:`wind_ingest.backends.grib_inspect.inspect`.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from datetime import datetime

import numpy as np

from wind_ingest.backends.grib_messages import (
    _Decoder,
    _reader_parts,
    _split,
)
from wind_ingest.backends.isolate import (
    READ_TIMEOUT_S,
    open_regular,
    run_isolated,
    run_isolated_parts,
)
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError, ReaderFailedError
from wind_ingest.grids import Area, crop_indices, geostrophic_crop
from wind_ingest.runs import DEFAULT_RUNS, check_run_steps, check_runs, choose_runs
from wind_ingest.times import iso_z, parse_time, times_listing
from wind_ingest.units import MPS_PER_KT

__all__ = ['G0_MPS2', 'detect', 'open_steps', 'read_grib', 'read_grib_steps',
           'scan_grib']

G0_MPS2 = 9.80665  # standard gravity: geopotential height [gpm] -> geopotential [m2/s2]

_WIND_UNITS = {'m s**-1': 1.0, 'm/s': 1.0, 'm s-1': 1.0, 'knots': MPS_PER_KT, 'kt': MPS_PER_KT}
_GEOPOTENTIAL = {'z': ('m**2 s**-2', 1.0), 'gh': ('gpm', G0_MPS2)}
#: The short name of air temperature (paramId 130), read at the level where present.
TEMPERATURE = 't'
#: The keys whose tables the warm-up loads (those read of every field).
_WARM_KEYS = ('shortName', 'name', 'units', 'typeOfLevel', 'level', 'dataType',
              'stepRange', 'validityDate', 'validityTime', 'dataDate', 'dataTime', 'Ni', 'Nj')
#: What the reader helper imports once, so that its children start at once.
_LIBRARIES = ('eccodes',)
#: The (edition, centre) pairs whose tables this process (the reader helper) has loaded.
_WARMED: set[tuple[int, str]] = set()


def detect(head: bytes) -> bool:
    """Whether a file's first bytes are a GRIB message's (``GRIB`` at 0, or after 4 bytes of
    a record length)."""
    return head.startswith(b'GRIB') or head[4:8] == b'GRIB'


def open_steps(paths: Sequence[str], level_hpa: float | None = None, area: Area | None = None,
               valid_time: datetime | str | None = None, *, geostrophic: bool = False,
               timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS,
               temperature: bool = False) -> list[WindEnsemble]:
    """The backend's reader (:mod:`wind_ingest.backends`): :func:`read_grib_steps`, which
    crops (geostrophic winds after they are derived) and picks ``valid_time`` itself."""
    return read_grib_steps(paths, level_hpa, geostrophic, area, valid_time=valid_time,
                           timeout_s=timeout_s, runs=runs, temperature=temperature)


def _require_eccodes(path):
    try:
        import eccodes
    except (ImportError, RuntimeError) as exc:  # pragma: no cover - installed with the project
        raise ForecastFileError(
            f'{path}: cannot read GRIB, ecCodes is unavailable ({exc})') from None
    return eccodes


def scan_grib(path: str | os.PathLike, wanted: Sequence[str] = (),
              level_hpa: float | Sequence[float] | None = None, *, area: Area | None = None,
              halo: int = 0, timeout_s: float = READ_TIMEOUT_S, isolated: bool = True
              ) -> list[dict]:
    """The keys of every field of a GRIB file, decoded in a child process.

    A GRIB2 file of at least ``SPLIT_MIN_BYTES`` is cut into runs of whole messages, one per
    core (at most ``MAX_READER_PARTS``), decoded by as many children at once; should a part
    fail short of a crash, the whole file is read again by one child, so that every error is
    the one a single reader gives. Each child looks up the slow parameter keys (shortName,
    name, units) once per parameter and crops each field as it is decoded.

    Parameters
    ----------
    path : path
        A GRIB1 or GRIB2 file (regular file).
    wanted : iterable of str
        Short names (``'u'``, ``'z'``) whose fields on pressure levels (``isobaricInhPa``)
        also get their ``values`` [n_lat, n_lon] (rows and columns in the file's order of
        latitudes, longitudes increasing).
    level_hpa : float or list of float, optional
        Decode values only at this pressure level [hPa] (or these levels).
    area : Area, optional
        The child crops the decoded ``values`` to the nodes enclosing this area plus ``halo``
        nodes on each side (as :func:`wind_ingest.grids.crop_indices`), so that only the crop
        crosses the process boundary; such fields' ``lat``/``lon`` are the crop's axes
        (increasing) and ``values`` rows follow them. A field the area does not fit is sent
        whole.
    halo : int
        Nodes kept around the area (1 for centred differences at its edges).
    timeout_s : float
        Longest the child may take [s].
    isolated : bool
        False decodes in this process (trusted files only).

    Returns
    -------
    list of dict
        One per field: ``shortName``, ``name``, ``typeOfLevel``, ``level``, ``units``,
        ``dataType``, ``gridType``, ``edition``, ``number``, ``valid`` and ``run``
        (datetimes, UTC), ``step``; ``lat``, ``lon`` [deg] on regular lat/lon grids.

    Raises
    ------
    ForecastFileError
        Naming the file: not a regular file, truncated or unreadable (the ecCodes error),
        no GRIB messages, or a reader that crashed or timed out.
    """
    path = os.fspath(path)
    box = None if area is None else [area.lat_min, area.lat_max, area.lon_min, area.lon_max]
    args = [sorted(wanted), level_hpa, box, int(halo)]
    answers = None
    split = _split(path, _reader_parts()) if isolated else None
    if split is not None:
        spans, centre = split
        try:
            answers = run_isolated_parts(_scan_here, path, [[*args, span] for span in spans],
                                         timeout_s=timeout_s, preload=_LIBRARIES,
                                         warm_up=_warm_new, warm=[(2, centre)])
        except ReaderFailedError:
            raise
        except ForecastFileError:
            answers = None  # read again by one child, which names the problem as ever
        if answers is not None and [len(m.get('fields', ())) for m, _ in answers] \
                != [span[1] for span in spans]:
            answers = None  # ecCodes saw the messages otherwise than their lengths said
    if answers is None:
        answers = [run_isolated(_scan_here, path, *args, timeout_s=timeout_s,
                                isolated=isolated, preload=_LIBRARIES, warm_up=_warm_new)]
    try:
        fields = []
        for meta, arrays in answers:
            for i, info in enumerate(meta['fields']):
                info = dict(info)
                for key in ('valid', 'run'):
                    info[key] = datetime.fromisoformat(info[key])
                for key in ('lat', 'lon', 'values'):
                    if f'{i}.{key}' in arrays:
                        info[key] = arrays[f'{i}.{key}']
                fields.append(info)
    except (KeyError, TypeError, ValueError):
        raise ForecastFileError(f'{path}: the GRIB reader sent malformed fields') from None
    return fields


def _scan_here(path, wanted, level_hpa, box=None, halo=0, span=None):
    """Decode the fields of ``path`` in this process (the child): ``(meta, arrays)``.

    ``span`` ``[offset, count, first]`` reads only ``count`` fields from the message at byte
    ``offset`` on, numbering them from ``first`` (a part of the file, see :func:`_split`).
    """
    area = None if box is None else Area(*box)
    eccodes = _require_eccodes(path)
    eccodes.codes_grib_multi_support_on()
    offset, count, first = (0, None, 1) if span is None else span
    fields: list[dict] = []
    arrays: dict = {}
    decoder = _Decoder(eccodes, path, set(wanted), level_hpa, area, halo)
    with open_regular(path) as f:
        decoder.fd = f.fileno()
        f.seek(offset)
        while count is None or len(fields) < count:
            index = first + len(fields)
            try:
                h = eccodes.codes_grib_new_from_file(f)
            except eccodes.CodesInternalError as exc:
                raise ForecastFileError(
                    f'{path}: GRIB message {index} is unreadable or truncated ({exc})'
                ) from None
            if h is None:
                break
            try:
                info = decoder.fields(h, index)
            except eccodes.CodesInternalError as exc:
                raise ForecastFileError(
                    f'{path}: GRIB message {index} is unreadable ({exc})') from None
            finally:
                eccodes.codes_release(h)
            for key in ('lat', 'lon', 'values'):
                if key in info:
                    arrays[f'{len(fields)}.{key}'] = info.pop(key)
            fields.append({**info, 'valid': info['valid'].isoformat(),
                           'run': info['run'].isoformat()})
    if not fields and span is None:
        raise ForecastFileError(f'{path}: no GRIB messages (not a GRIB file?)')
    warm = sorted({(f['edition'], f['centre']) for f in fields})
    return {'fields': fields, 'warm': warm}, arrays


def warm_up(pairs: Iterable[tuple[int, str | int]]) -> None:
    """Load ecCodes' tables for GRIB ``(edition, centre)`` pairs in this process.

    ecCodes parses its definition files on first use (0.2-0.5 s per edition and centre);
    the reader helper calls this with what its children met, so that later children, forked
    from it, decode at once. The messages are ecCodes' own samples; failures are ignored.
    """
    eccodes = _require_eccodes('warm-up')
    eccodes.codes_grib_multi_support_on()
    for edition, centre in pairs:
        try:
            h = eccodes.codes_grib_new_from_samples(f'regular_ll_pl_grib{int(edition)}')
        except eccodes.CodesInternalError:  # pragma: no cover - samples ship with ecCodes
            continue
        try:  # the centre by its abbreviation ('ecmf') or its number (98)
            eccodes.codes_set(h, 'centre', int(centre) if str(centre).isdigit() else centre)
            for key in _WARM_KEYS:
                eccodes.codes_get(h, key)
            _Decoder(eccodes, 'warm-up', {eccodes.codes_get(h, 'shortName')}, None).fields(h, 1)
        except (eccodes.CodesInternalError, ForecastFileError):
            pass
        finally:
            eccodes.codes_release(h)


def _warm_new(pairs) -> None:
    """:func:`warm_up` for the well-formed pairs not yet warmed in this process (the reader
    helper calls it with what a request or a child's answer names: it checks them)."""
    try:
        wanted = {(int(e), str(c)) for e, c in pairs if int(e) in (1, 2) and len(str(c)) < 32}
    except (ValueError, TypeError):
        return
    if wanted - _WARMED:
        warm_up(sorted(wanted - _WARMED))
        _WARMED.update(wanted)


def read_grib(paths: str | os.PathLike | Sequence[str | os.PathLike],
              level_hpa: float | None = None, geostrophic: bool = False,
              area: Area | None = None, *, valid_time: datetime | str | None = None,
              timeout_s: float = READ_TIMEOUT_S, isolated: bool = True,
              runs: str = DEFAULT_RUNS) -> WindEnsemble:
    """Read the u/v (or, with ``geostrophic``, the geopotential) ensemble at one pressure level
    and one valid time.

    Parameters
    ----------
    paths : path or list of paths
        GRIB files; their members are stacked by member number (control first).
    level_hpa : float, optional
        Pressure level [hPa]; may be left out when the files hold a single level.
    geostrophic : bool
        Derive geostrophic winds from geopotential (``z`` or ``gh``) instead of reading u/v.
    area : Area, optional
        Crop to the nodes enclosing this area. Geostrophic winds are derived on the data's
        full extent first (:func:`wind_ingest.grids.geostrophic_crop`): the crop's edges get
        centred differences.
    valid_time : datetime or ISO 8601 str, optional
        The step to read; needed where the files hold several valid times.
    timeout_s : float
        Longest the child process may take to decode one file [s].
    isolated : bool
        Decode in a child process (default), so that a crash of ecCodes on a corrupt file
        is an error; False decodes in this process (trusted files only).
    runs : str
        Where a valid time comes from several runs (``dataDate``/``dataTime``):
        ``'one'`` refuses, ``'latest'`` keeps its latest run (:mod:`wind_ingest.runs`).

    Raises
    ------
    ForecastFileError
        Naming the file and the problem: not a regular file, unreadable or truncated, no such
        variable, level or valid time, several valid times and none chosen (``FILE: holds 4
        valid times (...): choose one with valid_time / --valid-time``), members on different
        grids, bad units, missing values, a reader that crashed or timed out.
    """
    steps = read_grib_steps(paths, level_hpa, geostrophic, area, valid_time=valid_time,
                            timeout_s=timeout_s, isolated=isolated, runs=runs)
    if len(steps) > 1:
        raise ForecastFileError(
            f'{steps[0].source}: holds {len(steps)} valid times '
            f'({times_listing([e.valid_time for e in steps])}): choose one with valid_time / '
            '--valid-time')
    return steps[0]


def read_grib_steps(paths: str | os.PathLike | Sequence[str | os.PathLike],
                    level_hpa: float | None = None, geostrophic: bool = False,
                    area: Area | None = None, *, valid_time: datetime | str | None = None,
                    timeout_s: float = READ_TIMEOUT_S, isolated: bool = True,
                    runs: str = DEFAULT_RUNS, temperature: bool = False,
                    scanned: Mapping[str, list[dict]] | None = None) -> list[WindEnsemble]:
    """Every valid time of GRIB files, one :class:`WindEnsemble` per step, in time order.

    The steps may come in one file (several ``step``/validity times) or in several files
    (one per step, or members split across files, in any order); each field is placed by
    its validity date and time and its run (``dataDate``/``dataTime``). The steps may be of
    one run (a forecast) or of several (analyses, each valid time its own run at step 0, as
    ERA5; files of several runs): each valid time is read from one run, chosen by ``runs``
    where the files hold it from several (:func:`wind_ingest.runs.choose_runs`). Each step's
    ``attributes`` say its ``run`` and ``step``. All steps must share the grid and the
    members. Arguments as :func:`read_grib`; ``valid_time`` keeps only that step. With
    ``temperature``, the air temperature (:data:`TEMPERATURE`) at the level, where the files
    have it, is each step's ``temperature_k`` (every member needs it then: one without is
    refused); without, it is not decoded (as before temperature was read). ``scanned``:
    the fields of each path as :func:`scan_grib` gave them (with the values of this level),
    not scanned again (:func:`wind_ingest.backends.grib_levels.read_grib_levels` scans each
    file once for all its levels).

    Raises
    ------
    ForecastFileError
        As :func:`read_grib`, and one line for a field that appears twice at one valid time
        and run (duplicate steps), a valid time of several runs with ``runs='one'``, a run
        with a missing step (:func:`wind_ingest.runs.check_run_steps`), steps on different
        grids, a step that lacks members the others have, or a ``valid_time`` the files do
        not hold (the message lists those they hold).
    """
    paths = [str(os.fspath(p)) for p in ([paths] if isinstance(paths, (str, os.PathLike))
                                         else paths)]
    label = ' + '.join(str(p) for p in paths)
    winds = ('z', 'gh') if geostrophic else ('u', 'v')
    wanted = (*winds, TEMPERATURE) if temperature else winds
    try:
        runs = check_runs(runs)
        chosen = None if valid_time is None else parse_time(valid_time, 'valid time')
    except (EnsembleError, ForecastFileError) as exc:
        raise ForecastFileError(f'{label}: {exc}') from None

    def wanted_field(info):
        return info['typeOfLevel'] == 'isobaricInhPa' and info['shortName'] in wanted and (
            level_hpa is None or info['level'] == level_hpa)

    by_level: dict = {}
    names: set = set()
    levels: set = set()
    for path in paths:
        for info in scanned[str(path)] if scanned is not None else scan_grib(
                path, wanted, level_hpa, area=area, halo=1 if geostrophic else 0,
                timeout_s=timeout_s, isolated=isolated):
            names.add(info['shortName'])
            if info['typeOfLevel'] == 'isobaricInhPa' and info['shortName'] in winds:
                levels.add(info['level'])
            if not wanted_field(info):
                continue
            if info['gridType'] != 'regular_ll':
                raise ForecastFileError(
                    f"{path}: grid type {info['gridType']!r}, expected 'regular_ll'")
            fields = by_level.setdefault(info['level'], {}).setdefault(
                info['valid'], {}).setdefault(info['run'], {})
            key = (info['shortName'], info['number'])
            if key in fields:
                raise ForecastFileError(
                    f"{path}: member {info['number']} of {info['shortName']} at "
                    f"{info['level']:g} hPa valid {times_listing([info['valid']])} appears "
                    'twice (a duplicate step)')
            fields[key] = (path, info)
    if not levels:
        hint = (' (the file has geopotential: derive geostrophic winds)'
                if not geostrophic and names & {'z', 'gh'} else '')
        raise ForecastFileError(
            f'{label}: no {"/".join(winds)} on pressure levels; variables are '
            f'{", ".join(sorted(names))}{hint}')
    if level_hpa is None:
        if len(levels) > 1:
            raise ForecastFileError(
                f'{label}: {len(levels)} pressure levels ({_levels(levels)} hPa); '
                'choose one')
        level_hpa = next(iter(levels))
    if level_hpa not in levels:
        raise ForecastFileError(
            f'{label}: no {"/".join(winds)} at {level_hpa:g} hPa; levels are '
            f'{_levels(levels)} hPa')
    by_time = dict(sorted(by_level.pop(level_hpa).items()))
    by_level.clear()  # each step's fields are let go once it is assembled
    if chosen is not None:
        if chosen not in by_time:
            raise ForecastFileError(
                f'{label}: no step valid at {times_listing([chosen])}; valid times are '
                f'{times_listing(list(by_time), most=1000)}')
        by_time = {chosen: by_time[chosen]}
    else:
        valid_by_run: defaultdict = defaultdict(list)
        for when, held in by_time.items():
            for run in held:
                valid_by_run[run].append(when)
        check_run_steps(valid_by_run, label)
    by_time = {when: fields for when, (_, fields) in choose_runs(by_time, runs, label).items()}
    _check_steps(by_time)
    firsts = [next(iter(fields.values()))[1] for fields in by_time.values()]
    span = None  # a series of several runs: its id names the first and last step's
    if len({info['run'] for info in firsts}) > 1:
        span = f'{_run_step_id(firsts[0])}..{_run_step_id(firsts[-1])}'
    series: dict = {}  # each step's winds are assembled straight into one array of all

    def into(k):
        def array(name, shape):  # step k of the series' array of `name` (its first: made)
            if name not in series:
                series[name] = np.empty((len(times), *shape))
            whole = series[name]
            return whole[k] if whole.shape[1:] == shape else np.empty(shape)
        return array

    times = list(by_time)
    try:
        steps = [_assemble(by_time.pop(when), label, level_hpa, geostrophic, area, span,
                           into(k)) for k, when in enumerate(times)]
        for whole in series.values():  # read-only: the steps join without a copy
            whole.flags.writeable = False
        return steps
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
    except (ValueError, IndexError, TypeError, ArithmeticError) as exc:
        # Fields that decoded but do not fit together (a corrupt file): one line, no trace.
        raise ForecastFileError(
            f'{label}: fields inconsistent ({type(exc).__name__}: {exc})') from None


def _run_step_id(info) -> str:
    """``20160109T00+6h``: a step's run and step, as a forecast id names them."""
    return f"{info['run']:%Y%m%dT%H}+{info['step']}h"


def _check_steps(by_time):
    """Steps of one series: one grid, the same fields (members) at every time."""
    times = list(by_time)
    first_fields = by_time[times[0]]
    first_path, first = next(iter(first_fields.values()))
    for when in times[1:]:
        fields = by_time[when]
        path, info = next(iter(fields.values()))
        if info['lat'].shape != first['lat'].shape or info['lon'].shape != first['lon'].shape \
                or not (np.allclose(info['lat'], first['lat'])
                        and np.allclose(info['lon'], first['lon'])):
            raise ForecastFileError(
                f'{path}: step valid {times_listing([when])} lies on another grid than step '
                f'{times_listing([times[0]])} ({first_path}): steps must share a grid')
        missing = set(first_fields) - set(fields)
        extra = set(fields) - set(first_fields)
        if missing or extra:
            name, number = sorted(missing or extra)[0]
            lacking, having = (when, times[0]) if missing else (times[0], when)
            of = ('' if info['run'] == first['run'] else
                  f' (valid {iso_z(when)} is of the run {iso_z(info["run"])}, '
                  f'{iso_z(times[0])} of {iso_z(first["run"])})')
            raise ForecastFileError(
                f'{path}: member {number} of {name} is missing at valid '
                f'{times_listing([lacking])} but present at {times_listing([having])}: '
                f'every step needs every member{of}')


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose``, at once for the same axis (the fields of one reader share theirs)."""
    return a is b or (a.shape == b.shape and np.array_equal(a, b)) or np.allclose(a, b)


def _levels(levels):
    return ', '.join(f'{v:g}' for v in sorted(levels))


def _temperature_scale(path, info):
    """Air temperature comes in K (GRIB's unit for paramId 130); anything else is refused."""
    if info['units'] != 'K':
        raise ForecastFileError(f"{path}: {info['shortName']} has units {info['units']!r}, "
                                'expected K')
    return 1.0


def _assemble(fields, label, level_hpa, geostrophic, area, span=None, into=None):
    """One step's WindEnsemble from its fields; ``into(name, shape)``, if given, is where
    the winds and the temperature (the stacks that are kept) are written."""
    first_path, first = next(iter(fields.values()))
    members = sorted({number for _, number in fields})
    for path, info in fields.values():
        for key in ('valid', 'run'):
            if info[key] != first[key]:
                raise ForecastFileError(
                    f'{path}: {key} time {info[key]:%Y-%m-%d %H:%M} differs from '
                    f'{first[key]:%Y-%m-%d %H:%M} of {first_path}')
        if info['lat'].shape != first['lat'].shape or not (
                _close(info['lat'], first['lat']) and _close(info['lon'], first['lon'])):
            raise ForecastFileError(f'{path}: members lie on different grids')
    lat, lon = first['lat'], first['lon']
    flip = lat[0] > lat[-1]
    if flip:
        lat = lat[::-1]
    grid_lat, grid_lon = lat, lon  # the fields' own grid (with a halo for geostrophic)

    def stack(name, scale_for, rows=slice(None), cols=slice(None), check=True):
        out = None
        for k, number in enumerate(members):
            path, info = fields.get((name, number), (None, None))
            if info is None:
                raise ForecastFileError(f'{label}: member {number} has no {name} at '
                                        f'{level_hpa:g} hPa')
            values = (info['values'][::-1] if flip else info['values'])[rows]
            if not (isinstance(cols, slice) or (cols.size == values.shape[1]
                                                and np.array_equal(cols, np.arange(cols.size)))):
                values = values[:, cols]  # (fields the reader cropped need no second crop)
            if check and np.isnan(values).any():
                raise ForecastFileError(
                    f'{path}: {name} of member {number} has {int(np.isnan(values).sum())} '
                    'missing values; winds with gaps cannot be planned')
            if out is None:  # (a checked stack is kept: the step's winds)
                shape = (len(members), *values.shape)
                out = np.empty(shape) if into is None or not check else into(name, shape)
            out[k] = values
            scale = scale_for(path, info)
            if scale != 1.0:
                out[k] *= scale
        return out

    def wind_scale(path, info):
        try:
            return _WIND_UNITS[info['units']]
        except KeyError:
            raise ForecastFileError(
                f"{path}: {info['shortName']} has units {info['units']!r}, expected m s**-1 "
                'or knots') from None

    attributes = {'run': first['run'].isoformat(), 'step': first['step'],
                  'members': len(members)}
    if area is not None:
        attributes['area'] = [area.lat_min, area.lat_max, area.lon_min, area.lon_max]
    if geostrophic:
        name = 'z' if any(n == 'z' for n, _ in fields) else 'gh'
        unit, scale = _GEOPOTENTIAL[name]

        def z_scale(path, info):
            if info['units'] != unit:
                raise ForecastFileError(f"{path}: {name} has units {info['units']!r}, "
                                        f'expected {unit}')
            return scale

        try:  # derived on all the data hold (the reader kept a halo), then cropped
            east, north, lat, lon = geostrophic_crop(stack(name, z_scale, check=False), lat,
                                                     lon, area)
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None
        bad = np.isnan(east) | np.isnan(north)
        if bad.any():
            raise ForecastFileError(
                f'{first_path}: {name} has missing values ({int(bad.sum())} nodes of the '
                'derived winds); winds with gaps cannot be planned')
        attributes['wind'] = f'geostrophic, derived from {name}'
    else:
        rows: slice = slice(None)
        cols: slice | np.ndarray = slice(None)
        if area is not None:
            try:
                rows, cols, lat, lon = crop_indices(lat, lon, area)
            except EnsembleError as exc:
                raise ForecastFileError(f'{label}: {exc}') from None
        east, north = stack('u', wind_scale, rows, cols), stack('v', wind_scale, rows, cols)
        attributes['wind'] = 'u/v'
    temperature = None
    if any(name == TEMPERATURE for name, _ in fields):
        rows, cols = slice(None), slice(None)
        if area is not None:
            try:
                rows, cols, _, _ = crop_indices(grid_lat, grid_lon, area)
            except EnsembleError as exc:
                raise ForecastFileError(f'{label}: {exc}') from None
        temperature = stack(TEMPERATURE, _temperature_scale, rows, cols)
    forecast_id = (f'{os.path.basename(first_path)}:{span or _run_step_id(first)}:'
                   f'{level_hpa:g}hPa' + (':geostrophic' if geostrophic else ''))
    try:
        return WindEnsemble.one_step(lat, lon, east, north, first['valid'], temperature,
                                     level_pa=float(level_hpa) * 100.0, source=label,
                                     forecast_id=forecast_id, attributes=attributes)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
