"""The ensemble wind model every stage of the pipeline works on."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from wind_ingest.errors import EnsembleError
from wind_ingest.time_axis import (
    PROVENANCE_KEYS,
    TimeAxis,
    check_valid_time,
    check_valid_times,
)

__all__ = ['LAT_RANGE_DEG', 'LON_RANGE_DEG', 'MAX_LEVEL_PA', 'MAX_LON_SPAN_DEG',
           'MAX_WIND_SPEED_MPS', 'MIN_AXIS_STEP_DEG', 'TEMPERATURE_RANGE_K', 'WindEnsemble',
           'check_axes', 'check_axis', 'check_level_pa', 'check_temperature_k',
           'check_valid_time', 'check_wind_mps']

#: Largest wind component accepted [m/s]. The strongest jet-stream winds observed are near
#: 110 m/s (~215 kt); 200 m/s leaves room for any real forecast and refuses what is not a
#: wind in m/s (knots or km/h read as m/s, corrupt data).
MAX_WIND_SPEED_MPS = 200.0
#: Latitudes a grid axis may take [deg north].
LAT_RANGE_DEG = (-90.0, 90.0)
#: Longitudes a grid axis may take [deg east]: an area that crosses the antimeridian keeps
#: increasing values past 180.
LON_RANGE_DEG = (-180.0, 360.0)
#: Widest longitude axis [deg]: the whole globe, its first meridian repeated at most once.
MAX_LON_SPAN_DEG = 360.0
#: Finest grid spacing accepted [deg] (about 1.1 km; global forecasts are 0.1 deg or coarser).
#: With the ranges above it caps an axis at 18001 latitudes and 36001 longitudes.
MIN_AXIS_STEP_DEG = 0.01
#: How evenly an axis must be spaced: every step within this fraction of the mean step.
AXIS_SPACING_RTOL = 1e-6
#: Highest pressure level accepted [Pa]: sea-level pressure never reaches 110 kPa.
MAX_LEVEL_PA = 110_000.0
#: Air temperatures accepted, inclusive [K]: the coldest tropical tropopause and polar
#: stratosphere (about 180 K) and the hottest surface air (about 330 K), with a margin; a
#: temperature in Celsius or a corrupt field is refused.
TEMPERATURE_RANGE_K = (150.0, 350.0)


def check_axis(name: str, values_deg: npt.ArrayLike) -> np.ndarray:
    """Return ``values_deg`` as a float64 axis, strictly increasing and evenly spaced.

    Parameters
    ----------
    name : str
        The axis' name in error messages (``'lat_deg'``).
    values_deg : array_like [shape=(n,)]
        The axis [deg].

    Returns
    -------
    ndarray [shape=(n,)]
        The axis as float64 (``values_deg`` itself where it is one already).

    Raises
    ------
    EnsembleError
        If the axis has fewer than two values, is not finite, not strictly increasing, not
        evenly spaced (to ``AXIS_SPACING_RTOL`` of the spacing) or spaced finer than
        ``MIN_AXIS_STEP_DEG``.
    """
    try:
        axis = np.asarray(values_deg, dtype=np.float64)
    except (TypeError, ValueError):
        raise EnsembleError(f'{name} is not a numeric array, expected degrees') from None
    if axis.ndim != 1 or axis.size < 2:
        raise EnsembleError(f'{name} has shape {axis.shape}, expected at least 2 values in 1-D')
    if not np.all(np.isfinite(axis)):
        raise EnsembleError(f'{name} contains non-finite values')
    steps = np.diff(axis)
    if np.any(steps <= 0):
        raise EnsembleError(f'{name} must be strictly increasing, got steps {steps.min():g}')
    if np.ptp(steps) > AXIS_SPACING_RTOL * steps.mean():
        raise EnsembleError(
            f'{name} must be evenly spaced, got steps from {steps.min():g} to {steps.max():g}')
    if steps.mean() < MIN_AXIS_STEP_DEG * (1.0 - AXIS_SPACING_RTOL):  # 0.01 steps may round
        raise EnsembleError(f'{name} is spaced {steps.mean():g} deg, expected at least '
                            f'{MIN_AXIS_STEP_DEG:g} deg')
    return axis


def check_axes(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Check a grid's latitude and longitude axes: :func:`check_axis`, ranges and span.

    Parameters
    ----------
    lat_deg : array_like [shape=(n_lat,)]
        Latitudes [deg north], within ``LAT_RANGE_DEG``.
    lon_deg : array_like [shape=(n_lon,)]
        Longitudes [deg east], within ``LON_RANGE_DEG``, spanning at most
        ``MAX_LON_SPAN_DEG``.

    Returns
    -------
    lat, lon : ndarray
        Both axes as float64.

    Raises
    ------
    EnsembleError
        Naming the axis, the values received and the range expected.
    """
    lat = check_axis('lat_deg', lat_deg)
    lon = check_axis('lon_deg', lon_deg)
    if lat[0] < LAT_RANGE_DEG[0] or lat[-1] > LAT_RANGE_DEG[1]:
        raise EnsembleError(f'lat_deg spans {lat[0]:g}..{lat[-1]:g}, must lie within '
                            f'{LAT_RANGE_DEG[0]:g}..{LAT_RANGE_DEG[1]:g}')
    if lon[0] < LON_RANGE_DEG[0] or lon[-1] > LON_RANGE_DEG[1] \
            or lon[-1] - lon[0] > MAX_LON_SPAN_DEG:
        raise EnsembleError(
            f'lon_deg spans {lon[0]:g}..{lon[-1]:g}, must lie within {LON_RANGE_DEG[0]:g}..'
            f'{LON_RANGE_DEG[1]:g} and span at most {MAX_LON_SPAN_DEG:g} deg')
    return lat, lon


