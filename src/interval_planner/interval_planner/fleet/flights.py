"""Flights files: the CSV of a day's flights read and checked record by record, airports
resolved (IATA or ICAO codes, or ``lat,lon``: :mod:`interval_planner.airports`); the file is
read only if it is a regular file, and within documented caps (:data:`MAX_FILE_BYTES`,
:data:`MAX_FLIGHTS`, :data:`MAX_LINE_CHARS`)."""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from interval_planner.airports import resolve_airport
from interval_planner.errors import FleetError, ParameterError
from interval_planner.settings import BY_FIELD
from interval_planner.wire import parse_departure
from wind_ingest import EnsembleError
from wind_ingest.errors import ForecastFileError
from wind_ingest.load import open_regular
from wind_ingest.times import departure_for, iso_z
from wind_ingest.units import MPS_PER_KT

#: Columns every flights file has; ``departure`` and ``members`` may be left out.
REQUIRED_COLUMNS = ('flight_id', 'origin', 'destination', 'tas_kt')
OPTIONAL_COLUMNS = ('departure', 'members')
#: Columns read as information (schedules carry them); a 3-D fleet flies ``aircraft``.
INFO_COLUMNS = ('aircraft', 'scheduled_utc')
#: Largest flights file [bytes] (64 MiB; the committed day of 1,476 flights is ~90 KB, and
#: MAX_FLIGHTS lines of a usual 60-80 characters are ~16 MB): read in one bounded read, so
#: that memory is bounded before any parsing, and an endless file is never read to its end.
MAX_FILE_BYTES = 64 << 20
#: Most flights (non-blank records after the header) one file may hold.
MAX_FLIGHTS = 200_000
#: Longest record [characters], its quoted line ends included (not its last line's end): a
#: longer one is refused (with its flight id where that is readable) and reading goes on at
#: its next line, so that a quote that never closes costs at most this much.
MAX_LINE_CHARS = 4096
#: Most flights planned in one task: a larger group of flights sharing sweeps is split.
MAX_BATCH = 32
_TRUE = {'true', 'yes', '1', 'y'}
_FALSE = {'false', 'no', '0', 'n'}
#: One physical line and its end (LF, CRLF or CR: ``newline=''``, as :mod:`csv` wants).
_LINE = re.compile(r'[^\r\n]*(?:\r\n|\r|\n)?')
#: ASCII white space: blank lines are skipped between records.
_SPACE_CHARS = ' \t\n\r\x0b\x0c'
_SPACE = re.compile(f'[{_SPACE_CHARS}]*')
#: What ``surrogateescape`` decodes a byte that is not UTF-8 to.
_BAD_BYTE = re.compile('[\udc80-\udcff]')


# ---------------------------------------------------------------- input -----------------


@dataclass(frozen=True)
class Flight:
    """One flight to plan: positions [deg], TAS [m/s], and where it came from."""

    #: Position in the input (0-based), and the line its record starts on in the file
    #: (1-based; 0: none).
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
    #: The origin and destination as written (airport code or lat,lon).
    origin: str = ''
    destination: str = ''
    #: Departure (timezone-aware), where the line gives one. A forecast of several valid
    #: times plans the flight in time from it; one of one valid time, at that time (and it
    #: dates the waypoints: ETO = departure + EET).
    departure: datetime | None = None
    #: The ``aircraft`` cell: the type a 3-D fleet flies (``fleet`` with a flight option,
    #: docs/fleet.md), else information only (the operations outputs show it).
    aircraft: str = ''
    #: Whether the ``tas_kt`` cell gave the TAS (not the run's default): a 3-D flight with
    #: an aircraft flies that TAS, else the type's Mach.
    tas_given: bool = True


@dataclass(frozen=True)
class Refused:
    """An input line that is not a plannable flight; ``flight_id`` where the line has one
    (it then gets an error document), None otherwise, or for a repeated id (whose first line
    owns that id's document)."""

    index: int
    line: int
    flight_id: str | None
    message: str
    #: The record's cells by column (stripped), where it had the header's number of fields
    #: (the operations CSV shows its airports and aircraft as written); None otherwise.
    cells: Mapping[str, str] | None = None


Entry = Flight | Refused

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


