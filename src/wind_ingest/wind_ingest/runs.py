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

from collections.abc import Iterable, Mapping
from datetime import datetime
from typing import TypeVar

from wind_ingest.errors import ForecastFileError
from wind_ingest.times import iso_z

__all__ = ['DEFAULT_RUNS', 'LISTED_RUNS', 'RUNS', 'check_run_steps', 'check_runs', 'choose_runs',
           'lead_h', 'run_step', 'runs_lines', 'steps_text']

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
    """``2016-01-09T00:00Z +12 h`` (a run and the step of ``valid`` in it); the run alone
    where ``valid`` is unknown (an undated file: no step to tell)."""
    if run is None:
        return 'run unknown'
    lead = lead_h(valid, run)
    return iso_z(run) if lead is None else f'{iso_z(run)} +{lead:g} h'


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
        when = 'unknown' if valid is None else iso_z(valid)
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


#: Most runs :func:`runs_lines` lists one by one (the first and last of more).
LISTED_RUNS = 12


def runs_lines(pairs: Iterable[tuple[datetime, datetime]]) -> list[str]:
    """What ``inspect`` says of the runs of a file's ``(valid, run)`` pairs: a line per run
    with its steps and valid times (the first and last :data:`LISTED_RUNS` - 2 and 2 of
    more), then a line per valid time that several runs hold.

    ``  run 2016-01-09 00:00 UTC: steps 0, 6 h (2 valid times), valid 2016-01-09 00:00 ..
    2016-01-09 06:00``; ``  valid 2016-01-09 06:00 from 2 runs (2016-01-09T00:00Z +6 h,
    2016-01-09T06:00Z +0 h): read with --runs latest (the latest run), or give one run``.
    """
    by_run: dict[datetime, set[datetime]] = {}
    runs_of: dict[datetime, set[datetime]] = {}
    for when, of in pairs:
        by_run.setdefault(of, set()).add(when)
        runs_of.setdefault(when, set()).add(of)
    listed: list[datetime | None] = list(sorted(by_run))
    if len(listed) > LISTED_RUNS:
        listed = [*listed[:LISTED_RUNS - 2], None, *listed[-2:]]
    lines = []
    for run in listed:
        if run is None:
            lines.append(f'  ... ({len(by_run) - LISTED_RUNS} runs more)')
            continue
        valid = sorted(by_run[run])
        lines.append(f'  run {run:%Y-%m-%d %H:%M} UTC: {steps_text(run, valid)}, valid '
                     + (f'{valid[0]:%Y-%m-%d %H:%M}' if len(valid) == 1
                        else f'{valid[0]:%Y-%m-%d %H:%M} .. {valid[-1]:%Y-%m-%d %H:%M}'))
    for at, runs in sorted(runs_of.items()):
        if len(runs) > 1:
            names = ', '.join(run_step(at, r) for r in sorted(runs))
            lines.append(f'  valid {at:%Y-%m-%d %H:%M} from {len(runs)} runs ({names}): read '
                         'with --runs latest (the latest run), or give one run')
    return lines


def steps_text(run: datetime, valid: list[datetime]) -> str:
    """``step 0 h`` or ``steps 96, 102 h (2 valid times)``: the steps of one run."""
    leads = sorted({float(lead_h(v, run) or 0.0) for v in valid})
    if len(leads) > 1:
        return f'steps {", ".join(f"{h:g}" for h in leads)} h ({len(valid)} valid times)'
    return f'step {leads[0]:g} h'
