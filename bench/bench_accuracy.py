"""Beyond the paper: biases against exact answers, the probability method, coverage.

1. For each ground-speed model and link stencil: the no-wind path against the exact great
   circle, and a plan in a rigidly rotating atmosphere (u = 60 cos(lat) m/s) against its exact
   minimum time (``interval_planner.exact``), on the paper's route and grid; and the cost of
   one interval plan, as a ratio to the paper's stencil measured in the same run.
2. The probability method in full (member sweeps + k-medoids clustering) against the interval
   method on the synthetic ensemble: results and the speed-up, in one run.
3. Coverage: how often the grey interval holds every member's optimal time, on synthetic
   ensembles of several seeds and on the real 51-member ECMWF ensemble, against the hull.
Run: ``.venv/bin/python bench/bench_accuracy.py``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from grey_quant import quantify
from interval_planner import (
    Planner,
    PlannerConfig,
    WindBound,
    great_circle_distance_m,
    plan,
)
from interval_planner.exact import rigid_rotation_time_s, rigid_rotation_wind
from interval_planner.probability import probability_method
from wind_ingest import SyntheticJet, WindEnsemble, load_forecast, synthetic_ensemble

LAT, LON = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
ORIGIN, DEST = (30.0, -90.0), (60.0, 10.0)
STENCILS = {'paper (K=20)': {}, 'span 3, slope 4': {'stencil_span': 3, 'stencil_slope': 4},
            'span 4, slope 4': {'stencil_span': 4, 'stencil_slope': 4}}
ENS51 = Path(__file__).resolve().parents[1] / 'tests/data' / \
    'ecmwf_ens51_z500_20120920T00_step96_metview.grib'


def interval_plan_ms(planner, intervals, repeat=7):
    route = planner.route(ORIGIN, DEST)
    iv = intervals
    bounds = [WindBound.of_intervals(iv, fast=True), WindBound.of_intervals(iv, fast=False)]
    planner.solve(route, bounds)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        planner.solve(route, bounds)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def accuracy_table():
    zero = np.zeros((1, 1, LAT.size, LON.size))
    calm = quantify(WindEnsemble(LAT, LON, zero, zero), 'hull')
    east, north = rigid_rotation_wind(LAT, LON, 60.0)
    rotation = quantify(WindEnsemble(LAT, LON, east[None, None], north[None, None]), 'hull')
    jet = quantify(synthetic_ensemble())
    gc_m = great_circle_distance_m(*ORIGIN, *DEST)
    print('| model | stencil | links/node | no-wind vs great circle | rotation wind vs exact '
          '| interval plan | cost vs paper stencil |')
    print('|---|---|---|---|---|---|---|')
    base_ms = None
    for model in ('paper', 'triangle'):
        exact_s = rigid_rotation_time_s(ORIGIN, DEST, PlannerConfig().tas_mps, 60.0)
        for name, stencil in STENCILS.items():
            config = PlannerConfig(ground_speed=model, **stencil)
            planner = Planner(LAT, LON, config)
            no_wind = plan(calm, ORIGIN, DEST, config, planner=planner).no_wind
            rot = plan(rotation, ORIGIN, DEST, config, planner=planner).lower
            ms = interval_plan_ms(planner, jet)
            base_ms = base_ms or ms
            print(f'| {model} | {name} | {planner.geometry.span.size} | '
                  f'{100 * (no_wind.distance_m / gc_m - 1):+.3f} % | '
                  f'{100 * (rot.time_s / exact_s - 1):+.3f} % | {ms:.1f} ms | '
                  f'x{ms / base_ms:.2f} |')


def probability_against_interval():
    ens = synthetic_ensemble()
    iv = quantify(ens)
    planner = Planner(iv.lat_deg, iv.lon_deg, PlannerConfig())
    route = planner.route(ORIGIN, DEST)
    probability_method(planner, route, ens)  # warm
    prob = probability_method(planner, route, ens, n_clusters=3)
    start = time.perf_counter()
    result = plan(iv, ORIGIN, DEST, planner=planner)
    interval_s = time.perf_counter() - start
    times = np.array([p.time_s for p in prob.paths])
    print(f'\nprobability method: {len(prob.paths)} member sweeps {prob.sweeps_s * 1e3:.0f} ms '
          f'+ clustering {prob.clustering_s * 1e3:.1f} ms; member times {times.min():.0f} .. '
          f'{times.max():.0f} s')
    for c in prob.clusters:
        print(f'  route of member {c.medoid}: {c.time_s:.0f} s, {len(c.members)} members '
              f'({c.time_min_s:.0f} .. {c.time_max_s:.0f} s)')
    print(f'interval method: [T_lo, T_hi] = [{result.lower.time_s:.0f}, '
          f'{result.upper.time_s:.0f}] s (with mean and no-wind paths) in '
          f'{interval_s * 1e3:.0f} ms: x{(prob.sweeps_s + prob.clustering_s) / interval_s:.1f} '
          'faster than the probability method')


def coverage_study(seeds=range(1, 11)):
    print('\n| ensemble | grey c=2.5: members inside | hull: members inside |')
    print('|---|---|---|')
    all_grey = 0
    cases = [(f'synthetic seed {s}', synthetic_ensemble(SyntheticJet(seed=s)), ORIGIN, DEST)
             for s in seeds]
    cases.append(('ECMWF ENS z500 (geostrophic), 45N 45W -> 50N 15E',
                  load_forecast(ENS51, geostrophic=True), (45.0, -45.0), (50.0, 15.0)))
    for name, ens, origin, dest in cases:
        row = []
        for method in ('grey', 'hull'):
            result = plan(quantify(ens, method), origin, dest, ensemble=ens)
            inside, total = result.coverage
            row.append(f'{inside}/{total}')
            if method == 'grey' and inside == total:
                all_grey += 1
        print(f'| {name} | {row[0]} | {row[1]} |')
    print(f'grey interval held every member in {all_grey} of {len(cases)} ensembles; the hull '
          'in all, by construction')


if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    accuracy_table()
    probability_against_interval()
    coverage_study()