def check_wind_mps(name: str, values: npt.ArrayLike, lat_deg: np.ndarray, lon_deg: np.ndarray,
                   lead: tuple[str, ...] = ('step',)) -> np.ndarray:
    """Return a wind component as float64, finite and within +-``MAX_WIND_SPEED_MPS``.

    Parameters
    ----------
    name : str
        The field's name in error messages (``'east_mps'``).
    values : array_like [shape=(*lead, n_lat, n_lon)]
        The wind [m/s].
    lat_deg, lon_deg : ndarray
        The grid's axes [deg], for the shape and to say where the first bad value is.
    lead : tuple of str
        The names of the axes before the grid's (``('step', 'member')`` for an ensemble).

    Raises
    ------
    EnsembleError
        If ``values`` is not numeric, has another grid shape, or holds a non-finite value or
        one beyond the bound (with how many, the largest and where the first is).
    """
    try:
        x = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise EnsembleError(f'{name} is not a numeric array, expected winds in m/s') from None
    grid = (lat_deg.size, lon_deg.size)
    if x.ndim != 2 + len(lead) or x.shape[-2:] != grid:
        expected = ', '.join([*(f'n_{axis}s' for axis in lead), str(grid[0]), str(grid[1])])
        raise EnsembleError(f'{name}.shape={x.shape}, must be ({expected})')
    if x.size == 0 or (-MAX_WIND_SPEED_MPS <= x.min() and x.max() <= MAX_WIND_SPEED_MPS):
        return x  # the common case: one pass each for min and max (NaN fails both)
    bad = ~np.isfinite(x)
    if bad.any():
        where = _where(np.argwhere(bad)[0], lead, lat_deg, lon_deg)
        raise EnsembleError(f'{name} has {int(bad.sum())} non-finite values, first at {where}')
    over = np.abs(x) > MAX_WIND_SPEED_MPS
    where = _where(np.argwhere(over)[0], lead, lat_deg, lon_deg)
    raise EnsembleError(
        f'{name} reaches {np.abs(x).max():.1f} m/s, expected at most '
        f'{MAX_WIND_SPEED_MPS:g} m/s (wrong units?): {int(over.sum())} values beyond, first '
        f'at {where}')


def check_temperature_k(name: str, values: npt.ArrayLike | None, lat_deg: np.ndarray,
                        lon_deg: np.ndarray, shape: tuple[int, ...],
                        lead: tuple[str, ...] = ('step', 'member')) -> np.ndarray | None:
    """Return an air temperature field as float64, finite and within
    ``TEMPERATURE_RANGE_K``, of ``shape`` (the winds'); None stays None (no temperature).

    Raises
    ------
    EnsembleError
        If ``values`` is not numeric, has another shape than the winds, or holds a
        non-finite value or one outside the range (how many, the extreme, where the first
        is).
    """
    if values is None:
        return None
    try:
        x = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise EnsembleError(f'{name} is not a numeric array, expected temperatures in K') \
            from None
    if x.shape != tuple(shape):
        raise EnsembleError(f'{name}.shape={x.shape}, must be the winds\' {tuple(shape)}')
    low, high = TEMPERATURE_RANGE_K
    if x.size == 0 or (low <= x.min() and x.max() <= high):
        return x
    bad = ~np.isfinite(x)
    if bad.any():
        where = _where(np.argwhere(bad)[0], lead, lat_deg, lon_deg)
        raise EnsembleError(f'{name} has {int(bad.sum())} non-finite values, first at {where}')
    out = (x < low) | (x > high)
    extreme = x.min() if x.min() < low else x.max()
    where = _where(np.argwhere(out)[0], lead, lat_deg, lon_deg)
    raise EnsembleError(
        f'{name} reaches {extreme:.1f} K, expected {low:g}..{high:g} K (Celsius?): '
        f'{int(out.sum())} values outside, first at {where}')


