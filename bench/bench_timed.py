"""Benchmark of planning in time (4-D) against the static plan, in the same run.

The paper's grid (801 x 401, K = 20), the synthetic ensemble's grey intervals: the static
interval plan (``plan``: interval, mean-wind and no-wind paths, 4 sweeps) and the same on 6
forecast steps 3 h apart (``plan_in_time``; the steps here are the jet drifted east by
2 deg per step, so the times really move). The two run in turn; medians of wall and CPU
time (the CPU ratio is the steadier on a shared machine); target: 4-D within 2x the static
plan. Both are given the planner (its tables built once), as a node reuses it.
Run: ``.venv/bin/python bench/bench_timed.py [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from datetime import UTC, datetime, timedelta

import numpy as np

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, plan
from interval_planner.timed import plan_in_time
from wind_ingest import SyntheticJet, WindEnsemble, synthetic_ensemble

ORIGIN, DESTINATION = (30.0, -90.0), (60.0, 10.0)


def medians(fns: dict, repeat: int) -> dict[str, tuple[float, float]]:
    """Median wall and CPU (all threads) seconds of each function, run in turn ``repeat``
    times: on a shared machine the ratio of CPU times is the steadier figure."""
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            fn()
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (float(np.median(wall[name])), float(np.median(cpu[name]))) for name in fns}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='5 runs instead of 9')
    repeat = 5 if parser.parse_args().quick else 9
    base = SyntheticJet()
    start = datetime(2016, 1, 9, tzinfo=UTC)
    steps = quantify(WindEnsemble.concat([synthetic_ensemble(dataclasses.replace(
        base, phase_deg=base.phase_deg + 2.0 * k)).replace(
            valid_times=(start + timedelta(hours=3 * k),)) for k in range(6)]))
    first = steps.step(0)
    config = PlannerConfig()
    planner = Planner(steps.lat_deg, steps.lon_deg, config)
    plan(first, ORIGIN, DESTINATION, config, planner=planner)  # compile / load
    timed = plan_in_time(steps, start, ORIGIN, DESTINATION, config, planner=planner)
    figures = medians({
        'static': lambda: plan(first, ORIGIN, DESTINATION, config, planner=planner),
        'timed': lambda: plan_in_time(steps, start, ORIGIN, DESTINATION, config,
                                      planner=planner)}, repeat)
    (static_s, static_cpu), (timed_s, timed_cpu) = figures['static'], figures['timed']
    print(f'static plan (4 sweeps):           {static_s * 1e3:7.1f} ms median '
          f'({static_cpu * 1e3:.0f} ms CPU)')
    print(f'plan in time, 6 steps (4 sweeps): {timed_s * 1e3:7.1f} ms median '
          f'({timed_cpu * 1e3:.0f} ms CPU): x{timed_s / static_s:.2f} the static plan '
          f'(CPU x{timed_cpu / static_cpu:.2f})  [target <= x2]')
    print(f'4-D trajectory interval [{timed.lower.time_s:.0f}, {timed.upper.time_s:.0f}] s; '
          f'FIFO bound {timed.settings["fifo_bound"]:.4f} (< 1 keeps the sweep exact)')


if __name__ == '__main__':
    main()
