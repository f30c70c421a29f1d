"""Read ensemble winds from NetCDF (netCDF4-python, which reads NetCDF3 and 4); the writer
is :mod:`wind_ingest.backends.netcdf_write`.

A readable file has an eastward and a northward wind variable, found by CF standard name
(``eastward_wind``/``northward_wind``) or by the common short names (``u``/``v``, ``ugrd``/
``vgrd``), on dimensions (member, latitude, longitude) in any order of names listed below.
Dimensions of length 1 (time, level) are dropped; a member dimension may be absent (one
member). A time dimension (``time``, ``valid_time``) of several valid times is read as a time
series, its coordinate variable (CF units such as ``hours since ...``) giving the times, which
must increase strictly. Units must be m/s or knots (converted).

On request (``temperature``), the air temperature, where the file has it (CF standard name
``air_temperature``, or the names ``t``, ``ta``, ``temperature``, ``air_temperature``), is
read at the winds' level on their dimensions, in K (or Celsius, converted): each step's
``temperature_k``. A temperature variable without the winds' level is left out; one on other
dimensions is refused.

The run of each step (its forecast's reference time) is a ``forecast_reference_time``
variable (found by that CF standard name, or by the names ``forecast_reference_time``,
``reference_time``, ``reftime``): a scalar (one run for every step: a forecast) or one value
per time of the time dimension (a series of analyses, or steps of several runs); else a
global attribute ``forecast_reference_time`` in ISO 8601 (one run; as the watched directory
reads it, :mod:`wind_ingest.watch`). Each step's
``attributes`` then say its ``run`` and ``step`` (hours from the run). Without one the runs
are unknown: the steps carry no run, and files of one valid time stack their members.

The backend of NetCDF in :mod:`wind_ingest.backends`: :func:`detect`, :func:`open_steps`
(files of one valid time stack their members, in the order of the files; files of other
times add steps), and :func:`wind_ingest.backends.netcdf_inspect.inspect` and
:func:`~wind_ingest.backends.netcdf_inspect.pressure_levels`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import Any

import numpy as np

from wind_ingest.backends.isolate import READ_TIMEOUT_S, run_isolated
from wind_ingest.backends.netcdf_length import check_netcdf_length, netcdf_needed_bytes
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import Area, crop
from wind_ingest.runs import (
    DEFAULT_RUNS,
    check_run_steps,
    check_runs,
    choose_runs,
    lead_h,
)
from wind_ingest.times import parse_time, times_listing
from wind_ingest.units import MPS_PER_KT

__all__ = ['check_netcdf_length', 'detect', 'netcdf_needed_bytes', 'open_steps', 'read_netcdf',
           'read_netcdf_steps']


_WIND_NAMES = {
    'east': ('eastward_wind', ('u', 'ugrd', 'u_wind', 'uwnd', 'eastward_wind')),
    'north': ('northward_wind', ('v', 'vgrd', 'v_wind', 'vwnd', 'northward_wind')),
}
#: Air temperature: its CF standard name and the names it goes by.
_TEMPERATURE_NAMES = ('air_temperature', ('t', 'ta', 'temperature', 'air_temperature'))
#: Temperature units accepted: (scale, offset) to K.
_UNITS_TO_K = {'k': (1.0, 0.0), 'kelvin': (1.0, 0.0), 'degk': (1.0, 0.0),
               'degc': (1.0, 273.15), 'deg_c': (1.0, 273.15), 'celsius': (1.0, 273.15),
               'degree_celsius': (1.0, 273.15), 'degrees_celsius': (1.0, 273.15)}
_LAT_NAMES = ('latitude', 'lat', 'y')
_LON_NAMES = ('longitude', 'lon', 'x')
_MEMBER_NAMES = ('member', 'number', 'realization', 'ensemble', 'ens')
_TIME_NAMES = ('time', 'valid_time', 'times')
_RUN_NAMES = ('forecast_reference_time', 'reference_time', 'reftime')
_LEVEL_NAMES = ('level', 'isobaricInhPa', 'plev', 'pressure', 'lev', 'pressure_level')
_UNITS_TO_MPS = {
    'm s-1': 1.0, 'm/s': 1.0, 'm s**-1': 1.0, 'ms-1': 1.0, 'm.s-1': 1.0, 'meter/second': 1.0,
    'meters/second': 1.0, 'metre/second': 1.0,
    'kt': MPS_PER_KT, 'kts': MPS_PER_KT, 'knot': MPS_PER_KT, 'knots': MPS_PER_KT,
}
#: What the reader helper imports once, so that its children start at once.
_LIBRARIES = ('netCDF4', 'cftime')
#: The first bytes of NetCDF-3 (CDF-1, CDF-2, CDF-5) and of NetCDF-4 (HDF5) files.
_SIGNATURES = (b'CDF\x01', b'CDF\x02', b'CDF\x05', b'\x89HDF')


def detect(head: bytes) -> bool:
    """Whether a file's first bytes are those of NetCDF-3 or of NetCDF-4 (HDF5)."""
    return head.startswith(_SIGNATURES)


