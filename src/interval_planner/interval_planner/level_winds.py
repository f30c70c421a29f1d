"""Winds and temperature at flight levels, interpolated in log-pressure from a forecast's
pressure levels (issue #23, item 1, the planner's side).

A flight level is a pressure altitude: FL x 100 ft in the ICAO standard atmosphere
(:mod:`interval_planner.outputs.isa`), so its pressure is the ISA pressure at that altitude,
whatever the day's temperature. A forecast gives the winds on pressure levels; a flight level
between two of them gets each field linearly in ``ln p``:

    v(p) = (1 - w) v(p_a) + w v(p_b),   w = ln(p_a / p) / ln(p_a / p_b),   p_b < p < p_a

Linear in ``ln p`` is linear in height where the layer is isothermal (the hypsometric
equation: z = R T / g ln(p_a / p)), so it is the natural coordinate for a field that varies
smoothly with height. Interval ends are interpolated with the same positive weights, so the
interpolated interval [(1-w) lo_a + w lo_b, (1-w) hi_a + w hi_b] holds every member
interpolated the same way: the bracket of the planner holds on the interpolated winds. The
error of the interpolation itself (against the forecast's own level left out and rebuilt from
its neighbours, on the real GFS file) is measured in docs/method.md.

A level without temperature between levels with it (a file with ``t`` at some levels only)
counts at its ISA temperature.

The same rule serves :class:`~grey_quant.WindIntervals` (the interval ends, the mean and the
temperature) and :class:`~wind_ingest.WindEnsemble` (each member's wind and temperature, for
the members' own 3-D plans): any object with the fields listed in :data:`FIELDS` it has.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from grey_quant import QuantError
from interval_planner.errors import ParameterError
from interval_planner.levels import _levels, flight_level_altitude_m
from interval_planner.outputs.isa import (
    flight_level,
    pressure_altitude_m,
    pressure_at_altitude_pa,
    temperature_at_altitude_k,
)
from wind_ingest import EnsembleError
from wind_ingest.levels import check_stack

__all__ = ['FIELDS', 'LEVEL_MATCH_RTOL', 'at_flight_levels', 'at_pressure',
           'flight_level_pressure_pa', 'flight_level_span', 'forecast_flight_levels',
           'level_pressures_pa', 'log_pressure_weights']

#: The array fields interpolated, where the object has them (and they are not None).
FIELDS = ('east_lo_mps', 'east_hi_mps', 'north_lo_mps', 'north_hi_mps', 'east_mean_mps',
          'north_mean_mps', 'east_mps', 'north_mps', 'temperature_k')
#: A flight level whose ISA pressure is within this fraction of a forecast level's pressure
#: is that level (no interpolation): 250 hPa is 33 999 ft, FL340 is 249.99 hPa.
LEVEL_MATCH_RTOL = 1e-3


def flight_level_pressure_pa(flight_level: float) -> float:
    """The ISA pressure [Pa] of a flight level (hundreds of feet of pressure altitude)."""
    return pressure_at_altitude_pa(flight_level_altitude_m(flight_level))


def level_pressures_pa(stack: Sequence[Any]) -> np.ndarray:
    """Each level's ``level_pa`` [Pa] of a stack that ``wind_ingest.levels.check_stack``
    accepts (one kind of model, pressure descending, one grid, the same valid times and
    members: its one-line message), with the planner's own need on top: every level's
    pressure known, finite and > 0 (a one-level stack included, which check_stack lets go
    without)."""
    if isinstance(stack, str | bytes) or not isinstance(stack, Sequence) or not stack:
        raise ParameterError(f'a forecast of {type(stack).__name__}, expected a sequence of '
                             'one wind field per pressure level')
    out = []
    for i, level in enumerate(stack):
        p = getattr(level, 'level_pa', None)
        if isinstance(p, bool) or not isinstance(p, int | float) or not math.isfinite(p) \
                or p <= 0:
            raise ParameterError(f'level {i} of the forecast has level_pa={p!r}, expected its '
                                 'pressure in Pa (> 0)')
        out.append(float(p))
    try:
        check_stack(stack)
    except (EnsembleError, QuantError) as exc:
        raise ParameterError(str(exc)) from None
    return np.array(out)


def forecast_flight_levels(stack: Sequence[Any]) -> tuple[int, ...]:
    """The flight level of each of the forecast's own levels, by the 2-D plans' rule
    (:func:`interval_planner.outputs.isa.flight_level`): its pressure altitude in hundreds
    of feet, rounded to the nearest 10 (300 hPa = 30 065 ft: FL300, 250 hPa: FL340,
    200 hPa = 38 661 ft: FL390). A label: the level's winds, altitude and TAS stay those of
    its own pressure."""
    out = []
    for p in level_pressures_pa(stack):
        try:
            out.append(flight_level(float(p)))
        except ValueError as exc:
            raise ParameterError(f'forecast level {p / 100.0:g} hPa: {exc}') from None
    return tuple(out)


def flight_level_span(levels_pa: np.ndarray) -> tuple[int, int]:
    """The lowest and highest whole flight levels whose ISA pressure lies within the
    levels' span (within :data:`LEVEL_MATCH_RTOL` of the end levels): those
    :func:`at_flight_levels` interpolates (300..250 hPa: FL301..FL340)."""
    p = np.asarray(levels_pa, dtype=np.float64)
    ft100 = flight_level_altitude_m(1)
    try:
        low = pressure_altitude_m(float(p[0]) / (1.0 - LEVEL_MATCH_RTOL))
        high = pressure_altitude_m(float(p[-1]) / (1.0 + LEVEL_MATCH_RTOL))
    except ValueError as exc:
        raise ParameterError(f'forecast levels {p[0] / 100.0:g}..{p[-1] / 100.0:g} hPa: '
                             f'{exc}') from None
    return int(math.ceil(low / ft100 - 1e-9)), int(math.floor(high / ft100 + 1e-9))


def log_pressure_weights(levels_pa: np.ndarray, target_pa: float) -> tuple[int, int, float]:
    """``(a, b, w)``: the target is ``(1 - w)`` level a plus ``w`` level b, linear in ln p
    (``a == b`` and ``w == 0`` at a level's own pressure, within :data:`LEVEL_MATCH_RTOL`).

    Raises
    ------
    ParameterError
        A target outside the levels' span (no extrapolation).
    """
    p = np.asarray(levels_pa, dtype=np.float64)
    near = np.flatnonzero(np.abs(p / target_pa - 1.0) <= LEVEL_MATCH_RTOL)
    if near.size:
        a = int(near[np.argmin(np.abs(p[near] - target_pa))])
        return a, a, 0.0
    if not p[-1] < target_pa < p[0]:
        raise ParameterError(f'pressure {target_pa / 100.0:.2f} hPa outside the forecast\'s '
                             f'levels {p[0] / 100.0:g}..{p[-1] / 100.0:g} hPa')
    b = int(np.searchsorted(-p, -target_pa))  # first level above the target (p < target)
    a = b - 1
    w = math.log(p[a] / target_pa) / math.log(p[a] / p[b])
    return a, b, w


def at_flight_levels(stack: Sequence[Any], flight_levels: Sequence[int]) -> list[Any]:
    """The forecast at each flight level: every field of :data:`FIELDS` the levels have,
    linear in ln p between the two forecast levels around the flight level's ISA pressure
    (the level itself where one matches, :data:`LEVEL_MATCH_RTOL`), with ``level_pa`` the
    flight level's ISA pressure; a flight level outside the span that is an end level's
    label (:func:`forecast_flight_levels`: 200 hPa is FL390, whose ISA pressure is 196.8 hPa)
    is that level, at its own pressure.

    Parameters
    ----------
    stack : sequence of WindIntervals or WindEnsemble
        One per pressure level, pressure descending, on one grid with the same valid
        times (and members).
    flight_levels : sequence of int
        Increasing flight levels (hundreds of feet).

    Raises
    ------
    ParameterError
        A level without its pressure, levels out of order, a flight level outside the
        forecast's span, or a one-level forecast asked for a flight level other than its own.
    """
    p_levels = level_pressures_pa(stack)
    fls = _levels(flight_levels)
    own = forecast_flight_levels(stack)
    span = flight_level_span(p_levels)
    if len(stack) == 1:
        p = flight_level_pressure_pa(fls[0])
        if len(fls) > 1 or (abs(p / p_levels[0] - 1.0) > LEVEL_MATCH_RTOL
                            and fls[0] != own[0]):
            raise ParameterError(
                f'flight levels {list(fls)} from a one-level forecast ({p_levels[0] / 100.0:g} '
                f'hPa, FL{own[0]}), expected a forecast of at least two pressure levels to '
                'interpolate between (or its own level)')
    out = []
    for fl in fls:
        p = flight_level_pressure_pa(fl)
        try:
            log_pressure_weights(p_levels, p)
        except ParameterError:
            if fl in own:  # an end level's own label (FL390 of 200 hPa is at 196.8 hPa)
                out.append(_at_pressure(stack, p_levels, float(p_levels[own.index(fl)])))
                continue
            raise ParameterError(
                f'FL{fl} (ISA {p / 100.0:.1f} hPa) outside the forecast\'s levels '
                f'{p_levels[0] / 100.0:g}..{p_levels[-1] / 100.0:g} hPa, expected flight '
                f'levels between FL{span[0]} and FL{span[1]} or the forecast\'s own '
                f'({", ".join(f"FL{f}" for f in own)})') from None
        out.append(_at_pressure(stack, p_levels, p))
    return out


def at_pressure(stack: Sequence[Any], pressure_pa: float) -> Any:
    """The forecast at one pressure [Pa], linear in ln p between its two levels around it
    (as :func:`at_flight_levels`, which calls it at each flight level's ISA pressure)."""
    p_levels = level_pressures_pa(stack)
    p = float(pressure_pa)
    if not (math.isfinite(p) and p > 0):
        raise ParameterError(f'pressure_pa={pressure_pa!r}, expected a finite pressure > 0 Pa')
    return _at_pressure(stack, p_levels, p)


def _at_pressure(stack: Sequence[Any], p_levels: np.ndarray, p: float) -> Any:
    a, b, w = log_pressure_weights(p_levels, p)
    changes: dict[str, Any] = {'level_pa': p}
    for name in FIELDS:
        va, vb = getattr(stack[a], name, None), getattr(stack[b], name, None)
        if name == 'temperature_k' and (va is None) != (vb is None):
            # A file with t at some levels only: the others at their ISA temperature.
            shape = np.shape(np.asarray(vb if va is None else va))
            va, vb = (np.full(shape, _isa_k(p_levels[k])) if v is None else v
                      for k, v in ((a, va), (b, vb)))
        if va is None:
            continue
        if vb is None:
            raise ParameterError(f'forecast level {b} has no {name} where level {a} has it, '
                                 'expected the field at every level or none')
        changes[name] = va if a == b else (1.0 - w) * np.asarray(va) + w * np.asarray(vb)
    _order_ends(changes)
    return stack[a].replace(**changes)


def _isa_k(pressure_pa: float) -> float:
    """The ISA temperature [K] at a pressure."""
    return temperature_at_altitude_k(pressure_altitude_m(pressure_pa))


def _order_ends(changes: dict[str, Any]) -> None:
    """Positive weights keep ``lo <= mean <= hi``; rounding may not by an ulp: clip the mean."""
    for comp in ('east', 'north'):
        lo, hi, mean = (changes.get(f'{comp}_{x}_mps') for x in ('lo', 'hi', 'mean'))
        if lo is not None and hi is not None and mean is not None:
            changes[f'{comp}_mean_mps'] = np.clip(mean, lo, hi)
