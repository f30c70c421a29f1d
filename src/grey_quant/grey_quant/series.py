"""Intervals in time: the :class:`WindIntervals` of each step of a forecast series."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

from grey_quant.quantify import DEFAULT_QUANTIFIER, QuantError, WindIntervals, quantify
from wind_ingest import EnsembleError, ForecastSeries
from wind_ingest.series import StepSeries

__all__ = ['IntervalSeries', 'quantify_series']


@dataclass(frozen=True, eq=False)
class IntervalSeries(StepSeries[WindIntervals]):
    """The intervals of one forecast at each valid time: one :class:`WindIntervals` per step,
    on one grid, of one forecast, method and level, valid times strictly increasing.

    A one-step series is what the paper plans on (one frozen wind); with several steps the
    planner plans in time (:mod:`interval_planner.timed`).
    """

    steps: tuple[WindIntervals, ...]
    error: ClassVar[type[Exception]] = QuantError

    def __post_init__(self):
        steps = self._check_steps('an interval series')
        first = steps[0]
        for k, step in enumerate(steps[1:], start=1):
            for name in ('forecast_id', 'method', 'c', 'n_members', 'level_pa'):
                if getattr(step, name) != getattr(first, name):
                    raise QuantError(f'step {k} has {name} {getattr(step, name)!r}, step 0 '
                                     f'has {getattr(first, name)!r}')

    @classmethod
    def of(cls, steps: Sequence[WindIntervals] | WindIntervals) -> IntervalSeries:
        """A series of these steps (one WindIntervals: a one-step series)."""
        return cls((steps,) if isinstance(steps, WindIntervals) else tuple(steps))


def quantify_series(series: ForecastSeries, method: str = DEFAULT_QUANTIFIER,
                    c: float | None = None, **parameters: float | None) -> IntervalSeries:
    """Quantify each step of ``series`` on its own (:func:`quantify`, with the same method
    and parameters): the interval at a node and time holds that step's members."""
    try:
        return IntervalSeries(tuple(quantify(step, method, c, **parameters)
                                    for step in series.steps))
    except EnsembleError as exc:
        raise QuantError(str(exc)) from None
