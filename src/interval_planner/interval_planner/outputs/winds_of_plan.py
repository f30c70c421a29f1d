"""Which winds a plan's paths are re-flown on
(:func:`~interval_planner.outputs.reflight.fly`), and the rule of time they follow:
:func:`plan_winds` reads the plan's settings (time model, departure, valid times,
quantifier) and gives each path (lower, upper, mean, no-wind) its
:class:`~interval_planner.outputs.reflight.WindTimeline` as a :class:`PlanWinds`: an
ensemble quantified as the plan was, the steps the plan flew through, and for a 3-D plan one
per flight level (the forecast's levels interpolated in log-pressure to each level's
pressure, :func:`~interval_planner.level_winds.at_pressure`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np

from grey_quant import DEFAULT_QUANTIFIER, quantify
from interval_planner.outputs.reflight import WindTimeline, timeline_of
from wind_ingest.times import iso_z, parse_time

__all__ = ['PlanWinds', 'plan_winds']


@dataclass(frozen=True, eq=False)
class PlanWinds:
    """What a report re-flies each path of a plan on, and the rule of time it follows."""

    #: The wind of each path (lower, upper, mean, no_wind); None: still air; of a 3-D
    #: plan given its levels a tuple, one per level (:attr:`flight_levels`).
    paths: dict[str, Any]
    #: 'in_time' (4-D, from the departure through the steps) or 'frozen' (one step).
    time_model: str
    #: The plan's departure (None: a frozen plan that records none).
    departure: datetime | None
    #: Valid times of the steps flown through, and their times from the departure [s].
    valid_times: list[datetime | None]
    step_s: np.ndarray
    #: What the winds are, in words, for the report.
    source: str
    #: A 3-D plan's flight levels: each path's wind is then a tuple of WindTimeline (or
    #: None), one per level, in this order (:func:`~interval_planner.outputs.level_profile.
    #: level_profile` indexes them); None: one level (a 2-D plan, or a 3-D one given no
    #: forecast of its levels).
    flight_levels: tuple[int, ...] | None = None

    def describe(self) -> str:
        """One sentence naming the time model, the departure and the steps (built from
        times and numbers only: safe in Markdown as it is)."""
        when = 'none recorded' if self.departure is None else iso_z(self.departure)
        if self.time_model == 'in_time':
            steps = ', '.join(f'{iso_z(t)} ({s:+.0f} s)' for t, s in zip(
                self.valid_times, self.step_s, strict=True))
            return (f'Time model: in time (4-D); departure {when}; {len(self.valid_times)} '
                    f'steps: {steps}; the winds linear in time between steps, the last '
                    'held after it')
        valid = self.valid_times[0] if self.valid_times else None
        return (f"Time model: frozen (one step, valid {iso_z(valid) if valid else 'unknown'})"
                f'; departure {when}')


def _is_3d_doc(doc: dict) -> bool:
    return isinstance(doc.get('lower'), dict) and 'flight_level' in doc['lower']


def _as_stack(forecast: Any) -> tuple | None:
    """A forecast of pressure levels as a tuple (a stack, or one level with its pressure),
    or None (a 2-D wind, still air)."""
    if isinstance(forecast, list | tuple):
        return tuple(forecast)
    if forecast is not None and getattr(forecast, 'level_pa', None) is not None and (
            np.ndim(getattr(forecast, 'east_mps', getattr(forecast, 'east_mean_mps', 0))) > 2):
        return (forecast,)
    return None


def plan_winds(doc: dict, forecast: Any = None) -> PlanWinds:
    """The winds the plan of ``doc`` used, for re-flying its paths.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document (its ``settings``: ``time_model``, ``departure_time``,
        ``valid_times``, ``quantifier``, ``grey_c``; of a 3-D plan ``flight``'s
        ``flight_levels`` and ``level_pressure_hpa``).
    forecast : optional
        A WindEnsemble or WindIntervals (every step the plan used, or one), a 2-D mean
        wind (a MeanWind), or None (still air); for a 3-D plan its forecast's pressure
        levels (a sequence of them, pressure descending). An ensemble is quantified as the
        plan was (its quantifier and grey coefficient): the lower path flies the fast ends,
        the upper the slow ends, the mean path the mean and the no-wind path still air. A
        MeanWind has no intervals: every path but the no-wind one flies on it. Given one
        step of a plan in time, the paths fly frozen on it, as :meth:`PlanWinds.describe`
        then says. A 3-D plan's levels are the forecast's interpolated in log-pressure to
        each flight level's pressure as the planner did (:func:`~interval_planner.
        level_winds.at_pressure`); given no levels (a MeanWind, None), its winds are the
        2-D ones and :attr:`PlanWinds.flight_levels` None.

    Raises
    ------
    ValueError
        A forecast of several steps that lacks one of the plan's valid times; for a 3-D
        plan, a forecast whose levels do not span the plan's.
    """
    stack = _as_stack(forecast) if _is_3d_doc(doc) else None
    if stack is not None:
        return _plan_winds_3d(doc, stack)
    if isinstance(forecast, list | tuple):  # a 2-D plan given levels: the plan's own level
        forecast = _plan_level(doc, forecast)
    return _plan_winds_2d(doc, forecast)


def _plan_level(doc: dict, stack: Sequence[Any]) -> Any:
    """The level of ``stack`` a 2-D plan was made on (its ``forecast.level_pa``; else the
    only one)."""
    level = (doc.get('forecast') or {}).get('level_pa')
    for one in stack:
        if level is not None and one.level_pa is not None and math.isclose(
                one.level_pa, level, rel_tol=1e-6):
            return one
    if len(stack) == 1:
        return stack[0]
    raise ValueError(f'a forecast of {len(stack)} levels for a 2-D plan of level '
                     f'{level!r} Pa, expected that level among them')


def _plan_winds_3d(doc: dict, stack: tuple) -> PlanWinds:
    """:func:`plan_winds` of a 3-D plan: the 2-D rule at each of its flight levels."""
    from interval_planner.errors import PlannerError
    from interval_planner.level_winds import at_pressure

    s = doc.get('settings') or {}
    flight = s.get('flight') or {}
    fls, hpa = flight.get('flight_levels'), flight.get('level_pressure_hpa')
    if not fls or not hpa or len(fls) != len(hpa):
        raise ValueError(f"a 3-D plan with flight_levels={fls!r} and level_pressure_hpa="
                         f"{hpa!r} in settings.flight, expected one pressure per level")
    if any(hasattr(level, 'east_mps') for level in stack):  # members: quantified as planned
        stack = tuple(quantify(level, s.get('quantifier', DEFAULT_QUANTIFIER), s.get('grey_c'))
                      if hasattr(level, 'east_mps') else level for level in stack)
    try:
        levels = [at_pressure(stack, 100.0 * float(p)) for p in hpa]
    except PlannerError as exc:
        have = ', '.join(f'{level.level_pa / 100.0:g}' for level in stack
                         if getattr(level, 'level_pa', None) is not None)
        raise ValueError(f'the plan flew FL{min(fls)}..FL{max(fls)} ({max(hpa):.0f}..'
                         f'{min(hpa):.0f} hPa), the forecast given has levels {have} hPa '
                         f'({exc}): give the forecast the plan was made on') from None
    each = [_plan_winds_2d(doc, level) for level in levels]
    first = each[0]
    paths = {name: tuple(w.paths[name] for w in each) for name in first.paths}
    listed = ', '.join(f'FL{int(f):03d}' for f in fls)
    return PlanWinds(paths, first.time_model, first.departure, first.valid_times,
                     first.step_s, f'{first.source}; each link at its own flight level, '
                     f'{listed}, the forecast\'s levels interpolated in log-pressure to '
                     "the level's pressure as the planner does", tuple(int(f) for f in fls))


def _plan_winds_2d(doc: dict, forecast: Any) -> PlanWinds:
    """:func:`plan_winds` on one level."""
    s = doc.get('settings') or {}
    departure = parse_time(s['departure_time'], 'departure') if s.get(
        'departure_time') else None
    planned = [parse_time(t, 'valid time') if t else None for t in s.get('valid_times', [])]
    planned_s = s.get('steps_s')  # the steps' times from departure the planner used
    in_time = s.get('time_model') == 'in_time' or (
        'time_model' not in s and planned_s is not None and len(planned_s) > 1)
    if forecast is None or hasattr(forecast, 'east_mps') and np.ndim(forecast.east_mps) == 2:
        wind = timeline_of(forecast)
        valid = (doc.get('forecast') or {}).get('valid_time')
        source = ('the mean wind given (one step, no intervals: the lower and upper paths fly '
                  'on it too)' if wind is not None else 'still air (no forecast was given)')
        return PlanWinds({'lower': wind, 'upper': wind, 'mean': wind, 'no_wind': None},
                         'frozen', departure,
                         [parse_time(valid, 'valid time') if valid else None], np.zeros(1),
                         source)
    if hasattr(forecast, 'east_mps'):  # members: quantified as the plan was
        forecast = quantify(forecast, s.get('quantifier', DEFAULT_QUANTIFIER), s.get('grey_c'))
    steps = list(forecast.steps)
    by_time = {iv.valid_time: iv for iv in steps}
    if in_time and len(steps) > 1:
        if planned and all(t is not None for t in planned):
            missing = [t for t in planned if t not in by_time]
            if missing:
                raise ValueError(f'the forecast given has valid times '
                                 f'{[iso_z(t) for t in by_time if t]}, the plan was made on '
                                 f'{[iso_z(t) for t in planned if t]}')
            chosen = [by_time[t] for t in planned]
        elif planned_s is not None and len(planned_s) == len(steps):
            chosen = steps  # a plan without valid times: its steps in order
        else:
            raise ValueError(f'the forecast given has {len(steps)} steps, the plan was made '
                             f'on {len(planned_s or planned)}')
        if planned_s is not None:
            step_s = np.asarray(planned_s, dtype=float)
        else:
            assert departure is not None  # a plan in time has one
            step_s = np.array([(t - departure).total_seconds() for t in planned
                               if t is not None])
        model, note = 'in_time', 'the winds its plan used'
    else:
        first = planned[0] if planned else None
        chosen = [by_time.get(first, steps[0])]
        step_s = np.zeros(1)
        model = 'frozen'
        note = ('the winds its plan used' if not in_time else
                'ONE step only (the report was given one step of a plan made in time): '
                'the paths fly frozen on it')
    valid_times = [iv.valid_time for iv in chosen]
    paths = {'lower': WindTimeline.of_intervals(chosen, step_s, True),
             'upper': WindTimeline.of_intervals(chosen, step_s, False),
             'mean': WindTimeline.of_intervals(chosen, step_s, None), 'no_wind': None}
    return PlanWinds(paths, model, departure, valid_times, step_s,
                     f'{note}: the lower path on the fast interval ends, the upper on the '
                     'slow ends, the mean path on the mean, the no-wind path in still air')