def open_steps(paths: Sequence[str], level_hpa: float | None = None, area: Area | None = None,
               valid_time: datetime | str | None = None, *, geostrophic: bool = False,
               timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS,
               temperature: bool = False) -> list[WindEnsemble]:
    """The backend's reader (:mod:`wind_ingest.backends`): the steps of NetCDF files in time
    order, cropped to ``area``, only ``valid_time`` where given (with ``temperature``, each
    with its air temperature where the file has it).

    Each file is read by :func:`read_netcdf_steps`; files of the same valid time and run
    stack their members (in the order of the files), files of other times add steps; a
    valid time of several runs is refused or read from its latest, as ``runs`` says
    (:func:`wind_ingest.runs.choose_runs`).

    Raises
    ------
    ForecastFileError
        As :func:`read_netcdf_steps`; for ``geostrophic`` (GRIB only), files of one valid
        time on different grids or levels, undated files among dated ones, a step that some
        files lack, a valid time of several runs with ``runs='one'``, a run with a missing
        step, a ``valid_time`` the files do not hold, an area off the grid.
    """
    label = ' + '.join(str(p) for p in paths)
    if geostrophic:
        raise ForecastFileError(f'{label}: geostrophic winds are derived from GRIB files only')
    runs = check_runs(runs)
    steps = _steps([read_netcdf_steps(p, level_hpa, timeout_s=timeout_s,
                                      temperature=temperature) for p in paths],
                   label, valid_time, runs)
    if area is not None:
        try:
            steps = [crop(e, area) for e in steps]
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None
    return steps


def read_netcdf(path: str | os.PathLike, level_hpa: float | None = None, *,
                valid_time: datetime | str | None = None,
                timeout_s: float = READ_TIMEOUT_S, isolated: bool = True) -> WindEnsemble:
    """Read an ensemble of u/v winds at one valid time from a NetCDF file.

    The file is checked against its own header first (a NetCDF-3 file shorter than its
    variables' offsets and sizes, or an HDF5 file shorter than its end-of-file address, is
    refused), then read in a child process (:func:`wind_ingest.backends.isolate.run_isolated`).

    Parameters
    ----------
    path : path
        A NetCDF-3 (CDF-1, CDF-2, CDF-5) or NetCDF-4 file; regular files only.
    level_hpa : float, optional
        Selects a pressure level [hPa] where the winds have a level dimension of several
        levels (``level``, ``isobaricInhPa``, ``plev``, ``pressure``, ``lev``).
    valid_time : datetime or ISO 8601 str, optional
        The step to read where the file has a time dimension of several valid times.
    timeout_s : float
        Longest the child process may take [s].
    isolated : bool
        False reads in this process (trusted files only).

    Raises
    ------
    ForecastFileError
        If the file cannot be opened, is truncated (``PATH: truncated: header needs N bytes,
        file has M``), holds no usable winds, or several valid times and none chosen
        (``PATH: holds 4 valid times (...): choose one with valid_time / --valid-time``);
        the message names the file.
    """
    steps = read_netcdf_steps(path, level_hpa, valid_time=valid_time, timeout_s=timeout_s,
                              isolated=isolated)
    if len(steps) > 1:
        raise ForecastFileError(
            f'{os.fspath(path)}: holds {len(steps)} valid times '
            f'({times_listing([e.valid_time for e in steps])}): choose one with valid_time / '
            '--valid-time')
    return steps[0]


