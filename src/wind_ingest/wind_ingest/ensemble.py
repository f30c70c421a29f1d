"""The ensemble wind model every stage of the pipeline works on."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime

import numpy as np

from wind_ingest.errors import EnsembleError

__all__ = ['WindEnsemble', 'check_axis']

#: Largest wind speed accepted [m/s]; the strongest jets observed are near 110 m/s.
MAX_WIND_SPEED_MPS = 200.0


def check_axis(name: str, values_deg: np.ndarray) -> np.ndarray:
    """Return ``values_deg`` as a float64 axis, strictly increasing and evenly spaced.

    Raises
    ------
    EnsembleError
        If the axis has fewer than two values, is not finite, not strictly increasing or not
        evenly spaced (to 1e-6 of the spacing).
    """
    axis = np.asarray(values_deg, dtype=np.float64)
    if axis.ndim != 1 or axis.size < 2:
        raise EnsembleError(f'{name} has shape {axis.shape}, expected at least 2 values in 1-D')
    if not np.all(np.isfinite(axis)):
        raise EnsembleError(f'{name} contains non-finite values')
    steps = np.diff(axis)
    if np.any(steps <= 0):
        raise EnsembleError(f'{name} must be strictly increasing, got steps {steps.min():g}')
    if np.ptp(steps) > 1e-6 * steps.mean():
        raise EnsembleError(
            f'{name} must be evenly spaced, got steps from {steps.min():g} to {steps.max():g}')
    return axis


@dataclass(frozen=True, eq=False)
class WindEnsemble:
    """An ensemble forecast of horizontal wind on a regular lat/lon grid at one level and time.

    Attributes
    ----------
    lat_deg : ndarray [shape=(n_lat,)]
        Latitudes of the grid rows, strictly increasing, evenly spaced [deg north].
    lon_deg : ndarray [shape=(n_lon,)]
        Longitudes of the grid columns, strictly increasing, evenly spaced [deg east],
        in -180..360 (an area crossing the antimeridian keeps increasing values past 180).
    east_mps, north_mps : ndarray [shape=(n_members, n_lat, n_lon)]
        Eastward (u) and northward (v) wind of each member [m/s], finite float64.
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_mps: np.ndarray
    north_mps: np.ndarray
    #: Pressure level of the winds [Pa]; None where unknown.
    level_pa: float | None = None
    #: Time at which the forecast is valid (timezone-aware); None where unknown.
    valid_time: datetime | None = None
    #: Where the data came from (a file name, ``synthetic:seed=...``).
    source: str = ''
    #: Identifier that ties every product derived from this ensemble to it.
    forecast_id: str = ''
    #: Free-form provenance (model, run, derivation such as ``geostrophic``).
    attributes: dict = field(default_factory=dict)

    def __post_init__(self):
        lat = check_axis('lat_deg', self.lat_deg)
        lon = check_axis('lon_deg', self.lon_deg)
        if lat[0] < -90.0 or lat[-1] > 90.0:
            raise EnsembleError(f'lat_deg spans {lat[0]}..{lat[-1]}, must lie within -90..90')
        if lon[0] < -180.0 or lon[-1] > 360.0 or lon[-1] - lon[0] >= 360.0:
            raise EnsembleError(
                f'lon_deg spans {lon[0]}..{lon[-1]}, must lie within -180..360 and span < 360')
        shape = None
        for name in ('east_mps', 'north_mps'):
            values = np.asarray(getattr(self, name), dtype=np.float64)
            expected = (values.shape[0] if values.ndim == 3 else -1, lat.size, lon.size)
            if values.ndim != 3 or values.shape[1:] != expected[1:]:
                raise EnsembleError(
                    f'{name}.shape={values.shape}, must be (n_members, {lat.size}, {lon.size})')
            if values.shape[0] < 1:
                raise EnsembleError(f'{name} has no members, expected at least 1')
            if shape is not None and values.shape != shape:
                raise EnsembleError(
                    f'east_mps.shape={shape} and north_mps.shape={values.shape} differ')
            shape = values.shape
            bad = ~np.isfinite(values)
            if bad.any():
                member, row, col = np.argwhere(bad)[0]
                raise EnsembleError(
                    f'{name} has {int(bad.sum())} non-finite values, first at member {member}, '
                    f'lat {lat[row]:g}, lon {lon[col]:g}')
            if np.abs(values).max() > MAX_WIND_SPEED_MPS:
                raise EnsembleError(
                    f'{name} reaches {np.abs(values).max():.1f} m/s, expected at most '
                    f'{MAX_WIND_SPEED_MPS:g} m/s (wrong units?)')
            values.setflags(write=False)
            object.__setattr__(self, name, values)
        lat.setflags(write=False)
        lon.setflags(write=False)
        object.__setattr__(self, 'lat_deg', lat)
        object.__setattr__(self, 'lon_deg', lon)

    @property
    def n_members(self) -> int:
        return self.east_mps.shape[0]

    @property
    def shape(self) -> tuple[int, int, int]:
        """(n_members, n_lat, n_lon)."""
        return self.east_mps.shape

    def mean(self) -> WindEnsemble:
        """The ensemble mean as a one-member ensemble."""
        return self._replace_winds(self.east_mps.mean(axis=0, keepdims=True),
                                   self.north_mps.mean(axis=0, keepdims=True))

    def select(self, members) -> WindEnsemble:
        """A new ensemble made of the given member indices, in that order."""
        idx = np.asarray(members, dtype=np.int64)
        return self._replace_winds(self.east_mps[idx], self.north_mps[idx])

    def _replace_winds(self, east_mps, north_mps) -> WindEnsemble:
        return WindEnsemble(self.lat_deg, self.lon_deg, east_mps, north_mps, self.level_pa,
                            self.valid_time, self.source, self.forecast_id, dict(self.attributes))
