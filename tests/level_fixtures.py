"""Synthetic forecasts of several pressure levels for the tests (issue 23): a GRIB2 file made
with ecCodes and a NetCDF file made with netCDF4, whose every value is known
(:func:`value`)."""

from datetime import UTC, datetime

import eccodes
import netCDF4
import numpy as np

RUN = datetime(2024, 1, 1, tzinfo=UTC)
STEPS_H = (0, 6)
MEMBERS = 2
LEVELS_HPA = (200, 250, 300)
T_LEVELS_HPA = (250, 300)  # temperature at two of the three levels
LAT = 50.0 - np.arange(5.0)  # as GRIB stores them, north first
LON = 10.0 + np.arange(7.0)


def value(name, level, step_h, member, lat, lon):
    """The synthetic field: a plane in lat/lon that differs by variable, level, step and
    member, in multiples of 1/4 (exact in float32, the GRIB IEEE packing)."""
    base = {'u': 20.0, 'v': -5.0, 't': 200.0}[name]
    return (base + level / 10.0 + step_h / 2.0 + 0.25 * member
            + 0.5 * (np.asarray(lat)[:, None] - 46.0) - 0.25 * (np.asarray(lon)[None, :] - 10.0))


def write_levels_grib(path):
    """An ENS-like GRIB2 (control + 1 perturbed, steps 0 and 6 h) with u/v at 200, 250 and
    300 hPa, t at 250 and 300 hPa (and alone at 500 hPa), IEEE-packed (the values are
    exact)."""
    template = eccodes.codes_grib_new_from_samples('regular_ll_pl_grib2')
    for key, val in (('Ni', LON.size), ('Nj', LAT.size),
                     ('latitudeOfFirstGridPointInDegrees', LAT[0]),
                     ('latitudeOfLastGridPointInDegrees', LAT[-1]),
                     ('longitudeOfFirstGridPointInDegrees', LON[0]),
                     ('longitudeOfLastGridPointInDegrees', LON[-1]),
                     ('iDirectionIncrementInDegrees', 1.0), ('jDirectionIncrementInDegrees', 1.0),
                     ('centre', 'ecmf'), ('dataDate', 20240101), ('dataTime', 0),
                     ('productDefinitionTemplateNumber', 1), ('packingType', 'grid_ieee')):
        eccodes.codes_set(template, key, val)
    with open(path, 'wb') as f:
        for step in STEPS_H:
            for level in (*LEVELS_HPA, 500):
                names = ('u', 'v', 't') if level in T_LEVELS_HPA else ('u', 'v')
                for name in names if level != 500 else ('t',):  # t alone at 500 hPa
                    for member in range(MEMBERS):
                        h = eccodes.codes_clone(template)
                        eccodes.codes_set(h, 'typeOfLevel', 'isobaricInhPa')
                        eccodes.codes_set(h, 'level', level)
                        eccodes.codes_set(h, 'shortName', name)
                        eccodes.codes_set(h, 'typeOfEnsembleForecast', 3 if member else 1)
                        eccodes.codes_set(h, 'number', member)
                        eccodes.codes_set(h, 'step', step)
                        eccodes.codes_set_values(
                            h, value(name, level, step, member, LAT, LON).ravel())
                        eccodes.codes_write(h, f)
                        eccodes.codes_release(h)
    eccodes.codes_release(template)
    return path


def expected(name, level, lat=LAT[::-1], lon=LON):
    """(steps, members, lat ascending, lon) of the synthetic field at ``level``."""
    return np.stack([np.stack([value(name, level, step, m, lat, lon) for m in range(MEMBERS)])
                     for step in STEPS_H])


def write_levels_netcdf(path, t_units='K', t_levels=T_LEVELS_HPA, level_units='hPa'):
    """u/v at 200, 250, 300 hPa on a ``level`` dimension; t (standard_name air_temperature,
    named ``ta``) on a level dimension of its own, ``isobaricInhPa``, holding ``t_levels``."""
    lat, lon = LAT[::-1], LON
    with netCDF4.Dataset(path, 'w') as ds:
        for name, size in (('time', 2), ('level', 3), ('isobaricInhPa', len(t_levels)),
                           ('member', MEMBERS), ('lat', lat.size), ('lon', lon.size)):
            ds.createDimension(name, size)
        time = ds.createVariable('time', 'f8', ('time',))
        time.units = 'hours since 2024-01-01 00:00:00'
        time[:] = STEPS_H
        run = ds.createVariable('forecast_reference_time', 'f8', ())
        run.units, run.standard_name = 'hours since 2024-01-01 00:00:00', 'forecast_reference_time'
        run[...] = 0.0
        scale = 100.0 if level_units == 'Pa' else 1.0
        for name, levels in (('level', LEVELS_HPA), ('isobaricInhPa', t_levels)):
            var = ds.createVariable(name, 'f8', (name,))
            var.units = level_units
            var[:] = np.array(levels, float) * scale
        for name, values in (('lat', lat), ('lon', lon), ('member', np.arange(MEMBERS))):
            ds.createVariable(name, 'f8', (name,))[:] = values
        for name, short, dim, levels, units in (('u', 'u', 'level', LEVELS_HPA, 'm s-1'),
                                               ('v', 'v', 'level', LEVELS_HPA, 'm s-1'),
                                               ('ta', 't', 'isobaricInhPa', t_levels, t_units)):
            var = ds.createVariable(name, 'f8', ('time', dim, 'member', 'lat', 'lon'))
            var.units = units
            if short == 't':
                var.standard_name = 'air_temperature'
            offset = -273.15 if units == 'degC' else 0.0
            var[:] = np.stack([expected(short, level, lat, lon) for level in levels],
                              axis=1) + offset
