"""Flights files: the CSV of a day's flights read and checked line by line, airports
resolved (ICAO codes through ``airportsdata``, or ``lat,lon``)."""

from __future__ import annotations

import csv
import math
import os
import re
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from interval_planner.errors import FleetError, ParameterError
from interval_planner.settings import BY_FIELD
from interval_planner.wire import parse_departure
from wind_ingest import EnsembleError
from wind_ingest.times import departure_for, iso_z
from wind_ingest.units import MPS_PER_KT

#: Columns every flights file has; ``departure`` and ``members`` may be left out.
REQUIRED_COLUMNS = ('flight_id', 'origin', 'destination', 'tas_kt')
OPTIONAL_COLUMNS = ('departure', 'members')
#: Columns read as information only (schedules carry them), never planned on.
INFO_COLUMNS = ('aircraft', 'scheduled_utc')
#: Most flights one file may hold, and the longest line [characters].
MAX_FLIGHTS = 200_000
MAX_LINE_CHARS = 4096
#: Most flights planned in one task: a larger group of flights sharing sweeps is split.
MAX_BATCH = 32
_TRUE = {'true', 'yes', '1', 'y'}
_FALSE = {'false', 'no', '0', 'n'}
_ICAO = re.compile(r'^[A-Z0-9]{4}$')



# ---------------------------------------------------------------- input -----------------


@dataclass(frozen=True)
class Flight:
    """One flight to plan: positions [deg], TAS [m/s], and where it came from."""

    #: Position in the input (0-based), and line number in the file (1-based; 0: none).
    index: int
    line: int
    flight_id: str
    origin_deg: tuple[float, float]
    destination_deg: tuple[float, float]
    #: True airspeed [m/s].
    tas_mps: float
    #: Plan every member too; None: the run's default.
    members: bool | None = None
    #: Ground-speed model; None: the run's configuration.
    ground_speed: str | None = None
    #: The origin and destination as written (ICAO code or lat,lon).
    origin: str = ''
    destination: str = ''
    #: Departure (timezone-aware), where the line gives one. A forecast of several valid
    #: times plans the flight in time from it; one of one valid time, at that time.
    departure: datetime | None = None


@dataclass(frozen=True)
class Refused:
    """An input line that is not a plannable flight; ``flight_id`` where the line has one
    (it then gets an error document), None otherwise, or for a repeated id (whose first line
    owns that id's document)."""

    index: int
    line: int
    flight_id: str | None
    message: str


Entry = Flight | Refused

_airports: Mapping[str, Mapping[str, Any]] | None = None
_airports_lock = threading.Lock()


def airports() -> Mapping[str, Mapping[str, Any]]:
    """The ``airportsdata`` ICAO table (loaded once)."""
    global _airports
    with _airports_lock:
        if _airports is None:
            import airportsdata
            _airports = airportsdata.load('ICAO')
        return _airports


def airports_version() -> str:
    """The version of the ``airportsdata`` package in use."""
    from importlib.metadata import version
    return version('airportsdata')


def resolve_airport(text: str, table: Mapping[str, Mapping[str, Any]] | None = None
                    ) -> tuple[float, float]:
    """(lat, lon) [deg] of an ICAO airport code (``KJFK``, any case) or a ``lat,lon`` text.

    Raises
    ------
    ParameterError
        An empty text, an unknown code, or a position that is no pair of finite degrees in
        latitude -90..90 and longitude -180..360.
    """
    value = text.strip()
    if not value:
        raise ParameterError('is empty, expected an ICAO airport code or lat,lon')
    if ',' in value:
        try:
            lat, lon = (float(v) for v in value.split(','))
        except ValueError:
            raise ParameterError(f'{value!r} is no lat,lon in degrees') from None
        if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90
                and -180 <= lon <= 360):
            raise ParameterError(f'{value!r}: expected latitude -90..90 and longitude '
                                 '-180..360 deg')
        return lat, lon
    code = value.upper()
    if not _ICAO.match(code):
        raise ParameterError(f'{value!r} is no ICAO airport code (4 letters or digits) nor '
                             'lat,lon')
    entry = (airports() if table is None else table).get(code)
    if entry is None:
        raise ParameterError(f'unknown airport {code!r} (not in airportsdata '
                             f'{airports_version()})')
    return float(entry['lat']), float(entry['lon'])


