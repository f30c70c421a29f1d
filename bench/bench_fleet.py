"""Benchmark: fleet planning of the committed North Atlantic day (issue 16), in one run.

Paper grid (801 x 401, K = 20), synthetic ensemble, interval + mean-wind + no-wind paths;
measured one after the other in this run, so every ratio is against a baseline of the same
run on the same (shared, loaded) machine:

1. the library alone, one process, one ``plan()`` per flight with a reused Planner, on the
   first ``--sample`` flights (plans/s): the baseline of the issue;
2. the library with shared sweeps, ``FleetPlanner.plan`` on every flight, numba on all cores
   (no documents): "the library on all cores";
3. ``interval_planner fleet`` with its defaults (in-process): the planning part, its rate
   against 2 (target >= 0.85);
4. ``fleet --workers 1 --threads-per-worker 1`` and ``--workers 2 --threads-per-worker 1``:
   the planning part (start-up reported apart), target ratio >= 1.7;
   beside them, the machine's own ceiling for two: the same flights planned without Dask in
   two processes at once (one numba thread each) against one alone, so that a shortfall of
   the workers can be told from one of the (virtual) machine;
5. the whole day, default and ``--workers 2``, and with ``--members``: total time (target
   60 s) and peak memory.

The compared configurations (1 to 4) run on the first ``--subset`` flights, ``--repeat``
times each, alternating, and the best run of each counts: the machine is shared, and the
best run is the one least disturbed by others' work. Whole-day figures (5) are single runs.
Run: ``.venv/bin/python bench/bench_fleet.py [--subset N] [--repeat R] [--no-members]
[--no-day]``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchlib import cpu_ticks

REPO = Path(__file__).resolve().parents[1]
DAY = REPO / 'data' / 'flights.csv'

#: Runs the command line in a child and reports its peak memory on its last stderr line.
CHILD = ('import resource, sys\n'
         'from interval_planner.cli import main\n'
         'code = main(sys.argv[1:])\n'
         'sys.stderr.write(f"peak_rss_kb {resource.getrusage(resource.RUSAGE_SELF)'
         '.ru_maxrss}\\n")\n'
         'sys.exit(code)\n')


def _cli(flights: Path, *extra: str) -> dict:
    """One ``interval_planner fleet`` run in a child process: its figures."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'results.jsonl'
        started = time.perf_counter()
        run = subprocess.run([sys.executable, '-c', CHILD, 'fleet', '--synthetic', '--flights',
                              str(flights), '-o', str(out), '--quiet', *extra],
                             capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - started
        lines = out.read_text().count('\n') if out.exists() else 0
        size = out.stat().st_size if out.exists() else 0
    if run.returncode != 0:
        raise SystemExit(f'fleet {" ".join(extra)} failed ({run.returncode}):\n{run.stderr}')
    err = run.stderr
    total = re.search(r'total time\s+([\d.]+) s \(start-up ([\d.]+) s, planning ([\d.]+) s',
                      err)
    planned = re.search(r'planned \(ok\)\s+(\d+)', err)
    rss = re.search(r'peak_rss_kb (\d+)', err)
    assert total and planned and rss, err
    return {'wall_s': wall, 'startup_s': float(total[2]), 'planning_s': float(total[3]),
            'planned': int(planned[1]), 'lines': lines, 'peak_mb': int(rss[1]) / 1024,
            'output_mb': size / 1e6}


#: The work of one ``--workers 1 --threads-per-worker 1`` worker without Dask: plan the
#: flights file in process on one numba thread, documents included, once the file named
#: second appears (so that copies started together plan together); prints the seconds.
SOLO = ('import os, sys, time\n'
        'from grey_quant import quantify\n'
        'from interval_planner.fleet import FleetPlanner, plan_fleet, read_flights\n'
        'from interval_planner.planner import warm_up\n'
        'from wind_ingest import synthetic_ensemble\n'
        'warm_up()\n'
        'ens = synthetic_ensemble()\n'
        'planner = FleetPlanner(quantify(ens, "grey", 2.5),\n'
        '                       ensemble=ens)\n'
        'entries, _ = read_flights(open(sys.argv[1], "rb").read(), ens.valid_time)\n'
        'while not os.path.exists(sys.argv[2]):\n'
        '    time.sleep(0.005)\n'
        'started = time.perf_counter()\n'
        'for _ in plan_fleet(entries, planner):\n'
        '    pass\n'
        'print(time.perf_counter() - started)\n')


def _solo(flights: Path, copies: int) -> float:
    """Seconds of the slowest of ``copies`` SOLO processes planning at once."""
    with tempfile.TemporaryDirectory() as tmp:
        go = Path(tmp) / 'go'
        env = {**os.environ, 'NUMBA_NUM_THREADS': '1'}
        procs = [subprocess.Popen([sys.executable, '-c', SOLO, str(flights), str(go)], env=env,
                                  stdout=subprocess.PIPE, text=True) for _ in range(copies)]
        time.sleep(1.0)
        while any(p.poll() is None for p in procs) and not _all_waiting(procs):
            time.sleep(0.2)
        go.touch()
        outs = [p.communicate(timeout=3600)[0] for p in procs]
    if any(p.returncode != 0 for p in procs):
        raise SystemExit('the solo planning child failed')
    return max(float(o.split()[-1]) for o in outs)


def _all_waiting(procs: list[subprocess.Popen]) -> bool:
    """Whether every child has used no CPU for a while (loaded, polling for the go file)."""
    def ticks(pid: int) -> int:
        try:
            with open(f'/proc/{pid}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
            return int(fields[11]) + int(fields[12])
        except (OSError, ValueError, IndexError):
            return 0
    before = [ticks(p.pid) for p in procs]
    time.sleep(0.5)
    return all(ticks(p.pid) - b <= 2 for p, b in zip(procs, before, strict=True))


_TICKS = [cpu_ticks()]


def _load() -> str:
    """The load average, and the share of the CPU the host stole from this (virtual)
    machine since the last call: a shared host's steal stretches every figure here."""
    one, five, _ = os.getloadavg()
    (steal0, total0), (steal1, total1) = _TICKS[-1], cpu_ticks()
    _TICKS.append((steal1, total1))
    stolen = (f', CPU stolen by the host {100 * (steal1 - steal0) / (total1 - total0):.0f} %'
              if total1 > total0 else '')
    return f'load average {one:.1f} (1 min), {five:.1f} (5 min){stolen}'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--subset', type=int, default=400,
                        help='flights (the first of the day) of the repeated comparisons '
                             '(default %(default)s)')
    parser.add_argument('--repeat', type=int, default=3,
                        help='runs of each compared configuration, alternating; the best '
                             'counts (default %(default)s)')
    parser.add_argument('--sample', type=int, default=40,
                        help='flights of the per-flight plan() baseline (default %(default)s)')
    parser.add_argument('--no-members', action='store_true', help='skip the members day')
    parser.add_argument('--no-day', action='store_true', help='skip the whole-day runs (5)')
    args = parser.parse_args(argv)

    import numba

    from grey_quant import quantify
    from interval_planner import Planner, PlannerConfig, plan
    from interval_planner.fleet import FleetPlanner, Flight, read_flights
    from interval_planner.planner import warm_up
    from wind_ingest import synthetic_ensemble

    warm_up()
    with tempfile.TemporaryDirectory() as tmp:
        subset_file = Path(tmp) / 'flights.csv'
        lines = DAY.read_text().splitlines(keepends=True)
        subset_file.write_text(''.join(lines[:args.subset + 1]))
        ensemble = synthetic_ensemble()
        intervals = quantify(ensemble, 'grey', 2.5)
        day, _ = read_flights(DAY, ensemble.valid_time)
        flights = [e for e in day if isinstance(e, Flight)]
        subset = flights[:args.subset]
        print(f'fleet benchmark: {DAY.relative_to(REPO)} ({len(flights)} flights), paper '
              f'grid, interval + mean + no-wind; {os.cpu_count()} cores, numba threads '
              f'{numba.get_num_threads()} ({numba.threading_layer() if _ran() else "?"}); '
              f'comparisons on the first {len(subset)} flights, each configuration run '
              f'{args.repeat} times alternating, the best run counts; {_load()}')

        config = PlannerConfig()
        planner = Planner(intervals.lat_deg, intervals.lon_deg, config)
        fleet = FleetPlanner(intervals, config, ensemble,
                             planner=planner)

        def per_flight() -> float:
            sample = flights[:args.sample]
            started = time.perf_counter()
            for f in sample:
                plan(intervals, f.origin_deg, f.destination_deg,
                     PlannerConfig(tas_mps=f.tas_mps), planner=planner)
            return len(sample) / (time.perf_counter() - started)

        def shared() -> float:
            started = time.perf_counter()
            fleet.plan(subset)
            return len(subset) / (time.perf_counter() - started)

        def cli_rate(*extra: str) -> tuple[float, dict]:
            r = _cli(subset_file, *extra)
            return r['planned'] / r['planning_s'], r

        best: dict[str, float] = {}
        startup: dict[str, float] = {}
        def ceiling(copies: int) -> float:
            return copies * len(subset) / _solo(subset_file, copies)

        runs = {'per-flight': lambda: (per_flight(), None),
                'library': lambda: (shared(), None),
                'default': lambda: cli_rate(),
                'workers 1': lambda: cli_rate('--workers', '1', '--threads-per-worker', '1'),
                'workers 2': lambda: cli_rate('--workers', '2', '--threads-per-worker', '1'),
                'solo 1': lambda: (ceiling(1), None),
                'solo 2': lambda: (ceiling(2), None)}
        for _ in range(args.repeat):
            for name, run in runs.items():
                rate, r = run()
                best[name] = max(best.get(name, 0.0), rate)
                if r is not None:
                    startup[name] = min(startup.get(name, 1e9), r['startup_s'])
        print(f"1. library, one plan() per flight ({args.sample} flights): "
              f"{best['per-flight']:.1f} plans/s")
        print(f"2. library, shared sweeps (FleetPlanner.plan, all cores, no documents): "
              f"{best['library']:.1f} plans/s; x{best['library'] / best['per-flight']:.1f} "
              'the per-flight plan()')
        print(f"3. fleet, default (in-process; documents validated and written): "
              f"{best['default']:.1f} plans/s on the plans; "
              f"{best['default'] / best['library']:.2f} of the library on all cores "
              '[target >= 0.85]')
        for w in (1, 2):
            print(f"4. fleet --workers {w} --threads-per-worker 1: {best[f'workers {w}']:.1f} "
                  f"plans/s on the plans; start-up {startup[f'workers {w}']:.1f} s apart "
                  '(cluster, the forecast to each worker, its planner)')
        print(f"   --workers 2 / --workers 1: x{best['workers 2'] / best['workers 1']:.2f} "
              f"[target >= 1.7]; --workers 2 / default: "
              f"x{best['workers 2'] / best['default']:.2f}; {_load()}")
        print(f"4. the machine's own ceiling, without Dask: the same flights planned in two "
              f"processes at once, one numba thread each, against one alone: "
              f"x{best['solo 2'] / best['solo 1']:.2f} ({best['solo 1']:.1f} and "
              f"{best['solo 2']:.1f} plans/s); --workers 2 / --workers 1 is "
              f"{(best['workers 2'] / best['workers 1']) / (best['solo 2'] / best['solo 1']):.2f}"
              " of it")

        # 5. the whole day, once each
        days = (('default', ()),
                ('--workers 2 --threads-per-worker 1',
                 ('--workers', '2', '--threads-per-worker', '1')))
        for label, extra in () if args.no_day else days:
            r = _cli(DAY, *extra)
            memory = ('' if extra else
                      f", peak memory {r['peak_mb']:.0f} MB")
            print(f"5. the day ({r['planned']} flights), {label}: {r['wall_s']:.1f} s in all "
                  f"[target <= 60 s] (start-up {r['startup_s']:.1f} s, planning "
                  f"{r['planning_s']:.1f} s){memory}, {r['output_mb']:.0f} MB of results")
        if not (args.no_members or args.no_day):
            r = _cli(DAY, '--members')
            print(f"   with --members ({ensemble.n_members} member paths each), default: "
                  f"{r['wall_s']:.1f} s in all (planning {r['planning_s']:.1f} s), peak "
                  f"memory {r['peak_mb']:.0f} MB, {r['output_mb']:.0f} MB of results")
        print(f'   {_load()}')
    return 0


def _ran() -> bool:
    """Whether numba has started its threads (threading_layer() raises before that)."""
    import numba
    try:
        numba.threading_layer()
    except ValueError:
        return False
    return True


if __name__ == '__main__':
    sys.exit(main())
