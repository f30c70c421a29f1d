"""Benchmark of the first run after an install: numba's kernel cache empty, against filled
by the install's warm-up step (``python -m interval_planner.warm``, run by ``make``).

Each case runs in fresh processes with a cache directory of its own (``NUMBA_CACHE_DIR``), so
nothing of this checkout's cache is used or changed. Printed, same run:

- the demo's plan from the command line (in time, 5 valid times, all 34 members) as the
  first plan with an empty cache, and as the first plan after the warm-up step; the ratio;
- the warm-up step itself, with an empty cache and with the cache it filled;
- with ``--demo``: the whole ``make demo`` pipeline (three node processes; domain
  ``$ROS_DOMAIN_ID`` or 42), its "time to result", both ways.

Run: ``.venv/bin/python bench/bench_first_run.py [--demo]`` (about 1 min; 2 min with --demo).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time

PLAN = [sys.executable, '-m', 'interval_planner', 'plan', '--synthetic', '--steps', '5',
        '--members', '-o', os.devnull]
WARM = [sys.executable, '-m', 'interval_planner.warm']
TARGET_S = 10.0  # the first result of `make demo` after an install


def timed_run(cmd: list[str], cache: str) -> tuple[float, str]:
    """Wall time [s] of ``cmd`` with numba's cache in ``cache``, and its output."""
    env = {**os.environ, 'NUMBA_CACHE_DIR': cache}
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return time.perf_counter() - start, proc.stdout + proc.stderr


def demo_time_to_result_s(cache: str, out: str) -> float:
    """The demo's own "time to result" [s] (from its start to the first /plan/result)."""
    _, text = timed_run([sys.executable, '-m', 'pipeline_bringup.demo', '--output',
                         os.path.join(out, 'plan.json'), '--report',
                         os.path.join(out, 'report')], cache)
    found = re.search(r'time to result ([0-9.]+) s', text)
    if found is None:
        raise SystemExit(f'bench_first_run: the demo printed no "time to result":\n{text}')
    return float(found.group(1))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--demo', action='store_true', help='also run the ROS demo both ways')
    args = parser.parse_args()
    print(f'load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores')
    with tempfile.TemporaryDirectory() as empty, tempfile.TemporaryDirectory() as filled:
        cold_s, _ = timed_run(PLAN, empty)
        warm_step_s, _ = timed_run(WARM, filled)
        after_s, _ = timed_run(PLAN, filled)
        again_s, text = timed_run(WARM, filled)
        print(f'first CLI plan in time with members: {cold_s:5.1f} s with an empty numba '
              f'cache, {after_s:5.1f} s after the warm-up step: {cold_s / after_s:.1f}x faster')
        print(f'warm-up step (python -m interval_planner.warm): {warm_step_s:5.1f} s with an '
              f'empty cache (compiling), {again_s:4.1f} s with it filled '
              f'({text.strip().splitlines()[-1].split(": ", 1)[1]})')
        if args.demo:
            with tempfile.TemporaryDirectory() as cold_cache, \
                    tempfile.TemporaryDirectory() as out:
                demo_cold_s = demo_time_to_result_s(cold_cache, out)
                demo_after_s = demo_time_to_result_s(filled, out)
            print(f'make demo, time to result: {demo_cold_s:5.1f} s with an empty cache, '
                  f'{demo_after_s:5.1f} s after the warm-up step '
                  f'({demo_cold_s / demo_after_s:.1f}x)'
                  f'  [target <= {TARGET_S:g} s]')
    print(f'load average after: {os.getloadavg()[0]:.2f}')


if __name__ == '__main__':
    main()