def read_netcdf_steps(path: str | os.PathLike, level_hpa: float | None = None, *,
                      valid_time: datetime | str | None = None,
                      timeout_s: float = READ_TIMEOUT_S, isolated: bool = True,
                      temperature: bool = False) -> list[WindEnsemble]:
    """Every valid time of a NetCDF file, one :class:`WindEnsemble` per step, in time order
    (one step for a file without a time dimension). Arguments as :func:`read_netcdf`;
    ``temperature`` also reads the air temperature at the level (see the module).

    Raises
    ------
    ForecastFileError
        As :func:`read_netcdf`; and for a time dimension without times, with missing,
        repeated or decreasing times, or a ``valid_time`` that the file does not hold.
    """
    path = os.fspath(path)
    try:
        chosen = None if valid_time is None else parse_time(valid_time, 'valid time')
    except EnsembleError as exc:
        raise ForecastFileError(f'{path}: {exc}') from None
    meta, arrays = run_isolated(_read_here, path, level_hpa, bool(temperature),
                                timeout_s=timeout_s, isolated=isolated, preload=_LIBRARIES)
    try:
        times = [None if t is None else datetime.fromisoformat(t)
                 for t in meta['valid_times']]
        run_times = [None if r is None else datetime.fromisoformat(r)
                     for r in meta.get('runs') or [None] * len(times)]
        if len(run_times) != len(times):
            raise ValueError('runs')
        east, north = arrays['east'], arrays['north']
        if east.ndim != 4 or east.shape != north.shape or east.shape[0] != len(times):
            raise ValueError('shapes')
        for when, run in zip(times, run_times, strict=True):
            if run is not None and when is not None and run > when:
                raise ForecastFileError(
                    f'{path}: the step valid {times_listing([when])} is of a later run '
                    f'({times_listing([run])}): a run precedes its valid times')
        picks = range(len(times))
        if chosen is not None:
            if chosen not in times:
                raise ForecastFileError(
                    f'{path}: no step valid at {times_listing([chosen])}; valid times are '
                    f'{times_listing(times, most=1000)}')
            picks = range(times.index(chosen), times.index(chosen) + 1)
        t_k = arrays.get('temperature')
        if t_k is not None and t_k.shape != east.shape:
            raise ValueError('temperature shape')
        return [WindEnsemble.one_step(arrays['lat'], arrays['lon'], east[k], north[k], times[k],
                                      None if t_k is None else t_k[k],
                                      level_pa=meta['level_pa'], source=path,
                                      forecast_id=str(meta['forecast_id']),
                                      attributes=_run_attributes(times[k], run_times[k]))
                for k in picks]
    except EnsembleError as exc:
        raise ForecastFileError(f'{path}: {exc}') from None
    except (KeyError, TypeError, ValueError):
        raise ForecastFileError(f'{path}: the NetCDF reader sent a malformed answer') from None


def _run_attributes(valid: datetime | None, run: datetime | None) -> dict:
    """A step's provenance: its ``run`` (ISO 8601) and ``step`` (hours from it, as GRIB's
    ``stepRange``), none where the run is unknown."""
    if run is None:
        return {}
    lead = lead_h(valid, run)
    return {'run': run.isoformat(), **({} if lead is None else {'step': f'{lead:g}'})}


def _run_of(step: WindEnsemble) -> datetime | None:
    run = step.attributes.get('run')
    return None if run is None else datetime.fromisoformat(run)