def read_flights_file(path: str | os.PathLike) -> bytes:
    """The bytes of a flights file: a regular file of at most :data:`MAX_FILE_BYTES`.

    The path is opened without blocking and checked with ``fstat``
    (:func:`wind_ingest.load.open_regular`: a FIFO never hangs the run, a device is never
    read), then read in one read of at most ``MAX_FILE_BYTES + 1`` bytes (a file that grows
    without end is never read to its end).

    Raises
    ------
    FleetError
        One line: a path that cannot be opened or read (``PATH: cannot read the flights file
        (No such file or directory)``), one that is no regular file (``PATH: is a FIFO (named
        pipe), expected a regular file``; a directory, device or socket alike), or a file of
        more than :data:`MAX_FILE_BYTES`.
    """
    name = os.fspath(path)
    try:
        with open_regular(name, 'cannot read the flights file') as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_FILE_BYTES:  # nothing read
                raise FleetError(_too_big(name, size))
            data = f.read(MAX_FILE_BYTES + 1)
    except ForecastFileError as exc:
        raise FleetError(str(exc)) from None
    except OSError as exc:
        raise FleetError(f'{name}: cannot read the flights file ({exc.strerror})') from None
    if len(data) > MAX_FILE_BYTES:  # it grew since fstat
        raise FleetError(_too_big(name, None))
    return data


def _too_big(name: str, size: int | None) -> str:
    return (f'{name}: {"over " + str(MAX_FILE_BYTES) if size is None else size} bytes, at '
            f'most {MAX_FILE_BYTES} bytes in a flights file')


def read_flights(source: str | os.PathLike | bytes,
                 valid_time: datetime | Sequence[datetime | None] | None = None,
                 default_tas_mps: float = BY_FIELD['tas_mps'].default_si,
                 table: Mapping[str, Mapping[str, Any]] | None = None,
                 forecast_id: str | None = None) -> tuple[list[Entry], list[str]]:
    """The entries of a flights CSV file, in input order, and notes about the file.

    The file is read as CSV (RFC 4180: a quoted field may hold commas, doubled quotes and
    line ends; a line ends at LF, CRLF or CR) in UTF-8, a byte order mark allowed. Memory and
    time are bounded before any flight is planned: at most :data:`MAX_FILE_BYTES` are read,
    :data:`MAX_FLIGHTS` records, each of at most :data:`MAX_LINE_CHARS`.

    Parameters
    ----------
    source : path or bytes
        The file (a header record, one flight per record; ``origin`` and ``destination``
        as IATA or ICAO codes or quoted ``"lat,lon"``), or its bytes. A path must be a regular file
        (:func:`read_flights_file`).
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
        Airport code -> ``{'lat', 'lon', ...}`` (default: ``airportsdata``,
        :func:`interval_planner.airports.resolve_endpoint`).

    Returns
    -------
    entries : list of Flight or Refused
        One per non-blank record after the header, numbered by the line it starts on. A
        record that is not plannable is a Refused, with its flight id where that can be read
        (too long, not UTF-8, the wrong number of fields, a bad value). A malformed or too
        long record loses its first line only: reading goes on at the next line. A byte that
        is not UTF-8 refuses the record that holds it, named by its offset in the record.
    notes : list of str
        E.g. columns that are ignored.

    Raises
    ------
    FleetError
        The file cannot be read, is no regular file, is larger than
        :data:`MAX_FILE_BYTES`, is empty, has an unreadable header or one that lacks a
        required column, or holds more than :data:`MAX_FLIGHTS` records.
    """
    if isinstance(source, bytes):
        data, name = source, 'flights'
        if len(data) > MAX_FILE_BYTES:
            raise FleetError(_too_big(name, len(data)))
    else:
        name = os.fspath(source)
        data = read_flights_file(name)
    if data.startswith(b'\xef\xbb\xbf'):
        data = data[3:]
    # A byte that is not UTF-8 becomes a lone surrogate (never a quote, comma or line end),
    # so the CSV around it reads as it is and only its record is refused.
    records = _records(data.decode('utf-8', 'surrogateescape'))
    head = next(records, None)
    if head is None:
        raise FleetError(f'{name}: empty, expected a header line '
                         f'({",".join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)})')
    bad = _bad_byte(head.text)
    if bad is not None or head.cells is None:
        raise FleetError(f'{name}: line {head.line}: unreadable header ({bad or head.problem})')
    header = [c.strip() for c in head.cells]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise FleetError(f'{name}: line {head.line}: header {",".join(header)} lacks '
                         f'column(s) {", ".join(missing)} (expected '
                         f'{",".join(REQUIRED_COLUMNS)}[,{",".join(OPTIONAL_COLUMNS)}])')
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise FleetError(f'{name}: line {head.line}: column(s) {", ".join(repeated)} '
                         'appear more than once')
    notes = []
    unknown = [c for c in header if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS + INFO_COLUMNS]
    if unknown:
        notes.append(f'{name}: ignored column(s): {", ".join(unknown)}')
    valid_times: list[datetime | None] = (
        [] if valid_time is None else [valid_time] if isinstance(valid_time, datetime)
        else list(valid_time))
    entries: list[Entry] = []
    first_line: dict[str, int] = {}
    for record in records:
        if len(entries) == MAX_FLIGHTS:
            raise FleetError(f'{name}: line {record.line}: more than {MAX_FLIGHTS} flights, '
                             f'at most {MAX_FLIGHTS} in one file')
        entries.append(_entry(record, len(entries), header, valid_times, default_tas_mps,
                              table, first_line, forecast_id))
    return entries, notes


