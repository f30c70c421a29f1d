"""Fleet planning: every flight of a day on one forecast, in one process or on a Dask cluster,
at the forecast's one valid time or in time across several.

``interval_planner fleet --synthetic --flights flights.csv -o results.jsonl`` reads a CSV of
flights, plans each one and writes one TrajectoryInterval document per line, in input order.

The library parts, usable without the command line:

- :func:`read_flights` reads and checks the CSV: one :class:`Flight` per good line, one
  :class:`Refused` (line number and reason) per bad one, in input order;
  :func:`resolve_airport` turns an ICAO code (through the ``airportsdata`` package) or a
  ``lat,lon`` text into a position.
- :class:`FleetPlanner` plans flights on one forecast. Flights that leave the same grid node
  in the same direction at the same TAS (and the same ground-speed model and members choice)
  share their sweeps: a layered Bellman sweep gives the earliest arrival at every node of
  every column it passes, so one sweep to the farthest destination column serves every such
  flight, each backtracked from its own destination; the results are those of
  :func:`interval_planner.planner.plan` to the bit (tested). The fine-grid winds are
  interpolated once per forecast.
- :class:`TimedFleetPlanner` plans flights in time (4-D) on a forecast of several valid
  times, each from its own ``departure`` (required there, and within the valid times),
  through :func:`interval_planner.jobs.plan_request`, the planner node's job: one flight at
  a time. :func:`fleet_planner` picks the engine by the number of valid times.
- :func:`plan_fleet` runs a list of entries through an engine, in-process (the default) or on
  Dask (:class:`DaskPlanner`), and yields one :class:`Outcome` per entry, in input order, as
  soon as it and every entry before it are done.
- :class:`DaskPlanner` connects to a Dask scheduler (or starts a local cluster of worker
  processes on 127.0.0.1), sends what depends on the forecast to every worker once per
  forecast (a worker plugin, so a worker that joins later or replaces a dead one gets it too;
  every valid time of a forecast in time), and plans batches of flights. (The planner node
  plans one request at a time on a cluster through :mod:`interval_planner.executor`.)

Dask (``distributed``) is imported only when a :class:`DaskPlanner` is made.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import re
import sys
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path as FilePath
from typing import Any, TextIO

import numpy as np

from grey_quant import IntervalSeries, WindIntervals, quantify_series
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.executor import MAX_TIMEOUT_S, MIN_TIMEOUT_S, scheduler_address_problem
from interval_planner.jobs import PlannerCache, plan_request
from interval_planner.planner import (
    MPS_PER_KT,
    Path,
    Planner,
    PlannerConfig,
    Route,
    TrajectoryInterval,
    result_settings,
    sweep_channels,
)
from interval_planner.settings import BY_FIELD, add_method_options, config_kwargs
from interval_planner.wire import PlanRequest, encode_result, error_doc, forecast_info
from msgs_json import MessageError, encode
from wind_ingest import ForecastSeries, WindEnsemble
from wind_ingest.series import departure_outside, iso_z, times_listing

__all__ = ['DaskPlanner', 'FleetError', 'FleetPlanner', 'FleetSummary', 'Flight', 'Outcome',
           'Refused', 'TimedFleetPlanner', 'add_fleet_arguments', 'fleet_planner', 'plan_fleet',
           'read_flights', 'resolve_airport', 'run_fleet_command']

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


class FleetError(PlannerError):
    """A flights file or an engine that cannot be used at all (one line, exit 2)."""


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


def _parse_departure(text: str, valid_times: Sequence[datetime | None]
                     ) -> tuple[datetime | None, str | None]:
    """The departure of a cell (None where empty) and why it is refused (None: accepted).

    One valid time (or none known): empty or that time. Several: required, and within
    the first .. last valid time (the flight is planned in time from it).
    """
    several = len(valid_times) > 1
    if not text:
        if several:
            return None, (f'departure is empty: the forecast has {len(valid_times)} valid '
                          f'times, {_covers(valid_times)}, and each flight is planned in time '
                          'from its departure (give one in that range)')
        return None, None
    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        return None, f'departure {text!r} is no ISO 8601 time'
    if when.tzinfo is None:
        return None, (f'departure {text!r} has no time zone (write e.g. '
                      f'{text}Z or {text}+00:00)')
    if several:
        problem = departure_outside(valid_times, when)
        return (None, problem) if problem is not None else (when, None)
    valid_time = valid_times[0] if valid_times else None
    if valid_time is None:
        return None, (f'departure {text!r}: the forecast has no valid time to check it '
                      'against (leave departure empty)')
    if when != valid_time:
        return None, (f'departure {when.astimezone(UTC).isoformat()} is not the '
                      f"forecast's valid time {valid_time.astimezone(UTC).isoformat()}: "
                      'this forecast has one time, so flights are planned at that time only '
                      '(leave departure empty or give that time)')
    return when, None


def _covers(valid_times: Sequence[datetime | None]) -> str:
    """``first .. last`` of a forecast's valid times (:func:`iso_z`)."""
    return f'{iso_z(valid_times[0])} .. {iso_z(valid_times[-1])}'