def _where(index, lead: tuple[str, ...], lat_deg, lon_deg) -> str:
    *at, row, col = (int(i) for i in index)
    axes = ''.join(f'{axis} {i}, ' for axis, i in zip(lead, at, strict=True))
    return f'{axes}lat {lat_deg[row]:g}, lon {lon_deg[col]:g}'


def check_level_pa(level_pa: object) -> float | None:
    """Return ``level_pa`` [Pa] as a float in (0, ``MAX_LEVEL_PA``], or None.

    Raises
    ------
    EnsembleError
        If it is not a number in that range.
    """
    if level_pa is None:
        return None
    if isinstance(level_pa, bool) or not isinstance(level_pa, (int, float, np.number)) \
            or not 0.0 < float(level_pa) <= MAX_LEVEL_PA:
        raise EnsembleError(f'level_pa={level_pa!r}, expected None or a pressure in '
                            f'0 < p <= {MAX_LEVEL_PA:g} Pa')
    return float(level_pa)


@dataclass(frozen=True, eq=False)
class WindEnsemble(TimeAxis):
    """An ensemble forecast of horizontal wind on a regular lat/lon grid at one level, at one
    or several valid times: the one forecast model of the pipeline (a frozen forecast is
    one step; several steps are planned in time).

    Attributes
    ----------
    lat_deg : ndarray [shape=(n_lat,)]
        Latitudes of the grid rows, strictly increasing, evenly spaced [deg north].
    lon_deg : ndarray [shape=(n_lon,)]
        Longitudes of the grid columns, strictly increasing, evenly spaced [deg east],
        in -180..360 (an area crossing the antimeridian keeps increasing values past 180),
        spanning at most 360; both axes spaced at least ``MIN_AXIS_STEP_DEG``.
    east_mps, north_mps : ndarray [shape=(n_steps, n_members, n_lat, n_lon)]
        Eastward (u) and northward (v) wind of each member at each step [m/s], finite
        float64, each component within +-``MAX_WIND_SPEED_MPS``.
    valid_times : tuple of datetime or None [length n_steps]
        When each step is valid (timezone-aware; one without a zone is UTC), strictly
        increasing; None only for the one step of a forecast of unknown time.
    temperature_k : ndarray [shape=(n_steps, n_members, n_lat, n_lon)] or None
        Air temperature of each member at each step at the level [K], finite float64 within
        ``TEMPERATURE_RANGE_K``; None where the forecast has none (then the standard
        atmosphere's is used where one is needed).

    Raises
    ------
    EnsembleError
        On building it, for any field outside what is written here (one place:
        :meth:`validate` runs the same checks again).
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_mps: np.ndarray
    north_mps: np.ndarray
    valid_times: tuple[datetime | None, ...] = (None,)
    #: Pressure level of the winds [Pa]; None where unknown.
    level_pa: float | None = None
    #: Where the data came from (a file name, ``synthetic:seed=...``).
    source: str = ''
    #: Identifier that ties every product derived from this ensemble to it.
    forecast_id: str = ''
    #: Free-form provenance (model, run, derivation such as ``geostrophic``), of every step.
    attributes: dict = field(default_factory=dict)
    #: What differs between steps (a GRIB step's ``step``, ``run``): one dict per step, or
    #: empty. :meth:`step` merges a step's into ``attributes``.
    step_attributes: tuple[dict, ...] = ()
    #: Air temperature [K] of each step and member, or None (see the class).
    temperature_k: np.ndarray | None = None

    TIMED: ClassVar[tuple[str, ...]] = ('east_mps', 'north_mps', 'temperature_k')
    SHARED: ClassVar[tuple[str, ...]] = ('level_pa', 'n_members')

    def __post_init__(self):
        for name, value in self._checked().items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def one_step(cls, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, east_mps: npt.ArrayLike,
                 north_mps: npt.ArrayLike, valid_time: datetime | None = None,
                 temperature_k: npt.ArrayLike | None = None, **fields: Any) -> WindEnsemble:
        """A frozen forecast from winds (and ``temperature_k``, if any) of shape
        ``(n_members, n_lat, n_lon)`` valid at ``valid_time``; ``fields`` are the other
        attributes (``level_pa``, ``source``...)."""
        return cls(np.asarray(lat_deg), np.asarray(lon_deg), np.asarray(east_mps)[None],
                   np.asarray(north_mps)[None], (valid_time,),
                   temperature_k=None if temperature_k is None
                   else np.asarray(temperature_k)[None], **fields)

    def validate(self) -> WindEnsemble:
        """Check this ensemble again, as it was built; return it.

        For the entry points that receive one: an ensemble changed after it was built (its
        arrays made writable and edited) must not get past them.

        Raises
        ------
        EnsembleError
            What :class:`WindEnsemble` refuses.
        """
        self._checked()
        return self

    def _checked(self) -> dict:
        """Every field checked and converted: the one place an ensemble is validated."""
        lat, lon = check_axes(self.lat_deg, self.lon_deg)
        fields: dict[str, Any] = {'lat_deg': lat, 'lon_deg': lon}
        for name in ('east_mps', 'north_mps'):
            values = check_wind_mps(name, getattr(self, name), lat, lon, ('step', 'member'))
            if values.shape[0] < 1 or values.shape[1] < 1:
                raise EnsembleError(f'{name}.shape={values.shape}: no steps or no members, '
                                    'expected at least 1 of each')
            if 'east_mps' in fields and values.shape != fields['east_mps'].shape:
                raise EnsembleError(f'east_mps.shape={fields["east_mps"].shape} and '
                                    f'north_mps.shape={values.shape} differ')
            fields[name] = values
        fields['temperature_k'] = check_temperature_k('temperature_k', self.temperature_k, lat,
                                                      lon, fields['east_mps'].shape)
        fields['valid_times'] = check_valid_times(self.valid_times, fields['east_mps'].shape[0])
        fields['level_pa'] = check_level_pa(self.level_pa)
        for name in ('source', 'forecast_id'):
            if not isinstance(getattr(self, name), str):
                raise EnsembleError(f'{name}={getattr(self, name)!r}, expected a str')
        if not isinstance(self.attributes, dict):
            raise EnsembleError(f'attributes is a {type(self.attributes).__name__}, '
                                'expected a dict')
        per_step = tuple(self.step_attributes)
        if per_step and (len(per_step) != len(fields['valid_times'])
                         or not all(isinstance(a, dict) for a in per_step)):
            raise EnsembleError(f'step_attributes holds {len(per_step)} items, expected none '
                                f'or one dict per step ({len(fields["valid_times"])})')
        fields['step_attributes'] = per_step
        return fields

    def _of_step(self, k: int) -> dict:
        """A step's attributes: those of every step and its own."""
        if not self.step_attributes:
            return {}
        return {'attributes': {**self.attributes, **self.step_attributes[k]},
                'step_attributes': ()}

    @classmethod
    def concat(cls, parts: Sequence[WindEnsemble], release: bool = False) -> WindEnsemble:
        """The steps of ``parts`` joined along the time axis (:meth:`TimeAxis.concat`, with
        its ``release``); the attributes they all share stay ``attributes``, the others go
        to ``step_attributes``. Parts of several steps or with ``step_attributes`` are split
        into frozen steps first (with ``release``, in the caller's list)."""
        if len(parts) == 1:
            return parts[0]
        if any(p.n_steps > 1 or p.step_attributes for p in parts):
            # Frozen steps, each with its own attributes merged in (views of the parts).
            split = [p for part in parts for p in part.steps]
            if release and isinstance(parts, list):
                parts[:] = split  # the caller's list, given up: let go part by part
                del split
            else:
                parts = split
        attrs = [p.attributes for p in parts]
        joined = super().concat(parts, release=release)
        shared = {k: v for k, v in attrs[0].items() if all(a.get(k, v) == v and k in a
                                                           for a in attrs)}
        own = tuple({k: v for k, v in a.items() if k not in shared} for a in attrs)
        return joined.replace(attributes=shared,
                              step_attributes=own if any(own) else ())

    @property
    def provenance(self) -> tuple[dict, ...]:
        """Each step's ``run`` and ``step`` (:data:`~wind_ingest.time_axis.PROVENANCE_KEYS`)
        from its attributes (shared and its own), as str; empty where no step has them."""
        own = self.step_attributes or ({},) * self.n_steps
        out = tuple({key: str(merged[key]) for key in PROVENANCE_KEYS if key in merged}
                    for merged in ({**self.attributes, **a} for a in own))
        return out if any(out) else ()

    @property
    def n_members(self) -> int:
        return self.east_mps.shape[1]

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(n_steps, n_members, n_lat, n_lon)."""
        return self.east_mps.shape

    @property
    def has_temperature(self) -> bool:
        """Whether the forecast carries its air temperature (:attr:`temperature_k`)."""
        return self.temperature_k is not None

    def mean(self) -> WindEnsemble:
        """The ensemble mean at every step (winds and temperature), as a one-member
        ensemble."""
        return self.replace(attributes=dict(self.attributes), **{
            name: values.mean(axis=1, keepdims=True) for name, values in self.timed().items()})

    def select(self, members: npt.ArrayLike) -> WindEnsemble:
        """A new ensemble made of the given member indices, in that order."""
        idx = np.asarray(members, dtype=np.int64)
        return self.replace(attributes=dict(self.attributes),
                            **{name: values[:, idx] for name, values in self.timed().items()})
