"""The time axis every wind model has: its valid times, one per step (a frozen forecast is
one step), and what is done along it, once for the ensemble and for its intervals
(:class:`wind_ingest.WindEnsemble`, ``grey_quant.WindIntervals``).

A model with a time axis is a frozen dataclass with a ``valid_times`` field and arrays whose
first axis is the step; it names those arrays in ``TIMED`` (one that is optional, such as a
forecast's temperature, is None where the model has none, and then so at every step), the
fields that steps joined by :meth:`TimeAxis.concat` must share in ``SHARED``, and the error
it raises.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from typing import ClassVar, Self

import numpy as np

from wind_ingest.errors import EnsembleError
from wind_ingest.times import times_listing

__all__ = ['PROVENANCE_KEYS', 'TimeAxis', 'check_provenance', 'check_valid_time',
           'check_valid_times']

#: What a step's provenance says: the run of its forecast (ISO 8601, its reference time) and
#: its step in that run (hours, as GRIB's ``stepRange``); a series of analyses has a run per
#: step, each at step ``'0'``.
PROVENANCE_KEYS = ('run', 'step')


def check_valid_time(valid_time: object) -> datetime | None:
    """Return ``valid_time`` if it is a datetime or None; one without a zone is UTC (the
    project's one rule, :mod:`wind_ingest.times`), so every valid time compares with every
    departure.

    Raises
    ------
    EnsembleError
        For anything else (a string is parsed at the edge, ``msgs_json.time_from_json``).
    """
    if valid_time is not None and not isinstance(valid_time, datetime):
        raise EnsembleError(f'valid_time={valid_time!r}, expected a datetime or None')
    if valid_time is not None and valid_time.tzinfo is None:
        return valid_time.replace(tzinfo=UTC)
    return valid_time


def check_valid_times(valid_times: object, n_steps: int) -> tuple[datetime | None, ...]:
    """Return ``valid_times`` as a tuple of ``n_steps`` valid times (:func:`check_valid_time`):
    one per step; with several steps each known and strictly increasing.

    Raises
    ------
    EnsembleError
        Naming the count or the step that is wrong and what is expected.
    """
    if isinstance(valid_times, (str, bytes, datetime)) or not isinstance(valid_times, Sequence):
        raise EnsembleError(f'valid_times={valid_times!r}, expected a sequence of datetimes, '
                            'one per step')
    times = tuple(check_valid_time(t) for t in valid_times)
    if len(times) != n_steps:
        raise EnsembleError(f'{len(times)} valid times for {n_steps} steps, expected one per '
                            'step')
    if n_steps > 1:
        if any(t is None for t in times):
            raise EnsembleError('steps of a forecast in time need their valid times, got '
                                f'{times_listing(times)}')
        for k in range(1, n_steps):
            now, before = times[k], times[k - 1]
            assert now is not None and before is not None
            if now == before:
                raise EnsembleError(f'valid time {now.isoformat()} appears twice (step {k}, '
                                    f'expected after step {k - 1})')
            if now < before:
                raise EnsembleError(f'valid times unsorted: {before.isoformat()} before '
                                    f'{now.isoformat()} (step {k} expected after step '
                                    f'{k - 1})')
    return times


def check_provenance(provenance: object, n_steps: int) -> tuple[dict, ...]:
    """Return ``provenance`` as a tuple: empty (unknown), or one dict per step whose keys are
    of :data:`PROVENANCE_KEYS` with str values.

    Raises
    ------
    EnsembleError
        Naming the count or the item that is wrong and what is expected.
    """
    if isinstance(provenance, (str, bytes, dict)) or not isinstance(provenance, Sequence):
        raise EnsembleError(f'provenance={provenance!r}, expected a sequence of dicts, one '
                            'per step')
    items = tuple(provenance)
    if items and len(items) != n_steps:
        raise EnsembleError(f'provenance holds {len(items)} items, expected none or one per '
                            f'step ({n_steps})')
    for k, item in enumerate(items):
        if not isinstance(item, dict) or not set(item) <= set(PROVENANCE_KEYS) \
                or not all(isinstance(v, str) for v in item.values()):
            raise EnsembleError(f'provenance of step {k} is {item!r}, expected a dict of '
                                f'{"/".join(PROVENANCE_KEYS)} strings')
    return items


class TimeAxis:
    """What a wind model with a time axis can do along it (a mixin of frozen dataclasses)."""

    valid_times: tuple[datetime | None, ...]
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    #: The array fields whose first axis is the step (an optional one may be None).
    TIMED: ClassVar[tuple[str, ...]] = ()
    #: The fields that steps joined by :meth:`concat` must share (besides the grid).
    SHARED: ClassVar[tuple[str, ...]] = ()
    #: The error the model raises (its package's).
    error: ClassVar[type[Exception]] = EnsembleError
    #: The tuple fields of one item per step, or empty (unknown): :meth:`step` takes the
    #: step's, :meth:`concat` joins them.
    PER_STEP: ClassVar[tuple[str, ...]] = ()

    @property
    def n_steps(self) -> int:
        return len(self.valid_times)

    @property
    def provenance(self) -> tuple[dict, ...]:
        """Each step's run and step (:data:`PROVENANCE_KEYS`, those known), one dict per
        step; empty where none is known."""
        return ()

    @property
    def in_time(self) -> bool:
        """Whether the winds change in time (several steps), or are frozen (one)."""
        return self.n_steps > 1

    @property
    def valid_time(self) -> datetime | None:
        """The first step's valid time (a frozen forecast's one)."""
        return self.valid_times[0]

    def step_seconds(self, departure: datetime) -> np.ndarray:
        """The steps' valid times relative to ``departure`` [s]."""
        if any(t is None for t in self.valid_times):
            raise self.error('the forecast has no valid time to measure a departure from')
        return np.array([(t - departure).total_seconds()  # type: ignore[operator]
                         for t in self.valid_times])

    def index(self, valid_time: datetime) -> int:
        """The step valid at ``valid_time`` (exactly), or an error listing the times."""
        for k, when in enumerate(self.valid_times):
            if when == valid_time:
                return k
        raise self.error(f'no step valid at {valid_time.isoformat()}; the forecast has '
                         f'{times_listing(self.valid_times)}')

    def step_field(self, name: str, k: int) -> np.ndarray:
        """Array field ``name`` (one of ``TIMED``) at step ``k``: one view per field and step,
        the same object at every call, so that caches keyed by an array's identity (the
        planner's fine-grid winds) interpolate it once."""
        views = self.__dict__.setdefault('_step_views', {})
        view = views.get((name, k))
        if view is None:
            values = getattr(self, name)
            if values is None:
                raise self.error(f'{name} is absent from this forecast, expected it present '
                                 'to take its step')
            view = views.setdefault((name, k), values[k])
        return view

    def timed(self) -> dict[str, np.ndarray]:
        """The arrays of ``TIMED`` this model holds, by name (an optional one that is None
        left out)."""
        return {name: values for name in self.TIMED
                if (values := getattr(self, name)) is not None}

    def on_grid(self, lat_deg: np.ndarray, lon_deg: np.ndarray,
                regrid: Callable[[np.ndarray], np.ndarray], **changes: object) -> Self:
        """This model on another grid (a crop, a resampling): ``regrid`` maps each array of
        ``TIMED`` it holds, of shape ``(..., n_lat, n_lon)``, to ``lat_deg`` x ``lon_deg``;
        ``changes`` are other fields to change. One place that knows every gridded field, so
        that an optional one (temperature) is never left on the old grid."""
        return self.replace(lat_deg=lat_deg, lon_deg=lon_deg, **changes,
                            **{name: regrid(values) for name, values in self.timed().items()})

    def step(self, k: int) -> Self:
        """Step ``k`` as a frozen (one-step) model of its own; its arrays are views."""
        if not -self.n_steps <= k < self.n_steps:
            raise self.error(f'step {k}, expected 0..{self.n_steps - 1}')
        k %= self.n_steps
        return self.replace(valid_times=(self.valid_times[k],), **self._of_step(k),
                            **{name: values[k:k + 1] for name, values in self.timed().items()},
                            **{name: getattr(self, name)[k:k + 1] for name in self.PER_STEP})

    def _of_step(self, k: int) -> dict:
        """The other fields of step ``k`` alone (a model's per-step fields)."""
        return {}

    def at(self, valid_time: datetime) -> Self:
        """The step valid at ``valid_time`` (exactly) as a frozen model."""
        return self.step(self.index(valid_time))

    @property
    def steps(self) -> tuple[Self, ...]:
        """Every step as a frozen model, in time order."""
        return tuple(self.step(k) for k in range(self.n_steps))

    def replace(self, **changes: object) -> Self:
        """This model with ``changes`` (checked again, as every model is when built)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    @classmethod
    def concat(cls, parts: Sequence[Self], release: bool = False) -> Self:
        """The steps of ``parts`` joined along the time axis: on one grid, sharing ``SHARED``,
        their valid times strictly increasing. Raises the model's error naming the part
        that differs.

        ``release``: ``parts`` is a list the caller gives up; each item is dropped from it
        once copied, so that a large forecast is joined at its own size plus one part
        rather than twice its size (np.concatenate holds every part and the result)."""
        parts = parts if release and isinstance(parts, list) else list(parts)
        if not parts:
            raise cls.error('no steps to join, expected at least one')
        if len(parts) == 1:
            return parts[0]
        first = parts[0]
        for k, part in enumerate(parts[1:], start=1):
            if not (np.array_equal(part.lat_deg, first.lat_deg)
                    and np.array_equal(part.lon_deg, first.lon_deg)):
                raise cls.error(f'step {k} ({times_listing(part.valid_times)}) is on another '
                                f'grid than step 0 ({times_listing(first.valid_times)}): '
                                'steps must share a grid')
            for name in cls.SHARED:
                if getattr(part, name) != getattr(first, name):
                    raise cls.error(f'step {k} has {name} {getattr(part, name)!r}, step 0 '
                                    f'has {getattr(first, name)!r}')
            for name in cls.TIMED:
                if (getattr(part, name) is None) != (getattr(first, name) is None):
                    has, lacks = (k, 0) if getattr(first, name) is None else (0, k)
                    raise cls.error(f'step {has} has {name}, step {lacks} has none: steps '
                                    f'must all have it or none')
                if getattr(part, name) is None:
                    continue
                if getattr(part, name).shape[1:] != getattr(first, name).shape[1:]:
                    raise cls.error(f'step {k} has {name} of shape '
                                    f'{getattr(part, name).shape[1:]} per step, step 0 '
                                    f'{getattr(first, name).shape[1:]}')
        per_step = {}
        for name in cls.PER_STEP:
            joined: list[dict] = []
            for p in parts:
                joined.extend(getattr(p, name) or ({},) * p.n_steps)
            per_step[name] = tuple(joined) if any(joined) else ()
        valid_times = tuple(t for p in parts for t in p.valid_times)
        arrays = {name: np.empty((len(valid_times), *getattr(first, name).shape[1:]),
                                 np.result_type(*(getattr(p, name) for p in parts)))
                  if (whole := _tiled([getattr(p, name) for p in parts])) is None else whole
                  for name in first.timed()}
        at = 0
        for k, part in enumerate(parts):
            for name in arrays:
                if arrays[name].flags.writeable:  # (not the parts' own array: nothing to copy)
                    arrays[name][at:at + part.n_steps] = getattr(part, name)
            at += part.n_steps
            if release and k:
                parts[k] = None  # type: ignore[call-overload]
        del part
        return first.replace(valid_times=valid_times, **per_step, **arrays)


def _tiled(parts: list) -> np.ndarray | None:
    """The one read-only array whose consecutive steps ``parts`` are, in order and all of
    them (the steps a reader assembled into one array: joined without a copy), or None."""
    whole = parts[0].base
    if not isinstance(whole, np.ndarray) or whole.flags.writeable \
            or not whole.flags.c_contiguous or whole.ndim != parts[0].ndim \
            or whole.shape[0] != sum(p.shape[0] for p in parts):
        return None
    start, stride = whole.__array_interface__['data'][0], whole.strides[0]
    at = 0
    for part in parts:
        if part.base is not whole or part.dtype != whole.dtype \
                or part.shape[1:] != whole.shape[1:] or part.strides[1:] != whole.strides[1:] \
                or (part.shape[0] > 1 and part.strides[0] != stride) \
                or part.__array_interface__['data'][0] != start + at * stride:
            return None
        at += part.shape[0]
    return whole