def read_flights(source: str | os.PathLike | bytes,
                 valid_time: datetime | Sequence[datetime | None] | None = None,
                 default_tas_mps: float = BY_FIELD['tas_mps'].default_si,
                 table: Mapping[str, Mapping[str, Any]] | None = None
                 ) -> tuple[list[Entry], list[str]]:
    """The entries of a flights CSV file, in input order, and notes about the file.

    Parameters
    ----------
    source : path or bytes
        The file (UTF-8, a header line, one flight per line; ``origin`` and ``destination``
        as ICAO codes or quoted ``"lat,lon"``), or its bytes.
    valid_time : datetime or sequence of datetime, optional
        The forecast's valid time, or its valid times (increasing). One time: a
        ``departure`` must be empty or this time. Several: every flight needs a
        ``departure`` within the first .. last of them (it is planned in time from it); an
        empty one, or one outside, is refused with the covered range.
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
                              table, first_line))
    return entries, notes


def _entry(raw: bytes, line: int, index: int, header: list[str],
           valid_times: Sequence[datetime | None], default_tas_mps: float,
           table: Mapping[str, Mapping[str, Any]] | None, first_line: dict[str, int]) -> Entry:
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
    departure, problem = _parse_departure(row.get('departure', ''), valid_times)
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


# ---------------------------------------------------------------- planning --------------


@dataclass(frozen=True)
class Outcome:
    """What became of one entry: its document line (or None), status and where it ran."""

    index: int
    line: int
    flight_id: str | None
    #: 'ok', 'error' (could not be planned) or 'refused' (bad input line).
    status: str
    #: The TrajectoryInterval document, compact JSON, validated; None without an id.
    text: str | None
    error: str | None = None
    #: Compute time of this flight [s] (its share of the sweeps it shared).
    compute_s: float = 0.0
    #: The Dask worker that planned it ('' in-process).
    worker: str = ''
    #: (members inside [T_lo, T_hi], members) when members were planned.
    coverage: tuple[int, int] | None = None


@dataclass
class _Payload:
    """What a worker needs to plan on one forecast (sent once per worker): one valid time's
    intervals and ensemble, or every valid time's (a series, planned in time)."""

    intervals: WindIntervals | IntervalSeries
    config: PlannerConfig
    ensemble: WindEnsemble | ForecastSeries | None
    forecast: dict
    threads: int | None = None


def flight_config(config: PlannerConfig, flight: Flight) -> PlannerConfig:
    """``config`` with a flight's TAS and, where it says, its ground-speed model."""
    changes: dict[str, Any] = {'tas_mps': float(flight.tas_mps)}
    if flight.ground_speed is not None:
        changes['ground_speed'] = flight.ground_speed
    return dataclasses.replace(config, **changes)


