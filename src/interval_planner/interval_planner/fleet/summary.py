"""The summary table of a fleet run."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from interval_planner.fleet.engine import (
    Outcome,
)


@dataclass
class FleetSummary:
    """Counts and times of a fleet run, for the table on stderr."""

    engine: str
    forecast_id: str
    flights: int = 0
    ok: int = 0
    #: (line, flight_id, reason) of flights that could not be planned, and of refused lines.
    failed: list[tuple[int, str | None, str]] = field(default_factory=list)
    refused: list[tuple[int, str | None, str]] = field(default_factory=list)
    compute_s: float = 0.0
    startup_s: float = 0.0
    planning_s: float = 0.0
    workers: Counter = field(default_factory=Counter)
    with_members: int = 0
    all_inside: int = 0
    members_inside: int = 0
    members_total: int = 0
    #: (what, where) of the files written beside the results (the CSV, the flight plans).
    outputs: list[tuple[str, str]] = field(default_factory=list)

    def add(self, outcome: Outcome) -> None:
        """Count one outcome."""
        self.flights += 1
        if outcome.status == 'ok':
            self.ok += 1
        elif outcome.status == 'error':
            self.failed.append((outcome.line, outcome.flight_id, outcome.error or ''))
        else:
            self.refused.append((outcome.line, outcome.flight_id, outcome.error or ''))
        self.compute_s += outcome.compute_s
        if outcome.worker:
            self.workers[outcome.worker] += 1
        if outcome.coverage is not None:
            inside, total = outcome.coverage
            self.with_members += 1
            self.all_inside += inside == total
            self.members_inside += inside
            self.members_total += total

    def table(self, max_reasons: int = 20) -> str:
        """The summary: a two-column table, then the failures with their reasons."""
        planned = self.ok + len(self.failed)
        per_flight = self.planning_s / planned if planned else 0.0
        rate = planned / self.planning_s if self.planning_s > 0 else 0.0
        rows = [
            ('flights', f'{self.flights}'),
            ('planned (ok)', f'{self.ok}'),
            ('could not be planned', f'{len(self.failed)}'),
            ('refused (bad input)', f'{len(self.refused)}'),
            ('total time', f'{self.startup_s + self.planning_s:.1f} s (start-up '
                           f'{self.startup_s:.1f} s, planning {self.planning_s:.1f} s)'),
            ('per flight', f'{1000 * per_flight:.1f} ms of the run, '
                           f'{1000 * self.compute_s / max(1, planned):.1f} ms of compute; '
                           f'{rate:.1f} plans/s'),
        ]
        if self.with_members:
            rows.append(('coverage', f'{self.all_inside} of {self.with_members} flights with '
                                     f'every member inside [T_lo, T_hi]; '
                                     f'{self.members_inside} of {self.members_total} member '
                                     'times inside'))
        else:
            rows.append(('coverage', 'no members planned (--members)'))
        if self.workers:
            rows.append(('workers', ', '.join(f'{w} {n}' for w, n in
                                              sorted(self.workers.items()))))
        rows += self.outputs
        width = max(len(k) for k, _ in rows)
        lines = [f'fleet on {self.forecast_id} ({self.engine}):']
        lines += [f'  {k:<{width}}  {v}' for k, v in rows]
        problems = sorted(self.failed + self.refused, key=lambda p: p[0])
        if problems:
            lines.append('failures:')
            for line, flight_id, reason in problems[:max_reasons]:
                who = f' {flight_id}' if flight_id else ''
                text = reason if reason.startswith('line ') else f'line {line}: {reason}'
                lines.append(f'  {text}' if not who else f'  {flight_id}: {text}')
            if len(problems) > max_reasons:
                lines.append(f'  ... and {len(problems) - max_reasons} more')
            reasons = Counter(_reason_kind(r) for _, _, r in problems)
            lines.append('  by reason: ' + ', '.join(f'{k} {n}'
                                                     for k, n in reasons.most_common()))
        return '\n'.join(lines)


def _reason_kind(reason: str) -> str:
    """A short class of a failure reason, for the counts."""
    text = re.sub(r'^line \d+: ', '', reason)
    for kind in ('unknown airport', 'duplicate flight_id', 'departure', 'tas_kt', 'fields',
                 'outside the planning grid', 'same grid column', 'cannot be reached',
                 'members', 'not UTF-8', 'malformed CSV', 'the planning task failed'):
        if kind in text:
            return kind
    return text.split(':')[0][:40]
