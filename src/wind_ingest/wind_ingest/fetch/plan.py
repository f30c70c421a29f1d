"""What a fetch fetches: the sources, the plan (validated), its parsers, the names of runs in
the watched directory."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from wind_ingest.errors import EnsembleError, FetchError
from wind_ingest.grids import Area
from wind_ingest.times import iso_z, parse_time
from wind_ingest.watch import MARKER_SUFFIX  # the watched directory's marker ending: one rule

#: How far back ``latest`` looks for a published run [h].
LATEST_LOOKBACK_H = 48



@dataclass(frozen=True)
class Source:
    """A forecast source: its client, members, run cycle and longest step."""

    name: str
    #: The package that downloads it: ``ecmwf-opendata`` or ``herbie-data``.
    client: str
    label: str
    #: Member numbers of an ensemble (control 0 first); empty for a deterministic model.
    members: tuple[int, ...]
    #: Hours between runs (runs at 00, 06, 12, 18 UTC).
    cycle_h: int
    max_step_h: int
    #: The default product: ECMWF's resolution, Herbie's product name.
    product: str
    #: The ``stream`` of ECMWF open data; Herbie's model template for NOAA.
    stream: str

    @property
    def ensemble(self) -> bool:
        return bool(self.members)



SOURCES: dict[str, Source] = {s.name: s for s in (
    Source('ecmwf', 'ecmwf-opendata', 'ECMWF IFS open data', (), 6, 360, '0p25', 'oper'),
    Source('ecmwf-ens', 'ecmwf-opendata', 'ECMWF ENS open data', tuple(range(51)), 6, 360,
           '0p25', 'enfo'),
    Source('gfs', 'herbie-data', 'NOAA GFS', (), 6, 384, 'pgrb2.0p25', 'gfs'),
    Source('gefs', 'herbie-data', 'NOAA GEFS', tuple(range(31)), 6, 840, 'atmos.5', 'gefs'),
)}

#: The parameters a plan may ask for: ecCodes/ECMWF short name -> wgrib2 name (NOAA).
PARAMS = {'u': 'UGRD', 'v': 'VGRD', 't': 'TMP', 'gh': 'HGT'}

DEFAULT_PARAMS = ('u', 'v', 't')

_HOURS = re.compile(r'^(\d+)(?:-(\d+)(?:/(\d+))?)?$')



def _spans(text: str, what: str, unit: str, example: str) -> list[int]:
    """Integers of ``'0,6,12'``, ``'0-48/6'`` (from, to, by) or a mix, in the given order."""
    values: list[int] = []
    for item in str(text).replace(' ', '').split(','):
        m = _HOURS.match(item)
        if not m:
            raise FetchError(f'{what} {text!r}, expected {unit} as a list or ranges such as '
                             f'{example}')
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) is not None else first
        by = int(m.group(3)) if m.group(3) is not None else 1
        if last < first or by < 1:
            raise FetchError(f'{what} {item!r}: a range FROM-TO/BY needs TO >= FROM and BY '
                             '>= 1')
        if (last - first) // by > 10_000:
            raise FetchError(f'{what} {item!r} spans {(last - first) // by + 1} values, '
                             'expected at most 10001')
        values.extend(range(first, last + 1, by))
    return values



def parse_hours(text: str) -> tuple[int, ...]:
    """Forecast steps [h] from ``'0,6,12'`` or ``'0-48/6'`` (or ``'0-24/3,30-48/6'``):
    sorted, each once."""
    return tuple(sorted(set(_spans(text, 'steps', 'hours', '0-48/6 or 0,6,12'))))



def parse_levels(text: str) -> tuple[int, ...]:
    """Pressure levels [hPa] from ``'250,300'`` (or ranges): sorted, each once."""
    return tuple(sorted(set(_spans(text, 'levels', 'hPa', '200,250,300'))))



def parse_members(text: str) -> tuple[int, ...] | None:
    """Member numbers from ``'all'`` (None), ``'0-10'`` or ``'0,3,7'`` (0 is the control)."""
    if str(text).strip().lower() == 'all':
        return None
    return tuple(sorted(set(_spans(text, 'members', 'member numbers', '0-10 or all'))))



def parse_run(text: str | datetime | None) -> datetime | None:
    """A run (reference) time from ISO 8601 (UTC without a zone), or None for ``latest``."""
    if text is None or (isinstance(text, str) and text.strip().lower() == 'latest'):
        return None
    try:
        return parse_time(text, 'run')
    except EnsembleError as exc:
        raise FetchError(f'{exc} (or latest)') from None



@dataclass(frozen=True)
class FetchPlan:
    """What to fetch: a source's run, its steps, levels, parameters, members, area.

    Validated on creation; every problem is a :class:`FetchError` of one line.
    """

    #: A key of :data:`SOURCES`.
    source: str
    #: The steps [h] (from the run).
    steps_h: tuple[int, ...]
    #: Pressure levels [hPa].
    levels_hpa: tuple[int, ...]
    #: The run (reference) time, UTC; None: the newest the source has published with every
    #: step of the plan.
    run: datetime | None = None
    #: Short names, of :data:`PARAMS`.
    params: tuple[str, ...] = DEFAULT_PARAMS
    #: Member numbers of an ensemble (0 the control); None: all of the source's.
    members: tuple[int, ...] | None = None
    #: Crop every field to the nodes enclosing this area; None: whole fields.
    area: Area | None = None
    #: A mirror (or the test server) laid out as the source is; None: the source itself.
    base_url: str | None = None
    #: The source's product (ECMWF resolution, Herbie product); None: :attr:`Source.product`.
    product: str | None = None

    def __post_init__(self):
        spec = SOURCES.get(self.source)
        if spec is None:
            raise FetchError(f'source {self.source!r}, expected one of {", ".join(SOURCES)}')
        if not self.steps_h:
            raise FetchError('no steps, expected at least one forecast step [h]')
        bad = [s for s in self.steps_h if not 0 <= s <= spec.max_step_h]
        if bad:
            raise FetchError(f'step {bad[0]} h, expected 0..{spec.max_step_h} h for '
                             f'{self.source}')
        if not self.levels_hpa:
            raise FetchError('no levels, expected at least one pressure level [hPa]')
        bad = [v for v in self.levels_hpa if not 1 <= v <= 1100]
        if bad:
            raise FetchError(f'level {bad[0]} hPa, expected 1..1100 hPa')
        if not self.params:
            raise FetchError(f'no parameters, expected some of {", ".join(PARAMS)}')
        bad_p = [p for p in self.params if p not in PARAMS]
        if bad_p:
            raise FetchError(f'parameter {bad_p[0]!r}, expected some of {", ".join(PARAMS)}')
        if self.members is not None:
            if not spec.ensemble:
                raise FetchError(f'{self.source} is not an ensemble: --members is for '
                                 f'{", ".join(n for n, s in SOURCES.items() if s.ensemble)}')
            bad = [m for m in self.members if m not in spec.members]
            if bad or not self.members:
                raise FetchError(f'member {bad[0] if bad else "(none)"}, expected '
                                 f'{spec.members[0]}..{spec.members[-1]} for {self.source} '
                                 '(0 is the control)')
        if self.run is not None:
            run = self.run
            if run.tzinfo is None:
                raise FetchError(f'run {run.isoformat()} has no time zone, expected UTC')
            if run.minute or run.second or run.microsecond or run.hour % spec.cycle_h:
                hours = ', '.join(f'{h:02d}' for h in range(0, 24, spec.cycle_h))
                raise FetchError(f'run {iso_z(run)}: {self.source} runs at {hours} UTC')
        if self.base_url is not None and not re.match(r'^https?://[^\s/]+', self.base_url):
            raise FetchError(f'base URL {self.base_url!r}, expected http://HOST[:PORT][/PATH] '
                             'or https://...')

    @property
    def spec(self) -> Source:
        return SOURCES[self.source]

    @property
    def member_numbers(self) -> tuple[int, ...]:
        """The members fetched: ``(0,)`` for a deterministic model (ecCodes' number)."""
        if not self.spec.ensemble:
            return (0,)
        return self.members if self.members is not None else self.spec.members

    def expected(self) -> set[tuple[str, int, int, int]]:
        """Every field of a run: (short name, level [hPa], member, step [h])."""
        return {(p, lev, m, s) for p in self.params for lev in self.levels_hpa
                for m in self.member_numbers for s in self.steps_h}



def run_file_name(source: str, run: datetime) -> str:
    """``gfs-20261219T00Z.grib2``: the file of a run in the watched directory."""
    return f'{source}-{run.astimezone(UTC):%Y%m%dT%H}Z.grib2'



_RUN_NAME = re.compile(r'^(?P<source>[a-z-]+)-(?P<run>\d{8}T\d{2})Z\.grib2$')



def _complete_runs(directory: Path, source: str) -> dict[datetime, Path]:
    """The runs of ``source`` in ``directory`` that have their marker."""
    runs = {}
    for entry in os.scandir(directory):
        m = _RUN_NAME.match(entry.name)
        if m and m.group('source') == source and (directory /
                                                  (entry.name + MARKER_SUFFIX)).is_file():
            runs[datetime.strptime(m.group('run'), '%Y%m%dT%H').replace(tzinfo=UTC)] = \
                directory / entry.name
    return runs
