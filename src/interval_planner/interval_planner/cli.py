"""Command line: ``python -m interval_planner plan ...`` (also the ``interval_planner`` script).

``plan`` reads an ensemble (GRIB, NetCDF, or the built-in synthetic one), quantifies it and
writes the trajectory interval as JSON (and, with ``--report``, figures and exports).
``report`` turns a result JSON into figures, GeoJSON, route strings and a summary. ``demo``
runs the paper's case on the synthetic ensemble and prints a summary. Errors are one line on
stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from datetime import datetime
from typing import Any, TextIO

from tqdm import tqdm

from grey_quant import QuantError, quantify
from grey_quant.quantify import DEFAULT_QUANTIFIER, quantifier_parameters, quantify_stack
from interval_planner.airports import Endpoint, resolve_endpoint
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.flight_cli import add_flight_options, load_stack, request_fields, wants_3d
from interval_planner.jobs import plan_request
from interval_planner.plan3d import flight_spec
from interval_planner.planner import PlannerConfig, TrajectoryInterval
from interval_planner.settings import (
    BY_NAME,
    add_method_options,
    config_kwargs,
    quantifier_values,
)
from interval_planner.summary import summary
from interval_planner.wire import PlanRequest, forecast_info, result_to_doc
from msgs_json import MessageError, decode, encode
from wind_ingest import (
    Area,
    EnsembleError,
    IngestError,
    SyntheticJet,
    WindEnsemble,
    load_forecast,
    synthetic_ensemble,
    synthetic_series,
)
from wind_ingest.load import open_regular
from wind_ingest.runs import DEFAULT_RUNS, RUNS
from wind_ingest.times import iso_z, parse_time
from wind_ingest.watch import COMPLETIONS, WatchConfig, newest_complete_run

#: The paper's case: (30 N, 90 W) to (60 N, 10 E) (at the default 400 kt).
PAPER_ORIGIN = (30.0, -90.0)
PAPER_DESTINATION = (60.0, 10.0)


#: Files from this size on get a progress message when read [bytes].
LARGE_FILE_BYTES = 20_000_000


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as every other error of this tool
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)


def _end(text: str) -> Endpoint:
    """A route's end: an airport code (IATA or ICAO) or LAT,LON, through the fleet's and the
    PlanRequest's resolver (:func:`interval_planner.airports.resolve_endpoint`)."""
    try:
        return resolve_endpoint(text)
    except ParameterError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog='interval_planner', description=__doc__.split('\n')[0],
                     allow_abbrev=False)
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    p = sub.add_parser('plan', help='plan a trajectory interval and write it as JSON',
                       allow_abbrev=False)
    _source_options(p, required=True,
                    input_help='forecast: GRIB1/GRIB2 files (members stacked by number) or '
                               'NetCDF files with u/v (eastward_wind/northward_wind)',
                    synthetic_help='use the built-in synthetic 34-member North Atlantic '
                                   'ensemble')
    _plan_options(p)
    add_flight_options(p)
    _tas_default_unset(p)
    p.add_argument('--output', '-o', metavar='FILE', default='-',
                   help='JSON output file (default: standard output)')
    p.add_argument('--summary', action='store_true', help='print a summary on stderr')
    p.add_argument('--report', metavar='DIR', help='also write the report (figures, GeoJSON, '
                   'route strings, Markdown) into DIR')
    p.add_argument('--svg', action='store_true', help='with --report: the map as SVG too')
    p.add_argument('--dpi', type=float, default=100.0,
                   help='with --report: PNG resolution [dots per inch] (default %(default)g)')
    p.add_argument('--quiet', '-q', action='store_true', help='no progress messages')
    d = sub.add_parser('demo', help="the paper's case on the synthetic ensemble, with members",
                       allow_abbrev=False)
    d.add_argument('--output', '-o', metavar='FILE', default=None,
                   help='also write the JSON result to FILE')
    d.add_argument('--report', metavar='DIR', help='also write the report into DIR')
    r = sub.add_parser('report', help='figures, GeoJSON, route strings and a summary of a plan',
                       allow_abbrev=False)
    r.add_argument('result', metavar='RESULT',
                   help='a TrajectoryInterval JSON file, or an MCAP recording (its last '
                        '/plan/result of --request, drawn on its /wind/ensemble)')
    r.add_argument('--request', default='default',
                   help='with a recording: the request id to report (default %(default)s)')
    r.add_argument('--output', '-o', metavar='DIR', required=True, help='report folder')
    _source_options(r, required=False,
                    input_help='the forecast the plan used: the map draws its mean wind, the '
                               'tables re-fly the paths on it (every valid time of a plan in '
                               'time)',
                    synthetic_help='the synthetic ensemble (--seed, --steps) as the forecast')
    r.add_argument('--steps', type=int, default=1, metavar='N',
                   help='with --synthetic: N forecast steps 3 h apart, as the plan had them '
                        '(default %(default)s)')
    r.add_argument('--svg', action='store_true', help='the map as SVG too')
    r.add_argument('--dpi', type=float, default=100.0,
                   help='PNG resolution [dots per inch] (default %(default)g)')
    r.add_argument('--quiet', '-q', action='store_true', help='no progress messages')
    from interval_planner.fleet import add_fleet_arguments  # the fleet subcommand (issue 16)
    f = sub.add_parser('fleet', help='plan every flight of a CSV file; one result per line',
                       allow_abbrev=False)
    _source_options(f, required=True, input_help='forecast files (as for plan)',
                    synthetic_help='use the built-in synthetic ensemble')
    f.add_argument('--valid-time', type=_time_type('valid time'), metavar='ISO8601',
                   help='plan on the one step valid at this time (default: every valid time; '
                        'with several, each flight in time from its departure)')
    f.add_argument('--steps', type=int, default=1, metavar='N',
                   help='with --synthetic: N forecast steps 3 h apart, as for plan '
                        '(default %(default)s)')
    add_fleet_arguments(f)
    add_flight_options(f)
    return parser


