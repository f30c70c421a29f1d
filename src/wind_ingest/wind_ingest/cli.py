"""Command line: ``python -m wind_ingest inspect FILE [FILE ...]`` and ``python -m wind_ingest
fetch SOURCE ...``.

``inspect`` lists what a forecast file holds (variables, levels, members, times, area), so an
operator can choose the level and area to plan with: each file by the backend of its format
(:func:`wind_ingest.backends.inspect`), decoded in a child process, as every reader of the
package does. With ``--levels`` it then reads the files' pressure levels as one stack, as
the ingest node does with its ``levels`` parameter (:func:`wind_ingest.load.load_levels`),
and prints a line per level (steps, members, grid, strongest wind, temperature). Errors are
one line on stderr, exit code 2.

``fetch`` downloads a run of a forecast source into the watched directory
(:mod:`wind_ingest.fetch`): one line on stdout saying what it wrote (or why nothing was
needed), exit code 0; a failed download is one line on stderr, exit code 1, and nothing is
written; bad options are one line, exit code 2. ``--help`` imports no client and starts
nothing.
"""

from __future__ import annotations

import argparse
import signal
import sys

from wind_ingest.backends import inspect
from wind_ingest.errors import FetchError, IngestError

#: Exit codes of ``fetch``: a download that failed (nothing written), bad options.
EXIT_FETCH_FAILED = 1
EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        sys.stderr.write(f'{self.prog}: error: {message}\n')
        sys.exit(2)


def _fetch_parser(sub) -> None:
    from wind_ingest import fetch as f
    sources = ', '.join(
        f'{name} ({s.label}' + (f', members 0-{s.members[-1]})' if s.members else ')')
        for name, s in f.SOURCES.items())
    p = sub.add_parser(
        'fetch', help='download a forecast run into the watched directory',
        description='Download the fields a plan needs (parameters at levels, steps, members) '
        'of one run of a source by HTTP range requests, crop them to an area, and write the '
        'run atomically into the watched directory as SOURCE-YYYYmmddTHHZ.grib2 with its '
        f'marker .done. Sources: {sources}.')
    p.add_argument('source', choices=list(f.SOURCES), metavar='SOURCE',
                   help=f'one of {", ".join(f.SOURCES)}')
    p.add_argument('--run', default='latest', metavar='ISO8601|latest',
                   help='run (reference) time, UTC without a zone, e.g. 2026-12-19T00Z; '
                   'latest (default): the newest run published with every step of the plan')
    p.add_argument('--steps', required=True, metavar='HOURS',
                   help='forecast steps [h]: 0,6,12 or 0-48/6 (FROM-TO/BY), or a mix')
    p.add_argument('--levels', required=True, metavar='HPA',
                   help='pressure levels [hPa], e.g. 200,250,300')
    p.add_argument('--params', default=','.join(f.DEFAULT_PARAMS), metavar='NAMES',
                   help=f'parameters, some of {",".join(f.PARAMS)} (default: '
                   f'{",".join(f.DEFAULT_PARAMS)})')
    p.add_argument('--members', default=None, metavar='NUMBERS|all',
                   help='ensemble members (ecmwf-ens, gefs): 0-10, 0,3,7 or all (default); '
                   '0 is the control')
    p.add_argument('--area', default=None, metavar='LAT0,LAT1,LON0,LON1',
                   help='crop every field to the nodes enclosing this area [deg]; LON1 may '
                   'pass 180; default: whole fields')
    p.add_argument('-o', '--output', required=True, metavar='DIR',
                   help='the watched directory (must exist)')
    p.add_argument('--base-url', default=None, metavar='URL',
                   help='a mirror laid out as the source (ECMWF: as data.ecmwf.int; NOAA: as '
                   'the AWS open-data bucket); default: the source itself')
    p.add_argument('--product', default=None, metavar='NAME',
                   help='ECMWF resolution (0p25) or NOAA product (gfs: pgrb2.0p25, '
                   'pgrb2.0p50, pgrb2.1p00; gefs: atmos.5, atmos.5b, atmos.25)')
    p.add_argument('--timeout-s', type=float, default=f.DEFAULT_TIMEOUT_S, metavar='S',
                   help=f'longest the whole download may take [s] (default '
                   f'{f.DEFAULT_TIMEOUT_S:g})')
    p.add_argument('--retries', type=int, default=f.DEFAULT_RETRIES, metavar='N',
                   help='tries after the first of a request that failed short of a definite '
                   f'answer (default {f.DEFAULT_RETRIES})')
    p.add_argument('--retry-wait-s', type=float, default=f.DEFAULT_RETRY_WAIT_S, metavar='S',
                   help=f'wait before a retry [s] (default {f.DEFAULT_RETRY_WAIT_S:g})')
    p.add_argument('--keep', type=int, default=f.DEFAULT_KEEP, metavar='N',
                   help=f'runs of the source kept in DIR (default {f.DEFAULT_KEEP}); 0 keeps all')
    p.add_argument('--force', action='store_true',
                   help='fetch even when the run is complete in DIR')
    p.add_argument('-v', '--verbose', action='store_true',
                   help='a line on stderr per request fetched')
    p.add_argument('-q', '--quiet', action='store_true', help='no line on success')