@dataclass(frozen=True)
class _Record:
    """One CSV record of a flights file (:func:`_records`)."""

    #: The line it starts on (1-based).
    line: int
    #: Its text without its last line end; of a malformed record, its first line; of one
    #: too long, its first MAX_LINE_CHARS characters.
    text: str
    #: Its fields; None where it is malformed or too long (``problem`` says which).
    cells: list[str] | None
    problem: str | None = None
    too_long: bool = False


class _Feed:
    """The physical lines of a text, each with its line end, as csv.reader reads a file
    opened with ``newline=''``; at the start of a record (``at_start``) blank lines are
    skipped and the record's start noted; a line that would make the record longer than
    :data:`MAX_LINE_CHARS` is not given (``over``: the lines end there)."""

    def __init__(self, text: str) -> None:
        self.text = text
        #: Where the next line starts, and its number (1-based).
        self.pos, self.line = 0, 1
        #: Where the record being read starts, and its line.
        self.start, self.start_line = 0, 1
        self.at_start = True
        self.over = False

    def lines(self) -> Iterator[str]:
        text, size, match = self.text, len(self.text), _LINE.match
        while True:
            pos = self.pos
            if self.at_start:
                pos = self._skip_blank(pos)
                self.start, self.start_line, self.at_start = pos, self.line, False
            if pos >= size:
                return
            found = match(text, pos)
            if found is None:  # it always matches
                return
            end = found.end()
            line = found.group()
            if end - self.start > MAX_LINE_CHARS and _body_end(line, end) - self.start > \
                    MAX_LINE_CHARS:
                self.over = True
                return
            self.pos, self.line = end, self.line + 1
            yield line

    def _skip_blank(self, pos: int) -> int:
        """The start of the first line from ``pos`` that is not blank (ASCII white space);
        counts the lines skipped."""
        if pos >= len(self.text) or self.text[pos] not in _SPACE_CHARS:
            return pos
        space = _SPACE.match(self.text, pos)
        stop = pos if space is None else space.end()
        if stop < len(self.text):  # back to the start of that line
            stop = max(pos, self.text.rfind('\n', pos, stop) + 1,
                       self.text.rfind('\r', pos, stop) + 1)
        self.line += _line_ends(self.text, pos, stop)
        self.pos = stop
        return stop


def _body_end(line: str, end: int) -> int:
    """Where a line's text ends, before its line end."""
    return end - (2 if line.endswith('\r\n') else 1 if line.endswith(('\r', '\n')) else 0)


def _line_ends(text: str, start: int, stop: int) -> int:
    """How many line ends (LF, CRLF, CR) ``text[start:stop]`` holds."""
    return (text.count('\n', start, stop) + text.count('\r', start, stop)
            - text.count('\r\n', start, stop))