class FleetPlanner:
    """Plans flights on one forecast and planning grid: the :class:`Planner` and its tables,
    the intervals, the ensemble (for members) and the fine-grid winds, built once.

    Parameters
    ----------
    intervals : WindIntervals
    config : PlannerConfig
        Grid settings and ground-speed model; each flight brings its TAS.
    ensemble : WindEnsemble, optional
        Needed for flights that plan members.
    forecast : dict, optional
        The results' ``forecast`` field (default: :func:`forecast_info` of the ensemble, or
        of the intervals).
    planner : Planner, optional
        One built for this wind grid and these grid settings, to reuse.
    """

    #: Flights from one node share their sweeps: batches are sweep groups.
    shares_sweeps = True

    def __init__(self, intervals: WindIntervals, config: PlannerConfig | None = None,
                 ensemble: WindEnsemble | None = None, forecast: dict | None = None,
                 planner: Planner | None = None):
        config = PlannerConfig() if config is None else config
        self.intervals = intervals
        self.config = config
        self.ensemble = ensemble
        self.forecast = forecast if forecast is not None else forecast_info(
            ensemble if ensemble is not None else intervals)
        if planner is None:
            planner = Planner(intervals.lat_deg, intervals.lon_deg, config)
        elif not planner.accepts(intervals.lat_deg, intervals.lon_deg):
            raise ParameterError('planner was built for another wind grid')
        self.planner = planner.for_config(config)
        if ensemble is not None and not self.planner.accepts(ensemble.lat_deg,
                                                             ensemble.lon_deg):
            raise ParameterError(f'ensemble grid {ensemble.shape[1:]} differs from the '
                                 f'intervals grid {intervals.east_lo_mps.shape}')
        geometry = self.planner.geometry
        k = geometry.fanout
        #: Links to the next column only, families in offset order: backtracked together.
        self._one_column = (bool(np.all(geometry.span == 1))
                            and np.array_equal(geometry.offset, np.arange(-k, k + 1)))
        self._fine: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._lock = threading.Lock()
        self._zero = np.zeros_like(intervals.east_mean_mps)
        #: The members' winds, one (north, east) view each, made once: the fine-field cache
        #: is keyed by these arrays.
        self._members = ([] if ensemble is None else
                         [(ensemble.north_mps[m], ensemble.east_mps[m])
                          for m in range(ensemble.n_members)])
        # Every flight needs the interval, mean and zero winds on the fine grid: made now,
        # with the tables (start-up: half a second on the paper grid), not by the first
        # flight's plan.
        for bound in self._interval_bounds():
            for coarse in bound[:4]:
                self._fine_field(coarse)

    def _fine_field(self, coarse: np.ndarray) -> np.ndarray:
        """``coarse`` interpolated to the whole fine grid ``[n_cols, n_rows]`` float32 (once;
        float32 as the sweep's winds are, so a sign change later rounds the same). Only the
        planner's own arrays come here (intervals, zero, member views), so the cache holds
        at most 7 fields plus 2 per member."""
        key = id(coarse)
        with self._lock:
            hit = self._fine.get(key)
        if hit is None:
            hit = (coarse, self.planner.shepard.apply(coarse).astype(np.float32))
            with self._lock:
                self._fine[key] = hit
        return hit[1]

    def _winds(self, route: Route, bounds: list[tuple[np.ndarray, np.ndarray, np.ndarray,
                                                      np.ndarray, bool]]) -> np.ndarray:
        """:meth:`Planner.sweep_winds` from the cached fine fields: bounds are
        (north_lo, north_hi, east_lo, east_hi, fast)."""
        cols = route.cols
        out = np.empty((len(bounds), cols.size, 4, self.planner.grid.lat.size), np.float32)
        sign = np.float32(1.0 if route.eastbound else -1.0)
        for b, (n_lo, n_hi, e_lo, e_hi, fast) in enumerate(bounds):
            for ch, coarse in enumerate(sweep_channels(n_lo, n_hi, e_lo, e_hi, fast,
                                                       route.eastbound)):
                values = self._fine_field(coarse)[cols]
                out[b, :, ch, :] = values if ch < 2 else sign * values
        return out

    def _interval_bounds(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                             bool]]:
        iv, zero = self.intervals, self._zero
        return [(iv.north_lo_mps, iv.north_hi_mps, iv.east_lo_mps, iv.east_hi_mps, True),
                (iv.north_lo_mps, iv.north_hi_mps, iv.east_lo_mps, iv.east_hi_mps, False),
                (iv.north_mean_mps, iv.north_mean_mps, iv.east_mean_mps, iv.east_mean_mps,
                 True),
                (zero, zero, zero, zero, True)]

    def config_for(self, flight: Flight) -> PlannerConfig:
        """The configuration of one flight: its TAS and ground-speed model."""
        return flight_config(self.config, flight)

    def plan(self, flights: Sequence[Flight], members: bool = False
             ) -> list[TrajectoryInterval | PlannerError]:
        """Plan flights, sharing the sweeps of those that can; one result or error each,
        in the order given (``members``: the default of flights whose ``members`` is None).
        """
        out: list[TrajectoryInterval | PlannerError | None] = [None] * len(flights)
        groups: dict[tuple, list[int]] = {}
        routes: dict[int, Route] = {}
        for i, flight in enumerate(flights):
            try:
                config = self.config_for(flight)
                planner = self.planner.for_config(config)
                route = planner.route(flight.origin_deg, flight.destination_deg)
                want = members if flight.members is None else flight.members
                if want and self.ensemble is None:
                    raise ParameterError('members asked for, but this forecast was prepared '
                                         'without its ensemble')
            except PlannerError as exc:
                out[i] = exc
                continue
            routes[i] = route
            key = (route.origin_row, route.origin_col, route.eastbound, config, want)
            groups.setdefault(key, []).append(i)
        for (_, _, _, config, want), members_of in groups.items():
            for i, result in zip(members_of, self._plan_group(
                    [flights[i] for i in members_of], [routes[i] for i in members_of], config,
                    want), strict=True):
                out[i] = result
        assert all(r is not None for r in out)
        return [r for r in out if r is not None]

    def _plan_group(self, flights: list[Flight], routes: list[Route], config: PlannerConfig,
                    members: bool) -> list[TrajectoryInterval | PlannerError]:
        """Flights from one node, one way, one configuration: one sweep per bound to the
        farthest destination column, each flight backtracked from its destination."""
        planner = self.planner.for_config(config)
        first = routes[0]
        far = (max if first.eastbound else min)(r.dest_col for r in routes)
        sweep_route = Route(first.origin_row, first.origin_col, first.dest_row, far)
        bounds = self._interval_bounds()
        fast = np.array([b[4] for b in bounds])
        cost, pred_row, pred_span = self._sweep(planner, sweep_route, bounds, fast)
        paths = self._paths(planner, routes, cost, pred_row, pred_span)
        member_paths: list[list[Path]] = [[] for _ in routes]
        if members:
            assert self.ensemble is not None
            ens = self.ensemble
            batch = max(1, _num_threads())
            for start in range(0, ens.n_members, batch):
                chunk = [(north, north, east, east, True) for north, east in
                         self._members[start:start + batch]]
                cost, pred_row, pred_span = self._sweep(planner, sweep_route, chunk,
                                                        np.ones(len(chunk), np.bool_))
                for j, found in enumerate(self._paths(planner, routes, cost, pred_row,
                                                      pred_span)):
                    if isinstance(paths[j], PlannerError):
                        continue
                    if isinstance(found, PlannerError):
                        paths[j] = found
                    else:
                        member_paths[j] += found
        results: list[TrajectoryInterval | PlannerError] = []
        for flight, route, p, m in zip(flights, routes, paths, member_paths, strict=True):
            if isinstance(p, PlannerError):
                results.append(p)
                continue
            lower, upper, mean, no_wind = p
            results.append(TrajectoryInterval(lower, upper, mean, no_wind,
                                              tuple(m) if members else None,
                                              self._settings(flight, route, config)))
        return results

    def _paths(self, planner: Planner, routes: list[Route], cost: np.ndarray,
               pred_row: np.ndarray, pred_span: np.ndarray
               ) -> list[list[Path] | PlannerError]:
        """Every flight's path of every sweep of a batch ``cost[B, n_cols, n_rows]``: those
        of :meth:`Planner.backtrack`, each flight from its destination node and column.

        With the paper's stencil (links to the next column only) all flights and sweeps are
        backtracked together, one column at a time; otherwise one by one.
        """
        geometry = planner.geometry
        n_batch = cost.shape[0]
        if not self._one_column:
            out: list[list[Path] | PlannerError] = []
            for route in routes:
                n = abs(route.dest_col - route.origin_col) + 1
                try:
                    out.append([planner.backtrack(route, cost[b, :n], pred_row[b, :n],
                                                  pred_span[b, :n]) for b in range(n_batch)])
                except PlannerError as exc:
                    out.append(exc)
            return out
        n_cols = np.array([abs(r.dest_col - r.origin_col) + 1 for r in routes])
        dest = np.array([r.dest_row for r in routes])
        order = np.argsort(-n_cols, kind='stable')  # the longest first: actives are a prefix
        lengths = n_cols[order]
        rows = np.empty((n_batch, len(routes), int(lengths[0])), dtype=np.int64)
        cur = np.repeat(dest[order][None, :], n_batch, axis=0).astype(np.int64)
        batch = np.arange(n_batch)[:, None]
        for k in range(int(lengths[0]) - 1, -1, -1):
            active = int(np.searchsorted(-lengths, -(k + 1), side='right'))
            rows[:, :active, k] = cur[:, :active]
            if k:
                cur[:, :active] = pred_row[batch, k, cur[:, :active]]
        grid = planner.grid
        fanout = geometry.fanout
        found: list[list[Path] | PlannerError | None] = [None] * len(routes)
        for at, j in enumerate(order):
            route, n = routes[j], int(n_cols[j])
            times = cost[:, n - 1, route.dest_row]
            if not np.isfinite(times).all():
                b = int(np.flatnonzero(~np.isfinite(times))[0])
                try:  # raises its UnreachableError, with the reason
                    planner.backtrack(route, cost[b, :n], pred_row[b, :n], pred_span[b, :n])
                except PlannerError as exc:
                    found[j] = exc
                    continue
            lon = grid.lon[route.cols]
            paths = []
            for b in range(n_batch):
                path_rows = rows[b, at, :n]
                links = np.diff(path_rows) + fanout
                distance_m = float(geometry.dist_m[links, path_rows[1:]]
                                   .astype(np.float64).sum())
                paths.append(Path(float(times[b]), distance_m, grid.lat[path_rows], lon,
                                  path_rows, cost[b, np.arange(n), path_rows]))
            found[j] = paths
        assert all(f is not None for f in found)
        return [f for f in found if f is not None]

    def _sweep(self, planner: Planner, route: Route, bounds: list, fast: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return planner.sweep_tables(route, self._winds(route, bounds), fast)

    def _settings(self, flight: Flight, route: Route, config: PlannerConfig) -> dict:
        """The ``settings`` of a result, as :func:`plan` writes them (a fleet plans on the
        forecast's grid whole: no window)."""
        return result_settings(self.planner.for_config(config), route, self.intervals,
                               (flight.origin_deg, flight.destination_deg))

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 worker: str = '') -> list[Outcome]:
        """:meth:`plan` as outcomes with their validated document lines."""
        started = time.perf_counter()
        results = self.plan(flights, members)
        share = (time.perf_counter() - started) / max(1, len(flights))
        return _outcomes(flights, results, [share] * len(flights), self.forecast,
                         self.intervals.forecast_id, worker)