def _count(n: int, what: str) -> str:
    return f'{n} {what}' + ('' if n == 1 else 's')


def _fetch(args) -> int:
    from wind_ingest import fetch as f
    from wind_ingest.errors import EnsembleError
    from wind_ingest.grids import Area
    from wind_ingest.times import iso_z
    try:
        plan = f.FetchPlan(
            source=args.source, run=f.parse_run(args.run), steps_h=f.parse_hours(args.steps),
            levels_hpa=f.parse_levels(args.levels),
            params=tuple(dict.fromkeys(p.strip() for p in args.params.split(',') if p.strip())),
            members=None if args.members is None else f.parse_members(args.members),
            area=None if args.area is None else Area.parse(args.area),
            base_url=args.base_url, product=args.product)
    except (FetchError, EnsembleError) as exc:
        sys.stderr.write(f'wind_ingest fetch: error: {exc}\n')
        return EXIT_USAGE

    def progress(line: str) -> None:
        sys.stderr.write(f'wind_ingest fetch: {line}\n')

    note = progress if args.verbose else None

    def terminated(signum, frame):
        raise KeyboardInterrupt  # the fetch stops its download and removes its files

    previous = signal.signal(signal.SIGTERM, terminated)  # systemd's stop, timeout(1)
    try:
        result = f.fetch(plan, args.output, timeout_s=args.timeout_s, retries=args.retries,
                         retry_wait_s=args.retry_wait_s, keep=args.keep, force=args.force,
                         note=note)
    except FetchError as exc:
        sys.stderr.write(f'wind_ingest fetch: error: {exc}\n')
        return EXIT_FETCH_FAILED
    except KeyboardInterrupt:
        sys.stderr.write('wind_ingest fetch: interrupted; nothing written\n')
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    if not args.quiet:
        if result.skipped:
            print(f'wind_ingest fetch: up to date: {result.skipped}')
        else:
            mb = result.downloaded_bytes / 1e6
            removed = (f'; removed {len(result.removed)} older run(s)' if result.removed
                       else '')
            credit = '; ECMWF open data, CC BY 4.0' if plan.spec.client == 'ecmwf-opendata' \
                else ''
            counts = ', '.join(_count(n, what) for n, what in (
                (len(plan.steps_h), 'step'), (len(plan.member_numbers), 'member'),
                (len(plan.levels_hpa), 'level'), (len(plan.params), 'parameter')))
            print(f'wind_ingest fetch: {result.path}: run {iso_z(result.run)}, '
                  f'{result.n_fields} fields ({counts}), {mb:.1f} MB downloaded{removed}'
                  f'{credit}')
    return 0


def _levels_option(text: str) -> tuple[float, ...] | None:
    """The levels of ``--levels`` (None: all); one line for anything else."""
    from wind_ingest.levels import parse_levels_hpa

    wanted = parse_levels_hpa(text)
    if wanted == ():
        raise IngestError(f'--levels {text!r}, expected pressure levels in hPa (200,250,300) '
                          'or all')
    return wanted


def _stack_lines(files: list[str], levels: tuple[float, ...] | None) -> list[str]:
    """What ``inspect --levels`` prints: the stack the files give, one line per level."""
    import numpy as np

    from wind_ingest.levels import PA_PER_HPA, levels_text
    from wind_ingest.load import load_levels

    stack = load_levels(files, levels)
    lines = [f'{" + ".join(files)}: a stack of {_count(len(stack), "level")} '
             f'({levels_text(e.level_pa / PA_PER_HPA for e in stack if e.level_pa)} hPa)']
    for e in stack:
        speed = float(np.hypot(e.east_mps, e.north_mps).max())
        t = ('no temperature' if e.temperature_k is None else
             f'temperature {e.temperature_k.min():.1f}..{e.temperature_k.max():.1f} K')
        level = 'unknown level' if e.level_pa is None else f'{e.level_pa / PA_PER_HPA:g} hPa'
        lines.append(f'  {level}: {_count(e.n_steps, "step")}, {_count(e.n_members, "member")}'
                     f', {e.shape[2]} x {e.shape[3]} nodes, wind up to {speed:.1f} m/s, {t}')
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog='wind_ingest', description='Inspect forecast files; download runs '
                     'into the watched directory.')
    sub = parser.add_subparsers(dest='command', required=True, parser_class=_Parser)
    p = sub.add_parser('inspect', help='list variables, levels, members, times and area')
    p.add_argument('files', nargs='+', metavar='FILE')
    p.add_argument('--levels', default=None, metavar='HPA|all',
                   help='then read these pressure levels [hPa] of the files as one stack '
                   '(200,250,300; all: every level with u and v), as the ingest node does, '
                   'and print a line per level')
    _fetch_parser(sub)
    args = parser.parse_args(argv)
    if args.command == 'fetch':
        return _fetch(args)
    try:
        levels = None if args.levels is None else _levels_option(args.levels)
        for path in args.files:
            print('\n'.join(inspect(path)))
        if args.levels is not None:
            print('\n'.join(_stack_lines(args.files, levels)))
    except IngestError as exc:
        sys.stderr.write(f'wind_ingest: error: {exc}\n')
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
