"""Read and write ensemble winds in NetCDF (netCDF4-python, which reads NetCDF3 and 4).

A readable file has an eastward and a northward wind variable, found by CF standard name
(``eastward_wind``/``northward_wind``) or by the common short names (``u``/``v``, ``ugrd``/
``vgrd``), on dimensions (member, latitude, longitude) in any order of names listed below.
Dimensions of length 1 (time, level) are dropped; a member dimension may be absent (one
member). Units must be m/s or knots (converted).
"""

from __future__ import annotations

import os
from datetime import UTC

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError

__all__ = ['read_netcdf', 'write_netcdf']

MPS_PER_KT = 1852.0 / 3600.0  # knot -> m/s

_WIND_NAMES = {
    'east': ('eastward_wind', ('u', 'ugrd', 'u_wind', 'uwnd', 'eastward_wind')),
    'north': ('northward_wind', ('v', 'vgrd', 'v_wind', 'vwnd', 'northward_wind')),
}
_LAT_NAMES = ('latitude', 'lat', 'y')
_LON_NAMES = ('longitude', 'lon', 'x')
_MEMBER_NAMES = ('member', 'number', 'realization', 'ensemble', 'ens')
_LEVEL_NAMES = ('level', 'isobaricInhPa', 'plev', 'pressure', 'lev', 'pressure_level')
_UNITS_TO_MPS = {
    'm s-1': 1.0, 'm/s': 1.0, 'm s**-1': 1.0, 'ms-1': 1.0, 'm.s-1': 1.0, 'meter/second': 1.0,
    'meters/second': 1.0, 'metre/second': 1.0,
    'kt': MPS_PER_KT, 'kts': MPS_PER_KT, 'knot': MPS_PER_KT, 'knots': MPS_PER_KT,
}


def read_netcdf(path: str | os.PathLike, level_hpa: float | None = None) -> WindEnsemble:
    """Read an ensemble of u/v winds from a NetCDF file.

    ``level_hpa`` selects a pressure level [hPa] where the winds have a level dimension of
    several levels (``level``, ``isobaricInhPa``, ``plev``, ``pressure``, ``lev``).

    Raises
    ------
    ForecastFileError
        If the file cannot be opened or holds no usable winds; the message names the file.
    """
    import netCDF4  # imported here: the rest of the package must not need it

    path = os.fspath(path)
    try:
        dataset = netCDF4.Dataset(path, 'r')
    except (OSError, ValueError) as exc:
        raise ForecastFileError(f'{path}: cannot open as NetCDF ({exc})') from None
    try:
        with dataset:
            dataset.set_auto_mask(True)
            east, dims, level_found = _read_wind(dataset, path, 'east', level_hpa)
            north, north_dims, _ = _read_wind(dataset, path, 'north', level_hpa)
            if north_dims != dims:
                raise ForecastFileError(
                    f'{path}: u has dimensions {dims} but v has {north_dims}')
            lat = _coordinate(dataset, path, dims[1])
            lon = _coordinate(dataset, path, dims[2])
            valid_time = _valid_time(dataset)
            level_pa = level_found * 100.0 if level_found is not None else _level_pa(dataset)
            forecast_id = getattr(dataset, 'forecast_id', '') or os.path.basename(path)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    if lat[0] > lat[-1]:
        lat, east, north = lat[::-1], east[:, ::-1], north[:, ::-1]
    try:
        return WindEnsemble(lat, lon, east, north, level_pa=level_pa, valid_time=valid_time,
                            source=path, forecast_id=str(forecast_id))
    except EnsembleError as exc:
        raise ForecastFileError(f'{path}: {exc}') from None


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
    # Select the level, drop length-1 dimensions (time), never a latitude or longitude axis.
    axes = _LAT_NAMES + _LON_NAMES
    keep, level_found = [], None
    for d, n in zip(var.dimensions, var.shape, strict=True):
        if d in _LEVEL_NAMES and n > 1:
            index, level_found = _level_index(dataset, path, d, level_hpa)
            keep.append(index)
        else:
            keep.append(slice(None) if (n != 1 or d in axes) else 0)
    keep = tuple(keep)
    dims = [d for d, k in zip(var.dimensions, keep, strict=True) if isinstance(k, slice)]
    data = var[keep]
    if len(dims) == 2:
        dims = ['member', *dims]
        data = data[np.newaxis]
    if len(dims) != 3:
        raise ForecastFileError(
            f'{path}: {var.name} has dimensions {var.dimensions} with shape {var.shape}, '
            'expected (member, latitude, longitude) besides dimensions of length 1')
    roles = [_role(d) for d in dims]
    if sorted(roles) != ['lat', 'lon', 'member']:
        raise ForecastFileError(
            f'{path}: {var.name} has dimensions {tuple(dims)}, expected a member, a latitude '
            f'({"/".join(_LAT_NAMES)}) and a longitude ({"/".join(_LON_NAMES)}) dimension')
    order = [roles.index(r) for r in ('member', 'lat', 'lon')]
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


def write_netcdf(ensemble: WindEnsemble, path: str | os.PathLike) -> None:
    """Write ``ensemble`` as CF-style NetCDF4 that :func:`read_netcdf` reads back."""
    import netCDF4

    with netCDF4.Dataset(os.fspath(path), 'w', format='NETCDF4') as ds:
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
            var = ds.createVariable(name, 'f4', ('member', 'latitude', 'longitude'), zlib=True)
            var.units, var.standard_name = 'm s-1', standard_name
            var[:] = values