def _parse_departure(text: str, valid_times: Sequence[datetime | None],
                     forecast_id: str | None = None) -> tuple[datetime | None, str | None]:
    """The departure of a cell (None where empty) and why it is refused (None: accepted), by
    the one parser and rule of time (:mod:`wind_ingest.times`): no zone is UTC; a forecast of
    one valid time records any departure; of several, an empty one is the first valid time
    and one outside first .. last is refused with the range."""
    if not text:
        return None, None
    try:
        when = parse_departure(text)
        departure_for(valid_times, when, forecast_id)
    except (ParameterError, EnsembleError) as exc:
        return None, str(exc)
    return when, None


def _covers(valid_times: Sequence[datetime | None]) -> str:
    """``first .. last`` of a forecast's valid times (:func:`iso_z`)."""
    return f'{iso_z(valid_times[0])} .. {iso_z(valid_times[-1])}'


def read_flights(source: str | os.PathLike | bytes,
                 valid_time: datetime | Sequence[datetime | None] | None = None,
                 default_tas_mps: float = BY_FIELD['tas_mps'].default_si,
                 table: Mapping[str, Mapping[str, Any]] | None = None,
                 forecast_id: str | None = None) -> tuple[list[Entry], list[str]]:
    """The entries of a flights CSV file, in input order, and notes about the file.

    Parameters
    ----------
    source : path or bytes
        The file (UTF-8, a header line, one flight per line; ``origin`` and ``destination``
        as ICAO codes or quoted ``"lat,lon"``), or its bytes.
    valid_time : datetime or sequence of datetime, optional
        The forecast's valid time, or its valid times (increasing), for the rule of time
        (:mod:`wind_ingest.times`): with several, a ``departure`` outside the first .. last
        of them is refused with the covered range (an empty one is the first valid time);
        with one, any departure is recorded.
    forecast_id : str, optional
        Named in a refusal, as the planner node names it.
    default_tas_mps : float
        TAS of a line whose ``tas_kt`` cell is empty [m/s].
    table : dict, optional
        ICAO code -> ``{'lat', 'lon', ...}`` (default: ``airportsdata``).

    Returns
    -------
    entries : list of Flight or Refused
        One per non-blank line after the header.
    notes : list of str
        E.g. columns that are ignored.

    Raises
    ------
    FleetError
        The file cannot be read, is empty, lacks a required column, or holds more than
        :data:`MAX_FLIGHTS` lines.
    """
    if isinstance(source, bytes):
        data, name = source, 'flights'
    else:
        name = os.fspath(source)
        try:
            with open(name, 'rb') as f:
                data = f.read()
        except OSError as exc:
            raise FleetError(f'{name}: cannot read the flights file ({exc.strerror})') \
                from None
    if data.startswith(b'\xef\xbb\xbf'):
        data = data[3:]
    lines = data.split(b'\n')
    header_at = next((i for i, raw in enumerate(lines) if raw.strip()), None)
    if header_at is None:
        raise FleetError(f'{name}: empty, expected a header line '
                         f'({",".join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)})')
    try:
        header = [c.strip() for c in next(csv.reader([lines[header_at].decode('utf-8')]))]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise FleetError(f'{name}: line {header_at + 1}: unreadable header ({exc})') from None
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise FleetError(f'{name}: line {header_at + 1}: header {",".join(header)} lacks '
                         f'column(s) {", ".join(missing)} (expected '
                         f'{",".join(REQUIRED_COLUMNS)}[,{",".join(OPTIONAL_COLUMNS)}])')
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise FleetError(f'{name}: line {header_at + 1}: column(s) {", ".join(repeated)} '
                         'appear more than once')
    notes = []
    unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS + INFO_COLUMNS]
    if unknown:
        notes.append(f'{name}: ignored column(s): {", ".join(unknown)}')
    if len(lines) - header_at - 1 > MAX_FLIGHTS:
        raise FleetError(f'{name}: {len(lines) - header_at - 1} lines, at most {MAX_FLIGHTS}')
    valid_times: list[datetime | None] = (
        [] if valid_time is None else [valid_time] if isinstance(valid_time, datetime)
        else list(valid_time))
    entries: list[Entry] = []
    first_line: dict[str, int] = {}
    for i in range(header_at + 1, len(lines)):
        raw = lines[i].rstrip(b'\r')
        if not raw.strip():
            continue
        entries.append(_entry(raw, i + 1, len(entries), header, valid_times, default_tas_mps,
                              table, first_line, forecast_id))
    return entries, notes


