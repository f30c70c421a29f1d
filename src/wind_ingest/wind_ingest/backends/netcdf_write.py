"""Write an ensemble as CF-style NetCDF that :mod:`wind_ingest.backends.netcdf` reads back."""

from __future__ import annotations

import os

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.times import parse_time

__all__ = ['write_netcdf']


def write_netcdf(ensemble: WindEnsemble, path: str | os.PathLike,
                 format: str = 'NETCDF4') -> None:  # noqa: A002 - netCDF4's own name
    """Write ``ensemble`` as CF-style NetCDF that :func:`read_netcdf_steps` reads back (a
    forecast in time with a ``time`` dimension, a frozen one with a scalar time; the steps'
    runs, where every step has one, as ``forecast_reference_time``: a scalar where they
    share it, else on the time dimension; its air temperature, where it has one, as ``t``
    in K).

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
        dims: tuple[str, ...] = ('member', 'latitude', 'longitude')
        east, north = ensemble.east_mps[0], ensemble.north_mps[0]
        temperature = None if ensemble.temperature_k is None else ensemble.temperature_k[0]
        if ensemble.in_time:  # a time dimension, one valid time per step
            ds.createDimension('time', ensemble.n_steps)
            time = ds.createVariable('time', 'f8', ('time',))
            time.units = 'seconds since 1970-01-01 00:00:00'
            time[:] = [t.timestamp() for t in ensemble.valid_times]  # type: ignore[union-attr]
            dims, east, north = ('time', *dims), ensemble.east_mps, ensemble.north_mps
            temperature = ensemble.temperature_k
        elif ensemble.valid_time is not None:
            time = ds.createVariable('time', 'f8', ())
            time.units = 'seconds since 1970-01-01 00:00:00'
            time[...] = ensemble.valid_time.timestamp()
        step_runs = [s.attributes.get('run') for s in ensemble.steps]
        if step_runs and all(isinstance(r, str) for r in step_runs):
            seconds = [parse_time(str(r), 'run').timestamp() for r in step_runs]
            shared = len(set(seconds)) == 1
            run = ds.createVariable('forecast_reference_time', 'f8',
                                    () if shared else ('time',))
            run.units = 'seconds since 1970-01-01 00:00:00'
            run.standard_name = 'forecast_reference_time'
            run[...] = seconds[0] if shared else seconds
        for name, standard_name, units, values in (
                ('u', 'eastward_wind', 'm s-1', east), ('v', 'northward_wind', 'm s-1', north),
                ('t', 'air_temperature', 'K', temperature)):
            if values is None:
                continue
            var = ds.createVariable(name, 'f4', dims, zlib=compress)
            var.units, var.standard_name = units, standard_name
            var[:] = values