class Progress:
    """Progress of long steps on stderr, through tqdm: a bar with rate and ETA on a terminal,
    one line per finished step otherwise (a log, a pipe), nothing with ``quiet``."""

    def __init__(self, quiet: bool = False, stream: TextIO | None = None):
        self.quiet = quiet
        self.stream = sys.stderr if stream is None else stream
        self.members = self.counter('planning members', 'member', 'planned {total} member paths')

    @property
    def live(self) -> bool:
        """True on a terminal (bars are redrawn in place there)."""
        isatty = getattr(self.stream, 'isatty', None)
        return bool(isatty is not None and isatty())

    def step(self, text: str) -> None:
        """One line (above a running bar on a terminal)."""
        if self.quiet:
            return
        if self.live:
            tqdm.write(text, file=self.stream)
        else:
            self.stream.write(f'{text}\n')
            self.stream.flush()

    def counter(self, desc: str, unit: str, done_text: str) -> Callable[[int, int], None]:
        """A ``report(done, total)`` callback for work done in parts (member sweeps, runs): a
        tqdm bar with rate and ETA on a terminal; otherwise ``done_text`` (with ``{total}``)
        and the time taken, on one line when the work is complete. ``report(0, total)``
        marks the start."""
        bar: tqdm | None = None
        started = time.perf_counter()

        def report(done: int, total: int) -> None:
            nonlocal bar, started
            if self.quiet:
                return
            if done == 0:
                started = time.perf_counter()
            if self.live:
                if bar is None:
                    bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream,
                               dynamic_ncols=True)
                bar.update(done - bar.n)
                if done >= total:
                    bar.close()
                    bar = None
            elif done >= total:
                self.stream.write(f'{done_text.format(total=total)} in '
                                  f'{time.perf_counter() - started:.1f} s\n')
                self.stream.flush()
                started = time.perf_counter()

        return report


