"""Entries through an engine in batches, outcomes yielded in input order (spilled to a
temporary file when they run far ahead)."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol

from interval_planner.errors import ParameterError, PlannerError
from interval_planner.fleet.engine import (
    Engine,
    Outcome,
)
from interval_planner.fleet.flights import (
    MAX_BATCH,
    Entry,
    Flight,
    Refused,
)
from interval_planner.wire import error_doc
from msgs_json import encode


class ClusterEngine(Protocol):
    """What :func:`plan_fleet` needs of a cluster engine
    (:class:`interval_planner.fleet.DaskPlanner`)."""

    forecast_id: str

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 batch_size: int = MAX_BATCH) -> Iterator[list[Outcome]]: ...


def batches(flights: Sequence[Flight], size: int = MAX_BATCH, shared: bool = True
            ) -> list[list[Flight]]:
    """Flights in batches of at most ``size``, in the order of their first flight. With
    ``shared``, batches that share sweeps: same origin (rounded to 1e-6 deg), direction by
    longitude, TAS, model and members choice; without, runs of the input order (flights
    planned one by one, in time)."""
    if not shared:
        return [list(flights[i:i + size]) for i in range(0, len(flights), size)]
    groups: dict[tuple, list[Flight]] = {}
    for f in flights:
        key = (round(f.origin_deg[0], 6), round(f.origin_deg[1], 6),
               f.destination_deg[1] > f.origin_deg[1], f.tas_mps, f.ground_speed, f.members)
        groups.setdefault(key, []).append(f)
    out = []
    for group in groups.values():
        out += [group[i:i + size] for i in range(0, len(group), size)]
    out.sort(key=lambda b: b[0].index)
    return out


def _refused_outcome(entry: Refused, forecast_id: str) -> Outcome:
    text = (encode(error_doc(entry.flight_id, forecast_id, entry.message))
            if entry.flight_id is not None and 'duplicate flight_id' not in entry.message
            else None)
    return Outcome(entry.index, entry.line, entry.flight_id, 'refused', text, entry.message)


def plan_fleet(entries: Sequence[Entry], planner: Engine | None = None,
               dask: ClusterEngine | None = None, members: bool = False,
               batch_size: int = MAX_BATCH,
               on_done: Callable[[Outcome], object] | None = None,
               spill_bytes: int = 64 << 20) -> Iterator[Outcome]:
    """Plan every entry; yield one :class:`Outcome` each, in input order, as soon as it and
    every entry before it are done.

    Parameters
    ----------
    entries : Flight or Refused, in input order (:func:`read_flights`)
    planner : FleetPlanner or TimedFleetPlanner
        In-process engine (used when ``dask`` is None); :func:`fleet_planner` picks it. In
        time, flights are planned (and yielded) one by one.
    dask : DaskPlanner, optional
        Plan on its cluster, on the forecast it prepared last.
    members : bool
        Plan members for flights whose ``members`` is None.
    batch_size : int
        Most flights in one batch (one Dask task) of flights that share sweeps; in time
        each flight is a batch of its own.
    on_done : callable, optional
        Called with each outcome as it completes (completion order), e.g. a progress bar.
    spill_bytes : int
        Documents waiting for their turn beyond this size wait in a temporary file.
    """
    if (planner is None) == (dask is None):
        raise ParameterError('plan_fleet needs exactly one engine: planner or dask')
    forecast_id = (planner.intervals.forecast_id if planner is not None
                   else dask.forecast_id if dask is not None else '')
    flights = [e for e in entries if isinstance(e, Flight)]
    positions = [e.index for e in entries]
    if positions != list(range(len(entries))):
        raise ParameterError('entries must be numbered 0, 1, ... in input order '
                             '(as read_flights numbers them)')
    with _Reorder(spill_bytes) as pending:
        for e in entries:
            if isinstance(e, Refused):
                outcome = _refused_outcome(e, forecast_id)
                pending.put(outcome)
                if on_done is not None:
                    on_done(outcome)
        yield from pending.ready()
        if planner is not None:
            size = batch_size if planner.shares_sweeps else 1  # nothing to share in time
            source: Iterable[list[Outcome]] = (
                planner.outcomes(b, members)
                for b in batches(flights, size, planner.shares_sweeps))
        else:
            assert dask is not None
            source = dask.outcomes(flights, members=members, batch_size=batch_size)
        for done in source:
            for outcome in done:
                pending.put(outcome)
                if on_done is not None:
                    on_done(outcome)
            yield from pending.ready()
        if len(pending):  # every entry has an outcome, so this cannot be left over
            raise PlannerError(f'internal error: {len(pending)} outcomes out of order')


class _Reorder:
    """Outcomes that came before their turn, kept until every earlier one is there; past
    ``spill_bytes`` of waiting documents, the documents wait in a temporary file instead of
    memory (flights that share sweeps are spread over the day, so many wait)."""

    def __init__(self, spill_bytes: int):
        self.spill_bytes = spill_bytes
        self.waiting: dict[int, tuple[Outcome, int, int]] = {}  # index -> (o, offset, n)
        self.in_memory = 0
        self.file: Any = None
        self.next_index = 0

    def __enter__(self) -> _Reorder:
        return self

    def __exit__(self, *exc_info: object) -> None:
        if self.file is not None:
            self.file.close()

    def __len__(self) -> int:
        return len(self.waiting)

    def put(self, outcome: Outcome) -> None:
        text = outcome.text
        if text is not None and outcome.index != self.next_index \
                and self.in_memory + len(text) > self.spill_bytes:
            if self.file is None:
                import tempfile
                self.file = tempfile.TemporaryFile()
            data = text.encode('utf-8')
            self.file.seek(0, os.SEEK_END)
            offset = self.file.tell()
            self.file.write(data)
            self.waiting[outcome.index] = (dataclasses.replace(outcome, text=None), offset,
                                           len(data))
            return
        if text is not None:
            self.in_memory += len(text)
        self.waiting[outcome.index] = (outcome, -1, 0)

    def ready(self) -> Iterator[Outcome]:
        """The outcomes whose turn it is, in input order."""
        while self.next_index in self.waiting:
            outcome, offset, size = self.waiting.pop(self.next_index)
            if offset >= 0:
                self.file.seek(offset)
                outcome = dataclasses.replace(outcome,
                                              text=self.file.read(size).decode('utf-8'))
            elif outcome.text is not None:
                self.in_memory -= len(outcome.text)
            self.next_index += 1
            yield outcome
