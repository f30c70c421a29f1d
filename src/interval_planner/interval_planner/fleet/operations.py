"""What operations read of a fleet run, beside its JSONL: a flat CSV of one row per flight,
and (on request) each flight's Item 15 routes and waypoint tables.

The CSV (:data:`CSV_COLUMNS`): the flight as the flights file gave it (id, line, origin,
destination, aircraft), its departure (the plan's: the flight's own, recorded on a forecast of
one valid time too, or in time the first valid time by default), the trajectory interval and
the mean-wind and no-wind times of its result [s], the interval's width, the arrivals
departure + T_lo and departure + T_hi (UTC, where there is a departure), its status with
the reason, and a 3-D plan's block fuel [kg] (empty for a 2-D plan). Each time is the
result document's number, written as Python writes a float (it reads back to the same
float).

The flight plans (:func:`~interval_planner.outputs.report.write_flight_plans`, the report's
own): a folder per planned flight with ``item15.txt`` and ``waypoints_<path>.csv``, the same
files ``plan --report`` writes for that flight, their ETOs the departure plus each point's EET;
and ``item15.csv`` over the fleet (one row per planned flight, an Item 15 per path).
"""

from __future__ import annotations

import csv
import re
from collections.abc import Mapping
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, TextIO

import orjson

from interval_planner.fleet.engine import Outcome
from interval_planner.fleet.flights import Entry, Flight, Refused

__all__ = ['CSV_COLUMNS', 'ITEM15_COLUMNS', 'FlightPlanWriter', 'SummaryCsv', 'csv_row',
           'folder_name']

#: Columns of the fleet CSV: SI seconds, UTC times in ISO 8601.
CSV_COLUMNS = ('flight_id', 'line', 'origin', 'destination', 'aircraft', 'departure_utc',
               't_lo_s', 't_hi_s', 'mean_s', 'no_wind_s', 'width_s', 'arrival_lo_utc',
               'arrival_hi_utc', 'status', 'reason', 'block_fuel_kg')
#: Columns of ``item15.csv`` of the flight plans.
ITEM15_COLUMNS = ('flight_id', 'folder', 'departure_utc', 'item15_lower', 'item15_upper',
                  'item15_mean', 'item15_no_wind')
_PATHS = ('lower', 'upper', 'mean', 'no_wind')
#: The index of the flight plans, beside the flights' folders.
INDEX_NAME = 'item15.csv'
#: A flight id that is a file name as it is (no leading dot, no separator, at most 100).
_SAFE_NAME = re.compile(r'^[A-Za-z0-9][A-Za-z0-9._-]{0,99}$')
_UNSAFE_CHAR = re.compile(r'[^A-Za-z0-9._-]')


def _utc(when: datetime | None) -> str:
    return '' if when is None else when.astimezone(UTC).strftime('%Y-%m-%dT%H:%M:%SZ')


def _departure(doc: Mapping[str, Any] | None, entry: Entry | None) -> datetime | None:
    """The plan's departure (``settings.departure_time``), else the flight's own."""
    text = ((doc or {}).get('settings') or {}).get('departure_time')
    if text is not None:
        return datetime.fromisoformat(text)
    return entry.departure if isinstance(entry, Flight) else None


def csv_row(outcome: Outcome, entry: Entry | None, doc: Mapping[str, Any] | None) -> dict:
    """One row of the fleet CSV (:data:`CSV_COLUMNS`) for an outcome, its entry and its
    parsed document (None where it has none)."""
    flight = entry if isinstance(entry, Flight) else None
    row: dict[str, Any] = dict.fromkeys(CSV_COLUMNS, '')
    row.update(flight_id=outcome.flight_id or '', line=outcome.line, status=outcome.status,
               reason=outcome.error or '')
    if flight is not None:
        row.update(origin=flight.origin, destination=flight.destination,
                   aircraft=flight.aircraft)
    elif isinstance(entry, Refused) and entry.cells is not None:  # as written
        row.update({k: entry.cells.get(k, '') for k in ('origin', 'destination', 'aircraft')})
    departure = _departure(doc, entry)
    row['departure_utc'] = _utc(departure)
    if doc is not None and doc.get('status') == 'ok':
        lo, hi = float(doc['lower']['time_s']), float(doc['upper']['time_s'])
        row.update(t_lo_s=lo, t_hi_s=hi, mean_s=float(doc['mean']['time_s']),
                   no_wind_s=float(doc['no_wind']['time_s']), width_s=hi - lo)
        if departure is not None:
            row.update(arrival_lo_utc=_utc(departure + timedelta(seconds=round(lo))),
                       arrival_hi_utc=_utc(departure + timedelta(seconds=round(hi))))
        block = (doc.get('settings') or {}).get('block_fuel_kg')
        if isinstance(block, int | float) and not isinstance(block, bool):
            row['block_fuel_kg'] = round(float(block), 1)
    return row