def _steps(per_file: list[list[WindEnsemble]], label: str,
           valid_time: datetime | str | None, runs: str = DEFAULT_RUNS) -> list[WindEnsemble]:
    """Steps of NetCDF files: files of the same valid time and run stack their members (in
    the order of the files), files of other times add steps, a valid time of several runs is
    read from one (``runs``); sorted by valid time."""
    by_run: dict = {}
    for steps in per_file:
        for step in steps:
            by_run.setdefault(step.valid_time, {}).setdefault(_run_of(step), []).append(step)
    if len(by_run) > 1 and None in by_run:
        undated = next(iter(by_run[None].values()))[0].source
        raise ForecastFileError(f'{undated}: has no valid time, the other files have: the '
                                'steps of a series need their valid times')
    if valid_time is not None:  # the chosen valid time alone, as GRIB reads it
        try:
            chosen = parse_time(valid_time, 'valid time')
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None
        if chosen not in by_run:
            listed = sorted(by_run, key=lambda t: (t is not None, t))
            raise ForecastFileError(f'{label}: no step valid at {times_listing([chosen])}; '
                                    f'valid times are {times_listing(listed, most=1000)}')
        by_run = {chosen: by_run[chosen]}
    else:
        valid_by_run: dict = {}
        for when, held in by_run.items():
            for run in held:
                valid_by_run.setdefault(run, []).append(when)
        check_run_steps(valid_by_run, label)
    by_time = {when: held for when, (_, held) in choose_runs(by_run, runs, label).items()}
    times = sorted(by_time, key=lambda t: (t is not None, t))
    counts = {t: len(by_time[t]) for t in times}
    if len(set(counts.values())) > 1:
        most = max(counts, key=lambda t: counts[t])
        least = min(counts, key=lambda t: counts[t])
        raise ForecastFileError(
            f'{label}: {counts[least]} file(s) hold valid time {times_listing([least])} but '
            f'{counts[most]} hold {times_listing([most])}: a step is missing')
    return [_stack(by_time[t], ' + '.join(e.source for e in by_time[t])) for t in times]


def _stack(ensembles, label) -> WindEnsemble:
    """Members of several files of one forecast, in the order of the files."""
    first = ensembles[0]
    if len(ensembles) == 1:
        return first
    for other in ensembles[1:]:
        if not (np.array_equal(other.lat_deg, first.lat_deg)
                and np.array_equal(other.lon_deg, first.lon_deg)):
            raise ForecastFileError(f'{other.source}: grid differs from {first.source}')
        for key in ('valid_time', 'level_pa'):
            if getattr(other, key) != getattr(first, key):
                raise ForecastFileError(
                    f'{other.source}: {key} {getattr(other, key)} differs from '
                    f'{getattr(first, key)} of {first.source}')
    if len({e.temperature_k is None for e in ensembles}) > 1:
        lacking = next(e for e in ensembles if e.temperature_k is None)
        having = next(e for e in ensembles if e.temperature_k is not None)
        raise ForecastFileError(f'{lacking.source}: has no air temperature, {having.source} '
                                'has: the members of a forecast need it in every file or none')
    return first.replace(source=label, attributes=dict(first.attributes), **{
        name: np.concatenate([e.timed()[name] for e in ensembles], axis=1)
        for name in first.timed()})


def open_dataset(path: str) -> Any:
    """``path`` opened for reading, a ``netCDF4.Dataset`` (in a child process: the rest of
    the package must not need netCDF4), its declared length checked first; one line if it
    is no NetCDF."""
    import netCDF4

    check_netcdf_length(path)
    try:
        return netCDF4.Dataset(path, 'r')
    except (OSError, ValueError, RuntimeError) as exc:
        raise ForecastFileError(f'{path}: cannot open as NetCDF ({exc})') from None


