"""Operations on ensemble grids: crop to an area, resample, derive geostrophic winds."""

from __future__ import annotations

import dataclasses

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError

__all__ = ['Area', 'crop', 'crop_indices', 'geostrophic_crop', 'geostrophic_winds', 'is_global',
           'resample']

EARTH_RADIUS_M = 6_371_000.0
OMEGA_RAD_PER_S = 7.2921e-5  # earth's rotation rate
#: Geostrophic balance is refused closer to the equator than this [deg] (f -> 0).
GEOSTROPHIC_MIN_LAT_DEG = 5.0
_EPS_DEG = 1e-6


@dataclasses.dataclass(frozen=True)
class Area:
    """A lat/lon box [deg]. ``lon_max`` may exceed 180 (or ``lon_min`` be negative) for an area
    across the antimeridian or 0 deg: ``Area(30, 70, 150, 230)`` spans 150 E to 130 W."""

    lat_min: float
    lat_max: float
    lon_min: float
    lon_max: float

    def __post_init__(self):
        values = (self.lat_min, self.lat_max, self.lon_min, self.lon_max)
        if not all(np.isfinite(values)):
            raise EnsembleError(f'area {values} must be finite')
        if not -90 <= self.lat_min < self.lat_max <= 90:
            raise EnsembleError(
                f'area latitudes {self.lat_min}..{self.lat_max}, expected -90 <= min < max <= 90')
        if not 0 < self.lon_max - self.lon_min < 360:
            raise EnsembleError(
                f'area longitudes {self.lon_min}..{self.lon_max}, expected min < max < min + 360')

    @classmethod
    def parse(cls, text: str) -> Area:
        """``'LAT_MIN,LAT_MAX,LON_MIN,LON_MAX'`` [deg]."""
        try:
            values = [float(v) for v in text.split(',')]
            if len(values) != 4:
                raise ValueError
        except ValueError:
            raise EnsembleError(
                f'area {text!r}, expected LAT_MIN,LAT_MAX,LON_MIN,LON_MAX in degrees') from None
        return cls(*values)


def is_global(lon: np.ndarray) -> bool:
    """Whether the longitude axis (increasing, even) closes the globe: one more step after its
    last value reaches its first plus 360 (0..357.5 by 2.5, -180..179.75 by 0.25)."""
    if lon.size < 2:
        return False
    step = lon[1] - lon[0]
    return abs(lon[-1] - lon[0] + step - 360.0) < 1e-6 * 360


_is_global = is_global


def crop(ensemble: WindEnsemble, area: Area) -> WindEnsemble:
    """The ensemble on the smallest part of its grid that encloses ``area``.

    Longitudes are matched modulo 360, so a 0..360 grid serves an area given in -180..180 and
    areas across the antimeridian or 0 deg; the result's longitudes increase continuously
    in the area's convention. Raises EnsembleError if the data do not cover the area.
    """
    rows, cols, lat, lon = crop_indices(ensemble.lat_deg, ensemble.lon_deg, area)
    return ensemble.on_grid(
        lat, lon, lambda values: values[..., rows, :][..., cols],
        attributes={**ensemble.attributes, 'area': [area.lat_min, area.lat_max, area.lon_min,
                                                    area.lon_max]})