def _source_options(p, required: bool, input_help: str, synthetic_help: str):
    """Where the forecast comes from and how it is read (``plan`` and ``report``)."""
    source = p.add_mutually_exclusive_group(required=required)
    source.add_argument('--input', metavar='FILE', nargs='+',
                        help=input_help + '; or one directory: its newest complete run '
                        '(a watched directory, see the options below)')
    source.add_argument('--synthetic', action='store_true', help=synthetic_help)
    p.add_argument('--seed', type=int, default=SyntheticJet.seed,
                   help='seed of the synthetic ensemble (default %(default)s)')
    p.add_argument('--level', type=float, metavar='HPA',
                   help='pressure level [hPa] (needed where the file holds several)')
    p.add_argument('--area', metavar='LAT0,LAT1,LON0,LON1',
                   help='crop the forecast to this area [deg] (LON1 may exceed 180)')
    p.add_argument('--resample', type=float, metavar='DEG',
                   help='resample the forecast to multiples of DEG (e.g. 1 for integer degrees)')
    p.add_argument('--geostrophic', action='store_true',
                   help='derive geostrophic winds from geopotential (z or gh)')
    p.add_argument('--runs', choices=RUNS, default=DEFAULT_RUNS,
                   help='a valid time the files hold from several runs: "one" refuses it, '
                        '"latest" reads it from its latest run (default %(default)s)')
    w = p.add_argument_group('a directory as --input (docs/ground-station.md#a-watched-'
                             'directory)')
    w.add_argument('--pattern', default='*', metavar='GLOB',
                   help="the forecast files' names in the directory (default %(default)s)")
    w.add_argument('--completion', choices=COMPLETIONS, default='settle',
                   help='a file is complete when marked (NAME.done) or its size is unchanged '
                        'for --settle seconds (settle, the default), or only when marked')
    w.add_argument('--settle', type=float, default=10.0, metavar='S',
                   help='seconds a file must stay unchanged (default %(default)g); a file '
                        'still being written is waited for that long')
    w.add_argument('--expect-steps', type=int, default=0, metavar='N',
                   help='a complete run has at least N valid times (default: not checked)')
    w.add_argument('--expect-members', type=int, default=0, metavar='N',
                   help='a complete run has at least N members (default: not checked)')


def _plan_options(p):
    p.add_argument('--origin', type=_end, default=Endpoint(PAPER_ORIGIN),
                   metavar='CODE|LAT,LON',
                   help='origin: an airport code (IATA JFK or ICAO KJFK) or a position [deg] '
                        '(default 30,-90; write --origin=-10,20 for a negative latitude)')
    p.add_argument('--destination', type=_end, default=Endpoint(PAPER_DESTINATION),
                   metavar='CODE|LAT,LON',
                   help='destination: an airport code or a position [deg] (default 60,10)')
    add_method_options(p)
    p.add_argument('--members', action='store_true',
                   help='also plan every member (the probability-method baseline)')
    p.add_argument('--departure', type=_time_type('departure'), metavar='ISO8601',
                   help='the departure (UTC if no offset): with several forecast steps the '
                        'plan is in time (4-D) from it (default: the first valid time); on one '
                        'step it is recorded (it dates the waypoints)')
    p.add_argument('--valid-time', type=_time_type('valid time'), metavar='ISO8601',
                   help='plan on the one step valid at this time (a static plan)')
    p.add_argument('--steps', type=int, default=1, metavar='N',
                   help='with --synthetic: N forecast steps 3 h apart, the jet drifting and '
                        'strengthening (default %(default)s)')


def _tas_default_unset(p: argparse.ArgumentParser) -> None:
    """``--tas-kt`` of ``plan`` defaults to None (its help still says the default): with an
    aircraft a TAS given flies that TAS, none the type's Mach; :func:`_tas_default` puts
    the default back otherwise."""
    for action in p._actions:
        if action.dest == 'tas_kt':
            action.help = (action.help or '').replace('%(default)s', str(action.default))
            action.default = None


def _tas_default(args: argparse.Namespace) -> float | None:
    """The ``--tas-kt`` given, or None; ``args.tas_kt`` becomes the setting's default when
    none was given (what the 2-D plan flies)."""
    given = getattr(args, 'tas_kt', None)
    if given is None and hasattr(args, 'tas_kt'):
        args.tas_kt = BY_NAME['tas_kt'].default
    return given