def _entry(raw: bytes, line: int, index: int, header: list[str],
           valid_times: Sequence[datetime | None], default_tas_mps: float,
           table: Mapping[str, Mapping[str, Any]] | None, first_line: dict[str, int],
           forecast_id: str | None = None) -> Entry:
    """One data line as a Flight or a Refused."""
    def refused(message: str, flight_id: str | None = None) -> Refused:
        return Refused(index, line, flight_id, f'line {line}: {message}')

    if len(raw) > MAX_LINE_CHARS:
        return refused(f'{len(raw)} bytes, at most {MAX_LINE_CHARS}')
    try:
        text = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        return refused(f'not UTF-8 (byte {exc.start})')
    try:
        cells = next(csv.reader([text], strict=True))
    except (csv.Error, StopIteration) as exc:
        return refused(f'malformed CSV ({exc})')
    if len(cells) != len(header):
        return refused(f'{len(cells)} fields, expected {len(header)} ({",".join(header)})',
                       _id_of(cells, header))
    row = {k: v.strip() for k, v in zip(header, cells, strict=True)}
    flight_id = row['flight_id']
    if not flight_id:
        return refused('flight_id is empty')
    if len(flight_id) > 256 or not flight_id.isprintable():
        return refused(f'flight_id {flight_id[:40]!r}: expected 1..256 printable characters')
    if flight_id in first_line:
        return refused(f'duplicate flight_id {flight_id!r} (first on line '
                       f'{first_line[flight_id]}); this line is not planned')
    first_line[flight_id] = line
    positions = []
    for what in ('origin', 'destination'):
        try:
            positions.append(resolve_airport(row[what], table))
        except ParameterError as exc:
            return refused(f'{what} {exc}', flight_id)
    tas_text = row['tas_kt']
    if tas_text:
        try:
            tas_mps = float(tas_text) * MPS_PER_KT
        except ValueError:
            return refused(f'tas_kt {tas_text!r} is not a number', flight_id)
    else:
        tas_mps = default_tas_mps
    problem = BY_FIELD['tas_mps'].check_si(tas_mps)
    if problem is not None:
        return refused(f'tas_kt {tas_text or "(default)"}: {problem}', flight_id)
    departure, problem = _parse_departure(row.get('departure', ''), valid_times, forecast_id)
    if problem is not None:
        return refused(problem, flight_id)
    members_text = row.get('members', '').lower()
    members: bool | None = None
    if members_text in _TRUE:
        members = True
    elif members_text in _FALSE:
        members = False
    elif members_text:
        return refused(f"members {row['members']!r}: expected true or false (or empty)",
                       flight_id)
    return Flight(index, line, flight_id, positions[0], positions[1], tas_mps, members,
                  origin=row['origin'], destination=row['destination'], departure=departure)


def _id_of(cells: list[str], header: list[str]) -> str | None:
    """The flight id of a line with the wrong number of fields, if it can be told."""
    at = header.index('flight_id')
    if at < len(cells):
        value = cells[at].strip()
        if value and len(value) <= 256 and value.isprintable():
            return value
    return None
