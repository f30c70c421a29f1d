"""Interval quantification of ensemble members: a registry of quantifiers (grey, hull).

Every quantifier works on the member axis of any array, vectorised over every other axis, so
one call quantifies both wind components at every node. :data:`REGISTRY` names each one with
its function, its parameters (default and inclusive range) and a description; the method
list, the checks and their messages, the node's parameters and the command lines' options
derive from it, and a test pins the WindIntervalGrid schema (``method``'s enum, ``c``'s
bounds) to it. A new quantifier is one function ``(samples, axis=0, **parameters) ->
(lower, upper)`` and one entry of :data:`REGISTRY`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np

from grey_quant.errors import QuantError
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.ensemble import check_axes, check_level_pa, check_temperature_k, check_wind_mps
from wind_ingest.levels import check_stack
from wind_ingest.time_axis import TimeAxis, check_provenance, check_valid_times

__all__ = ['DEFAULT_QUANTIFIER', 'GREY_C_DEFAULT', 'GREY_C_RANGE', 'MEAN_TOLERANCE_MPS',
           'QUANTIFIERS', 'REGISTRY', 'QuantError', 'QuantParameter', 'Quantifier',
           'WindIntervals', 'grey_interval', 'hull_interval', 'parameter_values', 'quantifier',
           'quantifier_help', 'quantifier_parameters', 'quantify', 'quantify_stack']

#: The grey constant coefficient c the paper uses (eq. 7).
GREY_C_DEFAULT = 2.5
#: Grey coefficients accepted, inclusive: below 0.01 the interval is a point, above 10 it
#: is wider than every member's spread many times over.
GREY_C_RANGE = (0.01, 10.0)
#: How far an interval's mean may lie outside [lo, hi] [m/s]: the rounding of a mean of
#: equal members (float64 sums, float32 on the wire) and nothing more.
MEAN_TOLERANCE_MPS = 1e-3
#: The parameters a :class:`WindIntervals` (and its WindIntervalGrid document) records: a
#: quantifier's parameters are named among these (checked when this module is imported).
RECORDED_PARAMETERS = ('c',)


def grey_interval(samples: np.ndarray, c: float = GREY_C_DEFAULT,
                  axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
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
    # Delta(n) = 0, so max_k Delta(k) >= 0: clip the rounding of equal samples to it.
    delta_max = np.maximum(np.max(total * k / n - x1, axis=axis), 0.0)
    s = c * delta_max / n
    mean = np.take(total, 0, axis=axis) / n
    return mean - s, mean + s


def hull_interval(samples: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The min/max hull of the samples along ``axis``: the interval that contains every one."""
    x = np.asarray(samples, dtype=np.float64)
    if x.shape[axis] < 1:
        raise QuantError(f'{x.shape[axis]} samples along axis {axis}, expected at least 1')
    return x.min(axis=axis), x.max(axis=axis)


@dataclass(frozen=True)
class QuantParameter:
    """A numeric parameter of a quantifier: the function's keyword, default and range."""

    #: The function's keyword, the node's ROS parameter and the command lines' ``--name``.
    name: str
    default: float
    #: Accepted values, inclusive (the node's parameter range and the schema's bounds).
    range: tuple[float, float]
    #: One sentence, the unit in brackets: the ROS parameter's and ``--name``'s help.
    description: str
    #: How messages name it (``grey coefficient``); empty: the name alone.
    label: str = ''

    def refused(self, value: object) -> str | None:
        """Why ``value`` is refused (None: accepted)."""
        low, high = self.range
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
                or not low <= value <= high:
            return (f'{self.label + " " if self.label else ""}{self.name}={value!r}, '
                    f'expected {low:g} <= {self.name} <= {high:g}')
        return None


@dataclass(frozen=True)
class Quantifier:
    """One interval method: what :data:`REGISTRY` holds."""

    name: str
    #: ``(samples, axis=0, **parameters) -> (lower, upper)`` along the member axis.
    function: Callable[..., tuple[np.ndarray, np.ndarray]]
    #: One sentence (the ``method`` parameter's help lists them).
    description: str
    parameters: tuple[QuantParameter, ...] = ()

    def parameter(self, name: str) -> QuantParameter | None:
        """Its parameter ``name``, or None if it has none of that name."""
        return next((p for p in self.parameters if p.name == name), None)