def _records(text: str) -> Iterator[_Record]:
    """The CSV records of a text (strict quoting), blank lines skipped.

    A record that is malformed, or longer than :data:`MAX_LINE_CHARS`, has no cells, and
    reading goes on at its next line: a stray quote loses that one line (what it would open
    is read line by line), and no record is read for longer than the cap, so that the whole
    text is read in time about linear in its size."""
    feed = _Feed(text)
    reader = csv.reader(feed.lines(), strict=True)
    while True:
        feed.at_start = True
        problem = 'malformed CSV'
        try:
            cells: list[str] | None = next(reader)
        except StopIteration:
            if not feed.over:
                return
            cells = None
        except csv.Error as exc:
            cells = None
            problem = f'malformed CSV ({exc}'
            if feed.line - feed.start_line > 1:
                problem += f' on line {feed.line - 1}, in a quoted field from this line'
            problem += ')'
        start, line = feed.start, feed.start_line
        if cells is not None:
            end = feed.pos
            yield _Record(line, text[start:_body_end(text[max(start, end - 2):end], end)],
                          cells)
            continue
        first_end = _line_end(text, start)
        if feed.over:
            if feed.line > line:
                problem = (f'a record of over {MAX_LINE_CHARS} characters (a quoted field '
                           f'from this line is still open on line {feed.line})')
            else:
                problem = (f'{_body_end(text[start:first_end], first_end) - start} '
                           f'characters, at most {MAX_LINE_CHARS}')
            record = _Record(line, text[start:start + MAX_LINE_CHARS], None, problem, True)
        else:
            record = _Record(line, text[start:_body_end(text[start:first_end], first_end)],
                             None, problem)
        # Go on at the next line, with a reader of its own (this one may have ended).
        feed.pos, feed.line, feed.over = first_end, line + 1, False
        reader = csv.reader(feed.lines(), strict=True)
        yield record


def _line_end(text: str, start: int) -> int:
    """Where the line from ``start`` ends (after its line end)."""
    match = _LINE.match(text, start)  # it always matches
    return len(text) if match is None else match.end()


def _bad_byte(text: str) -> str | None:
    """``not UTF-8 (byte N)`` for the first byte of a record's text that is not UTF-8
    (N: its offset in the record, 0-based), None where every byte is."""
    bad = _BAD_BYTE.search(text)
    if bad is None:
        return None
    return f"not UTF-8 (byte {len(text[:bad.start()].encode('utf-8', 'surrogateescape'))})"


def _entry(record: _Record, index: int, header: list[str],
           valid_times: Sequence[datetime | None], default_tas_mps: float,
           table: Mapping[str, Mapping[str, Any]] | None, first_line: dict[str, int],
           forecast_id: str | None = None) -> Entry:
    """One data record as a Flight or a Refused."""
    line = record.line
    row: dict[str, str] | None = None  # the cells, once they are read

    def refused(message: str, flight_id: str | None = None) -> Refused:
        return Refused(index, line, flight_id, f'line {line}: {message}', row)

    def refused_as(message: str, flight_id: str | None) -> Refused:
        """Refused with its flight id (an error document), which it then owns, unless an
        earlier record owns it."""
        if flight_id is None:
            return refused(message)
        if flight_id in first_line:
            return refused(f'{message}; flight_id {flight_id!r} is on line '
                           f'{first_line[flight_id]} already')
        first_line[flight_id] = line
        return refused(message, flight_id)

    if record.too_long:
        return refused_as(record.problem or '', _id_of(_first_cells(record.text), header,
                                                       complete=True))
    bad = _bad_byte(record.text)
    if bad is not None:
        return refused_as(bad, None if record.cells is None else _id_of(record.cells, header))
    if record.cells is None:
        return refused(record.problem or 'malformed CSV')
    cells = record.cells
    if len(cells) != len(header):
        return refused_as(f'{len(cells)} fields, expected {len(header)} ({",".join(header)})',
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
                  origin=row['origin'], destination=row['destination'], departure=departure,
                  aircraft=row.get('aircraft', ''), tas_given=bool(tas_text))


def _first_cells(text: str) -> list[str]:
    """The fields of the start of a record cut short (a quoted field left open there is
    closed), [] where even they are malformed; the last one may be cut."""
    for tail in ('', '"'):
        try:
            return next(csv.reader([s for s in _LINE.findall(text + tail) if s], strict=True))
        except csv.Error:
            continue
        except StopIteration:
            break
    return []


def _id_of(cells: list[str], header: list[str], complete: bool = False) -> str | None:
    """The flight id of a record that is refused before its fields are read, if it can be
    told (``complete``: only from a field that is followed by another, of a record cut
    short)."""
    at = header.index('flight_id')
    if at < len(cells) - complete:
        value = cells[at].strip()
        if value and len(value) <= 256 and value.isprintable():
            return value
    return None
