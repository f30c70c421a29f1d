"""Read ensemble winds from GRIB1/GRIB2 with ecCodes (its wheel bundles the C library).

Handles what operational files do: NCEP GRIB2 that packs u and v into one message (read with
multi-field support), ECMWF ENS that splits the control (``cf``, number 0) from the perturbed
members (``pf``, 1..50), several files whose members are stacked by member number, scanning
modes, and geopotential (``z``, or ``gh`` in gpm) when winds are to be derived
(geostrophic).
"""

from __future__ import annotations

import os
from datetime import UTC, datetime

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import Area, crop_indices, geostrophic_winds

__all__ = ['G0_MPS2', 'read_grib', 'scan_grib']

G0_MPS2 = 9.80665  # standard gravity: geopotential height [gpm] -> geopotential [m2/s2]
MPS_PER_KT = 1852.0 / 3600.0  # knot -> m/s

_WIND_UNITS = {'m s**-1': 1.0, 'm/s': 1.0, 'm s-1': 1.0, 'knots': MPS_PER_KT, 'kt': MPS_PER_KT}
_GEOPOTENTIAL = {'z': ('m**2 s**-2', 1.0), 'gh': ('gpm', G0_MPS2)}


def _require_eccodes(path):
    try:
        import eccodes
    except (ImportError, RuntimeError) as exc:  # pragma: no cover - installed with the project
        raise ForecastFileError(
            f'{path}: cannot read GRIB, ecCodes is unavailable ({exc})') from None
    return eccodes


def scan_grib(path: str | os.PathLike, select=None):
    """Yield a dict of keys for every field of a file, with its ``values`` [n_lat, n_lon]
    (rows and columns in the file's order of latitudes, longitudes increasing) where
    ``select(keys)`` is true.

    Raises ForecastFileError naming the file on a truncated or unreadable file.
    """
    path = os.fspath(path)
    eccodes = _require_eccodes(path)
    eccodes.codes_grib_multi_support_on()
    try:
        f = open(path, 'rb')
    except OSError as exc:
        raise ForecastFileError(f'{path}: cannot open ({exc.strerror})') from None
    with f:
        index = 0
        while True:
            try:
                h = eccodes.codes_grib_new_from_file(f)
            except eccodes.CodesInternalError as exc:
                raise ForecastFileError(
                    f'{path}: GRIB message {index + 1} is unreadable or truncated ({exc})'
                ) from None
            if h is None:
                break
            index += 1
            try:
                yield _fields(eccodes, h, select)
            finally:
                eccodes.codes_release(h)
        if index == 0:
            raise ForecastFileError(f'{path}: no GRIB messages (not a GRIB file?)')


def _fields(eccodes, h, select):
    get = eccodes.codes_get
    info = {'shortName': get(h, 'shortName'), 'name': get(h, 'name'),
            'typeOfLevel': get(h, 'typeOfLevel'), 'level': get(h, 'level'),
            'units': get(h, 'units'), 'dataType': get(h, 'dataType'),
            'gridType': get(h, 'gridType'), 'edition': get(h, 'edition')}
    info['number'] = (get(h, 'number') if eccodes.codes_is_defined(h, 'number') else 0)
    info['valid'] = datetime.strptime(
        f"{get(h, 'validityDate'):08d}{get(h, 'validityTime'):04d}", '%Y%m%d%H%M'
    ).replace(tzinfo=UTC)
    info['run'] = datetime.strptime(
        f"{get(h, 'dataDate'):08d}{get(h, 'dataTime'):04d}", '%Y%m%d%H%M').replace(tzinfo=UTC)
    info['step'] = str(get(h, 'stepRange'))
    if info['gridType'] == 'regular_ll':
        ni, nj = get(h, 'Ni'), get(h, 'Nj')
        lat0 = get(h, 'latitudeOfFirstGridPointInDegrees')
        lat1 = get(h, 'latitudeOfLastGridPointInDegrees')
        lon0 = get(h, 'longitudeOfFirstGridPointInDegrees')
        lon1 = get(h, 'longitudeOfLastGridPointInDegrees')
        if get(h, 'iScansNegatively'):
            lon0, lon1 = lon1, lon0
        if lon1 < lon0:
            lon1 += 360.0
        info['lat'] = np.linspace(lat0, lat1, nj)
        info['lon'] = np.linspace(lon0, lon1, ni)
        if select is not None and select(info):
            data = eccodes.codes_get_double_array(h, 'values')
            if get(h, 'jPointsAreConsecutive'):
                data = data.reshape(ni, nj).T
            else:
                data = data.reshape(nj, ni)
            if get(h, 'iScansNegatively'):
                data = data[:, ::-1]
            if get(h, 'bitmapPresent'):
                missing = data == get(h, 'missingValue')
                data = np.where(missing, np.nan, data)
            info['values'] = data
    return info