class TimedFleetPlanner:
    """Plans flights in time (4-D) on a forecast of several valid times, each from its own
    departure, through :func:`interval_planner.jobs.plan_request` (the planner node's job):
    one plan per flight, the planners (link tables, Shepard weights) built once per grid.

    Flights that leave one node at one TAS and one departure could share a sweep in time
    too, but :func:`plan_request` plans one destination, so each flight is planned on its
    own (the results are :func:`plan_request`'s, tested).

    Parameters
    ----------
    intervals : IntervalSeries
        Every valid time's intervals (:func:`grey_quant.quantify_series`), two steps or more.
    config : PlannerConfig
        Grid settings and ground-speed model; each flight brings its TAS.
    ensemble : ForecastSeries, optional
        Needed for flights that plan members.
    forecast : dict, optional
        The results' ``forecast`` field (default: :func:`forecast_info` of the ensemble, or
        of the intervals; it lists the valid times).
    """

    #: Flights are planned one by one: batches are runs of the input, not sweep groups.
    shares_sweeps = False

    def __init__(self, intervals: IntervalSeries, config: PlannerConfig | None = None,
                 ensemble: ForecastSeries | None = None, forecast: dict | None = None):
        if intervals.n_steps < 2:
            raise ParameterError(f'{intervals.n_steps} valid time: a forecast of one valid '
                                 'time is planned by FleetPlanner')
        if ensemble is not None and ensemble.valid_times != intervals.valid_times:
            raise ParameterError(f'the ensemble has valid times '
                                 f'{times_listing(ensemble.valid_times)}, the intervals '
                                 f'{times_listing(intervals.valid_times)}')
        self.intervals = intervals
        self.config = PlannerConfig() if config is None else config
        self.ensemble = ensemble
        self.forecast = forecast if forecast is not None else forecast_info(
            ensemble if ensemble is not None else intervals)
        self.planners = PlannerCache()

    @property
    def valid_times(self) -> list[datetime | None]:
        return self.intervals.valid_times

    def config_for(self, flight: Flight) -> PlannerConfig:
        """The configuration of one flight: its TAS and ground-speed model."""
        return flight_config(self.config, flight)

    def plan_one(self, flight: Flight, members: bool = False) -> TrajectoryInterval:
        """One flight in time from its departure (``members``: the default where the
        flight's ``members`` is None).

        Raises
        ------
        PlannerError
            No departure, one outside the forecast, members without an ensemble, or what
            :func:`plan_request` refuses; the message says why.
        """
        want = members if flight.members is None else flight.members
        if want and self.ensemble is None:
            raise ParameterError('members asked for, but this forecast was prepared '
                                 'without its ensemble')
        if flight.departure is None:
            raise ParameterError(f'no departure: the forecast has {self.intervals.n_steps} '
                                 f'valid times, {_covers(self.valid_times)}, and each flight '
                                 'is planned in time from its departure')
        request = PlanRequest(flight.flight_id, flight.origin_deg, flight.destination_deg,
                              tas_mps=float(flight.tas_mps), members=want, standing=False,
                              ground_speed=flight.ground_speed,
                              departure_time=flight.departure)
        return plan_request(request, self.intervals, self.config_for(flight),
                            self.ensemble if want else None, self.planners)

    def plan(self, flights: Sequence[Flight], members: bool = False
             ) -> list[TrajectoryInterval | PlannerError]:
        """Plan flights one by one; one result or error each, in the order given."""
        return [r for r, _ in self._plan_timed(flights, members)]

    def _plan_timed(self, flights: Sequence[Flight], members: bool
                    ) -> list[tuple[TrajectoryInterval | PlannerError, float]]:
        out: list[tuple[TrajectoryInterval | PlannerError, float]] = []
        for flight in flights:
            started = time.perf_counter()
            result: TrajectoryInterval | PlannerError
            try:
                result = self.plan_one(flight, members)
            except PlannerError as exc:
                result = exc
            out.append((result, time.perf_counter() - started))
        return out

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 worker: str = '') -> list[Outcome]:
        """:meth:`plan` as outcomes with their validated document lines (each flight's
        ``compute_s`` its own plan's)."""
        timed = self._plan_timed(flights, members)
        return _outcomes(flights, [r for r, _ in timed], [t for _, t in timed],
                         self.forecast, self.intervals.forecast_id, worker)


