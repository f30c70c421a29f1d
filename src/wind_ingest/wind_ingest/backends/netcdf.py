"""Read and write ensemble winds in NetCDF (netCDF4-python, which reads NetCDF3 and 4).

A readable file has an eastward and a northward wind variable, found by CF standard name
(``eastward_wind``/``northward_wind``) or by the common short names (``u``/``v``, ``ugrd``/
``vgrd``), on dimensions (member, latitude, longitude) in any order of names listed below.
Dimensions of length 1 (time, level) are dropped; a member dimension may be absent (one
member). A time dimension (``time``, ``valid_time``) of several valid times is read as a time
series, its coordinate variable (CF units such as ``hours since ...``) giving the times, which
must increase strictly. Units must be m/s or knots (converted).

The backend of NetCDF in :mod:`wind_ingest.backends`: :func:`detect`, :func:`open_steps`
(files of one valid time stack their members, in the order of the files; files of other
times add steps), :func:`inspect`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import UTC, datetime
from typing import BinaryIO

import numpy as np

from wind_ingest.backends.isolate import READ_TIMEOUT_S, open_regular, run_isolated
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError, TruncatedFileError
from wind_ingest.grids import Area, crop
from wind_ingest.times import parse_time, times_listing
from wind_ingest.units import MPS_PER_KT

__all__ = ['check_netcdf_length', 'detect', 'inspect', 'netcdf_needed_bytes', 'open_steps',
           'read_netcdf', 'read_netcdf_steps', 'write_netcdf']


_WIND_NAMES = {
    'east': ('eastward_wind', ('u', 'ugrd', 'u_wind', 'uwnd', 'eastward_wind')),
    'north': ('northward_wind', ('v', 'vgrd', 'v_wind', 'vwnd', 'northward_wind')),
}
_LAT_NAMES = ('latitude', 'lat', 'y')
_LON_NAMES = ('longitude', 'lon', 'x')
_MEMBER_NAMES = ('member', 'number', 'realization', 'ensemble', 'ens')
_TIME_NAMES = ('time', 'valid_time', 'times')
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
               timeout_s: float = READ_TIMEOUT_S) -> list[WindEnsemble]:
    """The backend's reader (:mod:`wind_ingest.backends`): the steps of NetCDF files in time
    order, cropped to ``area``, only ``valid_time`` where given.

    Each file is read by :func:`read_netcdf_steps`; files of the same valid times stack
    their members (in the order of the files), files of other times add steps.

    Raises
    ------
    ForecastFileError
        As :func:`read_netcdf_steps`; for ``geostrophic`` (GRIB only), files of one valid
        time on different grids or levels, undated files among dated ones, a step that some
        files lack, a ``valid_time`` the files do not hold, an area off the grid.
    """
    label = ' + '.join(str(p) for p in paths)
    if geostrophic:
        raise ForecastFileError(f'{label}: geostrophic winds are derived from GRIB files only')
    steps = _steps([read_netcdf_steps(p, level_hpa, timeout_s=timeout_s) for p in paths], label,
                   valid_time)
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
                      timeout_s: float = READ_TIMEOUT_S, isolated: bool = True
                      ) -> list[WindEnsemble]:
    """Every valid time of a NetCDF file, one :class:`WindEnsemble` per step, in time order
    (one step for a file without a time dimension). Arguments as :func:`read_netcdf`.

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
    meta, arrays = run_isolated(_read_here, path, level_hpa, timeout_s=timeout_s,
                                isolated=isolated, preload=_LIBRARIES)
    try:
        times = [None if t is None else datetime.fromisoformat(t)
                 for t in meta['valid_times']]
        east, north = arrays['east'], arrays['north']
        if east.ndim != 4 or east.shape != north.shape or east.shape[0] != len(times):
            raise ValueError('shapes')
        picks = range(len(times))
        if chosen is not None:
            if chosen not in times:
                raise ForecastFileError(
                    f'{path}: no step valid at {times_listing([chosen])}; valid times are '
                    f'{times_listing(times, most=1000)}')
            picks = range(times.index(chosen), times.index(chosen) + 1)
        return [WindEnsemble(arrays['lat'], arrays['lon'], east[k], north[k],
                             level_pa=meta['level_pa'], valid_time=times[k], source=path,
                             forecast_id=str(meta['forecast_id']))
                for k in picks]
    except EnsembleError as exc:
        raise ForecastFileError(f'{path}: {exc}') from None
    except (KeyError, TypeError, ValueError):
        raise ForecastFileError(f'{path}: the NetCDF reader sent a malformed answer') from None