GREY_C = QuantParameter('c', GREY_C_DEFAULT, GREY_C_RANGE, 'Grey coefficient c of eq. (7).',
                        label='grey coefficient')

#: Every quantifier, by name (the first is the default).
REGISTRY: Mapping[str, Quantifier] = MappingProxyType({q.name: q for q in (
    Quantifier('grey', grey_interval, 'the grey interval of eq. (7), the mean +- c '
               'max_k Delta(k) / n of the sorted members', (GREY_C,)),
    Quantifier('hull', hull_interval, 'the min/max hull: the interval that holds every member'),
)})
#: The quantification methods :func:`quantify` accepts (the node's and CLI's choices).
QUANTIFIERS = tuple(REGISTRY)
#: The method used where none is named.
DEFAULT_QUANTIFIER = QUANTIFIERS[0]


def quantifier(name: object) -> Quantifier:
    """The registered quantifier ``name``.

    Raises
    ------
    QuantError
        ``unknown quantifier 'x', expected one of grey, hull``.
    """
    if not isinstance(name, str) or name not in REGISTRY:
        raise QuantError(f'unknown quantifier {name!r}, expected one of {", ".join(REGISTRY)}')
    return REGISTRY[name]


def quantifier_parameters() -> tuple[QuantParameter, ...]:
    """Every parameter of every quantifier, once each, in registry order: what the node
    declares and the command lines offer (one quantifier's are ignored by the others)."""
    seen: dict[str, QuantParameter] = {}
    for q in REGISTRY.values():
        for p in q.parameters:
            seen.setdefault(p.name, p)
    return tuple(seen.values())


def quantifier_help() -> str:
    """One line naming each quantifier and what it does (the ``method`` parameter's help)."""
    return '; '.join(f'{q.name}: {q.description}' for q in REGISTRY.values())


def parameter_values(method: str, **given: float | None) -> dict[str, float]:
    """The parameters of quantifier ``method``: each as given, else its default.

    A parameter given as None takes its default; one that only other quantifiers have is
    ignored (the hull ignores ``c``).

    Raises
    ------
    QuantError
        For an unknown method, or a keyword that no quantifier has.
    """
    q = quantifier(method)
    known = {p.name for p in quantifier_parameters()}
    unknown = sorted(set(given) - known)
    if unknown:
        raise QuantError(f'unknown quantifier parameter {unknown[0]!r}, expected one of '
                         f'{", ".join(sorted(known)) or "none"}')
    values: dict[str, float] = {}
    for p in q.parameters:
        value = given.get(p.name)
        values[p.name] = p.default if value is None else value
    return values


def _check_registry() -> None:
    """Refuse, at import, a registry the rest of the pipeline cannot follow."""
    shared: dict[str, QuantParameter] = {}
    for name, q in REGISTRY.items():
        if name != q.name or not callable(q.function):
            raise ValueError(f'quantifier {name!r}: registered as {q.name!r}, or no function')
        for p in q.parameters:
            if p.name not in RECORDED_PARAMETERS:
                raise ValueError(f'quantifier {name!r}: parameter {p.name!r} is not one a '
                                 f'WindIntervals records ({", ".join(RECORDED_PARAMETERS)})')
            if p.refused(p.default) is not None:
                raise ValueError(f'quantifier {name!r}: default {p.refused(p.default)}')
            # One ROS parameter and one option per name: quantifiers sharing it agree on it.
            if shared.setdefault(p.name, p) != p:
                raise ValueError(f'quantifier {name!r}: parameter {p.name!r} differs from '
                                 "another quantifier's")


_check_registry()