class SummaryCsv:
    """The fleet CSV, written row by row as outcomes come (in input order)."""

    def __init__(self, stream: TextIO):
        self.writer = csv.DictWriter(stream, CSV_COLUMNS, lineterminator='\n')
        self.writer.writeheader()

    def add(self, outcome: Outcome, entry: Entry | None, doc: Mapping[str, Any] | None
            ) -> None:
        self.writer.writerow(csv_row(outcome, entry, doc))


def folder_name(flight_id: str, line: int) -> str:
    """The folder of a flight's plans: its id where that is a plain file name (letters,
    digits, ``._-``, no leading dot, at most 100), else ``line<N>+<id made plain>`` (``+`` is
    in no plain name, so the two kinds never meet; N, the line, tells flights apart). The
    index's own name (``item15.csv``) is no flight's folder."""
    if _SAFE_NAME.match(flight_id) and flight_id.lower() != INDEX_NAME:
        return flight_id
    return f'line{line}+{_UNSAFE_CHAR.sub("_", flight_id)[:60]}'


class FlightPlanWriter:
    """Each planned flight's Item 15 routes and waypoint tables in its own folder under
    ``folder``, and ``item15.csv`` over them; each path re-flown on the winds its plan used
    (:func:`~interval_planner.outputs.winds_of_plan.plan_winds` on ``winds``, the forecast: the
    same tables as ``plan --report``, in time from the flight's departure; None: still
    air)."""

    def __init__(self, folder: str | Path, winds: Any = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.winds = winds
        #: The forecast quantified as each plan was, once per (quantifier, c).
        self._quantified: dict[tuple, Any] = {}
        self._file = (self.folder / INDEX_NAME).open('w', newline='', encoding='utf-8')
        self._index = csv.DictWriter(self._file, ITEM15_COLUMNS, lineterminator='\n')
        self._index.writeheader()
        self.written = 0

    def add(self, outcome: Outcome, doc: Mapping[str, Any] | None) -> Path | None:
        """Write the plans of an ok outcome; its folder (None for one not planned)."""
        if doc is None or doc.get('status') != 'ok' or outcome.flight_id is None:
            return None
        from interval_planner.outputs.report import filed_routes, write_flight_plans
        from interval_planner.outputs.winds_of_plan import plan_winds

        name = folder_name(outcome.flight_id, outcome.line)
        result = dict(doc)
        # A 3-D plan's paths re-flown level by level on the forecast's levels.
        plans = filed_routes(result, plan_winds(result, self._forecast(result)))
        write_flight_plans(result, self.folder / name, plans=plans)
        self._index.writerow({'flight_id': outcome.flight_id, 'folder': name,
                              'departure_utc': _utc(_departure(doc, None)),
                              **{f'item15_{p}': plans[p].item15 for p in _PATHS}})
        self.written += 1
        return self.folder / name

    def _forecast(self, doc: dict) -> Any:
        """The forecast as :func:`plan_winds` takes it: an ensemble (of a 3-D fleet each of
        its levels) quantified once for all flights planned with the same quantifier (it
        would quantify it for each)."""
        levels = isinstance(self.winds, tuple)  # a LevelStack: the levels of a 3-D fleet
        if self.winds is None or not (levels or hasattr(self.winds, 'east_mps')):
            return self.winds
        from grey_quant import DEFAULT_QUANTIFIER, quantify

        s = doc.get('settings') or {}
        key = (s.get('quantifier', DEFAULT_QUANTIFIER), s.get('grey_c'))
        if key not in self._quantified:
            self._quantified[key] = (
                tuple(quantify(level, *key) if hasattr(level, 'east_mps') else level
                      for level in self.winds) if levels else quantify(self.winds, *key))
        return self._quantified[key]

    def close(self) -> None:
        self._file.close()


def parsed(outcome: Outcome) -> dict | None:
    """An outcome's document, parsed (None where it has none). orjson: the committed day's
    41 MB in about 0.7 s of CPU, against about 2.5 s with :func:`json.loads`."""
    return None if outcome.text is None else orjson.loads(outcome.text)
