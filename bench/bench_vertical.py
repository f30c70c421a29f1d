"""Benchmark of the 3-D layered sweep (``interval_planner.vertical``) against the 2-D plan.

The paper's grid (801 x 401 nodes, K = 20, ``PlannerConfig()`` defaults) and route; winds:
the synthetic ensemble at 6 flight levels (FL290..FL390, the eastbound semicircular levels),
its jet scaled and its axis moved per level (``LEVEL_JETS``: strongest at FL350, the axis
tilting north with height), grey intervals per level; the 2-D plan flies FL350. Both plans are the
trajectory interval (2 sweeps: lower and upper bound) from the winds to the backtracked
paths, each given its planner (tables built once), run in turn: medians of wall and CPU
time. The 3-D rule: semicircular, ceiling FL410, climb 1500 ft/min and descent 2000 ft/min
over each link at TAS (``climb_steps``: up to 5 levels on the longest links), 30 s per level
change. Target: the 3-D plan within 8x the 2-D one. Peak memory: the most that Python and
numpy hold at once during one plan (``tracemalloc``), and the process's peak RSS.
Run: ``.venv/bin/python bench/bench_vertical.py [--quick]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import time
import tracemalloc

import numpy as np
from benchlib import answer_help

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, WindBound
from interval_planner.vertical import (
    FrozenLinkTimes,
    LevelRule,
    VerticalPlanner,
    climb_steps,
    flight_level_altitude_m,
)
from wind_ingest import SyntheticJet, synthetic_ensemble

ORIGIN, DESTINATION = (30.0, -90.0), (60.0, 10.0)
FLIGHT_LEVELS = (290, 310, 330, 350, 370, 390)
#: Per level: the jet's peak speed (and member spread) against the reference case (250 hPa,
#: about FL340), and its axis's shift north [deg latitude].
LEVEL_JETS = ((0.80, -3.0), (0.90, -1.5), (0.97, -0.5), (1.00, 0.0), (0.95, 1.5), (0.85, 3.0))
FT_PER_MIN = 0.3048 / 60.0  # ft/min -> m/s


def medians(fns: dict, repeat: int) -> dict[str, tuple[float, float]]:
    """Median wall and CPU seconds of each function, run in turn ``repeat`` times."""
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeat):
        for name, fn in fns.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            fn()
            wall[name].append(time.perf_counter() - start)
            cpu[name].append(time.process_time() - start_cpu)
    return {name: (float(np.median(wall[name])), float(np.median(cpu[name]))) for name in fns}


def peak_mb(fn) -> float:
    """Peak of the memory traced while ``fn`` runs [MB] (numpy's arrays included)."""
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 1e6
    finally:
        tracemalloc.stop()


def change_error_s(planner, hook, path) -> float:
    """The largest ``|T_new - T_old|`` over the links where ``path`` changes level: the
    bound of the change simplification's error per change (the link is flown at its new
    level; the real climb flies part of it at the old one)."""
    g = planner.geometry
    out = np.empty((len(FLIGHT_LEVELS), 1) + g.dist_m.shape, np.float32)
    worst = 0.0
    for i in np.flatnonzero(np.diff(path.levels)) + 1:
        k = int(i)  # the paper's stencil: node i lies on sweep column i
        n_cols = int(path.steps[-1]) + 1 if path.steps is not None else k + 1
        hook.fill(k, k + 1, None, out, np.zeros(n_cols, np.int64),
                  np.full(n_cols, g.dist_m.shape[1], np.int64), np.zeros(n_cols, np.int64))
        j, f = int(path.path.rows[i]), g.family[(1, int(path.path.rows[i]
                                                        - path.path.rows[i - 1]))]
        worst = max(worst, abs(float(out[path.levels[i], 0, f, j])
                               - float(out[path.levels[i - 1], 0, f, j])))
    return worst


def main() -> None:
    answer_help(__doc__)
    parser = argparse.ArgumentParser(description=(__doc__ or '').split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='5 runs instead of 9')
    repeat = 5 if parser.parse_args().quick else 9
    base = SyntheticJet()
    levels = [quantify(synthetic_ensemble(dataclasses.replace(
        base, jet_mps=base.jet_mps * s, jet_sd_mps=base.jet_sd_mps * s,
        axis_lat_deg=base.axis_lat_deg + shift))) for s, shift in LEVEL_JETS]
    ref = levels[FLIGHT_LEVELS.index(350)]  # the 2-D plan's level
    config = PlannerConfig()
    planner = Planner(ref.lat_deg, ref.lon_deg, config)
    route = planner.route(ORIGIN, DESTINATION)
    up, down = climb_steps(planner, FLIGHT_LEVELS, 1500 * FT_PER_MIN, 2000 * FT_PER_MIN)
    rule = LevelRule(FLIGHT_LEVELS, up, down, 'semicircular', flight_level_altitude_m(410),
                     change_penalty_s=30.0)
    vp = VerticalPlanner(planner, rule)

    def plan_2d():
        return planner.solve(route, [WindBound.of_intervals(ref, True),
                                     WindBound.of_intervals(ref, False)])

    def plan_3d():
        return vp.solve(route, [[WindBound.of_intervals(iv, fast) for iv in levels]
                                for fast in (True, False)])

    two, three = plan_2d(), plan_3d()  # compile / load the kernels
    figures = medians({'2d': plan_2d, '3d': plan_3d}, repeat)
    (t2, c2), (t3, c3) = figures['2d'], figures['3d']
    m2, m3 = peak_mb(plan_2d), peak_mb(plan_3d)
    lower, upper = three
    print(f'grid {planner.grid.shape[0]} x {planner.grid.shape[1]}, '
          f'{planner.geometry.span.size} link families; levels {list(FLIGHT_LEVELS)}, '
          f'changes of up to {vp.reach} levels per link')
    print(f'2-D interval plan (2 sweeps):           {t2 * 1e3:7.1f} ms median '
          f'({c2 * 1e3:.0f} ms CPU), peak {m2:6.1f} MB')
    print(f'3-D interval plan, 6 levels (2 sweeps): {t3 * 1e3:7.1f} ms median '
          f'({c3 * 1e3:.0f} ms CPU), peak {m3:6.1f} MB: x{t3 / t2:.2f} the 2-D plan '
          f'(CPU x{c3 / c2:.2f})  [target <= x8]')
    fixed = [min(p.time_s for p in vp.fixed_level(k).solve(route, [[
        WindBound.of_intervals(iv, True) for iv in levels]])) for k in range(len(levels))]
    print(f'2-D interval at FL350 [{two[0].time_s:.0f}, {two[1].time_s:.0f}] s; 3-D '
          f'[{lower.time_s:.0f}, {upper.time_s:.0f}] s; the best fixed level\'s lower bound '
          f'{min(fixed):.0f} s (FL{FLIGHT_LEVELS[int(np.argmin(fixed))]})')
    for name, path in (('lower', lower), ('upper', upper)):
        hook = FrozenLinkTimes(planner, route, [WindBound.of_intervals(iv, name == 'lower')
                                                for iv in levels])
        changes = np.flatnonzero(np.diff(path.levels)) + 1
        print(f'  {name} path: FL{path.flight_levels[0]}, then '
              + ', '.join(f'FL{path.flight_levels[i]} at {path.path.lon_deg[i]:.2f} E'
                          for i in changes)
              + f' ({path.n_changes} changes, {path.penalty_s:.0f} s of penalties); largest '
              f'|T_new - T_old| of a changing link '
              f'{change_error_s(planner, hook, path):.2f} s')
    print(f'process peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3:.0f} MB')


if __name__ == '__main__':
    main()
