"""A forecast in time: the ensemble at each of several valid times (members x times x lat x
lon), the input of 4-D planning."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import ClassVar, Generic, Protocol, TypeVar

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError
from wind_ingest.times import departure_outside, iso_z, parse_time, times_listing

__all__ = ['ForecastSeries', 'StepSeries', 'departure_outside', 'iso_z', 'off_grid_step',
           'parse_valid_time', 'times_listing']


class _Gridded(Protocol):
    @property
    def lat_deg(self) -> np.ndarray: ...

    @property
    def lon_deg(self) -> np.ndarray: ...


class _Step(_Gridded, Protocol):
    @property
    def forecast_id(self) -> str: ...

    @property
    def valid_time(self) -> datetime | None: ...


S = TypeVar('S', bound=_Step)


class StepSeries(Generic[S]):
    """What every forecast with a time axis has, once for the ensemble's and the intervals'
    (:class:`ForecastSeries`, ``grey_quant.IntervalSeries``): its steps on one grid, one per
    valid time (a frozen forecast is one step), and the time axis.

    A subclass is a frozen dataclass with a ``steps`` field and says which error it raises.
    """

    steps: tuple[S, ...]
    #: The error a subclass raises (its package's).
    error: ClassVar[type[Exception]] = EnsembleError

    @property
    def first(self) -> S:
        return self.steps[0]

    @property
    def n_steps(self) -> int:
        return len(self.steps)

    @property
    def forecast_id(self) -> str:
        return self.first.forecast_id

    @property
    def lat_deg(self) -> np.ndarray:
        return self.first.lat_deg

    @property
    def lon_deg(self) -> np.ndarray:
        return self.first.lon_deg

    @property
    def valid_times(self) -> list[datetime | None]:
        return [s.valid_time for s in self.steps]

    def step_seconds(self, departure: datetime) -> np.ndarray:
        """The steps' valid times relative to ``departure`` [s]."""
        times = [t for t in self.valid_times if t is not None]
        if len(times) != len(self.steps):
            raise self.error('the forecast has no valid time to measure a departure from')
        return np.array([(t - departure).total_seconds() for t in times])

    def _check_steps(self, noun: str) -> tuple[S, ...]:
        """The checks every series makes of its steps (stored as a tuple, returned): at
        least one, on one grid, each with a valid time and in increasing order when there are
        several. ``noun`` names the series in the message."""
        steps = tuple(self.steps)
        if not steps:
            raise self.error(f'{noun} needs at least one step')
        first = steps[0]
        off = off_grid_step(steps)
        if off is not None:
            raise self.error(f'step {off} ({steps[off].valid_time}) is on another grid than '
                             f'step 0 ({first.valid_time}): steps must share a grid')
        if len(steps) > 1:
            times = [s.valid_time for s in steps]
            if any(t is None for t in times):
                raise self.error('steps of a series need their valid times')
            for k in range(1, len(times)):
                now, before = times[k], times[k - 1]
                assert now is not None and before is not None
                if now == before:
                    raise self.error(f'valid time {now.isoformat()} appears twice (step {k}, '
                                     f'expected after step {k - 1})')
                if now < before:
                    raise self.error(f'valid times unsorted: {before.isoformat()} before '
                                     f'{now.isoformat()} (step {k} expected after step '
                                     f'{k - 1})')
        object.__setattr__(self, 'steps', steps)
        return steps

    def at(self, valid_time: datetime) -> S:
        """The step valid at ``valid_time`` (exactly), or an error listing the times."""
        for step in self.steps:
            if step.valid_time == valid_time:
                return step
        listed = ', '.join(t.isoformat() if t else 'none' for t in self.valid_times)
        raise self.error(f'no step valid at {valid_time.isoformat()}; the forecast has '
                         f'{listed}')


def off_grid_step(steps: Sequence[_Gridded]) -> int | None:
    """The first step whose axes differ from step 0's, or None when they all share them."""
    first = steps[0]
    for k, step in enumerate(steps[1:], start=1):
        if not (np.array_equal(step.lat_deg, first.lat_deg)
                and np.array_equal(step.lon_deg, first.lon_deg)):
            return k
    return None


@dataclass(frozen=True, eq=False)
class ForecastSeries(StepSeries[WindEnsemble]):
    """The steps of one forecast: a :class:`WindEnsemble` per valid time, on one grid, with
    the same members and level, valid times strictly increasing (timezone-aware)."""

    steps: tuple[WindEnsemble, ...]

    def __post_init__(self):
        steps = self._check_steps('a forecast series')
        first = steps[0]
        for k, step in enumerate(steps[1:], start=1):
            if step.n_members != first.n_members:
                raise EnsembleError(f'step {k} has {step.n_members} members, step 0 has '
                                    f'{first.n_members}')
            if step.level_pa != first.level_pa:
                raise EnsembleError(f'step {k} is at {step.level_pa} Pa, step 0 at '
                                    f'{first.level_pa} Pa')

    @property
    def n_members(self) -> int:
        return self.first.n_members

    @classmethod
    def of(cls, steps: Sequence[WindEnsemble] | WindEnsemble) -> ForecastSeries:
        """A series of these steps (one WindEnsemble: a one-step series)."""
        return cls((steps,) if isinstance(steps, WindEnsemble) else tuple(steps))


def parse_valid_time(value: datetime | str) -> datetime:
    """A valid time from a datetime or ISO 8601 text (:func:`wind_ingest.times.parse_time`:
    without a zone it is UTC). Raises EnsembleError for text that is not a time."""
    return parse_time(value, 'valid time')
