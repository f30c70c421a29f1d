"""The ``fleet`` subcommand: options, reading, planning, writing, the summary."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from grey_quant import quantify
from grey_quant.quantify import quantify_stack
from interval_planner.dask_link import MAX_TIMEOUT_S, MIN_TIMEOUT_S, TlsFiles
from interval_planner.errors import FleetError
from interval_planner.fleet.cluster import (
    DaskPlanner,
)
from interval_planner.fleet.engine import (
    Engine,
    _num_threads,
    _set_threads,
    fleet_planner,
)
from interval_planner.fleet.flights import (
    MAX_BATCH,
    Refused,
    _covers,
    read_flights,
    read_flights_file,
)
from interval_planner.fleet.operations import FlightPlanWriter, SummaryCsv, parsed
from interval_planner.fleet.ordering import (
    plan_fleet,
)
from interval_planner.fleet.summary import (
    FleetSummary,
)
from interval_planner.plan3d import as_levels
from interval_planner.planner import (
    PlannerConfig,
)
from interval_planner.settings import add_method_options, config_kwargs, quantifier_values
from wind_ingest import WindEnsemble


def add_fleet_arguments(p: argparse.ArgumentParser) -> None:
    """The ``fleet`` subcommand's options besides the forecast source (cli.py adds that)."""
    p.add_argument('--flights', metavar='CSV', required=True,
                   help='flights file: flight_id,origin,destination,tas_kt[,departure]'
                        '[,members][,aircraft][,scheduled_utc]; origin/destination ICAO or '
                        'IATA codes or "lat,lon"')
    add_method_options(p)
    p.add_argument('--members', action='store_true',
                   help='also plan every member, for flights whose members cell is empty')
    p.add_argument('--output', '-o', metavar='FILE', required=True,
                   help='results: one TrajectoryInterval document per line (- for stdout)')
    p.add_argument('--csv', metavar='FILE',
                   help='the flat summary, one row per flight (id, airports, aircraft, '
                        'departure, T_lo, T_hi, mean and no-wind time, width, arrivals, '
                        'status, reason); default: beside --output, its name with .csv '
                        '(none with -o -); - for none')
    p.add_argument('--flight-plans', metavar='DIR',
                   help="also write every planned flight's Item 15 routes and waypoint "
                        'tables (with ETOs) into DIR/<flight_id>/, as plan --report does, '
                        'and DIR/item15.csv')
    engine = p.add_mutually_exclusive_group()
    engine.add_argument('--workers', type=int, metavar='N',
                        help='plan on a local Dask cluster of N worker processes '
                             '(default: in this process)')
    engine.add_argument('--scheduler', metavar='tls://HOST:PORT',
                        help='plan on the Dask cluster of this scheduler (tls:// with --tls-*; '
                             'tcp:// on loopback only, unless --allow-plain-tcp)')
    p.add_argument('--threads-per-worker', type=int, metavar='T',
                   help="numba threads of each worker's plans (default: every core; "
                        'in-process: the threads of this process)')
    p.add_argument('--scheduler-timeout', type=float, default=10.0, metavar='S',
                   help=f'how long to try to reach the scheduler [s], {MIN_TIMEOUT_S:g} to '
                        f'{MAX_TIMEOUT_S:g} (default %(default)g)')
    for part, what in (('ca', "the cluster's CA"), ('cert', "this client's certificate"),
                       ('key', "this client's private key (mode 600)")):
        p.add_argument(f'--tls-{part}', default='', metavar='PEM',
                       help=f'{what}, for a tls:// scheduler (python -m '
                            'interval_planner.dask_certs makes them)')
    p.add_argument('--allow-plain-tcp', action='store_true',
                   help='take a tcp:// scheduler off loopback: whoever reaches it runs code '
                        'in this process (Dask moves pickles)')
    p.add_argument('--task-timeout', type=float, default=900.0, metavar='S',
                   help='longest wait for the next batch on the Dask cluster [s], 1 to 86400; '
                        'then the batches still out are answered with errors (default '
                        '%(default)g)')
    p.add_argument('--batch-size', type=int, default=MAX_BATCH, metavar='N',
                   help='most flights per task, of flights that share sweeps (default '
                        '%(default)s; in time each flight is a task)')
    p.add_argument('--quiet', '-q', action='store_true', help='no progress bar')


def csv_output(output: str, given: str | None) -> str | None:
    """Where the fleet CSV goes: ``given`` (``-``: nowhere), else beside the output, its name
    with ``.csv`` for ``.jsonl`` (``.csv`` added to any other name); nowhere with ``-o -``."""
    if given is not None:
        return None if given == '-' else given
    if output == '-':
        return None
    path = Path(output)
    return str(path.with_suffix('.csv') if path.suffix == '.jsonl' else
               path.with_name(path.name + '.csv'))


def _progress_bar(total: int, quiet: bool, stream: TextIO) -> Any:
    """A tqdm bar with rate and ETA on a terminal; None when quiet or not on a terminal."""
    isatty = getattr(stream, 'isatty', None)
    if quiet or isatty is None or not isatty():
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc='planning flights', unit='flight', file=stream,
                dynamic_ncols=True)