def read_grib(paths, level_hpa: float | None = None, geostrophic: bool = False,
              area: Area | None = None) -> WindEnsemble:
    """Read the u/v (or, with ``geostrophic``, the geopotential) ensemble at one pressure level.

    Parameters
    ----------
    paths : path or list of paths
        GRIB files; their members are stacked by member number (control first).
    level_hpa : float, optional
        Pressure level [hPa]; may be left out when the files hold a single level.
    geostrophic : bool
        Derive geostrophic winds from geopotential (``z`` or ``gh``) instead of reading u/v.
    area : Area, optional
        Crop to the nodes enclosing this area (before deriving geostrophic winds, so that a
        global file serves an area away from the equator).

    Raises
    ------
    ForecastFileError
        Naming the file and the problem: unreadable or truncated, no such variable or level,
        members on different grids or valid times, bad units, missing values.
    """
    paths = [os.fspath(p) for p in ([paths] if isinstance(paths, (str, os.PathLike))
                                    else paths)]
    wanted = ('z', 'gh') if geostrophic else ('u', 'v')

    def wanted_field(info):
        return info['typeOfLevel'] == 'isobaricInhPa' and info['shortName'] in wanted and (
            level_hpa is None or info['level'] == level_hpa)

    by_level, names, levels = {}, set(), set()
    for path in paths:
        for info in scan_grib(path, select=wanted_field):
            names.add(info['shortName'])
            if info['typeOfLevel'] == 'isobaricInhPa' and info['shortName'] in wanted:
                levels.add(info['level'])
            if not wanted_field(info):
                continue
            if info['gridType'] != 'regular_ll':
                raise ForecastFileError(
                    f"{path}: grid type {info['gridType']!r}, expected 'regular_ll'")
            fields = by_level.setdefault(info['level'], {})
            key = (info['shortName'], info['number'])
            if key in fields:
                raise ForecastFileError(
                    f"{path}: member {info['number']} of {info['shortName']} at "
                    f"{info['level']:g} hPa appears twice")
            fields[key] = (path, info)
    label = ' + '.join(paths)
    if not levels:
        hint = (' (the file has geopotential: derive geostrophic winds)'
                if not geostrophic and names & {'z', 'gh'} else '')
        raise ForecastFileError(
            f'{label}: no {"/".join(wanted)} on pressure levels; variables are '
            f'{", ".join(sorted(names))}{hint}')
    if level_hpa is None:
        if len(by_level) > 1:
            raise ForecastFileError(
                f'{label}: {len(by_level)} pressure levels ({_levels(by_level)} hPa); '
                'choose one')
        level_hpa = next(iter(by_level))
    if level_hpa not in by_level:
        raise ForecastFileError(
            f'{label}: no {"/".join(wanted)} at {level_hpa:g} hPa; levels are '
            f'{_levels(levels)} hPa')
    fields = by_level[level_hpa]
    return _assemble(fields, label, level_hpa, geostrophic, area)


def _levels(levels):
    return ', '.join(f'{v:g}' for v in sorted(levels))


def _assemble(fields, label, level_hpa, geostrophic, area):
    first_path, first = next(iter(fields.values()))
    members = sorted({number for _, number in fields})
    for path, info in fields.values():
        for key in ('valid', 'run'):
            if info[key] != first[key]:
                raise ForecastFileError(
                    f'{path}: {key} time {info[key]:%Y-%m-%d %H:%M} differs from '
                    f'{first[key]:%Y-%m-%d %H:%M} of {first_path}')
        if info['lat'].shape != first['lat'].shape or not (
                np.allclose(info['lat'], first['lat']) and np.allclose(info['lon'], first['lon'])):
            raise ForecastFileError(f'{path}: members lie on different grids')
    lat, lon = first['lat'], first['lon']
    flip = lat[0] > lat[-1]
    if flip:
        lat = lat[::-1]
    rows, cols = slice(None), slice(None)
    if area is not None:
        try:
            rows, cols, lat, lon = crop_indices(lat, lon, area)
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None

    def stack(name, scale_for):
        out = []
        for number in members:
            path, info = fields.get((name, number), (None, None))
            if info is None:
                raise ForecastFileError(f'{label}: member {number} has no {name} at '
                                        f'{level_hpa:g} hPa')
            values = (info['values'][::-1] if flip else info['values'])[rows][:, cols]
            bad = np.isnan(values)
            if bad.any():
                raise ForecastFileError(
                    f'{path}: {name} of member {number} has {int(bad.sum())} missing values; '
                    'winds with gaps cannot be planned')
            out.append(values * scale_for(path, info))
        return np.stack(out)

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

        try:
            east, north = geostrophic_winds(stack(name, z_scale), lat, lon)
        except EnsembleError as exc:
            raise ForecastFileError(f'{label}: {exc}') from None
        attributes['wind'] = f'geostrophic, derived from {name}'
    else:
        east, north = stack('u', wind_scale), stack('v', wind_scale)
        attributes['wind'] = 'u/v'
    forecast_id = (f"{os.path.basename(first_path)}:{first['run']:%Y%m%dT%H}+{first['step']}h:"
                   f'{level_hpa:g}hPa' + (':geostrophic' if geostrophic else ''))
    try:
        return WindEnsemble(lat, lon, east, north, level_pa=float(level_hpa) * 100.0,
                            valid_time=first['valid'], source=label, forecast_id=forecast_id,
                            attributes=attributes)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
