"""One entry point for every forecast source: detect the format, read, crop, resample."""

from __future__ import annotations

import os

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


def load_forecast(paths, level_hpa: float | None = None, area: Area | None = None,
                  resample_deg: float | None = None, geostrophic: bool = False
                  ) -> WindEnsemble:
    """Read an ensemble from GRIB or NetCDF files, then crop and resample it.

    Parameters
    ----------
    paths : path or list of paths
        One NetCDF file, or one or several GRIB files (members stacked by number).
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
    elif len(paths) == 1:
        if geostrophic:
            raise ForecastFileError(f'{label}: geostrophic winds are derived from GRIB files only')
        from wind_ingest.netcdf import read_netcdf

        ensemble = read_netcdf(paths[0], level_hpa)
    else:
        raise ForecastFileError(f'{label}: several files are read as GRIB only, got '
                                f'{", ".join(sorted(set(formats.values())))}')
    try:
        if area is not None:
            ensemble = crop(ensemble, area)
        if resample_deg:
            ensemble = resample(ensemble, resample_deg)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
    return ensemble
