"""Forecast sources in miniature for the download tests: small real GRIB2 files made with
ecCodes, laid out as each source lays them out, with their index files.

- ECMWF open data (``data.ecmwf.int/forecasts``, and its cloud copies):
  ``{date}/{HH}z/ifs/0p25/{stream}/{date}{HH}0000-{step}h-{stream}-{type}.grib2`` with
  ``.index`` beside it, one JSON line per field (``domain``, ``date``, ``time``, ``expver``,
  ``class``, ``type``, ``stream``, ``step``, ``levtype``, ``number`` for the perturbed members
  only, ``levelist``, ``param``, ``_offset``, ``_length``), as the real index files are (their
  form: ECMWF's file naming convention page and the index lines quoted in open-data tools).
  ENS: one file per step (``-ef``) holding the control (``cf``) and members (``pf``).
- NOAA on the AWS open-data buckets: GFS ``gfs.{date}/{HH}/atmos/gfs.t{HH}z.pgrb2.0p25.f{FFF}``,
  GEFS ``gefs.{date}/{HH}/atmos/pgrb2ap5/ge{c00|pNN}.t{HH}z.pgrb2a.0p50.f{FFF}`` (one file
  per member), each with ``.idx`` beside it: wgrib2 ``-s`` lines
  ``N:OFFSET:d=YYYYMMDDHH:VAR:LEVEL mb:FCST:`` (GEFS adds ``ENS=...``).

As in the real files, every file ends with a surface field (mean sea level pressure) that no
plan asks for. The fields are 5 deg global grids (ECMWF from -180 E, NOAA from 0 E, rows
north to south), simple packing at 16 bits, values from :func:`field_values` so that a test
can compute what it should read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path

import eccodes
import numpy as np

STEP_DEG = 5.0
NOAA_NAMES = {'u': 'UGRD', 'v': 'VGRD', 't': 'TMP', 'gh': 'HGT'}


def field_values(short: str, level: int, step: int, member: int, lat, lon) -> np.ndarray:
    """The value of a test field at nodes (lat, lon) [deg]: a smooth pattern that differs by
    parameter, level, step and member."""
    lat, lon = np.radians(np.asarray(lat, float)), np.radians(np.asarray(lon, float))
    base = {'u': 10.0, 'v': -5.0, 't': 220.0, 'gh': 10000.0}[short]
    return (base + level / 100.0 + 0.5 * step + 0.75 * member
            + 20.0 * np.cos(lat) * np.sin(lon + 0.1 * member) + 5.0 * np.sin(2 * lat))


def grib_message(short: str, level: int | None, step: int, run: datetime, *,
                 member: int | None = None, n_members: int = 51, centre: str = 'ecmf',
                 lon0: float = -180.0) -> bytes:
    """One GRIB2 field on the 5 deg global grid (``level`` None: mean sea level pressure)."""
    sample = 'regular_ll_pl_grib2' if level is not None else 'regular_ll_sfc_grib2'
    h = eccodes.codes_grib_new_from_samples(sample)
    try:
        eccodes.codes_set(h, 'centre', centre)
        if member is not None:
            eccodes.codes_set(h, 'productDefinitionTemplateNumber', 1)
            eccodes.codes_set(h, 'typeOfEnsembleForecast', 1 if member == 0 else 3)
            eccodes.codes_set(h, 'perturbationNumber', member)
            eccodes.codes_set(h, 'numberOfForecastsInEnsemble', n_members)
        eccodes.codes_set(h, 'dataDate', int(f'{run:%Y%m%d}'))
        eccodes.codes_set(h, 'dataTime', run.hour * 100)
        eccodes.codes_set(h, 'stepUnits', 1)
        eccodes.codes_set(h, 'step', step)
        if level is not None:
            eccodes.codes_set(h, 'typeOfLevel', 'isobaricInhPa')
            eccodes.codes_set(h, 'level', level)
            eccodes.codes_set(h, 'shortName', short)
        else:
            eccodes.codes_set(h, 'shortName', 'msl')
        ni, nj = int(360 / STEP_DEG), int(180 / STEP_DEG) + 1
        for key, value in (('Ni', ni), ('Nj', nj), ('iDirectionIncrementInDegrees', STEP_DEG),
                           ('jDirectionIncrementInDegrees', STEP_DEG),
                           ('latitudeOfFirstGridPointInDegrees', 90.0),
                           ('latitudeOfLastGridPointInDegrees', -90.0),
                           ('longitudeOfFirstGridPointInDegrees', lon0),
                           ('longitudeOfLastGridPointInDegrees', lon0 + 360.0 - STEP_DEG),
                           ('bitsPerValue', 16)):
            eccodes.codes_set(h, key, value)
        lat = np.linspace(90.0, -90.0, nj)[:, None]
        lon = (lon0 + STEP_DEG * np.arange(ni))[None, :]
        values = (field_values(short, level, step, member or 0, lat, lon) if level is not None
                  else 101325.0 + 0.0 * lat * lon)
        eccodes.codes_set_values(h, values.ravel())
        return eccodes.codes_get_message(h)
    finally:
        eccodes.codes_release(h)


@dataclass
class Layout:
    """What a miniature source holds: per URL path, its fields' (key, offset, length), key
    ``(short, level, member, step)``; and the messages by key, per run."""

    root: Path
    fields: dict[str, list[tuple[tuple, int, int]]] = field(default_factory=dict)
    messages: dict[tuple, bytes] = field(default_factory=dict)

    def lengths(self, keys) -> int:
        """Bytes of the messages of these (run, key) pairs."""
        return sum(len(self.messages[k]) for k in keys)


def ecmwf_tree(root: Path, run: datetime, steps, levels, *, stream: str = 'oper',
               members=(), params=('gh', 't', 'u', 'v'), layout: Layout | None = None
               ) -> Layout:
    """ECMWF open data for one run (``stream`` ``oper``, or ``enfo`` with ``members``)."""
    layout = layout or Layout(root)
    date, hh = f'{run:%Y%m%d}', f'{run:%H}'
    for step in steps:
        kind = 'fc' if stream == 'oper' else 'ef'
        rel = f'{date}/{hh}z/ifs/0p25/{stream}/{date}{hh}0000-{step}h-{stream}-{kind}.grib2'
        data, lines, entries = b'', [], []
        numbers = [None] if stream == 'oper' else list(members)
        for number in numbers:
            for level in levels:
                for short in params:
                    msg = grib_message(short, level, step, run, member=number)
                    typ = 'fc' if number is None else ('cf' if number == 0 else 'pf')
                    line = {'domain': 'g', 'date': date, 'time': f'{hh}00', 'expver': '0001',
                            'class': 'od', 'type': typ, 'stream': stream, 'step': str(step),
                            'levtype': 'pl'}
                    if number:
                        line['number'] = str(number)
                    line.update({'levelist': str(level), 'param': short,
                                 '_offset': len(data), '_length': len(msg)})
                    key = (short, level, number or 0, step)
                    layout.messages[(run, key)] = msg
                    entries.append((key, len(data), len(msg)))
                    lines.append(json.dumps(line))
                    data += msg
        msl = grib_message('msl', None, step, run)
        lines.append(json.dumps({'domain': 'g', 'date': date, 'time': f'{hh}00',
                                 'expver': '0001', 'class': 'od', 'type': 'fc',
                                 'stream': stream, 'step': str(step), 'levtype': 'sfc',
                                 'param': 'msl', '_offset': len(data), '_length': len(msl)}))
        data += msl
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        path.with_suffix('.index').write_text('\n'.join(lines) + '\n', encoding='utf-8')
        layout.fields['/' + rel] = entries
    return layout


def noaa_tree(root: Path, model: str, run: datetime, steps, levels, *, members=(),
              params=('gh', 't', 'u', 'v'), layout: Layout | None = None, tail: bool = True
              ) -> Layout:
    """NOAA GFS (``model='gfs'``) or GEFS (``'gefs'``, one file per member) for one run;
    ``tail=False`` leaves out the closing surface field."""
    layout = layout or Layout(root)
    date, hh = f'{run:%Y%m%d}', f'{run:%H}'
    d = f'd={run:%Y%m%d%H}'
    for step in steps:
        numbers = [None] if model == 'gfs' else list(members)
        for number in numbers:
            if model == 'gfs':
                rel = f'gfs.{date}/{hh}/atmos/gfs.t{hh}z.pgrb2.0p25.f{step:03d}'
            else:
                name = 'c00' if number == 0 else f'p{number:02d}'
                rel = f'gefs.{date}/{hh}/atmos/pgrb2ap5/ge{name}.t{hh}z.pgrb2a.0p50.f{step:03d}'
            fcst = 'anl' if step == 0 else f'{step} hour fcst'
            ens = '' if number is None else ('ENS=low-res ctl' if number == 0
                                             else f'ENS=+{number}')
            data, lines, entries = b'', [], []
            for level in levels:
                for short in params:
                    msg = grib_message(short, level, step, run, member=number, n_members=31,
                                       centre='kwbc', lon0=0.0)
                    lines.append(f'{len(lines) + 1}:{len(data)}:{d}:{NOAA_NAMES[short]}:'
                                 f'{level} mb:{fcst}:{ens}')
                    key = (short, level, number or 0, step)
                    layout.messages[(run, key)] = msg
                    entries.append((key, len(data), len(msg)))
                    data += msg
            if tail:
                msl = grib_message('msl', None, step, run, centre='kwbc', lon0=0.0)
                lines.append(f'{len(lines) + 1}:{len(data)}:{d}:PRMSL:mean sea level:{fcst}:'
                             f'{ens}')
                data += msl
            path = root / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            Path(f'{path}.idx').write_text('\n'.join(lines) + '\n', encoding='utf-8')
            layout.fields['/' + rel] = entries
    return layout


def packing_step(message: bytes) -> float:
    """The packing step of a simple-packed message: 2**E * 10**-D."""
    h = eccodes.codes_new_from_message(message)
    try:
        return (2.0 ** eccodes.codes_get(h, 'binaryScaleFactor')
                * 10.0 ** -eccodes.codes_get(h, 'decimalScaleFactor'))
    finally:
        eccodes.codes_release(h)


def recent_run(hours_back: int = 6, cycle_h: int = 6) -> datetime:
    """A run time in the past, on the cycle, ``hours_back`` before now's cycle (UTC)."""
    from datetime import UTC
    now = datetime.now(UTC)
    start = now.replace(minute=0, second=0, microsecond=0, hour=now.hour - now.hour % cycle_h)
    return start - timedelta(hours=hours_back)
