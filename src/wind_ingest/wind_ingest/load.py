"""One entry point for every forecast source: read (by the backend of the files' format),
crop, resample.

The readers are backends behind :func:`wind_ingest.backends.open_forecast` (one per format,
detected by the files' first bytes); each decodes in a child process
(:mod:`wind_ingest.backends.isolate`). This module adds the resampling, and names, for the
code that imports them from here, the sandbox's :func:`open_regular`, :func:`run_isolated`
and :func:`run_isolated_parts` and the registry's :func:`file_format`.

:func:`load_forecast` reads one pressure level; :func:`load_levels` reads several, a stack
(:mod:`wind_ingest.levels`): each level by the same reader, one after the other, so that a
stack of many levels holds only its own arrays and one level's fields at a time.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from datetime import datetime

from wind_ingest.backends import file_format, forecast_paths, open_forecast, open_levels
from wind_ingest.backends.isolate import (
    READ_TIMEOUT_S,
    open_regular,
    run_isolated,
    run_isolated_parts,
)
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import Area, resample
from wind_ingest.levels import check_levels_hpa, check_stack, levels_text
from wind_ingest.runs import DEFAULT_RUNS

__all__ = ['READ_TIMEOUT_S', 'file_format', 'load_forecast', 'load_levels', 'load_stack',
           'open_regular', 'run_isolated', 'run_isolated_parts']


def load_forecast(paths: str | os.PathLike | Sequence[str | os.PathLike],
                  level_hpa: float | None = None, area: Area | None = None,
                  resample_deg: float | None = None, geostrophic: bool = False,
                  valid_time: datetime | str | None = None, *,
                  timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS,
                  temperature: bool = False) -> WindEnsemble:
    """Read a forecast from GRIB or NetCDF files, every valid time a step, then crop and
    resample it.

    Steps come from GRIB files with several steps (validity times), NetCDF files with a time
    dimension, or several files one per step (or any mix of those, of one format), in any
    order; they are sorted by valid time. The steps may be of one run (a forecast) or of
    several (analyses, each valid time its own run at step 0, as ERA5; files of several
    runs); each valid time is read from one run (``runs``), and each step's ``run`` and
    ``step`` are in its attributes (:attr:`WindEnsemble.step_attributes` where they differ).
    Every file is decoded in a child process (:func:`run_isolated`).

    Parameters
    ----------
    paths : path or list of paths
        GRIB files (members stacked by member number) or NetCDF files (members stacked in
        the order of the files); not both. Regular files only.
    level_hpa : float, optional
        Pressure level [hPa]; needed where the files hold several.
    area : Area, optional
        Crop to the smallest part of the grid that encloses it.
    resample_deg : float, optional
        Resample to the nodes that are multiples of this step [deg] (e.g. 1.0).
    geostrophic : bool
        Derive geostrophic winds from geopotential (GRIB only), on the data's full extent
        before the crop.
    valid_time : datetime or ISO 8601 str, optional
        Keep only the step valid at this time (a frozen forecast); refused, naming the valid
        times, when there is none.
    timeout_s : float
        Longest the reader of one file may take [s].
    runs : str
        Where the files hold a valid time from several runs: ``'one'`` (default) refuses,
        naming it and its runs; ``'latest'`` reads it from its latest run
        (:mod:`wind_ingest.runs`).
    temperature : bool
        Also read the air temperature ``t`` at the level where the files have it
        (``temperature_k``); False (the default) reads the winds alone, as before.

    Returns
    -------
    WindEnsemble
        Steps on one grid with the same members and level, valid times increasing.

    Raises
    ------
    ForecastFileError
        One line naming the file and the problem (subclasses: NotAFileError,
        TruncatedFileError, ReaderFailedError): steps on different grids or members, a
        valid time of several runs (``runs='one'``), a run with a missing step, a duplicate
        step (one field twice at one valid time, or one file given twice), unsorted,
        repeated or missing times, a ``valid_time`` not in the files.
    """
    paths = forecast_paths(paths)
    label = ' + '.join(paths)
    ensemble = open_forecast(paths, level_hpa, area, valid_time, geostrophic=geostrophic,
                             timeout_s=timeout_s, runs=runs, temperature=temperature)
    try:
        return resample(ensemble, resample_deg) if resample_deg else ensemble
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None


def load_levels(paths: str | os.PathLike | Sequence[str | os.PathLike],
                levels_hpa: Sequence[float] | None = None, area: Area | None = None,
                resample_deg: float | None = None, geostrophic: bool = False,
                valid_time: datetime | str | None = None, *,
                timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS
                ) -> tuple[WindEnsemble, ...]:
    """Read a forecast of several pressure levels: a stack, one :class:`WindEnsemble` per
    level (:func:`wind_ingest.levels.check_stack`), ordered by pressure descending.

    Each level is read as :func:`load_forecast` reads one, with its temperature where the
    files have ``t`` at that level (``temperature_k``, else None).

    Parameters
    ----------
    paths : path or list of paths
        As :func:`load_forecast`.
    levels_hpa : sequence of float, optional
        The pressure levels [hPa], in any order; None: every pressure level at which each
        file has u and v (with ``geostrophic``, geopotential).
    area, resample_deg, geostrophic, valid_time, timeout_s, runs
        As :func:`load_forecast`.

    Returns
    -------
    tuple of WindEnsemble
        One per level, pressure descending; one grid, valid times and members.

    Raises
    ------
    ForecastFileError
        One line naming the file and the value: a level list that is not one
        (:func:`wind_ingest.levels.check_levels_hpa`), a level a file does not hold (with the
        levels it has), a file without winds on pressure levels, files that hold the winds at
        different levels, levels on different grids, times or members, and whatever
        :func:`load_forecast` refuses.
    """
    paths = forecast_paths(paths)
    label = ' + '.join(paths)
    try:
        wanted = None if levels_hpa is None else check_levels_hpa(levels_hpa)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
    stack = open_levels(paths, wanted, area, valid_time, geostrophic=geostrophic,
                        timeout_s=timeout_s, runs=runs)
    try:
        return check_stack(tuple(resample(e, resample_deg) for e in stack)) if resample_deg \
            else stack
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None


def load_stack(paths: str | os.PathLike | Sequence[str | os.PathLike],
               level_hpa: float | None = None, levels_hpa: Sequence[float] | None = (),
               area: Area | None = None, resample_deg: float | None = None,
               geostrophic: bool = False, valid_time: datetime | str | None = None, *,
               timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS
               ) -> tuple[WindEnsemble, ...]:
    """What the ingest node reads: with ``levels_hpa`` empty (the default) the one level
    ``level_hpa`` (:func:`load_forecast`) as a stack of one; else the levels
    (:func:`load_levels`; None: every level), ``level_hpa`` left out. Other arguments as
    :func:`load_forecast`.

    Raises
    ------
    ForecastFileError
        As those two, and for both a ``level_hpa`` and levels (``level_hpa=250 and levels
        300, 200 hPa: give one of them``).
    """
    if levels_hpa is not None and len(levels_hpa) == 0:
        return (load_forecast(paths, level_hpa, area, resample_deg, geostrophic, valid_time,
                              timeout_s=timeout_s, runs=runs),)
    if level_hpa is not None:
        asked = 'all' if levels_hpa is None else f'{levels_text(levels_hpa)} hPa'
        raise ForecastFileError(f'level_hpa={level_hpa:g} and levels {asked}: give one of '
                                'them')
    return load_levels(paths, levels_hpa, area, resample_deg, geostrophic, valid_time,
                       timeout_s=timeout_s, runs=runs)
