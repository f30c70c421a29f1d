"""Several pressure levels of GRIB files at once (the GRIB backend's ``open_levels``): each
file is scanned once, with the values of every level wanted, and each level is then read as
:func:`~wind_ingest.backends.grib.read_grib_steps` reads one, from those fields.

Scanning is most of a read (ecCodes decodes every message's header): the 26 levels of the
shared GFS file (344 messages, 2.5 deg) took 78.7 s read level by level, 7.4 s this way (one
level alone: 6.1 s), on a 2-core machine at load 3.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import datetime

from wind_ingest.backends.grib import TEMPERATURE, read_grib_steps, scan_grib
from wind_ingest.backends.grib_inspect import PRESSURE_LEVELS
from wind_ingest.backends.isolate import READ_TIMEOUT_S
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import ForecastFileError
from wind_ingest.grids import Area
from wind_ingest.levels import WIND_NAMES, choose_levels, wind_levels, winds_text
from wind_ingest.runs import DEFAULT_RUNS

__all__ = ['open_levels', 'read_grib_levels']


def open_levels(paths: Sequence[str], levels_hpa: Sequence[float] | None = None,
                area: Area | None = None, valid_time: datetime | str | None = None, *,
                geostrophic: bool = False, timeout_s: float = READ_TIMEOUT_S,
                runs: str = DEFAULT_RUNS) -> list[list[WindEnsemble]]:
    """The backend's reader of several levels (:mod:`wind_ingest.backends`):
    :func:`read_grib_levels`."""
    return read_grib_levels(paths, levels_hpa, geostrophic, area, valid_time=valid_time,
                            timeout_s=timeout_s, runs=runs)


def read_grib_levels(paths: str | os.PathLike | Sequence[str | os.PathLike],
                     levels_hpa: Sequence[float] | None = None, geostrophic: bool = False,
                     area: Area | None = None, *, valid_time: datetime | str | None = None,
                     timeout_s: float = READ_TIMEOUT_S, isolated: bool = True,
                     runs: str = DEFAULT_RUNS) -> list[list[WindEnsemble]]:
    """The steps of each pressure level of GRIB files: one list of frozen ensembles per
    level (as :func:`~wind_ingest.backends.grib.read_grib_steps` gives them), in the order
    of ``levels_hpa``.

    Parameters
    ----------
    levels_hpa : sequence of float, optional
        The levels [hPa]; None: every level at which every file has u and v (with
        ``geostrophic``, ``z`` or ``gh``), pressure descending.
    paths, geostrophic, area, valid_time, timeout_s, isolated, runs
        As :func:`~wind_ingest.backends.grib.read_grib_steps`.

    Raises
    ------
    ForecastFileError
        As ``read_grib_steps`` for each level; for a level a file does not hold (naming the
        levels it has), and for files that hold their winds at different levels (with
        ``levels_hpa`` None).
    """
    files = [str(os.fspath(p)) for p in ([paths] if isinstance(paths, (str, os.PathLike))
                                         else paths)]
    wanted = [*(name for need in WIND_NAMES[geostrophic] for name in need), TEMPERATURE]
    scanned = {path: scan_grib(path, wanted, None if levels_hpa is None else list(levels_hpa),
                               area=area, halo=1 if geostrophic else 0, timeout_s=timeout_s,
                               isolated=isolated)
               for path in files}
    held = {}
    for path, fields in scanned.items():
        by_level: dict[float, set[str]] = {}
        for info in fields:
            if info['typeOfLevel'] == PRESSURE_LEVELS:
                by_level.setdefault(float(info['level']), set()).add(info['shortName'])
        held[path] = wind_levels(by_level, geostrophic)
        if not held[path]:
            raise ForecastFileError(f'{path}: no {winds_text(geostrophic)} on pressure '
                                    'levels; it has fields '
                                    f'{", ".join(sorted({f["shortName"] for f in fields}))}')
    levels_hpa = choose_levels(held, levels_hpa, geostrophic)
    out = []
    for level in levels_hpa:
        out.append(read_grib_steps(files, level, geostrophic, area, valid_time=valid_time,
                                   timeout_s=timeout_s, isolated=isolated, runs=runs,
                                   temperature=True, scanned=scanned))
        for fields in scanned.values():  # the level's values are copied: let them go
            for info in fields:
                if info['level'] == level:
                    info.pop('values', None)
    return out
