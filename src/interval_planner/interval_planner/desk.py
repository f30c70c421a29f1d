"""The planner node's requests without ROS: what it took, what it still owes, its journal.

The node's worker thread owns a :class:`RequestDesk`: inputs go in (:meth:`RequestDesk.take`
feeds the :class:`~interval_planner.scheduler.Scheduler`), jobs come out, and every one-off
request stays *unanswered* (and journaled, with ``state_file``, with the stamp it came
with) until its result or error result is published. The texts the node reports are made
here too.

Restoring a journal keeps what the limits allow and says what it dropped: standing requests
beyond ``max_standing_requests`` (the oldest go first) are dropped with one WARN that counts
them and names the copy of the whole journal (``PATH.over-limit-TIME``); entries that cannot
be read are reported and the journal copied aside too; a journal that cannot be read at all
is moved aside (:class:`~interval_planner.delivery.Journal`). These reports are scheduler
notes, so the worker puts them on /diagnostics once it runs.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Callable
from typing import Any

from interval_planner.delivery import Journal, SeenRequests
from interval_planner.planner import TrajectoryInterval
from interval_planner.scheduler import Job, Note, Scheduler
from interval_planner.wire import PlanRequest

__all__ = ['MAX_REQUEST_BYTES', 'RequestDesk', 'planned_message', 'readable_request_id']

#: Largest PlanRequest read [bytes]: a request is a few hundred bytes; the grids' limit
#: (max_message_bytes, hundreds of MiB) would let one request cost gigabytes of objects.
MAX_REQUEST_BYTES = 1 << 20


class RequestDesk:
    """The scheduler, the requests seen, and the one-off requests not answered yet."""

    def __init__(self, scheduler: Scheduler, journal: Journal | None = None):
        self.scheduler = scheduler
        self.journal = journal
        #: One-off requests taken and not answered yet (journaled).
        self.unanswered: OrderedDict[str, PlanRequest] = OrderedDict()
        #: Request ids and stamps seen: a duplicate is acknowledged, not planned again.
        self.seen = SeenRequests()
        #: The stamp of each request taken (journaled with it).
        self.stamps: dict[str, int] = {}
        self._handlers: dict[str, Callable[[Any, float], list[Job]]] = {
            'intervals': scheduler.on_intervals, 'ensemble': scheduler.on_ensemble,
            'request': scheduler.on_request}

    def restore(self, now: float) -> tuple[int, list[str]]:
        """The journal's standing and unanswered requests, back in the scheduler and seen
        with their stamps (the same request sent again is a duplicate): how many, and the
        problems of the journal (one line each; also a scheduler note, for /diagnostics)."""
        if self.journal is None:
            return 0, []
        requests, problems = self.journal.load()
        scheduler = self.scheduler
        standing = [r for r in requests if r.standing]
        room = max(0, scheduler.limits.max_standing - len(scheduler.standing))
        dropped = standing[:max(0, len(standing) - room)]  # the oldest first
        if dropped:
            problems.append(
                f'{self.journal.path}: {len(standing)} standing requests, more than '
                f'max_standing_requests allows ({scheduler.limits.max_standing}, '
                f'{len(scheduler.standing)} taken by the parameters): kept the newest '
                f'{len(standing) - len(dropped)}, dropped {len(dropped)} (the oldest, from '
                f'{dropped[0].request_id!r}); {self.journal.keep_aside("over-limit")}')
        elif any(' skipped: ' in p for p in problems):
            problems.append(f'{self.journal.path}: {self.journal.keep_aside("skipped")}')
        skip = {id(r) for r in dropped}
        kept = [r for r in requests if id(r) not in skip]
        for request in kept:
            stamp = self.journal.stamp(request.request_id)
            self.seen.add(request.request_id, stamp)
            self.stamps[request.request_id] = stamp
            if not request.standing:
                self.unanswered[request.request_id] = request
            scheduler.on_request(request, now)
        # "Waits for intervals" is said once by the node; refusals (more one-offs than
        # may wait) are answered by the worker with error results.
        notes = [n for n in scheduler.take_notes() if n.refused is not None]
        if problems:
            unread = any('unreadable journal' in p for p in problems)
            notes.append(Note('error' if unread else 'warn', 'journal: ' + '; '.join(
                problems if len(problems) <= 4 else
                [*problems[:3], f'... {len(problems) - 4} more ...', problems[-1]])))
        scheduler.notes = notes
        return len(kept), problems

    def take(self, kind: str, item: Any, now: float) -> list[Job]:
        """An input of ``kind`` ('intervals', 'ensemble', 'request' or 'tick'): the jobs to
        run now, the clock's included."""
        if kind == 'request' and self.journal is not None:
            self.stamps[item.request_id] = self.seen.stamp(item.request_id)
        if kind == 'request' and not item.standing:
            self.unanswered[item.request_id] = item
        jobs = [] if kind == 'tick' else self._handlers[kind](item, now)
        return jobs + self.scheduler.on_tick(now)

    def refused(self, request_id: str) -> None:
        """A request the scheduler refused: its error result is its answer."""
        self.unanswered.pop(request_id, None)

    def answered(self, request: PlanRequest) -> bool:
        """``request`` got its answer; True if it was owed (the journal changed)."""
        return self.unanswered.pop(request.request_id, None) is not None

    def save(self) -> str | None:
        """Write the journal; None, or why it could not be written."""
        if self.journal is None:
            return None
        requests = [r for r in [*self.scheduler.standing.values(), *self.unanswered.values()]
                    if r.request_id != 'default']
        self.stamps = {r.request_id: self.stamps.get(r.request_id, 0) for r in requests}
        try:
            self.journal.write(requests, self.stamps)
        except OSError as exc:
            return f'cannot write {self.journal.path}: {exc}'
        return None


def planned_message(request_id: str, forecast_id: str, result: TrajectoryInterval) -> str:
    """The node's report of a plan: its times, coverage and time model."""
    coverage = result.coverage
    return (f'planned {request_id} on {forecast_id}: T_lo {result.lower.time_s:.0f} s,'
            f' T_hi {result.upper.time_s:.0f} s'
            + (f', {coverage[0]}/{coverage[1]} members inside' if coverage else '')
            + (f' ({result.settings["time_model"]}, from {result.settings["departure_time"]})'
               if result.settings.get('time_model') == 'in_time' else ''))


def readable_request_id(text: object) -> str | None:
    """The ``request_id`` of a request text that could not be decoded, where one can be read
    safely (a JSON object with a short string id); None otherwise."""
    if not isinstance(text, str) or len(text) > MAX_REQUEST_BYTES:
        return None
    try:
        doc = json.loads(text)
    except Exception:  # noqa: BLE001 - any way the text is bad: no id
        return None
    request_id = doc.get('request_id') if isinstance(doc, dict) else None
    if isinstance(request_id, str) and 0 < len(request_id) <= 256:
        try:
            request_id.encode('utf-8')
        except UnicodeEncodeError:  # lone surrogates cannot be published
            return None
        return request_id
    return None