def _read_here(path, level_hpa, temperature=False):
    """Read ``path`` in this process (the child): ``(meta, arrays)``, the winds as
    [time, member, lat, lon] and ``meta['valid_times']`` (ISO text or None, one per step)."""
    dataset = open_dataset(path)
    try:
        with dataset:
            dataset.set_auto_mask(True)
            east, dims, level_found = _read_wind(dataset, path, 'east', level_hpa)
            north, north_dims, _ = _read_wind(dataset, path, 'north', level_hpa)
            if north_dims != dims:
                raise ForecastFileError(
                    f'{path}: u has dimensions {dims} but v has {north_dims}')
            lat = _coordinate(dataset, path, dims[2])
            lon = _coordinate(dataset, path, dims[3])
            if dims[0] is None:
                valid_times = [_valid_time(dataset)]
            else:
                valid_times = _valid_times(dataset, path, dims[0])
            level_pa = level_found * 100.0 if level_found is not None else _level_pa(dataset)
            temperature = None if not temperature else _read_temperature(
                dataset, path, level_hpa if level_pa is None else level_pa / 100.0, dims)
            runs = _run_times(dataset, path, dims[0], len(valid_times))
            forecast_id = getattr(dataset, 'forecast_id', '') or os.path.basename(path)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    arrays = {'lat': lat, 'east': east, 'north': north,
              **({} if temperature is None else {'temperature': temperature})}
    if lat.size and lat[0] > lat[-1]:
        arrays = {name: values[..., ::-1, :] if name != 'lat' else values[::-1]
                  for name, values in arrays.items()}
    meta = {'level_pa': level_pa, 'forecast_id': str(forecast_id),
            'valid_times': [None if t is None else t.isoformat() for t in valid_times],
            'runs': [None if r is None else r.isoformat() for r in runs]}
    return meta, {**arrays, 'lon': lon}


def _cf_times(var, path, what: str) -> list[datetime]:
    """The times of a CF time variable (``units`` such as ``hours since ...``), in UTC; a
    missing or unreadable one is one line naming ``what``."""
    import cftime

    raw = var[:]
    if np.ma.is_masked(raw) or not np.all(np.isfinite(np.ma.getdata(raw).astype(float))):
        raise ForecastFileError(f'{path}: {var.name} has missing {what}')
    try:
        when = cftime.num2date(np.ma.getdata(raw).ravel(), var.units,
                               only_use_cftime_datetimes=False,
                               only_use_python_datetimes=True)
    except (ValueError, TypeError, OverflowError) as exc:
        raise ForecastFileError(f'{path}: {var.name} times unreadable ({exc})') from None
    return [t.replace(tzinfo=UTC) for t in when]


def _valid_times(dataset, path, dim):
    """The valid times of a time dimension: present, and strictly increasing."""

    var = dataset.variables.get(dim)
    if var is None or var.dimensions != (dim,):
        var = next((v for v in dataset.variables.values()
                    if v.dimensions == (dim,) and hasattr(v, 'units')), None)
    if var is None or not hasattr(var, 'units'):
        raise ForecastFileError(f'{path}: time dimension {dim!r} has no coordinate variable '
                                'with units: the valid times are missing')
    times = _cf_times(var, path, 'valid times')
    for k in range(1, len(times)):
        if times[k] == times[k - 1]:
            raise ForecastFileError(f'{path}: valid time {times_listing([times[k]])} appears '
                                    f'twice in {var.name} (a duplicate step)')
        if times[k] < times[k - 1]:
            raise ForecastFileError(
                f'{path}: valid times unsorted in {var.name}: {times_listing([times[k - 1]])} '
                f'before {times_listing([times[k]])}')
    return times


def _run_times(dataset, path, time_dim, n_steps):
    """The run of each step (see the module): a ``forecast_reference_time`` variable,
    scalar or on the time dimension; None for each where there is none."""

    var = next((v for v in dataset.variables.values()
                if getattr(v, 'standard_name', None) == 'forecast_reference_time'), None)
    if var is None:
        var = next((dataset.variables[n] for n in _RUN_NAMES if n in dataset.variables), None)
    if var is None and hasattr(dataset, 'forecast_reference_time'):  # a global attribute
        text = str(dataset.forecast_reference_time)
        try:
            run = parse_time(text.strip(), 'forecast_reference_time')
        except EnsembleError:
            raise ForecastFileError(
                f'{path}: forecast_reference_time {text[:40]!r} is not ISO 8601 (e.g. '
                '2026-12-20T06:00Z)') from None
        return [run] * n_steps
    if var is None:
        return [None] * n_steps
    if not (var.ndim == 0 or (time_dim is not None and var.dimensions == (time_dim,))
            or (var.size == 1 and all(d in _TIME_NAMES for d in var.dimensions))):
        raise ForecastFileError(
            f'{path}: {var.name} has dimensions {var.dimensions}, expected none (one run) or '
            f'the time dimension ({time_dim or "none here"}): one run per valid time')
    if not hasattr(var, 'units'):
        raise ForecastFileError(f'{path}: {var.name} has no units (such as "hours since '
                                '1970-01-01"): the runs are unreadable')
    runs = _cf_times(var, path, 'run times')
    return runs * n_steps if len(runs) == 1 else runs