def crop_indices(lat: np.ndarray, lon: np.ndarray, area: Area, halo: int = 0
                 ) -> tuple[slice, np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, new_lat, new_lon): ``field[..., rows, :][..., cols]`` is the crop of a
    field on the grid (lat, lon), both increasing, to the nodes that enclose ``area``.

    ``halo`` adds that many nodes on every side where the data have them (on a global grid
    always in longitude, wrapping round), so that differences at the crop's edges can be
    centred.
    """
    rows = _enclosing(lat, area.lat_min, area.lat_max)
    if rows is None:
        raise EnsembleError(
            f'area latitudes {area.lat_min:g}..{area.lat_max:g} lie outside the data '
            f'{lat[0]:g}..{lat[-1]:g}')
    if halo:
        rows = slice(max(rows.start - halo, 0), min(rows.stop + halo, lat.size))
    step = lon[1] - lon[0]
    if _is_global(lon):
        # Unroll the cyclic grid so that it runs continuously across the area.
        start = area.lon_min - ((area.lon_min - lon[0]) % step)
        n = int(np.ceil((area.lon_max - start) / step - _EPS_DEG)) + 1
        start, n = start - halo * step, n + 2 * halo
        new_lon = start + step * np.arange(n)
        cols = np.rint(((new_lon - lon[0]) % 360.0) / step).astype(np.int64) % lon.size
    else:
        # Shift the data's longitudes by a multiple of 360 to the area's convention.
        shift = 360.0 * np.round((area.lon_min - lon[0]) / 360.0)
        cand = [s for s in (shift - 360.0, shift, shift + 360.0)
                if lon[0] + s <= area.lon_min + _EPS_DEG
                and lon[-1] + s >= area.lon_max - _EPS_DEG]
        if not cand:
            raise EnsembleError(
                f'area longitudes {area.lon_min:g}..{area.lon_max:g} lie outside the data '
                f'{lon[0]:g}..{lon[-1]:g}')
        sel = _enclosing(lon + cand[0], area.lon_min, area.lon_max)
        assert sel is not None  # the candidate shift covers the area
        cols = np.arange(max(sel.start - halo, 0), min(sel.stop + halo, lon.size))
        new_lon = lon[cols] + cand[0]
    return rows, cols, lat[rows], new_lon


def _enclosing(axis: np.ndarray, low: float, high: float) -> slice | None:
    """Slice of the smallest run of ``axis`` (increasing) that encloses [low, high]."""
    if axis[0] > low + _EPS_DEG or axis[-1] < high - _EPS_DEG:
        return None
    first = int(np.searchsorted(axis, low + _EPS_DEG, side='right')) - 1
    last = int(np.searchsorted(axis, high - _EPS_DEG, side='left'))
    return slice(max(first, 0), min(last, axis.size - 1) + 1)


def resample(ensemble: WindEnsemble, step_deg: float) -> WindEnsemble:
    """Bilinear resampling onto the nodes that are multiples of ``step_deg`` inside the grid
    (e.g. 1.0 for the paper's integer-degree grid)."""
    if not (np.isfinite(step_deg) and step_deg > 0):
        raise EnsembleError(f'resample step {step_deg}, expected > 0 deg')
    lat, lon = ensemble.lat_deg, ensemble.lon_deg
    new_lat = _multiples(lat[0], lat[-1], step_deg)
    new_lon = _multiples(lon[0], lon[-1], step_deg)
    if new_lat.size < 2 or new_lon.size < 2:
        raise EnsembleError(
            f'resampling {lat[0]:g}..{lat[-1]:g} x {lon[0]:g}..{lon[-1]:g} to {step_deg:g} deg '
            'leaves fewer than 2 x 2 nodes')

    def interp(values):  # every field of every step and member, bilinear
        fields = values.reshape(-1, lat.size, lon.size)
        along_lon = np.stack([np.stack([np.interp(new_lon, lon, row) for row in field])
                              for field in fields])
        out = np.stack([np.stack([np.interp(new_lat, lat, col) for col in field.T]).T
                        for field in along_lon])
        return out.reshape(*values.shape[:-2], new_lat.size, new_lon.size)

    return ensemble.on_grid(new_lat, new_lon, interp,
                            attributes={**ensemble.attributes, 'resampled_deg': step_deg})


def _multiples(first: float, last: float, step: float) -> np.ndarray:
    k0 = int(np.ceil(first / step - _EPS_DEG))
    k1 = int(np.floor(last / step + _EPS_DEG))
    return step * np.arange(k0, k1 + 1, dtype=np.float64)


def geostrophic_winds(z_m2ps2: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Geostrophic wind from geopotential on a lat/lon grid.

    ``u_g = -(1/f) dZ/dy``, ``v_g = (1/f) dZ/dx`` with ``f = 2 Omega sin(lat)``, centred
    differences (one-sided at the edges), ``dy = R dlat``, ``dx = R cos(lat) dlon``.

    Parameters
    ----------
    z_m2ps2 : ndarray [shape=(..., n_lat, n_lon)]
        Geopotential [m^2/s^2] (geopotential height times g0).

    Returns
    -------
    east_mps, north_mps : ndarray, the shape of ``z_m2ps2``.
    """
    lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    if np.abs(lat).min() < GEOSTROPHIC_MIN_LAT_DEG:
        raise EnsembleError(
            f'geostrophic winds need |lat| >= {GEOSTROPHIC_MIN_LAT_DEG:g} deg (f -> 0 at the '
            f'equator), the grid reaches {lat[np.abs(lat).argmin()]:g}')
    return _geostrophic(z_m2ps2, lat, lon)


def geostrophic_crop(z_m2ps2: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray,
                     area: Area | None = None
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Geostrophic winds derived on the data's full extent, then cropped to ``area``.

    Every node of the result, its edges included, gets the centred differences that
    :func:`geostrophic_winds` computes on the whole field wherever the data hold the
    neighbours: the derivation runs on the crop plus one node on each side (all a centred
    difference needs), then that halo is dropped. On a global grid the longitudes wrap
    round, so the first and last meridians are centred too (the full field's cyclic
    difference). Only the data's own edges are one-sided. The equatorial band
    (``GEOSTROPHIC_MIN_LAT_DEG``) is refused only where the result reaches it.

    Parameters
    ----------
    z_m2ps2 : ndarray [shape=(..., n_lat, n_lon)]
        Geopotential [m^2/s^2] on (lat_deg, lon_deg), both increasing.
    area : Area, optional
        The crop (as :func:`crop_indices`); None keeps the whole grid.

    Returns
    -------
    east_mps, north_mps, lat_deg, lon_deg
        The winds on the cropped grid and its axes.
    """
    lat, lon = np.asarray(lat_deg, float), np.asarray(lon_deg, float)
    if area is None:
        rows, cols, new_lat, new_lon = slice(0, lat.size), np.arange(lon.size), lat, lon
        if is_global(lon):  # the cyclic neighbours of the first and last meridians
            step = lon[1] - lon[0]
            cols = np.concatenate([[lon.size - 1], cols, [0]])
            new_lon = np.concatenate([[lon[0] - step], lon, [lon[-1] + step]])
            inner_cols = slice(1, -1)
        else:
            inner_cols = slice(None)
        inner_rows = slice(None)
    else:
        rows, cols, new_lat, new_lon = crop_indices(lat, lon, area, halo=1)
        crop_rows, crop_cols, _, crop_lon = crop_indices(lat, lon, area)
        first_col = int(np.rint((crop_lon[0] - new_lon[0]) / (lon[1] - lon[0])))
        inner_rows = slice(crop_rows.start - rows.start,
                           crop_rows.start - rows.start + (crop_rows.stop - crop_rows.start))
        inner_cols = slice(first_col, first_col + crop_lon.size)
    out_lat = new_lat[inner_rows]
    if np.abs(out_lat).min() < GEOSTROPHIC_MIN_LAT_DEG:
        raise EnsembleError(
            f'geostrophic winds need |lat| >= {GEOSTROPHIC_MIN_LAT_DEG:g} deg (f -> 0 at the '
            f'equator), the grid reaches {out_lat[np.abs(out_lat).argmin()]:g}')
    field = np.asarray(z_m2ps2)[..., rows, :][..., cols]
    with np.errstate(divide='ignore', invalid='ignore'):  # halo rows near the equator
        east, north = _geostrophic(field, new_lat, new_lon)
    return (east[..., inner_rows, inner_cols], north[..., inner_rows, inner_cols], out_lat,
            new_lon[inner_cols])


def _geostrophic(z, lat, lon):
    phi, lam = np.radians(lat), np.radians(lon)
    dz_dphi = np.gradient(z, phi, axis=-2)
    dz_dlam = np.gradient(z, lam, axis=-1)
    f = 2.0 * OMEGA_RAD_PER_S * np.sin(phi)[:, None]
    east = -dz_dphi / (EARTH_RADIUS_M * f)
    north = dz_dlam / (EARTH_RADIUS_M * np.cos(phi)[:, None] * f)
    return east, north