def run_fleet_command(args: argparse.Namespace,
                      load: Callable[[], WindEnsemble | tuple[WindEnsemble, ...]],
                      stderr: TextIO | None = None, flight_fields: dict | None = None) -> int:
    """``interval_planner fleet``: 0 when every flight was planned, 1 when some could not be
    planned or were refused (each has its line on stderr, and an error document where it
    has an id); raises FleetError for what stops the whole run (exit 2).

    ``load`` gives the forecast: a series of one valid time is planned at that time with
    shared sweeps (:class:`FleetPlanner`), one of several in time from each flight's
    departure (:class:`TimedFleetPlanner`). A forecast of several levels (a tuple, one
    WindEnsemble per level) or ``flight_fields`` (the run's flight options) plan every
    flight in 3-D, flying its ``aircraft`` cell, one by one: in-process, or on the Dask
    cluster (the levels and the options go to every worker once, with the forecast)."""
    err = sys.stderr if stderr is None else stderr
    for name in ('workers', 'threads_per_worker', 'batch_size'):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise FleetError(f'--{name.replace("_", "-")} {value}: expected >= 1')
    if not 1.0 <= args.task_timeout <= 86400.0:  # NaN too
        raise FleetError(f'--task-timeout {args.task_timeout:g}: expected 1 to 86400 s')
    if not MIN_TIMEOUT_S <= args.scheduler_timeout <= MAX_TIMEOUT_S:  # NaN too
        raise FleetError(f'--scheduler-timeout {args.scheduler_timeout:g}: expected '
                         f'{MIN_TIMEOUT_S:g} to {MAX_TIMEOUT_S:g} s')
    if flight_fields is not None and flight_fields.get('cost_index_kg_per_min') is not None:
        from interval_planner.aircraft import check_cost_index

        check_cost_index(flight_fields['cost_index_kg_per_min'])  # the run's: one line, now
    data = read_flights_file(args.flights)  # a regular file, within MAX_FILE_BYTES
    config = PlannerConfig(**config_kwargs(vars(args)))
    dask: DaskPlanner | None = None
    if args.workers is not None or args.scheduler is not None:
        dask = DaskPlanner(args.scheduler, args.workers, args.threads_per_worker,
                           timeout_s=args.scheduler_timeout,
                           tls=TlsFiles.given(args.tls_ca, args.tls_cert, args.tls_key),
                           allow_plain_tcp=args.allow_plain_tcp,
                           task_timeout_s=args.task_timeout)
    try:
        loaded = load()
        if isinstance(loaded, tuple):  # the levels of a 3-D fleet
            series = as_levels(loaded)
            intervals = as_levels(quantify_stack(loaded, args.quantifier,
                                                 **quantifier_values(args)))
        else:
            series = loaded
            intervals = quantify(series, args.quantifier, **quantifier_values(args))
        in_time = intervals.in_time
        entries, notes = read_flights(data, series.valid_times if in_time
                                      else series.valid_time, config.tas_mps,
                                      forecast_id=series.forecast_id)
        for note in notes:
            err.write(f'interval_planner: note: {note}\n')
        for e in entries:
            if isinstance(e, Refused):
                err.write(f'interval_planner: {args.flights}: {e.message}\n')
        started = time.perf_counter()
        planner: Engine | None = None
        if dask is None:
            _set_threads(args.threads_per_worker)
            planner = fleet_planner(intervals, config, series, flight_fields=flight_fields)
            engine = f'in-process, numba threads {_num_threads()}'
        else:
            dask.prepare(intervals, config, series, flight_fields=flight_fields)
            n = dask.n_workers()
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
        csv_path = csv_output(args.output, args.csv)
        table = None if csv_path is None else open(csv_path, 'w', newline='', encoding='utf-8')
        try:  # the CSV first: a CSV that cannot be written leaves no empty results file
            out = sys.stdout if args.output == '-' else open(args.output, 'w', encoding='utf-8')
        except OSError:
            if table is not None:
                table.close()
                os.unlink(table.name)
            raise
        plans = None
        try:
            if args.flight_plans:
                plans = FlightPlanWriter(args.flight_plans, series)
            rows = None if table is None else SummaryCsv(table)
            for outcome in plan_fleet(entries, planner, dask, args.members, args.batch_size,
                                      on_done=(lambda _o: bar.update(1)) if bar else None):
                if outcome.text is not None:
                    out.write(outcome.text + '\n')
                summary.add(outcome)
                doc = parsed(outcome) if rows is not None or plans is not None else None
                if rows is not None:
                    rows.add(outcome, entries[outcome.index], doc)
                if plans is not None:
                    plans.add(outcome, doc)
        finally:
            if out is not sys.stdout:
                out.close()
            if table is not None:
                table.close()
            if plans is not None:
                plans.close()
            if bar is not None:
                bar.close()
        summary.planning_s = time.perf_counter() - started
        if csv_path is not None:
            summary.outputs.append(('summary CSV', csv_path))
        if plans is not None:
            summary.outputs.append(('flight plans', f'{plans.written} flights in '
                                                    f'{args.flight_plans}'))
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