def find_variable(dataset: Any, standard_name: str, short_names: Sequence[str]) -> Any:
    """The variable of a CF ``standard_name``, else the first of ``short_names`` the file
    has, else None."""
    var = next((v for v in dataset.variables.values()
                if getattr(v, 'standard_name', None) == standard_name), None)
    if var is None:
        var = next((dataset.variables[n] for n in short_names if n in dataset.variables), None)
    return var


def _read_wind(dataset, path, component, level_hpa):
    standard_name, short_names = _WIND_NAMES[component]
    var = find_variable(dataset, standard_name, short_names)
    if var is None:
        raise ForecastFileError(
            f'{path}: no {component}ward wind variable (standard_name {standard_name!r} or '
            f'one of {", ".join(short_names)}); variables are {", ".join(dataset.variables)}')
    data, dims, level_found = _field(dataset, path, var, level_hpa)
    units = str(getattr(var, 'units', '')).strip()
    if units.lower() not in _UNITS_TO_MPS:
        raise ForecastFileError(
            f'{path}: {var.name} has units {units!r}, expected m/s (m s-1) or knots')
    values = np.ma.getdata(data).astype(np.float64) * _UNITS_TO_MPS[units.lower()]
    return values, dims, level_found


def _read_temperature(dataset, path, level_hpa, dims):
    """The air temperature [K] at the winds' level (``level_hpa``) on their dimensions
    ``dims``, as [time, member, lat, lon]; None where the file has none at that level."""
    var = find_variable(dataset, *_TEMPERATURE_NAMES)
    if var is None:
        return None
    level_dim = next((d for d, n in zip(var.dimensions, var.shape, strict=True)
                      if d in _LEVEL_NAMES and n > 1), None)
    if level_dim is not None and level_hpa is not None and not np.isclose(
            pressure_levels_of(dataset, path, level_dim), level_hpa).any():
        return None  # not at the winds' level
    data, t_dims, _ = _field(dataset, path, var, level_hpa)
    if t_dims != dims:
        raise ForecastFileError(f'{path}: {var.name} has dimensions {t_dims}, the winds '
                                f'{dims}: air temperature must lie on the winds\' grid')
    units = str(getattr(var, 'units', '')).strip()
    if units.lower() not in _UNITS_TO_K:
        raise ForecastFileError(f'{path}: {var.name} has units {units!r}, expected K (or '
                                'degC)')
    scale, offset = _UNITS_TO_K[units.lower()]
    return np.ma.getdata(data).astype(np.float64) * scale + offset


