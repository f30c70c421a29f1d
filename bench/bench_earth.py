"""What the spherical earth costs in flight time: sphere against WGS-84 on real routes.

Plans the paper's route and three airport pairs on the synthetic ensemble (grey, c = 2.5,
the paper's grid and TAS) twice, with ``earth='sphere'`` (the paper's 6371 km sphere) and
``earth='wgs84'`` (link lengths and bearings on the ellipsoid), and prints a Markdown table of
the mean-wind times and of the interval bounds, with the differences wgs84 - sphere in s and %;
then what building the link tables costs (once per grid, not per plan).
Run: ``.venv/bin/python bench/bench_earth.py``.
"""

from __future__ import annotations

import time

import numpy as np
from pyproj import Geod

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, great_circle_distance_m, plan
from interval_planner.grid import LinkGeometry
from wind_ingest import synthetic_ensemble

#: (name, origin (lat, lon), destination (lat, lon)) [deg]; airports at their reference points.
ROUTES = (
    ('paper: 30N 90W -> 60N 10E', (30.0, -90.0), (60.0, 10.0)),
    ('EGLL -> KJFK', (51.4700, -0.4543), (40.6413, -73.7781)),
    ('LFPG -> CYUL', (49.0097, 2.5479), (45.4706, -73.7408)),
    ('EDDF -> KORD', (50.0379, 8.5622), (41.9742, -87.9073)),
)
EARTHS = ('sphere', 'wgs84')


def geometry_ms(lat: np.ndarray, config: PlannerConfig, repeat: int = 7) -> float:
    """Median time to build the link tables of ``config`` on the rows ``lat`` [ms]."""
    args = (lat, config.dlon_deg, config.fanout, config.earth_radius_m, config.stencil_span,
            config.stencil_slope, config.earth)
    LinkGeometry(*args)  # imports pyproj once
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        LinkGeometry(*args)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def main() -> None:
    ens = synthetic_ensemble()
    intervals = quantify(ens, 'grey', c=2.5)
    planners = {earth: Planner(ens.lat_deg, ens.lon_deg, PlannerConfig(earth=earth))
                for earth in EARTHS}
    geod = Geod(ellps='WGS84')
    print('| route | geodesic: sphere / WGS-84 [km] | mean wind: sphere [s] | WGS-84 [s] '
          '| difference | T_lo difference | T_hi difference |')
    print('|---|---|---|---|---|---|---|')

    def diff(a: float, b: float) -> str:
        return f'{b - a:+.0f} s ({100 * (b / a - 1):+.2f} %)'

    for name, origin, dest in ROUTES:
        res = {earth: plan(intervals, origin, dest, planners[earth].config,
                           planner=planners[earth]) for earth in EARTHS}
        s, w = res['sphere'], res['wgs84']
        gc_km = great_circle_distance_m(*origin, *dest) / 1e3
        geo_km = geod.inv(origin[1], origin[0], dest[1], dest[0])[2] / 1e3
        print(f'| {name} | {gc_km:.1f} / {geo_km:.1f} | {s.mean.time_s:.0f} | '
              f'{w.mean.time_s:.0f} | {diff(s.mean.time_s, w.mean.time_s)} | '
              f'{diff(s.lower.time_s, w.lower.time_s)} | '
              f'{diff(s.upper.time_s, w.upper.time_s)} |')
    print()
    lat = planners['sphere'].grid.lat
    built = {earth: geometry_ms(lat, planners[earth].config) for earth in EARTHS}
    print(f'link tables of the paper grid ({lat.size} rows, K = 20), once per grid: '
          f'sphere {built["sphere"]:.0f} ms, wgs84 {built["wgs84"]:.0f} ms; the sweep is the '
          'same code on the same table sizes, so a plan costs the same')

if __name__ == '__main__':
    from benchlib import answer_help

    answer_help(__doc__)
    main()