Engine = FleetPlanner | TimedFleetPlanner


def fleet_planner(intervals: WindIntervals | IntervalSeries, config: PlannerConfig | None = None,
                  ensemble: WindEnsemble | ForecastSeries | None = None,
                  forecast: dict | None = None) -> Engine:
    """The engine for a forecast: :class:`FleetPlanner` (shared sweeps, at the one valid
    time) for one valid time, :class:`TimedFleetPlanner` (in time, flight by flight) for
    several."""
    if isinstance(intervals, IntervalSeries):
        if intervals.n_steps > 1:
            if ensemble is not None and not isinstance(ensemble, ForecastSeries):
                raise ParameterError('a forecast of several valid times needs its ensemble '
                                     'as a ForecastSeries')
            return TimedFleetPlanner(intervals, config, ensemble, forecast)
        intervals = intervals.first
    if isinstance(ensemble, ForecastSeries):
        if len(ensemble.steps) > 1:
            raise ParameterError('one valid time of intervals, several of the ensemble')
        ensemble = ensemble.first
    return FleetPlanner(intervals, config, ensemble, forecast)


def _outcomes(flights: Sequence[Flight], results: Sequence[TrajectoryInterval | PlannerError],
              compute_s: Sequence[float], forecast: dict, forecast_id: str,
              worker: str) -> list[Outcome]:
    """Results as outcomes with their validated document lines."""
    out = []
    for flight, result, share in zip(flights, results, compute_s, strict=True):
        if isinstance(result, PlannerError):
            doc = error_doc(flight.flight_id, forecast_id, str(result))
            out.append(Outcome(flight.index, flight.line, flight.flight_id, 'error',
                               encode(doc), str(result), share, worker))
            continue
        try:
            text = encode_result(result, flight.flight_id, forecast, compute_s=share)
        except MessageError as exc:  # a result the contract refuses: report, go on
            text = encode(error_doc(flight.flight_id, forecast_id, str(exc)))
            out.append(Outcome(flight.index, flight.line, flight.flight_id, 'error', text,
                               str(exc), share, worker))
            continue
        out.append(Outcome(flight.index, flight.line, flight.flight_id, 'ok', text, None,
                           share, worker, result.coverage))
    return out


def _num_threads() -> int:
    from numba import get_num_threads
    return int(get_num_threads())


def _set_threads(threads: int | None) -> None:
    """Numba threads of the calling thread, at most what numba was started with."""
    if threads is None:
        return
    import numba
    most = int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]
    numba.set_num_threads(max(1, min(int(threads), most)))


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
               dask: DaskPlanner | None = None, members: bool = False,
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


# ---------------------------------------------------------------- Dask ------------------

#: On a worker: the forecasts it was given (key -> payload) and their planners, built once.
_PAYLOADS: dict[str, _Payload] = {}
_PLANNERS: dict[str, Engine] = {}
#: Planners built in this process, by forecast key (once per worker and forecast).
BUILDS: Counter = Counter()
_WORKER_LOCK = threading.Lock()


def _worker_planner(key: str) -> Engine:
    """The engine of forecast ``key`` on this worker (:func:`fleet_planner`), built on first
    use."""
    with _WORKER_LOCK:
        planner = _PLANNERS.get(key)
        if planner is None:
            payload = _PAYLOADS.get(key)
            if payload is None:
                raise FleetError(f'forecast {key} was not prepared on this worker')
            planner = fleet_planner(payload.intervals, payload.config, payload.ensemble,
                                    payload.forecast)
            _PLANNERS[key] = planner
            BUILDS[key] += 1
        return planner


def _builds() -> dict[str, int]:
    return dict(BUILDS)


def _worker_address() -> str:
    from distributed import get_worker
    return str(get_worker().address)


def _plan_batch(key: str, flights: list[Flight], members: bool) -> list[Outcome]:
    """The task: plan a batch on this worker's planner of forecast ``key``."""
    planner = _worker_planner(key)
    _set_threads(_PAYLOADS[key].threads)
    return planner.outcomes(flights, members, worker=_worker_address())