def _plan_series(args: argparse.Namespace, series: WindEnsemble, members: bool,
                 progress: Progress, departure: datetime | None = None) -> TrajectoryInterval:
    """Quantify ``series`` and plan the route on it through the one request path
    (:func:`interval_planner.jobs.plan_request`: the rule of time, the cut to the route)."""
    config = PlannerConfig(**config_kwargs(vars(args)))
    intervals = quantify(series, args.quantifier, **quantifier_values(args))
    request = PlanRequest.from_ends('cli', args.origin, args.destination, members=members,
                                    standing=False, departure_time=departure)
    if members and not series.in_time:
        progress.members(0, series.n_members)
    return plan_request(request, intervals, config, series if members else None,
                        progress=progress.members)


def _time_type(what: str) -> Callable[[str], datetime]:
    """The argparse type of a time option: :func:`wind_ingest.times.parse_time`."""
    def parse(text: str) -> datetime:
        try:
            return parse_time(text, what)
        except EnsembleError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def _watched_input(args: argparse.Namespace, progress: Progress) -> list[str]:
    """The files of --input: those given, or of a directory (given alone) its newest complete
    run (:mod:`wind_ingest.watch`), waiting up to --settle for a file still being written."""
    if not any(os.path.isdir(p) for p in args.input):
        return list(args.input)
    if len(args.input) > 1:
        raise ValueError(f'--input {" ".join(args.input)}: a directory is given alone (its '
                         'newest complete run is read), not with other files')
    config = WatchConfig(args.input[0], args.pattern, args.settle, args.completion,
                         args.expect_steps, args.expect_members)
    run = newest_complete_run(config, timeout_s=args.settle + 2.0,
                              waiting=lambda text: progress.step(f'waiting: {text}'))
    progress.step(f'{args.input[0]}: {run.label}, {len(run.paths)} file(s): '
                  f'{", ".join(os.path.basename(p) for p in run.paths)}')
    return list(run.paths)


def _announce_large_files(args: argparse.Namespace, progress: Progress) -> None:
    for path in args.input:
        size = os.path.getsize(path) if os.path.exists(path) else 0
        if size >= LARGE_FILE_BYTES:
            progress.step(f'reading {path} ({size / 1e6:.0f} MB)')


def _load_series(args: argparse.Namespace, progress: Progress,
                 valid_time: datetime | None = None) -> WindEnsemble:
    """Every step of the forecast named by --synthetic (--steps) or --input, or the one step
    valid at ``valid_time``."""
    steps = getattr(args, 'steps', 1)  # `report` has no --steps: one step
    if steps < 1:
        raise ValueError(f'--steps {steps}: expected >= 1')
    if args.synthetic:
        jet = SyntheticJet(seed=args.seed)
        series = (synthetic_series(jet, n_steps=steps) if steps > 1
                  else synthetic_ensemble(jet))
        return series if valid_time is None else series.at(valid_time)
    if steps != 1:
        raise ValueError(f'--steps {steps} is for --synthetic: forecast files bring their '
                         'own valid times')
    args.input = _watched_input(args, progress)
    _announce_large_files(args, progress)
    area = Area.parse(args.area) if args.area else None
    return load_forecast(args.input, args.level, area, args.resample, args.geostrophic,
                         valid_time, runs=args.runs)


def _plan_3d(args: argparse.Namespace, progress: Progress, tas_kt: float | None
             ) -> tuple[TrajectoryInterval, tuple[WindEnsemble, ...]]:
    """The 3-D plan the flight options ask for (:mod:`interval_planner.flight_cli`): its
    FlightSpec checked before the forecast is read; every level quantified; the one
    request path. Returns the plan and the forecast's levels."""
    config = PlannerConfig(**config_kwargs(vars(args)))
    fields = request_fields(args)
    if tas_kt is not None:
        if fields.get('mach') is not None:  # in the units given (FlightSpec's line is in SI)
            raise ParameterError(f'--mach {fields["mach"]:g} and --tas-kt {tas_kt:g}, expected '
                                 'one speed rule (a Mach or a TAS)')
        fields['tas_mps'] = BY_NAME['tas_kt'].to_si(tas_kt)
    request = PlanRequest.from_ends('cli', args.origin, args.destination, members=args.members,
                                    standing=False, departure_time=args.departure, **fields)
    flight_spec(request, config)  # every bad value: one line, before any reading
    stack = _load_levels(args, progress, args.valid_time)
    levels = quantify_stack(stack, args.quantifier, **quantifier_values(args))
    return plan_request(request, levels, config, stack if args.members else None), stack