@dataclass(frozen=True, eq=False)
class WindIntervals(TimeAxis):
    """Per-node intervals of the east and north wind on the ensemble's coarse grid, at each
    of its valid times (a frozen forecast is one step; the paper plans on one).

    Attributes
    ----------
    lat_deg, lon_deg : ndarray [shape=(n_lat,), (n_lon,)]
        The grid's axes [deg], as a :class:`~wind_ingest.WindEnsemble`'s: strictly
        increasing, evenly spaced, latitudes in -90..90, longitudes in -180..360 spanning at
        most 360.
    east_lo_mps, east_hi_mps, north_lo_mps, north_hi_mps : ndarray
        [shape=(n_steps, n_lat, n_lon)]
        The interval of each component at each step and node [m/s], ``lo <= hi``, finite,
        within +-``wind_ingest.ensemble.MAX_WIND_SPEED_MPS``.
    east_mean_mps, north_mean_mps : ndarray [shape=(n_steps, n_lat, n_lon)]
        The ensemble mean [m/s], inside its interval (to ``MEAN_TOLERANCE_MPS``).
    valid_times : tuple of datetime or None [length n_steps]
        As the ensemble's (:class:`wind_ingest.WindEnsemble`).
    temperature_k : ndarray [shape=(n_steps, n_lat, n_lon)] or None
        The members' mean air temperature [K] (within
        ``wind_ingest.ensemble.TEMPERATURE_RANGE_K``), None where the forecast has none. It
        has no interval: the model takes the uncertainty of the wind only, the true airspeed
        from a Mach number is the same at both ends of an interval (docs/method.md).

    Raises
    ------
    QuantError
        On building it, for any field outside what is written here (one place:
        :meth:`validate` runs the same checks again).
    """

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_lo_mps: np.ndarray
    east_hi_mps: np.ndarray
    north_lo_mps: np.ndarray
    north_hi_mps: np.ndarray
    east_mean_mps: np.ndarray
    north_mean_mps: np.ndarray
    #: The quantifier, a name of :data:`QUANTIFIERS`.
    method: str
    #: Its coefficient c, in its range (grey: ``GREY_C_RANGE``); None for a quantifier
    #: without one (the hull).
    c: float | None
    #: Members the intervals were quantified from, >= 1.
    n_members: int
    valid_times: tuple[datetime | None, ...] = (None,)
    #: Pressure level [Pa], or None.
    level_pa: float | None = None
    forecast_id: str = ''
    #: Each step's run and step (:data:`wind_ingest.time_axis.PROVENANCE_KEYS`), as the
    #: ensemble's :attr:`~wind_ingest.WindEnsemble.provenance`: one dict per step, or empty.
    provenance: tuple[dict, ...] = ()
    #: The members' mean air temperature [K] of each step, or None (see the class).
    temperature_k: np.ndarray | None = None

    #: The intervals' and means' arrays (the winds).
    WINDS: ClassVar[tuple[str, ...]] = ('east_lo_mps', 'east_hi_mps', 'north_lo_mps',
                                        'north_hi_mps', 'east_mean_mps', 'north_mean_mps')
    TIMED: ClassVar[tuple[str, ...]] = (*WINDS, 'temperature_k')
    SHARED: ClassVar[tuple[str, ...]] = ('forecast_id', 'method', 'c', 'n_members', 'level_pa')
    error: ClassVar[type[Exception]] = QuantError
    PER_STEP: ClassVar[tuple[str, ...]] = ('provenance',)

    def __post_init__(self):
        for name, value in self._checked().items():
            object.__setattr__(self, name, value)

    def validate(self) -> WindIntervals:
        """Check these intervals again, as they were built; return them.

        For the entry points that receive intervals: ones changed after they were built (an
        array edited in place) must not get past them.

        Raises
        ------
        QuantError
            What :class:`WindIntervals` refuses.
        """
        self._checked()
        return self

    def _checked(self) -> dict:
        """Every field checked and converted: the one place intervals are validated."""
        try:
            lat, lon = check_axes(self.lat_deg, self.lon_deg)
            fields: dict[str, Any] = {'lat_deg': lat, 'lon_deg': lon}
            for name in self.WINDS:
                fields[name] = check_wind_mps(name, getattr(self, name), lat, lon)
                if fields[name].shape != fields['east_lo_mps'].shape:
                    raise QuantError(f'{name}.shape={fields[name].shape}, expected '
                                     f'east_lo_mps.shape={fields["east_lo_mps"].shape}')
            fields['temperature_k'] = check_temperature_k(
                'temperature_k', self.temperature_k, lat, lon, fields['east_lo_mps'].shape,
                ('step',))
            fields['valid_times'] = check_valid_times(self.valid_times,
                                                      fields['east_lo_mps'].shape[0])
            fields['level_pa'] = check_level_pa(self.level_pa)
            fields['provenance'] = check_provenance(self.provenance,
                                                    len(fields['valid_times']))
        except EnsembleError as exc:
            raise QuantError(str(exc)) from None
        for comp in ('east', 'north'):
            lo, hi = fields[f'{comp}_lo_mps'], fields[f'{comp}_hi_mps']
            mean = fields[f'{comp}_mean_mps']
            if np.any(lo > hi):
                raise QuantError(f'{comp}_lo_mps exceeds {comp}_hi_mps at {(lo > hi).sum()} '
                                 f'nodes, first at {_where(lo > hi, lat, lon)}')
            outside = (mean < lo - MEAN_TOLERANCE_MPS) | (mean > hi + MEAN_TOLERANCE_MPS)
            if outside.any():
                raise QuantError(
                    f'{comp}_mean_mps lies outside [{comp}_lo_mps, {comp}_hi_mps] at '
                    f'{outside.sum()} nodes, first at {_where(outside, lat, lon)}, expected '
                    f'inside (to {MEAN_TOLERANCE_MPS:g} m/s)')
        q = quantifier(self.method)
        c = q.parameter('c')
        if c is None:
            if self.c is not None:
                raise QuantError(f'c={self.c!r} with the {q.name}, expected None')
        elif (problem := c.refused(self.c)) is not None:
            raise QuantError(problem)
        if isinstance(self.n_members, bool) or not isinstance(self.n_members, (int, np.integer)) \
                or self.n_members < 1:
            raise QuantError(f'n_members={self.n_members!r}, expected an integer >= 1')
        if not isinstance(self.forecast_id, str):
            raise QuantError(f'forecast_id={self.forecast_id!r}, expected a str')
        return fields


