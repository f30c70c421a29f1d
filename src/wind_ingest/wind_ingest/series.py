"""A forecast in time: the ensemble at each of several valid times (members x times x lat x
lon), the input of 4-D planning."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Protocol

import numpy as np

from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError

__all__ = ['ForecastSeries', 'departure_outside', 'iso_z', 'off_grid_step', 'parse_valid_time',
           'times_listing']


class _Gridded(Protocol):
    @property
    def lat_deg(self) -> np.ndarray: ...

    @property
    def lon_deg(self) -> np.ndarray: ...


def off_grid_step(steps: Sequence[_Gridded]) -> int | None:
    """The first step whose axes differ from step 0's, or None when they all share them."""
    first = steps[0]
    for k, step in enumerate(steps[1:], start=1):
        if not (np.array_equal(step.lat_deg, first.lat_deg)
                and np.array_equal(step.lon_deg, first.lon_deg)):
            return k
    return None


@dataclass(frozen=True, eq=False)
class ForecastSeries:
    """The steps of one forecast: a :class:`WindEnsemble` per valid time, on one grid, with
    the same members and level, valid times strictly increasing (timezone-aware)."""

    steps: tuple[WindEnsemble, ...]

    def __post_init__(self):
        steps = tuple(self.steps)
        if not steps:
            raise EnsembleError('a forecast series needs at least one step')
        first = steps[0]
        off = off_grid_step(steps)
        if off is not None:
            raise EnsembleError(f'step {off} ({steps[off].valid_time}) is on another grid than '
                                f'step 0 ({first.valid_time}): steps must share a grid')
        for k, step in enumerate(steps[1:], start=1):
            if step.n_members != first.n_members:
                raise EnsembleError(f'step {k} has {step.n_members} members, step 0 has '
                                    f'{first.n_members}')
            if step.level_pa != first.level_pa:
                raise EnsembleError(f'step {k} is at {step.level_pa} Pa, step 0 at '
                                    f'{first.level_pa} Pa')
        if len(steps) > 1:
            if any(s.valid_time is None for s in steps):
                raise EnsembleError('steps of a series need their valid times')
            times = [s.valid_time for s in steps if s.valid_time is not None]
            for k in range(1, len(times)):
                if times[k] == times[k - 1]:
                    raise EnsembleError(f'valid time {times[k].isoformat()} appears twice')
                if times[k] < times[k - 1]:
                    raise EnsembleError(f'valid times unsorted: {times[k - 1].isoformat()} '
                                        f'before {times[k].isoformat()}')
        object.__setattr__(self, 'steps', steps)

    @property
    def valid_times(self) -> list[datetime | None]:
        return [s.valid_time for s in self.steps]

    @property
    def first(self) -> WindEnsemble:
        return self.steps[0]

    @property
    def forecast_id(self) -> str:
        return self.first.forecast_id

    @property
    def n_members(self) -> int:
        return self.first.n_members

    @property
    def lat_deg(self) -> np.ndarray:
        return self.first.lat_deg

    @property
    def lon_deg(self) -> np.ndarray:
        return self.first.lon_deg

    def step_seconds(self, departure: datetime) -> np.ndarray:
        """The steps' valid times relative to ``departure`` [s]."""
        times = [t for t in self.valid_times if t is not None]
        if len(times) != len(self.steps):
            raise EnsembleError('the forecast has no valid time to measure a departure from')
        return np.array([(t - departure).total_seconds() for t in times])

    def check_departure(self, departure: datetime) -> None:
        """Refuse a departure outside the forecast, naming the covered range."""
        problem = departure_outside(self.valid_times, departure)
        if problem is not None:
            raise EnsembleError(problem)

    def at(self, valid_time: datetime) -> WindEnsemble:
        """The step valid at ``valid_time`` (exactly), or an error listing the times."""
        for step in self.steps:
            if step.valid_time == valid_time:
                return step
        listed = ', '.join(t.isoformat() if t else 'none' for t in self.valid_times)
        raise EnsembleError(f'no step valid at {valid_time.isoformat()}; the forecast has '
                            f'{listed}')

    @classmethod
    def of(cls, steps: Sequence[WindEnsemble]) -> ForecastSeries:
        return cls(tuple(steps))


def departure_outside(valid_times: Sequence[datetime | None], departure: datetime,
                      forecast_id: str | None = None) -> str | None:
    """Why ``departure`` lies outside a forecast of these valid times, naming the range it
    covers (None: inside, first and last valid time included)."""
    first, last = valid_times[0], valid_times[-1]
    if first is not None and last is not None and first <= departure <= last:
        return None
    name = f' {forecast_id}' if forecast_id else ''
    span = (f'which covers {iso_z(first)} .. {iso_z(last)}' if first and last
            else 'which has no valid time')
    return f'departure {iso_z(departure)} outside the forecast{name}, {span}'


def iso_z(when: datetime | None) -> str:
    """A valid time as ``2016-01-09T00:00Z`` (UTC, minutes; seconds where there are any)."""
    if when is None:
        return 'none'
    utc = when.astimezone(UTC) if when.tzinfo else when
    return utc.strftime('%Y-%m-%dT%H:%M:%SZ' if utc.second else '%Y-%m-%dT%H:%MZ')


def times_listing(times: Sequence[datetime | None], most: int = 6) -> str:
    """``t0, t1, ...`` of valid times (:func:`iso_z`); the first and last few of long lists."""
    shown = [iso_z(t) for t in times]
    if len(shown) > most:
        shown = [*shown[:most - 2], '...', *shown[-2:]]
    return ', '.join(shown)


def parse_valid_time(value: datetime | str) -> datetime:
    """A valid time from a datetime or ISO 8601 text (``2016-01-09T06:00Z``); without a zone
    it is taken as UTC. Raises EnsembleError for text that is not a time."""
    if isinstance(value, str):
        try:
            value = datetime.fromisoformat(value.strip())
        except ValueError:
            raise EnsembleError(f'valid time {value!r}, expected ISO 8601 such as '
                                '2016-01-09T06:00Z') from None
    if not isinstance(value, datetime):
        raise EnsembleError(f'valid time {value!r}, expected a datetime or ISO 8601 text')
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value