def _load_levels(args: argparse.Namespace, progress: Progress,
                 valid_time: datetime | None) -> tuple[WindEnsemble, ...]:
    """The forecast's levels of a 3-D plan or fleet (:func:`interval_planner.flight_cli.
    load_stack`): --synthetic (--steps) or --input (a watched directory too)."""
    steps = getattr(args, 'steps', 1)
    if steps < 1:
        raise ValueError(f'--steps {steps}: expected >= 1')
    if not args.synthetic:
        if steps != 1:
            raise ValueError(f'--steps {steps} is for --synthetic: forecast files bring '
                             'their own valid times')
        args.input = _watched_input(args, progress)
        _announce_large_files(args, progress)
    stack = load_stack(args, [] if args.synthetic else args.input,
                       None if args.synthetic else valid_time, steps, load_forecast)
    if valid_time is not None:
        stack = tuple(e.at(valid_time) for e in stack)
    progress.step(f'{len(stack)} level(s): '
                  f'{", ".join(f"{e.level_pa / 100:g} hPa" for e in stack if e.level_pa)}')
    return stack


def _plan_any(args: argparse.Namespace, progress: Progress
              ) -> tuple[TrajectoryInterval, WindEnsemble]:
    """The plan --departure/--valid-time ask for: in time over several steps, or static on
    one; and the forecast it was made on, for provenance (and its first step for the map)."""
    series = _load_series(args, progress, None if args.synthetic else args.valid_time)
    if args.valid_time is not None:  # one step: a departure is recorded (the rule of time)
        series = series.at(args.valid_time)
    return _plan_series(args, series, args.members, progress, args.departure), series