def _steps(per_file: list[list[WindEnsemble]], label: str,
                  valid_time: datetime | str | None) -> list[WindEnsemble]:
    """Steps of NetCDF files: files of the same valid times stack their members (in the order
    of the files), files of other times add steps; sorted by valid time."""
    by_time: dict = {}
    for steps in per_file:
        for step in steps:
            by_time.setdefault(step.valid_time, []).append(step)
    if len(by_time) > 1 and None in by_time:
        undated = by_time[None][0].source
        raise ForecastFileError(f'{undated}: has no valid time, the other files have: the '
                                'steps of a series need their valid times')
    times = sorted(by_time, key=lambda t: (t is not None, t))
    if valid_time is not None:
        try:
            chosen = parse_time(valid_time, 'valid time')
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None
        if chosen not in by_time:
            raise ForecastFileError(f'{label}: no step valid at {times_listing([chosen])}; '
                                    f'valid times are {times_listing(times, most=1000)}')
        times = [chosen]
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
    return WindEnsemble(first.lat_deg, first.lon_deg,
                        np.concatenate([e.east_mps for e in ensembles]),
                        np.concatenate([e.north_mps for e in ensembles]),
                        level_pa=first.level_pa, valid_time=first.valid_time, source=label,
                        forecast_id=first.forecast_id, attributes=dict(first.attributes))


def _read_here(path, level_hpa):
    """Read ``path`` in this process (the child): ``(meta, arrays)``, the winds as
    [time, member, lat, lon] and ``meta['valid_times']`` (ISO text or None, one per step)."""
    import netCDF4  # imported here: the rest of the package must not need it

    check_netcdf_length(path)
    try:
        dataset = netCDF4.Dataset(path, 'r')
    except (OSError, ValueError, RuntimeError) as exc:
        raise ForecastFileError(f'{path}: cannot open as NetCDF ({exc})') from None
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
            forecast_id = getattr(dataset, 'forecast_id', '') or os.path.basename(path)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    if lat.size and lat[0] > lat[-1]:
        lat, east, north = lat[::-1], east[:, :, ::-1], north[:, :, ::-1]
    meta = {'level_pa': level_pa, 'forecast_id': str(forecast_id),
            'valid_times': [None if t is None else t.isoformat() for t in valid_times]}
    return meta, {'lat': lat, 'lon': lon, 'east': east, 'north': north}


def inspect(path: str | os.PathLike) -> list[str]:
    """The lines that describe a NetCDF file (``python -m wind_ingest inspect``): its
    dimensions and variables; read in a child process."""
    meta, _ = run_isolated(_inspect_here, os.fspath(path), preload=_LIBRARIES)
    return [str(line) for line in meta['lines']]


def _inspect_here(path):
    import netCDF4

    check_netcdf_length(path)
    try:
        ds = netCDF4.Dataset(path)
    except (OSError, ValueError, RuntimeError) as exc:
        raise ForecastFileError(f'{path}: cannot open as NetCDF ({exc})') from None
    try:
        with ds:
            lines = [f'{path}: NetCDF ({ds.data_model}), dimensions '
                     + ', '.join(f'{d}={len(v)}' for d, v in ds.dimensions.items())]
            for name, var in ds.variables.items():
                units = getattr(var, 'units', '')
                text = f'  {name:14s} {var.dtype} {var.dimensions} [{units}]'
                if var.ndim == 1 and var.size > 0 and var.dtype.kind in 'fiu':
                    values = var[:]
                    text += f' {float(values.min()):g}..{float(values.max()):g}'
                if hasattr(var, 'standard_name'):
                    text += f' standard_name={var.standard_name}'
                lines.append(text)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    return {'lines': lines}, {}


