"""The readers of forecast files, as backends behind one entry point (:func:`open_forecast`).

Every backend keeps one contract, functions of its module ``<format>.py`` (or of the modules
named after it, ``<format>_*.py``, where one would be too long):

- ``detect(head: bytes) -> bool``: whether a file's first :data:`SIGNATURE_BYTES` bytes are
  its format's (the file's signature, never its name);
- ``open_steps(paths, level_hpa, area, valid_time, *, geostrophic, timeout_s, runs) ->
  list[WindEnsemble]``: the forecast of files all of its format, one frozen (one-step)
  ensemble per valid time in time order (:func:`open_forecast` joins them), at one
  pressure level, cropped to ``area``, only ``valid_time`` where it is given, each valid
  time from one run (``runs``, :mod:`wind_ingest.runs`), its ``run`` and ``step`` in its
  ``attributes`` where the format says them; every problem a
  :class:`~wind_ingest.errors.ForecastFileError` of one line naming the file;
- ``inspect(path) -> list[str]``: what a file holds, for ``python -m wind_ingest inspect``;
- ``pressure_levels(path) -> dict[float, frozenset[str]]`` (optional): each pressure level
  [hPa] of a file with the fields there (the winds and temperature as ``u``, ``v``, ``t``),
  of which :func:`open_levels` reads a stack; a format without it reads only the levels it
  is given;
- ``open_levels(paths, levels_hpa, area, valid_time, *, geostrophic, timeout_s, runs) ->
  list[list[WindEnsemble]]`` (optional): the steps of several levels at once (one list per
  level, in the order asked; None: every level with winds), for a format that reads them
  faster together than one by one (GRIB: one scan of each file); without it,
  :func:`open_levels` reads each level with ``open_steps``.

A backend decodes in a child process through :mod:`wind_ingest.backends.isolate` (the
sandbox, which knows no format: the backend names the libraries its children need and what
warms them); of the readers it imports only that module, never this registry nor
:mod:`wind_ingest.load`, so that no import runs in a cycle.

To add a format: write ``wind_ingest/backends/<format>.py`` with these three functions, and
add one :class:`Backend` entry to :data:`BACKENDS` below. Nothing else changes: detection,
the refusal of unknown or mixed files, ``load_forecast`` and the ``inspect`` command all go
through this registry. (Then the format's paragraph in docs/command-line.md, and its hostile
files in tests/test_hostile_files.py.)
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Protocol

from wind_ingest.backends import grib, grib_inspect, grib_levels, netcdf, netcdf_inspect
from wind_ingest.backends.isolate import READ_TIMEOUT_S, open_regular
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError, ForecastFileError
from wind_ingest.grids import Area
from wind_ingest.levels import PA_PER_HPA, check_stack, choose_levels, wind_levels
from wind_ingest.runs import DEFAULT_RUNS

__all__ = ['BACKENDS', 'SIGNATURE_BYTES', 'Backend', 'backend', 'file_format', 'forecast_paths',
           'inspect', 'open_forecast', 'open_levels', 'pressure_levels']

#: How many first bytes of a file ``detect`` sees.
SIGNATURE_BYTES = 8


class OpenSteps(Protocol):
    """The reader of a backend (``open_steps``), as the module docstring describes it."""

    def __call__(self, paths: Sequence[str], level_hpa: float | None = None,
                 area: Area | None = None, valid_time: datetime | str | None = None, *,
                 geostrophic: bool = False, timeout_s: float = READ_TIMEOUT_S,
                 runs: str = DEFAULT_RUNS, temperature: bool = False
                 ) -> list[WindEnsemble]: ...


class OpenLevels(Protocol):
    """The reader of several levels of a backend (``open_levels``, optional)."""

    def __call__(self, paths: Sequence[str], levels_hpa: Sequence[float] | None = None,
                 area: Area | None = None, valid_time: datetime | str | None = None, *,
                 geostrophic: bool = False, timeout_s: float = READ_TIMEOUT_S,
                 runs: str = DEFAULT_RUNS) -> list[list[WindEnsemble]]: ...


@dataclass(frozen=True)
class Backend:
    """A format: its name (what :func:`file_format` returns), its label in messages, and
    the functions of its module."""

    name: str
    label: str
    detect: Callable[[bytes], bool]
    open_steps: OpenSteps
    inspect: Callable[[str], list[str]]
    pressure_levels: Callable[[str], dict[float, frozenset[str]]] | None = None
    open_levels: OpenLevels | None = None


#: The registry, in the order detection tries them.
BACKENDS: tuple[Backend, ...] = (
    Backend('grib', 'GRIB', grib.detect, grib.open_steps, grib_inspect.inspect,
            grib_inspect.pressure_levels, grib_levels.open_levels),
    Backend('netcdf', 'NetCDF', netcdf.detect, netcdf.open_steps, netcdf_inspect.inspect,
            netcdf_inspect.pressure_levels),
)


def _either(labels: list[str], last: str) -> str:
    """``A``, ``A or B``, ``A, B or C`` (``last`` is the final word)."""
    return f' {last} '.join(filter(None, [', '.join(labels[:-1]), labels[-1]]))


def backend(path: str | os.PathLike) -> Backend:
    """The backend whose signature a file's first bytes have.

    Raises
    ------
    NotAFileError, ForecastFileError
        As :func:`~wind_ingest.backends.isolate.open_regular`; for an empty file (``PATH:
        empty file, expected GRIB or NetCDF``) and for one of no known format (``PATH:
        neither GRIB nor NetCDF (it starts with text)``): the message says whether it holds
        text or binary data, never its bytes (they could be a secret).
    """
    path = os.fspath(path)
    with open_regular(path) as f:
        try:
            head = f.read(SIGNATURE_BYTES)
        except OSError as exc:
            raise ForecastFileError(f'{path}: cannot read ({exc.strerror})') from None
    for entry in BACKENDS:
        if entry.detect(head):
            return entry
    labels = [entry.label for entry in BACKENDS]
    if not head:
        raise ForecastFileError(f'{path}: empty file, expected {_either(labels, "or")}')
    kind = 'text' if all(32 <= b < 127 or b in b'\t\n\r' for b in head) else 'binary data'
    known = (f'neither {" nor ".join(labels)}' if len(labels) == 2
             else f'not {labels[0]}' if len(labels) == 1
             else f'none of {_either(labels, "or")}')
    raise ForecastFileError(f'{path}: {known} (it starts with {kind})')


def file_format(path: str | os.PathLike) -> str:
    """The name of a file's format (``'grib'``, ``'netcdf'``) from its first bytes (not its
    name); raises as :func:`backend`."""
    return backend(path).name


def forecast_paths(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> list[str]:
    """One path or several, as a list of str."""
    return [str(os.fspath(p)) for p in ([paths] if isinstance(paths, (str, os.PathLike))
                                        else paths)]


def open_forecast(paths: str | os.PathLike | Sequence[str | os.PathLike],
                  level_hpa: float | None = None, area: Area | None = None,
                  valid_time: datetime | str | None = None, *, geostrophic: bool = False,
                  timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS,
                  temperature: bool = False) -> WindEnsemble:
    """The forecast in files of one format, read by its backend: every valid time in time
    order (only ``valid_time`` where it is given), cropped to ``area``; with
    ``temperature``, its air temperature at the level where the files have it.

    Parameters
    ----------
    paths : path or list of paths
        Files of one format (regular files), each given once.
    level_hpa, area, valid_time, geostrophic, timeout_s, runs
        As :func:`wind_ingest.load.load_forecast`.

    Raises
    ------
    ForecastFileError
        One line naming the file: no file, one given twice, of an unknown format, files of
        several formats (``A + B: files mix GRIB and NetCDF; give one format``), and
        whatever the backend refuses, steps that are not one series (grids, members,
        levels, times, a valid time of several runs with ``runs='one'``).
    """
    paths, entry = _of_one_format(paths)
    label = ' + '.join(paths)
    steps = entry.open_steps(paths, level_hpa, area, valid_time, geostrophic=geostrophic,
                             timeout_s=timeout_s, runs=runs,
                             **({'temperature': True} if temperature else {}))
    try:
        return WindEnsemble.concat(steps, release=True)  # at its size plus one step
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None


def _of_one_format(paths: str | os.PathLike | Sequence[str | os.PathLike]
                   ) -> tuple[list[str], Backend]:
    """The paths as str and their backend; refused as :func:`open_forecast` says."""
    paths = forecast_paths(paths)
    if not paths:
        raise ForecastFileError('no forecast file given')
    label = ' + '.join(paths)
    seen: set = set()
    for p in paths:
        key = os.path.realpath(p)
        if key in seen:
            raise ForecastFileError(f'{p}: given twice (a duplicate step or members)')
        seen.add(key)
    found = {backend(p).name for p in paths}
    if len(found) > 1:
        labels = [entry.label for entry in BACKENDS if entry.name in found]
        raise ForecastFileError(f'{label}: files mix {_either(labels, "and")}; give one format')
    return paths, next(entry for entry in BACKENDS if entry.name in found)


def open_levels(paths: str | os.PathLike | Sequence[str | os.PathLike],
                levels_hpa: Sequence[float] | None = None, area: Area | None = None,
                valid_time: datetime | str | None = None, *, geostrophic: bool = False,
                timeout_s: float = READ_TIMEOUT_S, runs: str = DEFAULT_RUNS
                ) -> tuple[WindEnsemble, ...]:
    """Several pressure levels of the forecast in files of one format, a stack
    (:func:`wind_ingest.levels.check_stack`): each level as :func:`open_forecast` reads
    one, by the backend's ``open_levels`` where it has one, else level by level.

    Parameters
    ----------
    levels_hpa : sequence of float, optional
        The levels [hPa], pressure descending (``wind_ingest.levels.check_levels_hpa``);
        None: every level at which each file has winds (the backend's ``pressure_levels``).
    paths, area, valid_time, geostrophic, timeout_s, runs
        As :func:`open_forecast`.

    Raises
    ------
    ForecastFileError
        As :func:`open_forecast`; for a level a file does not hold (with the levels it
        has), files whose winds are at different levels (``levels_hpa`` None), a level
        read at another pressure than asked, and a stack that is not one forecast (grids,
        valid times, members differ between levels).
    """
    paths, entry = _of_one_format(paths)
    label = ' + '.join(paths)
    if entry.open_levels is not None:
        per_level = entry.open_levels(paths, levels_hpa, area, valid_time,
                                      geostrophic=geostrophic, timeout_s=timeout_s, runs=runs)
    else:
        levels_hpa = _held_levels(entry, paths, levels_hpa, geostrophic)
        per_level = [entry.open_steps(paths, level, area, valid_time, geostrophic=geostrophic,
                                      timeout_s=timeout_s, runs=runs, temperature=True)
                     for level in levels_hpa]
    try:
        stack = tuple(WindEnsemble.concat(steps, release=True) for steps in per_level)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None
    asked = levels_hpa if levels_hpa is not None else [None] * len(stack)
    for level, ensemble in zip(asked, stack, strict=True):
        got = ensemble.level_pa
        if got is None or (level is not None and abs(got - level * PA_PER_HPA) > 1e-3):
            raise ForecastFileError(
                f'{label}: asked for {"every level" if level is None else f"{level:g} hPa"}, '
                f'read winds at {"an unknown level" if got is None else f"{got:g} Pa"}')
    try:
        return check_stack(stack)
    except EnsembleError as exc:
        raise ForecastFileError(f'{label}: {exc}') from None


def _held_levels(entry: Backend, paths: list[str], levels_hpa: Sequence[float] | None,
                 geostrophic: bool) -> Sequence[float]:
    """The levels to read level by level (:func:`wind_ingest.levels.choose_levels`)."""
    if entry.pressure_levels is None:
        if levels_hpa is None:
            raise ForecastFileError(f'{paths[0]}: {entry.label} files do not list their '
                                    'pressure levels here; give the levels')
        return levels_hpa  # the reader names a level it lacks
    return choose_levels({p: wind_levels(entry.pressure_levels(p), geostrophic)
                          for p in paths}, levels_hpa, geostrophic)


def inspect(path: str | os.PathLike) -> list[str]:
    """The lines that describe what a forecast file holds, by its backend."""
    return backend(path).inspect(os.fspath(path))


def pressure_levels(path: str | os.PathLike) -> dict[float, frozenset[str]]:
    """Each pressure level [hPa] of a forecast file with the fields there, by its backend
    (see the module).

    Raises
    ------
    ForecastFileError
        As :func:`backend`, and for a format whose backend cannot list its levels
        (``PATH: Zarr files do not list their pressure levels here; give the levels``).
    """
    entry = backend(path)
    if entry.pressure_levels is None:
        raise ForecastFileError(f'{os.fspath(path)}: {entry.label} files do not list their '
                                'pressure levels here; give the levels')
    return entry.pressure_levels(os.fspath(path))
