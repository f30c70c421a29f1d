"""Which run each valid time of a series comes from: the rule the readers share.

A series of valid times may come from one forecast run (its steps), from analyses (each
valid time its own run at step 0: ERA5 and other reanalyses), or from files of several runs.
Each valid time is read from exactly one run. Where the files hold a valid time from several
runs, the rule (:data:`RUNS`, the ``--runs`` option and the ingest node's ``runs``
parameter) decides:

- ``'one'`` (the default): refused, naming the valid time and its runs;
- ``'latest'``: the latest run of that valid time is kept (the newest forecast of it), the
  others are dropped.

A run is a forecast's reference time: GRIB ``dataDate``/``dataTime``, NetCDF a
``forecast_reference_time`` variable (:mod:`wind_ingest.backends.netcdf`).
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import TypeVar

from wind_ingest.errors import ForecastFileError
from wind_ingest.times import iso_z

__all__ = ['DEFAULT_RUNS', 'RUNS', 'check_run_steps', 'check_runs', 'choose_runs', 'lead_h',
           'run_step']

#: The rules for a valid time that several runs hold (see the module).
RUNS = ('one', 'latest')
#: The default rule: refuse.
DEFAULT_RUNS = 'one'

T = TypeVar('T')


def check_runs(runs: object) -> str:
    """Return ``runs`` if it is one of :data:`RUNS`; else one line naming it and those."""
    if runs not in RUNS:
        raise ForecastFileError(f'runs={runs!r}, expected one of {", ".join(RUNS)}')
    return str(runs)


def lead_h(valid: datetime | None, run: datetime | None) -> float | None:
    """Hours from ``run`` to ``valid`` (a step's lead time), None where either is unknown."""
    if valid is None or run is None:
        return None
    return (valid - run).total_seconds() / 3600.0


def run_step(valid: datetime | None, run: datetime | None) -> str:
    """``2016-01-09T00:00Z +12 h`` (a run and the step of ``valid`` in it)."""
    if run is None:
        return 'run unknown'
    return f'{iso_z(run)} +{lead_h(valid, run):g} h'


def choose_runs(by_time: Mapping[datetime | None, Mapping[datetime | None, T]], runs: str,
                label: str) -> dict[datetime | None, tuple[datetime | None, T]]:
    """The run of every valid time, by the rule ``runs``.

    Parameters
    ----------
    by_time : mapping
        ``{valid time: {run: what the files hold of it}}`` (a run may be None: unknown).
    runs : str
        One of :data:`RUNS`.
    label : str
        The files, for the message.

    Returns
    -------
    dict
        ``{valid time: (run, what it holds)}``, in the order of ``by_time``.

    Raises
    ------
    ForecastFileError
        ``runs='one'`` and a valid time of several runs: ``FILES: valid time T comes from 2
        runs (R1 +12 h, R2 +0 h): give one run per valid time, or --runs latest (runs:=latest)
        to keep the latest``; ``runs='latest'`` and a valid time of runs not all known.
    """
    runs = check_runs(runs)
    chosen: dict = {}
    for valid, held in by_time.items():
        if len(held) == 1:
            chosen[valid] = next(iter(held.items()))
            continue
        known = sorted(r for r in held if r is not None)
        order = known + [None] * (len(held) - len(known))
        names = ', '.join(run_step(valid, r) for r in order)
        when = iso_z(valid)
        if runs == 'one':
            raise ForecastFileError(
                f'{label}: valid time {when} comes from {len(held)} runs ({names}): give one '
                'run per valid time, or --runs latest (runs:=latest) to keep the latest')
        if len(known) != len(held):
            raise ForecastFileError(
                f'{label}: valid time {when} comes from {len(held)} runs ({names}), not all '
                'of known time: the latest cannot be told')
        chosen[valid] = (known[-1], held[known[-1]])
    return chosen


def check_run_steps(valid_by_run: Mapping[datetime | None, list], label: str) -> None:
    """Refuse a run with a missing step: one whose steps (lead times) are spaced wider
    somewhere than right after (steps 0, 3, 6, 12, 15 h lack 9 h). Lead times may grow
    coarser (a forecast's 1 h, then 3 h, then 6 h) but a wider gap followed by a narrower
    one is a hole; steps of a run at the end cannot be told missing.

    Raises
    ------
    ForecastFileError
        ``FILES: run R has steps 0, 3, 6, 12, 15 h: a step is missing between 6 and 12 h
        (its steps are 3 h apart after)``.
    """
    for run, valid in valid_by_run.items():
        if run is None or len(valid) < 3:
            continue
        leads = sorted(float(lead_h(v, run) or 0.0) for v in valid)
        gaps = [b - a for a, b in zip(leads, leads[1:], strict=False)]
        for k in range(len(gaps) - 1):
            if gaps[k] > gaps[k + 1] + 1e-9:
                raise ForecastFileError(
                    f'{label}: run {iso_z(run)} has steps '
                    f'{", ".join(f"{h:g}" for h in leads)} h: a step is missing between '
                    f'{leads[k]:g} and {leads[k + 1]:g} h (its steps are {gaps[k + 1]:g} h '
                    'apart after)')