def _valid_times(dataset, path, dim):
    """The valid times of a time dimension: present, and strictly increasing."""
    import cftime

    var = dataset.variables.get(dim)
    if var is None or var.dimensions != (dim,):
        var = next((v for v in dataset.variables.values()
                    if v.dimensions == (dim,) and hasattr(v, 'units')), None)
    if var is None or not hasattr(var, 'units'):
        raise ForecastFileError(f'{path}: time dimension {dim!r} has no coordinate variable '
                                'with units: the valid times are missing')
    raw = var[:]
    if np.ma.is_masked(raw) or not np.all(np.isfinite(np.ma.getdata(raw).astype(float))):
        raise ForecastFileError(f'{path}: {var.name} has missing valid times')
    try:
        when = cftime.num2date(np.ma.getdata(raw).ravel(), var.units,
                               only_use_cftime_datetimes=False,
                               only_use_python_datetimes=True)
    except (ValueError, TypeError, OverflowError) as exc:
        raise ForecastFileError(f'{path}: {var.name} times unreadable ({exc})') from None
    times = [t.replace(tzinfo=UTC) for t in when]
    for k in range(1, len(times)):
        if times[k] == times[k - 1]:
            raise ForecastFileError(f'{path}: valid time {times_listing([times[k]])} appears '
                                    f'twice in {var.name} (a duplicate step)')
        if times[k] < times[k - 1]:
            raise ForecastFileError(
                f'{path}: valid times unsorted in {var.name}: {times_listing([times[k - 1]])} '
                f'before {times_listing([times[k]])}')
    return times


# NetCDF-3 header (https://docs.unidata.ucar.edu/netcdf-c/current/file_format_specifications.html)
_NC_DIMENSION, _NC_VARIABLE, _NC_ATTRIBUTE = 10, 11, 12
_NC_TYPE_BYTES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
_HDF5_SIGNATURE = b'\x89HDF\r\n\x1a\n'


class _Header:
    """Big-endian reads from a NetCDF-3 header; running past the end is truncation."""

    def __init__(self, f, path, size, version):
        self.f, self.path, self.size = f, path, size
        self.count_bytes = 8 if version == 5 else 4  # NON_NEG: counts, lengths, sizes
        self.offset_bytes = 4 if version == 1 else 8  # OFFSET: a variable's begin

    def read(self, n):
        data = self.f.read(n)
        if len(data) < n:
            raise TruncatedFileError(
                f'{self.path}: truncated: the header runs past the end of the file '
                f'({self.size} bytes)')
        return data

    def uint(self, n):
        return int.from_bytes(self.read(n), 'big')

    def count(self, min_item_bytes):
        """An element count that the rest of the file could hold."""
        n = self.uint(self.count_bytes)
        if n * min_item_bytes > self.size:
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: {n} items, more than a file of '
                f'{self.size} bytes holds')
        return n

    def name(self):
        n = self.count(1)
        self.read(n + (-n) % 4)

    def tag_list(self, tag, min_item_bytes):
        got = self.uint(4)
        n = self.count(min_item_bytes)
        if got not in (0, tag) or (got == 0 and n):
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: list tag {got}, expected {tag} or 0')
        return n

    def attributes(self):
        for _ in range(self.tag_list(_NC_ATTRIBUTE, 12)):
            self.name()
            nc_type = self.nc_type()
            n = self.count(_NC_TYPE_BYTES[nc_type])
            length = n * _NC_TYPE_BYTES[nc_type]
            self.read(length + (-length) % 4)

    def nc_type(self):
        nc_type = self.uint(4)
        if nc_type not in _NC_TYPE_BYTES:
            raise ForecastFileError(
                f'{self.path}: corrupt NetCDF header: type code {nc_type}, expected 1 to 11')
        return nc_type