def _warm(key: str) -> tuple[str, int, int]:
    """The task run once per worker by :meth:`DaskPlanner.prepare`: build the planner, load
    the kernels; returns (worker address, pid, numba threads)."""
    from interval_planner.planner import warm_up

    planner = _worker_planner(key)
    _set_threads(_PAYLOADS[key].threads)
    warm_up()
    if not planner.shares_sweeps:
        _warm_up_in_time()
    return _worker_address(), os.getpid(), _num_threads()


def _warm_up_in_time() -> None:
    """Load (or compile) the kernels of planning in time, on a tiny two-step problem."""
    from interval_planner.timed import plan_in_time

    lat, lon = np.array([0.0, 1.0]), np.array([0.0, 1.0, 2.0])
    zero = np.zeros((2, 3))
    steps = [WindIntervals(lat, lon, zero, zero, zero, zero, zero, zero, 'hull', None, 1)
             for _ in range(2)]
    plan_in_time(steps, [0.0, 3600.0], (0.0, 0.0), (1.0, 2.0),
                 PlannerConfig(fanout=1, dlat_deg=0.5, dlon_deg=0.5))


_plugin_class: type | None = None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else 'no answer'


def _forecast_plugin_class() -> type:
    """The worker plugin that hands a forecast to each worker (made on first use, so that
    this module imports without Dask)."""
    global _plugin_class
    if _plugin_class is None:
        from distributed.diagnostics.plugin import WorkerPlugin

        class ForecastPlugin(WorkerPlugin):
            """Holds one forecast's payload; each worker, also one that joins later, keeps a
            copy under the forecast's key until the plugin is unregistered."""

            def __init__(self, key: str, payload: _Payload):
                self.key = key
                self.payload = payload
                self.name = f'interval_planner-forecast-{key}'

            def setup(self, worker: Any) -> None:
                with _WORKER_LOCK:
                    _PAYLOADS[self.key] = self.payload

            def teardown(self, worker: Any) -> None:
                with _WORKER_LOCK:
                    _PAYLOADS.pop(self.key, None)
                    _PLANNERS.pop(self.key, None)

        ForecastPlugin.__module__ = __name__
        ForecastPlugin.__qualname__ = '_ForecastPlugin'
        _plugin_class = ForecastPlugin
    return _plugin_class


def __getattr__(name: str) -> Any:  # workers unpickle the plugin class by this name
    if name == '_ForecastPlugin':
        return _forecast_plugin_class()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