def _where(mask: np.ndarray, lat_deg: np.ndarray, lon_deg: np.ndarray) -> str:
    step, row, col = np.argwhere(mask)[0]
    return f'step {step}, lat {lat_deg[row]:g}, lon {lon_deg[col]:g}'


def quantify(ensemble: WindEnsemble, method: str = DEFAULT_QUANTIFIER, c: float | None = None,
             **parameters: float | None) -> WindIntervals:
    """Quantify every step, node and both components of ``ensemble`` into a
    :class:`WindIntervals` (each step on its own: the interval at a node and time holds that
    step's members).

    ``c`` (the grey coefficient) and ``parameters`` are the method's parameters (see
    :data:`REGISTRY`; the default where None or not given); those of other methods are
    ignored: the hull has none and its intervals say ``c=None``. The ensemble's temperature,
    where it has one, becomes the members' mean (:attr:`WindIntervals.temperature_k`).
    """
    q = quantifier(method)
    values = parameter_values(method, **({} if c is None else {'c': c}), **parameters)
    (e_lo, e_hi), (n_lo, n_hi) = (q.function(ensemble.east_mps, axis=1, **values),
                                  q.function(ensemble.north_mps, axis=1, **values))
    return WindIntervals(
        ensemble.lat_deg, ensemble.lon_deg, e_lo, e_hi, n_lo, n_hi,
        ensemble.east_mps.mean(axis=1), ensemble.north_mps.mean(axis=1), method,
        values.get('c'), ensemble.n_members, ensemble.valid_times, ensemble.level_pa,
        ensemble.forecast_id, ensemble.provenance,
        None if ensemble.temperature_k is None else ensemble.temperature_k.mean(axis=1))


def quantify_stack(stack: Sequence[WindEnsemble], method: str = DEFAULT_QUANTIFIER,
                   c: float | None = None, **parameters: float | None
                   ) -> tuple[WindIntervals, ...]:
    """The intervals of each level of a stack of pressure levels
    (:func:`wind_ingest.levels.check_stack`), each level quantified on its own as
    :func:`quantify` does, in the stack's order (pressure descending).

    Raises
    ------
    QuantError
        For a stack that is not one forecast (one line naming the level), and what
        :func:`quantify` refuses.
    """
    try:
        levels = check_stack(stack)
    except EnsembleError as exc:
        raise QuantError(str(exc)) from None
    return tuple(quantify(level, method, c, **parameters) for level in levels)
