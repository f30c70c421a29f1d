"""What a NetCDF file holds, for ``python -m wind_ingest inspect``: its dimensions,
variables and runs, and its pressure levels with the variables at each
(:func:`pressure_levels`, what ``wind_ingest.load.load_levels`` reads); read in a child
process."""

from __future__ import annotations

import os
from collections import defaultdict
from datetime import UTC

import numpy as np

from wind_ingest.backends.isolate import run_isolated
from wind_ingest.backends.netcdf import (
    _LAT_NAMES,
    _LEVEL_NAMES,
    _LIBRARIES,
    _LON_NAMES,
    _TEMPERATURE_NAMES,
    _TIME_NAMES,
    _WIND_NAMES,
    _level_pa,
    _run_times,
    find_variable,
    open_dataset,
    pressure_levels_of,
)
from wind_ingest.errors import ForecastFileError
from wind_ingest.levels import PA_PER_HPA, levels_lines
from wind_ingest.runs import runs_lines

__all__ = ['inspect', 'pressure_levels']


def pressure_levels(path: str | os.PathLike) -> dict[float, frozenset[str]]:
    """Each pressure level [hPa] of a NetCDF file with the fields there: the winds and the
    temperature by the names the reader gives them (``u``, ``v``, ``t``, whatever the file
    calls them), other fields by their own names. A field without a level dimension is at
    the file's one level where a scalar level variable says it, else at none."""
    meta, _ = run_isolated(_levels_of_file, os.fspath(path), preload=_LIBRARIES)
    try:
        return {float(level): frozenset(str(n) for n in names)
                for level, names in meta['levels']}
    except (KeyError, TypeError, ValueError):
        raise ForecastFileError(f'{path}: the NetCDF reader sent a malformed answer') from None


def _levels_of_file(path):
    dataset = open_dataset(path)
    try:
        with dataset:
            held = _levels_here(dataset, path)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    return {'levels': [[level, sorted(names)] for level, names in held.items()]}, {}


def _levels_here(dataset, path) -> dict[float, set[str]]:
    roles: dict[str, str] = {}
    for role, (standard_name, names) in (('u', _WIND_NAMES['east']),
                                         ('v', _WIND_NAMES['north']), ('t', _TEMPERATURE_NAMES)):
        var = find_variable(dataset, standard_name, names)
        if var is not None:
            roles.setdefault(var.name, role)
    scalar_pa = _level_pa(dataset)
    held: defaultdict[float, set[str]] = defaultdict(set)
    for name, var in dataset.variables.items():
        dims = var.dimensions
        if not (set(dims) & set(_LAT_NAMES) and set(dims) & set(_LON_NAMES)):
            continue  # no field on a grid
        label = roles.get(name, name)
        level_dim = next((d for d in dims if d in _LEVEL_NAMES), None)
        if level_dim is not None:
            for level in pressure_levels_of(dataset, path, level_dim):
                held[level].add(label)
        elif scalar_pa is not None:
            held[scalar_pa / PA_PER_HPA].add(label)
    return held


def inspect(path: str | os.PathLike) -> list[str]:
    """The lines that describe a NetCDF file (``python -m wind_ingest inspect``): its
    dimensions, variables, runs and pressure levels; read in a child process."""
    meta, _ = run_isolated(_inspect_here, os.fspath(path), preload=_LIBRARIES)
    return [str(line) for line in meta['lines']]


def _inspect_here(path):
    ds = open_dataset(path)
    try:
        with ds:
            lines = [f'{path}: NetCDF ({ds.data_model}), dimensions '
                     + ', '.join(f'{d}={len(v)}' for d, v in ds.dimensions.items())]
            for name, var in ds.variables.items():
                units = getattr(var, 'units', '')
                text = f'  {name:14s} {var.dtype} {var.dimensions} [{units}]'
                if var.ndim == 1 and var.size > 0 and var.dtype.kind in 'fiu':
                    values = var[:]
                    text += f' {float(values.min()):g}..{float(values.max()):g}'
                if hasattr(var, 'standard_name'):
                    text += f' standard_name={var.standard_name}'
                lines.append(text)
            lines += levels_lines(_levels_here(ds, path))
            lines += _inspect_runs(ds, path)
    except (OSError, RuntimeError, KeyError) as exc:
        raise ForecastFileError(f'{path}: cannot read ({exc})') from None
    return {'lines': lines}, {}


def _inspect_runs(dataset, path) -> list[str]:
    """What ``inspect`` says of the runs (:func:`wind_ingest.runs.runs_lines`), or that they
    are unknown; nothing where the times do not read (the reader says why)."""
    import cftime

    var = next((dataset.variables[n] for n in _TIME_NAMES
                if n in dataset.variables and hasattr(dataset.variables[n], 'units')), None)
    if var is None or var.ndim > 1:
        return []
    try:
        times = [t.replace(tzinfo=UTC) for t in cftime.num2date(
            np.ma.getdata(var[:]).ravel(), var.units, only_use_cftime_datetimes=False,
            only_use_python_datetimes=True)]
        runs = _run_times(dataset, path, var.dimensions[0] if var.ndim else None, len(times))
    except (ForecastFileError, ValueError, TypeError, OverflowError, AttributeError):
        return []
    if not times:
        return []
    if any(r is None for r in runs):
        return [f'  runs unknown (no forecast_reference_time): {len(times)} valid time(s)']
    return runs_lines(zip(times, runs, strict=True))