class DaskPlanner:
    """Plans on a Dask cluster: an existing one (``scheduler``), or a local cluster of worker
    processes on 127.0.0.1 (``workers``).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler, ``tcp://HOST:PORT``.
    workers : int, optional
        Without ``scheduler``: start a LocalCluster of this many worker processes (one task
        thread each) on 127.0.0.1, closed with this object.
    threads_per_worker : int, optional
        Numba threads of each worker's plans (None: numba's default, every core; a local
        cluster's workers get ``NUMBA_NUM_THREADS`` set to it).
    timeout_s : float
        How long to try to reach the scheduler [s].
    retries : int
        Re-runs of a task that raised (a task of a lost worker is re-run by the scheduler
        anyway, up to its ``allowed-failures``).
    keep_forecasts : int
        Forecasts kept on the workers; preparing one more releases the oldest.

    Raises
    ------
    FleetError
        The scheduler cannot be reached, or the cluster cannot be started (one line).
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 threads_per_worker: int | None = None, timeout_s: float = 10.0,
                 retries: int = 2, keep_forecasts: int = 2):
        if (scheduler is None) == (workers is None):
            raise ParameterError('DaskPlanner needs a scheduler address or a number of '
                                 'workers, not both')
        if workers is not None and workers < 1:
            raise ParameterError(f'workers={workers}, expected >= 1')
        if threads_per_worker is not None and threads_per_worker < 1:
            raise ParameterError(f'threads_per_worker={threads_per_worker}, expected >= 1')
        if not MIN_TIMEOUT_S <= timeout_s <= MAX_TIMEOUT_S:
            raise ParameterError(f'timeout_s={timeout_s!r}, expected {MIN_TIMEOUT_S:g} to '
                                 f'{MAX_TIMEOUT_S:g} s')
        import logging

        from distributed import Client, LocalCluster

        self.threads_per_worker = threads_per_worker
        self.retries = retries
        self.keep_forecasts = max(1, keep_forecasts)
        self.cluster: Any = None
        self._forecasts: list[str] = []
        self._configs: dict[str, PlannerConfig] = {}
        #: Forecast key -> planned in time (several valid times).
        self._in_time: dict[str, bool] = {}
        self.forecast_id = ''
        self.startup_s = 0.0
        started = time.perf_counter()
        if scheduler is None:
            env = ({'NUMBA_NUM_THREADS': str(threads_per_worker)}
                   if threads_per_worker is not None else {})
            try:
                self.cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    host='127.0.0.1', dashboard_address='127.0.0.1:0', env=env,
                    silence_logs=logging.ERROR)
            except (OSError, TimeoutError, RuntimeError) as exc:  # Runtime: a worker failed
                raise FleetError(f'cannot start a local Dask cluster of {workers} workers: '
                                 f'{type(exc).__name__}: {_first_line(exc)}') from None
            address = str(self.cluster.scheduler_address)
        else:
            problem = scheduler_address_problem(scheduler)
            if problem is not None:
                raise FleetError(f'--scheduler {scheduler!r}: {problem}')
            address = scheduler
        self._address = address
        try:
            self.client = Client(address, timeout=timeout_s, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:  # Value: an address Dask refuses
            self.close()
            raise FleetError(f'cannot reach the Dask scheduler at {address} within '
                             f'{timeout_s:g} s ({type(exc).__name__}: {_first_line(exc)})') \
                from None
        if workers is not None:
            try:
                self.client.wait_for_workers(workers, timeout=max(60.0, timeout_s))
            except (OSError, TimeoutError) as exc:
                self.close()
                raise FleetError(f'the local Dask cluster did not start {workers} workers: '
                                 f'{type(exc).__name__}: {_first_line(exc)}') from None
        self.startup_s = time.perf_counter() - started

    @property
    def address(self) -> str:
        """The scheduler's address."""
        return self._address

    def worker_pids(self) -> dict[str, int]:
        """Process id of each worker, by worker address."""
        return {str(k): int(v) for k, v in self.client.run(os.getpid).items()}

    def worker_builds(self) -> dict[str, dict[str, int]]:
        """Planners each worker built, by forecast key (1 each: once per forecast)."""
        return {str(k): v for k, v in self.client.run(_builds).items()}

    def prepare(self, intervals: WindIntervals | IntervalSeries,
                config: PlannerConfig | None = None,
                ensemble: WindEnsemble | ForecastSeries | None = None,
                forecast: dict | None = None, warm: bool = True) -> str:
        """Send a forecast to every worker (once each; workers that join later get it when
        they join) and, with ``warm``, build its planner and load the kernels on each worker
        now; return its key (new plans use the forecast prepared last).

        A series of several valid times (``intervals`` an IntervalSeries, ``ensemble`` a
        ForecastSeries) is planned in time (:class:`TimedFleetPlanner`); a series of one is
        sent as that one valid time's intervals and ensemble.
        """
        config = PlannerConfig() if config is None else config
        if isinstance(intervals, IntervalSeries) and intervals.n_steps == 1:
            intervals = intervals.first
        if isinstance(ensemble, ForecastSeries) and isinstance(intervals, WindIntervals):
            if len(ensemble.steps) > 1:
                raise ParameterError('one valid time of intervals, several of the ensemble')
            ensemble = ensemble.first
        if forecast is None:
            forecast = forecast_info(ensemble if ensemble is not None else intervals)
        key = f'{intervals.forecast_id}-{uuid.uuid4().hex[:12]}'
        payload = _Payload(intervals, config, ensemble, forecast, self.threads_per_worker)
        plugin = _forecast_plugin_class()(key, payload)
        self.client.register_plugin(plugin, name=plugin.name)
        self._forecasts.append(key)
        self._configs[key] = config
        self._in_time[key] = isinstance(intervals, IntervalSeries)
        self.forecast_id = intervals.forecast_id
        while len(self._forecasts) > self.keep_forecasts:
            self.release(self._forecasts[0])
        if warm:
            self.warm(key)
        return key

    def warm(self, key: str | None = None) -> list[tuple[str, int, int]]:
        """Build the planner of forecast ``key`` on every worker now; (address, pid, numba
        threads) of each."""
        key = key or self._forecasts[-1]
        futures = [self.client.submit(_warm, key, workers=[w], allow_other_workers=False,
                                      pure=False, key=f'warm-{key}-{w}')
                   for w in self.client.scheduler_info()['workers']]
        return list(self.client.gather(futures))

    def release(self, key: str) -> None:
        """Remove forecast ``key`` from the workers."""
        if key in self._forecasts:
            self._forecasts.remove(key)
            self._configs.pop(key, None)
            self._in_time.pop(key, None)
            self.client.unregister_worker_plugin(f'interval_planner-forecast-{key}')

    def _key(self, key: str | None) -> str:
        if key is None:
            if not self._forecasts:
                raise ParameterError('no forecast prepared: call prepare() first')
            return self._forecasts[-1]
        return key

    def submit_batch(self, flights: list[Flight], members: bool = False,
                     key: str | None = None) -> Any:
        """Submit one batch of flights; a Dask future of its list of :class:`Outcome`."""
        return self.client.submit(_plan_batch, self._key(key), flights, members,
                                  pure=False, retries=self.retries)

    def outcomes(self, flights: Sequence[Flight], members: bool = False,
                 batch_size: int = MAX_BATCH, key: str | None = None
                 ) -> Iterator[list[Outcome]]:
        """Plan flights in batches on the cluster; yield each batch's outcomes as it
        completes (a batch whose task failed for good gives an error outcome per flight).
        A forecast in time shares no sweeps: each flight is a task of its own."""
        from distributed import as_completed

        key = self._key(key)
        in_time = self._in_time.get(key, False)  # nothing to share: a task per flight
        todo = batches(flights, 1 if in_time else batch_size, shared=not in_time)
        futures = {self.submit_batch(b, members, key): b for b in todo}
        for future in as_completed(list(futures), loop=self.client.loop):
            batch = futures.pop(future)
            if future.status == 'finished':
                yield future.result()
            else:
                exc = future.exception()
                message = f'the planning task failed: {type(exc).__name__}: {exc}'
                yield [Outcome(f.index, f.line, f.flight_id, 'error',
                               encode(error_doc(f.flight_id, self.forecast_id, message)),
                               message) for f in batch]
            future.release()

    def close(self) -> None:
        """Close the client and, if this object started it, the local cluster."""
        client = getattr(self, 'client', None)
        if client is not None:
            try:
                client.close()
            except Exception:  # noqa: BLE001 - closing what may be gone already
                pass
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def __enter__(self) -> DaskPlanner:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


# ---------------------------------------------------------------- summary and CLI -------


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


