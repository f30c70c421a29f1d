"""What a GRIB file holds, for ``python -m wind_ingest inspect``: its runs and steps, its
fields and its pressure levels with the variables at each (:func:`pressure_levels`, what
``wind_ingest.load.load_levels`` reads), from :func:`~wind_ingest.backends.grib.scan_grib`
(no values decoded)."""

from __future__ import annotations

import os
from collections import defaultdict
from datetime import datetime

from wind_ingest.backends.grib import scan_grib
from wind_ingest.levels import levels_lines
from wind_ingest.runs import runs_lines, steps_text

__all__ = ['inspect', 'pressure_levels']

#: The level type of pressure levels [hPa] in ecCodes.
PRESSURE_LEVELS = 'isobaricInhPa'


def pressure_levels(path: str | os.PathLike) -> dict[float, frozenset[str]]:
    """Each pressure level [hPa] of a GRIB file with the short names of its fields there
    (``u``, ``v``, ``t``, ``z``...); decoded in a child process, no values."""
    return _by_level(scan_grib(path))


def _by_level(fields) -> dict[float, frozenset[str]]:
    held: defaultdict[float, set[str]] = defaultdict(set)
    for info in fields:
        if info['typeOfLevel'] == PRESSURE_LEVELS:
            held[float(info['level'])].add(info['shortName'])
    return {level: frozenset(names) for level, names in held.items()}


def inspect(path: str | os.PathLike) -> list[str]:
    """The lines that describe a GRIB file (``python -m wind_ingest inspect``): its runs and
    their steps (a file of analyses: one run per valid time, step 0), a valid time that
    several runs hold, its fields grouped by variable and level type, with levels,
    members, valid times and grids, and each pressure level with its variables
    (:func:`wind_ingest.levels.levels_lines`); decoded in a child process."""
    groups: defaultdict[tuple, dict[str, set]] = defaultdict(
        lambda: {'levels': set(), 'members': set(), 'types': set(), 'valid': set(),
                 'grids': set()})
    count = 0
    by_run: defaultdict[datetime, set[datetime]] = defaultdict(set)  # valid times of a run
    pairs: set[tuple[datetime, datetime]] = set()
    fields = scan_grib(path)
    for info in fields:
        by_run[info['run']].add(info['valid'])
        pairs.add((info['valid'], info['run']))
        count += 1
        g = groups[(info['shortName'], info['name'], info['typeOfLevel'], info['units'])]
        g['levels'].add(info['level'])
        g['members'].add(info['number'])
        g['types'].add(info['dataType'])
        g['valid'].add(info['valid'])
        if 'lat' in info:
            lat, lon = info['lat'], info['lon']
            g['grids'].add((lat.size, lon.size, min(lat[0], lat[-1]), max(lat[0], lat[-1]),
                            lon[0], lon[-1], _spacing(lat, absolute=True), _spacing(lon)))
        else:
            g['grids'].add((info['gridType'],))
    if len(by_run) == 1:
        run, held = next(iter(by_run.items()))
        lines = [f'{path}: GRIB, {count} fields, run {run:%Y-%m-%d %H:%M} UTC, '
                 f'{steps_text(run, sorted(held))}']
    else:
        lines = [f'{path}: GRIB, {count} fields, {len(by_run)} runs '
                 f'({min(by_run):%Y-%m-%d %H:%M} .. {max(by_run):%Y-%m-%d %H:%M} UTC), '
                 f'{len({valid for valid, _ in pairs})} valid times']
        lines += runs_lines(pairs)
    for (short, name, level_type, units), g in sorted(groups.items()):
        members = sorted(g['members'])
        lines.append(
            f'  {short:6s} {name} [{units}] on {level_type}: levels '
            f'{", ".join(f"{v:g}" for v in sorted(g["levels"]))}; '
            f'{len(members)} member(s) {_span(members)} ({"/".join(sorted(g["types"]))}); '
            f'valid {", ".join(f"{t:%Y-%m-%d %H:%M}" for t in sorted(g["valid"]))}')
        for grid in sorted(g['grids']):
            if len(grid) == 1:
                lines.append(f'         grid {grid[0]} (not readable as a wind grid)')
            else:
                nj, ni, lat0, lat1, lon0, lon1, dlat, dlon = grid
                lines.append(f'         grid {nj} x {ni}: lat {lat0:g}..{lat1:g}, lon '
                             f'{lon0:g}..{lon1:g}, step {dlat} x {dlon} deg')
    return lines + levels_lines(_by_level(fields))


def _spacing(axis, absolute: bool = False) -> str:
    """The spacing of a grid axis in degrees (``1``), ``-`` for an axis of one node."""
    if axis.size < 2:
        return '-'
    step = float(axis[1] - axis[0])
    return f'{abs(step) if absolute else step:g}'


def _span(values):
    return f'{values[0]}..{values[-1]}' if len(values) > 1 else f'{values[0]}'