def _field(dataset, path, var, level_hpa):
    """A variable's values at ``level_hpa`` as [time, member, lat, lon] (masked), its
    dimensions in that order (None for an absent time) and the level found [hPa] where it
    has a level dimension of several."""
    # Select the level, drop length-1 dimensions (time), never a latitude or longitude axis;
    # a time dimension of several steps is kept.
    axes = _LAT_NAMES + _LON_NAMES + _TIME_NAMES
    keep, level_found = [], None
    for d, n in zip(var.dimensions, var.shape, strict=True):
        if d in _LEVEL_NAMES and n > 1:
            index, level_found = _level_index(dataset, path, d, level_hpa)
            keep.append(index)
        else:
            keep.append(slice(None) if (n != 1 or d in axes) else 0)
    keep_tuple = tuple(keep)
    dims = [d for d, k in zip(var.dimensions, keep_tuple, strict=True) if isinstance(k, slice)]
    data = var[keep_tuple]
    time_dim = next((d for d in dims if d in _TIME_NAMES), None)
    if time_dim is not None and data.shape[dims.index(time_dim)] == 1:  # a single time
        data = np.ma.take(data, 0, axis=dims.index(time_dim))
        dims.remove(time_dim)
        time_dim = None
    if time_dim is None:
        dims = [None, *dims]
        data = data[np.newaxis]
    else:  # the time axis first
        data = np.ma.asarray(np.moveaxis(data, dims.index(time_dim), 0))
        dims = [time_dim, *(d for d in dims if d != time_dim)]
    if len(dims) == 3:
        dims = [dims[0], 'member', *dims[1:]]
        data = data[:, np.newaxis]
    if len(dims) != 4:
        raise ForecastFileError(
            f'{path}: {var.name} has dimensions {var.dimensions} with shape {var.shape}, '
            'expected ([time,] member, latitude, longitude) besides dimensions of length 1')
    roles = ['time' if k == 0 else _role(d) for k, d in enumerate(dims)]
    if sorted(roles) != ['lat', 'lon', 'member', 'time']:
        raise ForecastFileError(
            f'{path}: {var.name} has dimensions {tuple(d for d in dims if d)}, expected a '
            f'member, a latitude ({"/".join(_LAT_NAMES)}) and a longitude '
            f'({"/".join(_LON_NAMES)}) dimension')
    order = [roles.index(r) for r in ('time', 'member', 'lat', 'lon')]
    data = np.ma.transpose(data, order)
    if np.ma.is_masked(data):
        count = int(np.ma.count_masked(data))
        raise ForecastFileError(
            f'{path}: {var.name} has {count} missing values; fields with gaps cannot be '
            'planned')
    return data, tuple(dims[i] for i in order), level_found


def pressure_levels_of(dataset: Any, path: str, dim: str) -> list[float]:
    """The pressure levels [hPa] of a level dimension's coordinate variable (in Pa or hPa)."""
    var = dataset.variables.get(dim)
    if var is None:
        raise ForecastFileError(f'{path}: level dimension {dim!r} has no coordinate variable')
    scale = {'pa': 0.01, 'hpa': 1.0, 'mbar': 1.0, 'millibars': 1.0}.get(
        str(getattr(var, 'units', 'hPa')).lower())
    if scale is None:
        raise ForecastFileError(f'{path}: level units {var.units!r}, expected Pa or hPa')
    return [float(v) for v in np.ma.getdata(var[:]).astype(float).ravel() * scale]


def _level_index(dataset, path, dim, level_hpa):
    levels = np.array(pressure_levels_of(dataset, path, dim))
    listing = ', '.join(f'{v:g}' for v in levels)
    if level_hpa is None:
        raise ForecastFileError(f'{path}: {levels.size} pressure levels ({listing} hPa); '
                                'choose one')
    match = np.flatnonzero(np.isclose(levels, level_hpa))
    if match.size == 0:
        raise ForecastFileError(f'{path}: no level {level_hpa:g} hPa; levels are {listing} hPa')
    return int(match[0]), float(levels[match[0]])


def _role(dim):
    if dim in _LAT_NAMES:
        return 'lat'
    if dim in _LON_NAMES:
        return 'lon'
    return 'member'


def _coordinate(dataset, path, dim):
    if dim not in dataset.variables:
        raise ForecastFileError(f'{path}: dimension {dim!r} has no coordinate variable')
    return np.ma.getdata(dataset.variables[dim][:]).astype(np.float64)


def _valid_time(dataset):
    import cftime

    for name in ('valid_time', 'time'):
        var = dataset.variables.get(name)
        if var is not None and var.size == 1 and hasattr(var, 'units'):
            when = cftime.num2date(var[:].ravel()[0], var.units,
                                   only_use_cftime_datetimes=False,
                                   only_use_python_datetimes=True)
            return when.replace(tzinfo=UTC)
    return None


def _level_pa(dataset):
    for name in ('level', 'isobaricInhPa', 'plev', 'pressure'):
        var = dataset.variables.get(name)
        if var is not None and var.size == 1:
            scale = {'pa': 1.0, 'hpa': 100.0, 'mbar': 100.0, 'millibars': 100.0}
            factor = scale.get(str(getattr(var, 'units', 'hPa')).lower())
            if factor is not None:
                return float(np.ma.getdata(var[:]).ravel()[0]) * factor
    return None
