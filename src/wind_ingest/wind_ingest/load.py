"""One entry point for every forecast source: detect the format, read, crop, resample."""

from __future__ import annotations

import os

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import Area, crop, resample

__all__ = ['file_format', 'load_forecast']


def file_format(path: str | os.PathLike) -> str:
    """'grib' or 'netcdf' from the file's first bytes (not its name)."""
    path = os.fspath(path)
    try:
        with open(path, 'rb') as f:
            head = f.read(8)
    except OSError as exc:
        raise ForecastFileError(f'{path}: cannot open ({exc.strerror})') from None
    if head.startswith(b'GRIB') or head[4:8] == b'GRIB':
        return 'grib'
    if head.startswith((b'CDF\x01', b'CDF\x02', b'CDF\x05', b'\x89HDF')):
        return 'netcdf'
    raise ForecastFileError(f'{path}: neither GRIB nor NetCDF (starts with {head[:4]!r})')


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


def load_forecast(paths, level_hpa: float | None = None, area: Area | None = None,
                  resample_deg: float | None = None, geostrophic: bool = False
                  ) -> WindEnsemble:
    """Read an ensemble from GRIB or NetCDF files, then crop and resample it.

    Parameters
    ----------
    paths : path or list of paths
        GRIB files (members stacked by member number) or NetCDF files (members stacked in
        the order of the files); not both.
    level_hpa : float, optional
        Pressure level [hPa]; needed where the files hold several.
    area : Area, optional
        Crop to the smallest part of the grid that encloses it.
    resample_deg : float, optional
        Resample to the nodes that are multiples of this step [deg] (e.g. 1.0).
    geostrophic : bool
        Derive geostrophic winds from geopotential (GRIB only).
    """
    paths = [os.fspath(p) for p in ([paths] if isinstance(paths, (str, os.PathLike))
                                    else paths)]
    if not paths:
        raise ForecastFileError('no forecast file given')
    formats = {p: file_format(p) for p in paths}
    label = ' + '.join(paths)
    if set(formats.values()) == {'grib'}:
        from wind_ingest.grib import read_grib

        ensemble = read_grib(paths, level_hpa, geostrophic, area)
        area = None  # cropped by the reader
    elif set(formats.values()) == {'netcdf'}:
        if geostrophic:
            raise ForecastFileError(f'{label}: geostrophic winds are derived from GRIB files only')
        from wind_ingest.netcdf import read_netcdf

        ensemble = _stack([read_netcdf(p, level_hpa) for p in paths], label)
    else:
        raise ForecastFileError(f'{label}: files mix GRIB and NetCDF; give one format')
    try:
        if area is not None:
            ensemble = crop(ensemble, area)
        if resample_deg:
            ensemble = resample(ensemble, resample_deg)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
    return ensemble