def _from_recording(path, request_id):
    """The last /plan/result of ``request_id`` in a recording, and the ensemble it used (of
    a forecast in time: the step nearest the departure, whose mean wind the map shows)."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    from ros_common.bag import BagError, read_bag
    from wind_ingest.wire import doc_to_stack

    result, ensembles = None, {}
    try:
        for m in read_bag(path, ['/plan/result', '/wind/ensemble']):
            schema = ('msgs_json/EnsembleWindGrid' if m.topic == '/wind/ensemble'
                      else 'msgs_json/TrajectoryInterval')
            doc = decode(deserialize_message(m.data, String).data, schema)
            if m.topic == '/wind/ensemble':
                ensembles[doc['forecast_id']] = doc
            elif doc['request_id'] == request_id:
                result = doc
    except BagError as exc:
        raise MessageError(str(exc)) from None
    if result is None:
        raise MessageError(f'{path}: no /plan/result for request {request_id!r}')
    ensemble = ensembles.get(result['forecast_id'])
    if ensemble is None:
        return result, None
    levels = doc_to_stack(ensemble)
    if isinstance(result.get('lower'), dict) and 'flight_level' in result['lower']:
        return result, tuple(levels)  # a 3-D plan: re-flown level by level
    return result, levels[len(levels) // 2]  # of several levels: the middle one's wind


def _doc_is_3d(doc: dict) -> bool:
    return isinstance(doc.get('lower'), dict) and 'flight_level' in doc['lower']


def _report_levels(args: argparse.Namespace, progress: Progress, doc: dict
                   ) -> tuple[WindEnsemble, ...]:
    """A 3-D plan's forecast for its report: the pressure levels it was planned on
    (``settings.levels_pa``; --level: that one), so that every link is re-flown at its
    level."""
    levels_pa = (doc.get('settings') or {}).get('levels_pa')
    args.levels = ([float(p) / 100.0 for p in levels_pa]
                   if levels_pa and args.level is None else None)
    return _load_levels(args, progress, None)


def _report(doc, folder, forecast, svg, progress: Progress, dpi: float = 100.0):
    """The report of ``doc``, its paths re-flown on ``forecast`` (a series or one step; None:
    still air) as the plan flew them."""
    from interval_planner.outputs import write_report

    files = write_report(doc, folder, svg=svg, dpi=dpi, forecast=forecast)
    progress.step(f"report written to {folder}: {', '.join(p.name for p in files.values())}")


def _check_runs(doc: dict, forecast: WindEnsemble) -> None:
    """Refuse a forecast of other runs than the plan's (where both say theirs): its report
    would re-fly the plan on winds it was not planned on (a watched directory's newest run,
    say, after a newer one arrived)."""
    planned = {parse_time(p['run'], 'run') for p in (doc.get('forecast') or {}).get(
        'provenance') or () if isinstance(p, dict) and isinstance(p.get('run'), str)}
    given = {parse_time(p['run'], 'run') for p in forecast.provenance if 'run' in p}
    if planned and given and not planned <= given:
        raise ValueError(f'the plan was made on run {", ".join(map(iso_z, sorted(planned)))}, '
                         f'the forecast given is of run {", ".join(map(iso_z, sorted(given)))}: '
                         'give the forecast the plan was made on')


def _write(doc: dict, output: str | None):
    text = json.dumps(json.loads(encode(doc)), indent=1)  # validated TrajectoryInterval
    if output == '-':
        sys.stdout.write(text + '\n')
    elif output:
        with open(output, 'w', encoding='utf-8') as f:
            f.write(text + '\n')


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == 'demo':
            started = time.perf_counter()
            synthetic = synthetic_ensemble()
            args = argparse.Namespace(
                origin=PAPER_ORIGIN, destination=PAPER_DESTINATION, quantifier=DEFAULT_QUANTIFIER,
                output=args.output, report=args.report,
                **{q.name: q.default for q in quantifier_parameters()})
            report = args.report
            result = _plan_series(args, synthetic, True, Progress(quiet=True))
            doc = result_to_doc(result, 'demo', forecast_info(synthetic))
            print(f'synthetic ensemble {synthetic.forecast_id}: {synthetic.n_members} members '
                  f'on {synthetic.shape[2]} x {synthetic.shape[3]} nodes')
            print(summary(doc))
            print(f'done in {time.perf_counter() - started:.2f} s')
            _write(doc, args.output)
            if report:
                _report(doc, report, synthetic, False, Progress())
            return 0
        progress = Progress(quiet=getattr(args, 'quiet', False))
        if args.command == 'fleet':
            from interval_planner.fleet import run_fleet_command
            # One valid time is planned at that time (shared sweeps), several in time from
            # each flight's departure.
            if wants_3d(args):  # every flight in 3-D, flying its aircraft cell
                return run_fleet_command(args, lambda: _load_levels(args, progress,
                                                                    args.valid_time),
                                         flight_fields=request_fields(args))
            return run_fleet_command(args, lambda: _load_series(args, progress,
                                                                args.valid_time))
        if args.command == 'report':
            with open_regular(args.result) as f:  # never blocks on a FIFO
                head = f.read()
            is_bag = head.startswith(b'\x89MCAP')
            ensemble: Any = None  # one level, or a 3-D plan's levels
            if is_bag:
                doc, ensemble = _from_recording(args.result, args.request)
            else:
                doc = decode(head, 'msgs_json/TrajectoryInterval')
            if (args.input or args.synthetic) and _doc_is_3d(doc):
                ensemble = _report_levels(args, progress, doc)
                _check_runs(doc, ensemble[0])
            elif args.input or args.synthetic:
                ensemble = _load_series(args, progress)
                _check_runs(doc, ensemble)
            _report(doc, args.output, ensemble, args.svg, progress, args.dpi)
            return 0
        tas_kt = _tas_default(args)
        if wants_3d(args):
            result, stack = _plan_3d(args, progress, tas_kt)
            ensemble = stack  # re-flown level by level; the map's wind the middle level's
            doc = result_to_doc(result, 'cli', forecast_info(stack))
        else:
            result, ensemble = _plan_any(args, progress)
            doc = result_to_doc(result, 'cli', forecast_info(ensemble))
        _write(doc, args.output)
        if args.summary:
            sys.stderr.write(summary(doc) + '\n')
        if args.report:
            _report(doc, args.report, ensemble, args.svg, progress, args.dpi)
        return 0
    except (PlannerError, IngestError, QuantError, MessageError, ValueError, OSError) as exc:
        sys.stderr.write(f'interval_planner: error: {exc}\n')
        return 2


if __name__ == '__main__':
    sys.exit(main())