def netcdf_needed_bytes(f: BinaryIO, path: str, size: int) -> int | None:
    """The length [bytes] a NetCDF file must have by its own header, or None when the header
    does not say (HDF5 with a user block, a NetCDF-3 file being streamed).

    NetCDF-3 (CDF-1, CDF-2, CDF-5): the end of the last variable's data, from each
    variable's begin offset, its dimensions and type, and the number of records. NetCDF-4:
    the HDF5 superblock's end-of-file address.

    Parameters
    ----------
    f : binary file
        Open at its start.
    path : str
        Named by errors.
    size : int
        The file's length [bytes].

    Raises
    ------
    TruncatedFileError
        When the header itself runs past the end of the file.
    ForecastFileError
        For a header that contradicts itself (counts larger than the file, unknown types).
    """
    magic = f.read(8)
    if magic.startswith(_HDF5_SIGNATURE):
        return _hdf5_needed_bytes(f, path, size)
    is_cdf = magic[:3] == b'CDF' and len(magic) > 3 and magic[3] in (1, 2, 5)
    if len(magic) < 8 and (is_cdf or _HDF5_SIGNATURE.startswith(magic[:4])):
        raise TruncatedFileError(f'{path}: truncated: the header runs past the end of the '
                                 f'file ({size} bytes)')
    if not is_cdf:
        return None
    h = _Header(f, path, size, magic[3])
    numrecs = int.from_bytes(magic[4:8] + (h.read(4) if magic[3] == 5 else b''), 'big')
    streaming = numrecs == (1 << (8 * h.count_bytes)) - 1
    dims = []
    for _ in range(h.tag_list(_NC_DIMENSION, 8)):
        h.name()
        dims.append(h.uint(h.count_bytes))
    h.attributes()
    record_vars, ends = [], [f.tell()]
    for _ in range(h.tag_list(_NC_VARIABLE, 16)):
        h.name()
        dimids = [h.uint(h.count_bytes) for _ in range(h.count(h.count_bytes))]
        if any(d >= len(dims) for d in dimids):
            raise ForecastFileError(
                f'{path}: corrupt NetCDF header: dimension id {max(dimids)} of '
                f'{len(dims)} dimensions')
        h.attributes()
        item = _NC_TYPE_BYTES[h.nc_type()]
        h.uint(h.count_bytes)  # vsize: recomputed below (it overflows for large variables)
        begin = h.uint(h.offset_bytes)
        is_record = bool(dimids) and dims[dimids[0]] == 0
        shape = [dims[d] for d in (dimids[1:] if is_record else dimids)]
        nbytes = item * int(np.prod(shape, dtype=object))
        if is_record:
            record_vars.append((begin, nbytes))
        else:
            ends.append(begin + nbytes)
    if record_vars and numrecs and not streaming:
        if len(record_vars) == 1:
            record_bytes = record_vars[0][1]  # a single record variable is not padded
        else:
            record_bytes = sum(n + (-n) % 4 for _, n in record_vars)
        ends.extend(begin + (numrecs - 1) * record_bytes + n for begin, n in record_vars)
    return max(ends)


def _hdf5_needed_bytes(f, path, size):
    """Base address + end-of-file address of an HDF5 superblock at offset 0 (versions 0 to 3:
    https://docs.hdfgroup.org/hdf5/develop/_f_m_t3.html#Superblock)."""
    head = f.read(8)  # the 8 bytes after the signature
    if len(head) == 8 and head[0] in (0, 1):
        width = head[5]  # size of offsets
        skip = 8 + (4 if head[0] == 1 else 0)  # B-tree K values, flags [, indexed K]
        rest = f.read(skip + 3 * width)
        base, eof = rest[skip:skip + width], rest[skip + 2 * width:skip + 3 * width]
    elif len(head) == 8 and head[0] in (2, 3):
        width = head[1]  # the base address starts in head[4:8]
        rest = f.read(3 * width - 4)
        base = (head[4:] + rest)[:width]
        eof = rest[2 * width - 4:3 * width - 4]
    elif len(head) == 8:
        return None  # a later superblock version: HDF5 checks it itself
    else:
        base = eof = b''
        width = 8
    if width not in (2, 4, 8, 16):
        raise ForecastFileError(f'{path}: corrupt HDF5 superblock: offsets of {width} bytes, '
                                'expected 2, 4, 8 or 16')
    if len(eof) < width:
        raise TruncatedFileError(f'{path}: truncated: the HDF5 superblock runs past the end '
                                 f'of the file ({size} bytes)')
    undefined = (1 << (8 * width)) - 1
    base, eof = int.from_bytes(base, 'little'), int.from_bytes(eof, 'little')
    return None if undefined in (base, eof) else base + eof


def check_netcdf_length(path: str | os.PathLike) -> None:
    """Refuse a NetCDF file shorter than its own header says.

    Raises
    ------
    NotAFileError, ForecastFileError
        As :func:`wind_ingest.backends.isolate.open_regular` (``PATH: cannot open as NetCDF
        (...)``).
    TruncatedFileError
        ``PATH: truncated: header needs N bytes, file has M``.
    """
    path = os.fspath(path)
    with open_regular(path, 'cannot open as NetCDF') as f:
        size = os.fstat(f.fileno()).st_size
        needed = netcdf_needed_bytes(f, path, size)
    if needed is not None and needed > size:
        raise TruncatedFileError(
            f'{path}: truncated: header needs {needed} bytes, file has {size}')


