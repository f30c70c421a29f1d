"""Interval quantification of ensemble members: the grey method of eq. (7) and the hull.

Both work on the member axis of any array, vectorised over every other axis, so one call
quantifies both wind components at every node.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wind_ingest import WindEnsemble

__all__ = ['GREY_C_DEFAULT', 'QUANTIFIERS', 'QuantError', 'WindIntervals', 'grey_interval',
           'hull_interval', 'quantify']

#: The grey constant coefficient c the paper uses (eq. 7).
GREY_C_DEFAULT = 2.5

#: The quantification methods :func:`quantify` accepts.
QUANTIFIERS = ('grey', 'hull')


class QuantError(ValueError):
    """Bad input to a quantifier (too few members, a bad coefficient, an unknown method)."""


def grey_interval(samples: np.ndarray, c: float = GREY_C_DEFAULT, axis: int = 0):
    """Grey uncertainty interval of eq. (7) along ``axis``.

    For the n samples x sorted ascending, with cumulative sums x1(k)::

        Delta(k) = x1(n) k / n - x1(k),   s = c max_k Delta(k) / n,   [mean - s, mean + s]

    Parameters
    ----------
    samples : ndarray [shape=(..., n, ...)]
        The samples; ``axis`` is the sample (member) axis, n >= 1.
    c : float
        Grey constant coefficient, > 0 (the paper: 2.5).

    Returns
    -------
    lower, upper : ndarray, the shape of ``samples`` without ``axis``.
    """
    x = np.asarray(samples, dtype=np.float64)
    if not np.isfinite(c) or c <= 0:
        raise QuantError(f'grey coefficient c={c}, expected a finite value > 0')
    n = x.shape[axis]
    if n < 1:
        raise QuantError(f'{n} samples along axis {axis}, expected at least 1')
    x0 = np.sort(x, axis=axis)
    x1 = np.cumsum(x0, axis=axis)
    k = np.arange(1, n + 1).reshape([-1 if a == axis % x.ndim else 1 for a in range(x.ndim)])
    total = np.take(x1, [n - 1], axis=axis)
    delta_max = np.max(total * k / n - x1, axis=axis)
    s = c * delta_max / n
    mean = np.take(total, 0, axis=axis) / n
    return mean - s, mean + s


def hull_interval(samples: np.ndarray, axis: int = 0):
    """The min/max hull of the samples along ``axis``: the interval that contains every one."""
    x = np.asarray(samples, dtype=np.float64)
    if x.shape[axis] < 1:
        raise QuantError(f'{x.shape[axis]} samples along axis {axis}, expected at least 1')
    return x.min(axis=axis), x.max(axis=axis)


@dataclass(frozen=True, eq=False)
class WindIntervals:
    """Per-node intervals of the east and north wind on the ensemble's coarse grid.

    ``east_lo_mps <= east_hi_mps`` and ``north_lo_mps <= north_hi_mps``, all of shape
    (n_lat, n_lon) [m/s]; ``mean_*`` is the ensemble mean.
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_lo_mps: np.ndarray
    east_hi_mps: np.ndarray
    north_lo_mps: np.ndarray
    north_hi_mps: np.ndarray
    east_mean_mps: np.ndarray
    north_mean_mps: np.ndarray
    #: 'grey' or 'hull'.
    method: str
    #: Grey coefficient c (None for the hull).
    c: float | None
    n_members: int
    level_pa: float | None = None
    valid_time: object = None
    forecast_id: str = ''

    def __post_init__(self):
        shape = (self.lat_deg.size, self.lon_deg.size)
        for name in ('east_lo_mps', 'east_hi_mps', 'north_lo_mps', 'north_hi_mps',
                     'east_mean_mps', 'north_mean_mps'):
            values = np.asarray(getattr(self, name), dtype=np.float64)
            if values.shape != shape:
                raise QuantError(f'{name}.shape={values.shape}, must be {shape}')
            if not np.all(np.isfinite(values)):
                raise QuantError(f'{name} contains non-finite values')
            object.__setattr__(self, name, values)
        for comp in ('east', 'north'):
            lo, hi = getattr(self, f'{comp}_lo_mps'), getattr(self, f'{comp}_hi_mps')
            if np.any(lo > hi):
                raise QuantError(f'{comp}_lo_mps exceeds {comp}_hi_mps at {(lo > hi).sum()} nodes')


def quantify(ensemble: WindEnsemble, method: str = 'grey', c: float = GREY_C_DEFAULT):
    """Quantify every node and both components of ``ensemble`` into a :class:`WindIntervals`."""
    if method == 'grey':
        (e_lo, e_hi), (n_lo, n_hi) = (grey_interval(ensemble.east_mps, c),
                                      grey_interval(ensemble.north_mps, c))
    elif method == 'hull':
        (e_lo, e_hi), (n_lo, n_hi) = (hull_interval(ensemble.east_mps),
                                      hull_interval(ensemble.north_mps))
        c = None
    else:
        raise QuantError(f'quantifier {method!r}, expected one of {", ".join(QUANTIFIERS)}')
    return WindIntervals(
        ensemble.lat_deg, ensemble.lon_deg, e_lo, e_hi, n_lo, n_hi,
        ensemble.east_mps.mean(axis=0), ensemble.north_mps.mean(axis=0), method, c,
        ensemble.n_members, ensemble.level_pa, ensemble.valid_time, ensemble.forecast_id)