def add_fleet_arguments(p: argparse.ArgumentParser) -> None:
    """The ``fleet`` subcommand's options besides the forecast source (cli.py adds that)."""
    p.add_argument('--flights', metavar='CSV', required=True,
                   help='flights file: flight_id,origin,destination,tas_kt[,departure]'
                        '[,members]; origin/destination ICAO codes or "lat,lon"')
    add_method_options(p)
    p.add_argument('--members', action='store_true',
                   help='also plan every member, for flights whose members cell is empty')
    p.add_argument('--output', '-o', metavar='FILE', required=True,
                   help='results: one TrajectoryInterval document per line (- for stdout)')
    engine = p.add_mutually_exclusive_group()
    engine.add_argument('--workers', type=int, metavar='N',
                        help='plan on a local Dask cluster of N worker processes '
                             '(default: in this process)')
    engine.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                        help='plan on the Dask cluster of this scheduler')
    p.add_argument('--threads-per-worker', type=int, metavar='T',
                   help="numba threads of each worker's plans (default: every core; "
                        'in-process: the threads of this process)')
    p.add_argument('--scheduler-timeout', type=float, default=10.0, metavar='S',
                   help=f'how long to try to reach the scheduler [s], {MIN_TIMEOUT_S:g} to '
                        f'{MAX_TIMEOUT_S:g} (default %(default)g)')
    p.add_argument('--batch-size', type=int, default=MAX_BATCH, metavar='N',
                   help='most flights per task, of flights that share sweeps (default '
                        '%(default)s; in time each flight is a task)')
    p.add_argument('--quiet', '-q', action='store_true', help='no progress bar')


def _progress_bar(total: int, quiet: bool, stream: TextIO) -> Any:
    """A tqdm bar with rate and ETA on a terminal; None when quiet or not on a terminal."""
    isatty = getattr(stream, 'isatty', None)
    if quiet or isatty is None or not isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc='planning flights', unit='flight', file=stream,
                dynamic_ncols=True)


def run_fleet_command(args: argparse.Namespace,
                      load: Callable[[], ForecastSeries | WindEnsemble],
                      stderr: TextIO | None = None) -> int:
    """``interval_planner fleet``: 0 when every flight was planned, 1 when some could not be
    planned or were refused (each has its line on stderr, and an error document where it
    has an id); raises FleetError for what stops the whole run (exit 2).

    ``load`` gives the forecast: a series of one valid time is planned at that time with
    shared sweeps (:class:`FleetPlanner`), one of several in time from each flight's
    departure (:class:`TimedFleetPlanner`)."""
    err = sys.stderr if stderr is None else stderr
    for name in ('workers', 'threads_per_worker', 'batch_size'):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise FleetError(f'--{name.replace("_", "-")} {value}: expected >= 1')
    if not MIN_TIMEOUT_S <= args.scheduler_timeout <= MAX_TIMEOUT_S:  # NaN too
        raise FleetError(f'--scheduler-timeout {args.scheduler_timeout:g}: expected '
                         f'{MIN_TIMEOUT_S:g} to {MAX_TIMEOUT_S:g} s')
    try:
        data = FilePath(args.flights).read_bytes()
    except OSError as exc:
        raise FleetError(f'{args.flights}: cannot read the flights file ({exc.strerror})') \
            from None
    config = PlannerConfig(**config_kwargs(vars(args)))
    dask: DaskPlanner | None = None
    if args.workers is not None or args.scheduler is not None:
        dask = DaskPlanner(args.scheduler, args.workers, args.threads_per_worker,
                           timeout_s=args.scheduler_timeout)
    try:
        loaded = load()
        series = loaded if isinstance(loaded, ForecastSeries) else ForecastSeries((loaded,))
        intervals = quantify_series(series, args.quantifier, args.c)
        in_time = intervals.n_steps > 1
        entries, notes = read_flights(data, series.valid_times if in_time
                                      else series.first.valid_time, config.tas_mps)
        for note in notes:
            err.write(f'interval_planner: note: {note}\n')
        for e in entries:
            if isinstance(e, Refused):
                err.write(f'interval_planner: {args.flights}: {e.message}\n')
        started = time.perf_counter()
        planner: Engine | None = None
        if dask is None:
            _set_threads(args.threads_per_worker)
            planner = fleet_planner(intervals, config, series)
            engine = f'in-process, numba threads {_num_threads()}'
        else:
            dask.prepare(intervals, config, series)
            n = len(dask.client.scheduler_info()['workers'])
            engine = (f'Dask at {dask.address}, {n} workers'
                      + (f', numba threads per worker: {args.threads_per_worker}'
                         if args.threads_per_worker else ''))
        if in_time:
            engine += (f'; in time on {intervals.n_steps} valid times '
                       f'{_covers(intervals.valid_times)}')
        summary = FleetSummary(engine, intervals.forecast_id)
        summary.startup_s = time.perf_counter() - started + (dask.startup_s if dask else 0.0)
        bar = _progress_bar(len(entries), args.quiet, err)
        started = time.perf_counter()
        out = sys.stdout if args.output == '-' else open(args.output, 'w', encoding='utf-8')
        try:
            for outcome in plan_fleet(entries, planner, dask, args.members, args.batch_size,
                                      on_done=(lambda _o: bar.update(1)) if bar else None):
                if outcome.text is not None:
                    out.write(outcome.text + '\n')
                summary.add(outcome)
        finally:
            if out is not sys.stdout:
                out.close()
            if bar is not None:
                bar.close()
        summary.planning_s = time.perf_counter() - started
        err.write(summary.table() + '\n')
        return 0 if summary.ok == summary.flights else 1
    except (OSError, TimeoutError) as exc:
        if dask is None or isinstance(exc, FileNotFoundError | PermissionError):
            raise
        raise FleetError(f'the Dask cluster at {dask.address} failed: '
                         f'{type(exc).__name__}: {exc}') from None
    finally:
        if dask is not None:
            dask.close()