def _read_wind(dataset, path, component, level_hpa):
    standard_name, short_names = _WIND_NAMES[component]
    var = None
    for candidate in dataset.variables.values():
        if getattr(candidate, 'standard_name', None) == standard_name:
            var = candidate
            break
    if var is None:
        var = next((dataset.variables[n] for n in short_names if n in dataset.variables), None)
    if var is None:
        raise ForecastFileError(
            f'{path}: no {component}ward wind variable (standard_name {standard_name!r} or '
            f'one of {", ".join(short_names)}); variables are {", ".join(dataset.variables)}')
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
            f'{path}: {var.name} has {count} missing values; winds with gaps cannot be planned')
    units = str(getattr(var, 'units', '')).strip()
    if units.lower() not in _UNITS_TO_MPS:
        raise ForecastFileError(
            f'{path}: {var.name} has units {units!r}, expected m/s (m s-1) or knots')
    values = np.ma.getdata(data).astype(np.float64) * _UNITS_TO_MPS[units.lower()]
    return values, tuple(dims[i] for i in order), level_found


def _level_index(dataset, path, dim, level_hpa):
    var = dataset.variables.get(dim)
    if var is None:
        raise ForecastFileError(f'{path}: level dimension {dim!r} has no coordinate variable')
    scale = {'pa': 0.01, 'hpa': 1.0, 'mbar': 1.0, 'millibars': 1.0}.get(
        str(getattr(var, 'units', 'hPa')).lower())
    if scale is None:
        raise ForecastFileError(f'{path}: level units {var.units!r}, expected Pa or hPa')
    levels = np.ma.getdata(var[:]).astype(float) * scale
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


def write_netcdf(ensemble: WindEnsemble, path: str | os.PathLike,
                 format: str = 'NETCDF4') -> None:  # noqa: A002 - netCDF4's own name
    """Write ``ensemble`` as CF-style NetCDF that :func:`read_netcdf` reads back.

    ``format`` is netCDF4's: ``'NETCDF4'`` (compressed winds), or ``'NETCDF3_CLASSIC'``,
    ``'NETCDF3_64BIT_OFFSET'``, ``'NETCDF3_64BIT_DATA'`` (NetCDF-3, uncompressed).
    """
    import netCDF4

    compress = format.startswith('NETCDF4')
    with netCDF4.Dataset(os.fspath(path), 'w', format=format) as ds:  # type: ignore[arg-type]
        ds.Conventions = 'CF-1.8'
        ds.forecast_id = ensemble.forecast_id
        ds.source = ensemble.source
        ds.createDimension('member', ensemble.n_members)
        ds.createDimension('latitude', ensemble.lat_deg.size)
        ds.createDimension('longitude', ensemble.lon_deg.size)
        member = ds.createVariable('member', 'i4', ('member',))
        member[:] = np.arange(ensemble.n_members)
        lat = ds.createVariable('latitude', 'f8', ('latitude',))
        lat.units, lat.standard_name = 'degrees_north', 'latitude'
        lat[:] = ensemble.lat_deg
        lon = ds.createVariable('longitude', 'f8', ('longitude',))
        lon.units, lon.standard_name = 'degrees_east', 'longitude'
        lon[:] = ensemble.lon_deg
        if ensemble.level_pa is not None:
            level = ds.createVariable('level', 'f8', ())
            level.units = 'Pa'
            level[...] = ensemble.level_pa
        if ensemble.valid_time is not None:
            time = ds.createVariable('time', 'f8', ())
            time.units = 'seconds since 1970-01-01 00:00:00'
            time[...] = ensemble.valid_time.timestamp()
        for name, standard_name, values in (('u', 'eastward_wind', ensemble.east_mps),
                                            ('v', 'northward_wind', ensemble.north_mps)):
            var = ds.createVariable(name, 'f4', ('member', 'latitude', 'longitude'),
                                    zlib=compress)
            var.units, var.standard_name = 'm s-1', standard_name
            var[:] = values
