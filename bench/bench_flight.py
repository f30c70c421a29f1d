"""Measurements behind the 3-D flight planner's design choices (docs/method.md, docs/aircraft.md):

1. Winds and temperature at a level left out of the real GFS forecast (26 pressure levels,
   /work/shared/DATA.md), rebuilt from its two neighbours: RMS error linear in ln p (what
   ``interval_planner.level_winds`` does), linear in p, and the nearer level as it is.
2. One TAS per level: the spread of Mach 0.85's TAS over an area at one level, from the GFS
   temperature, against the TAS at the area-mean temperature (what the planner flies).
3. The mass iteration of a fuel plan against OpenAP integrated exactly along the final path.
4. What a flight plan costs on the paper's grid (801 x 401, K = 20): ``plan_flight`` for time,
   fuel and cost (the interval: lower and upper), A359, FL310..FL390 every 2000 ft
   interpolated from three synthetic pressure levels, wall and CPU time (one run each, after a
   warm-up).
5. At one level the least fuel flies the least time (the trip fuel grows with the flight time
   alone), so the time plan's path is the exact fuel optimum: the fuel plan's excess fuel over
   it, with the costate weights (``fuel_costs.costates``) and without (every link's fuel at
   its mass-profile mass alone), paper grid.
6. Speed (issue #23 item 7), paper grid, with the load average: (a) bench_openap_top.py's case
   (A359 at 0.85 MTOW, JFK -> LHR, one deterministic forecast of 6 pressure levels 500..150
   hPa, Mach 0.674, FL200..FL420: 12 planning levels) for time, fuel and cost: the fuel plan
   against the time plan (target <= 2.5x; against openap-top, solved in the same run:
   bench_openap_top.py); (b) the 2-D interval plan (FL350), the 3-D interval plan of 6
   levels (FL290..FL390, grey intervals of the 34 members, time) (target <= 8x the 2-D) and
   the 34 members' own 3-D plans (``plan_members_3d``, target < 5 s; and in time, on 3
   valid times 3 h apart, departing at the first; and for fuel, against the same members
   each bounded by its own first pass only, the baseline of the run), with peak memory
   (``tracemalloc``: what Python and numpy hold at once) and the process's peak RSS.

Usage: .venv/bin/python bench/bench_flight.py [GFS_FILE] [--speed]   (about 2 min; --speed:
part 6 only)
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from benchlib import answer_help

GFS = Path('/work/shared/data/gfs_2p5deg_20111008T00_f072_pygrib.grib2')
#: The North Atlantic, as the paper's case: latitudes and longitudes [deg].
NAT = ((20.0, 70.0), (-80.0, 20.0))


def read_gfs(path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    """{(shortName, hPa): field [lat, lon]} of u, v, t on isobaric levels, lat, lon."""
    import eccodes

    eccodes.codes_grib_multi_support_on()
    out: dict = {}
    lat = lon = None
    with open(path, 'rb') as f:
        while (h := eccodes.codes_grib_new_from_file(f)) is not None:
            try:
                name = eccodes.codes_get(h, 'shortName')
                if name in ('u', 'v', 't') and \
                        eccodes.codes_get(h, 'typeOfLevel') == 'isobaricInhPa':
                    nj, ni = eccodes.codes_get(h, 'Nj'), eccodes.codes_get(h, 'Ni')
                    out[(name, eccodes.codes_get(h, 'level'))] = \
                        eccodes.codes_get_values(h).reshape(nj, ni)
                    if lat is None:
                        lat = eccodes.codes_get_array(h, 'distinctLatitudes')
                        lon = eccodes.codes_get_array(h, 'distinctLongitudes')
            finally:
                eccodes.codes_release(h)
    assert lat is not None and lon is not None
    return lat, np.where(lon > 180.0, lon - 360.0, lon), out


def area_mask(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    (la, lb), (oa, ob) = NAT
    return ((lat[:, None] >= la) & (lat[:, None] <= lb) & (lon[None, :] >= oa)
            & (lon[None, :] <= ob))


def leave_one_out(lat, lon, f) -> None:
    from interval_planner.level_winds import log_pressure_weights

    levels = sorted({h for (_, h) in f}, reverse=True)  # hPa, descending
    mask = area_mask(lat, lon)
    print('1. A GFS level left out, rebuilt from its neighbours: RMS wind vector error '
          '[m/s] and temperature error [K], global | North Atlantic')
    print(f'   {"level":>9} {"layer":>11}  {"log p":>13} {"p":>13} {"nearer":>13}  '
          f'{"T log p":>11} {"T nearer":>11}')
    totals: dict[str, list] = {k: [] for k in ('log', 'lin', 'near')}
    for i in range(1, len(levels) - 1):
        below, target, above = levels[i - 1], levels[i], levels[i + 1]
        if not 100 <= target <= 700:
            continue
        a, b, w = log_pressure_weights(np.array([below, above], float) * 100.0, target * 100.0)
        assert (a, b) == (0, 1)
        w_lin = (below - target) / (below - above)
        near = below if math.log(below / target) <= math.log(target / above) else above

        def est(name, weight, f=f, below=below, above=above):
            return (1 - weight) * f[(name, below)] + weight * f[(name, above)]

        def rms(x, m=None):
            return float(np.sqrt(np.mean(x ** 2 if m is None else x[m] ** 2)))

        row = {}
        for key, weight in (('log', w), ('lin', w_lin), ('near', None)):
            if weight is None:
                du, dv = f[('u', near)] - f[('u', target)], f[('v', near)] - f[('v', target)]
            else:
                du = est('u', weight) - f[('u', target)]
                dv = est('v', weight) - f[('v', target)]
            err = np.hypot(du, dv)
            row[key] = (rms(err), rms(err, mask))
            totals[key].append(row[key])
        t_log = est('t', w) - f[('t', target)]
        t_near = f[('t', near)] - f[('t', target)]
        print(f'   {target:>5} hPa {below:>4}-{above:<4}  '
              + '  '.join(f'{g:5.2f} | {n:5.2f}' for g, n in row.values())
              + f'  {rms(t_log):4.2f} | {rms(t_log, mask):4.2f} {rms(t_near):4.2f} | '
                f'{rms(t_near, mask):4.2f}')
    for key in totals:
        g, n = np.sqrt(np.mean(np.array(totals[key]) ** 2, axis=0))
        print(f'   all levels, {key:>4}: {g:5.2f} | {n:5.2f} m/s')


def tas_spread(lat, lon, f) -> None:
    from interval_planner.aircraft import tas_from_mach
    from interval_planner.level_winds import flight_level_pressure_pa, log_pressure_weights

    mask = area_mask(lat, lon)
    levels = sorted({h for (_, h) in f}, reverse=True)
    p = np.array(levels, float) * 100.0
    print('2. One TAS per level (Mach 0.85 at the area-mean temperature) against the TAS of '
          'each node, North Atlantic')
    print(f'   {"level":>6} {"T mean":>7} {"T range":>13} {"TAS":>6} {"RMS dTAS":>9} '
          f'{"max |dTAS|":>10} {"mean along 50N":>15}')
    row50 = int(np.argmin(np.abs(lat - 50.0)))
    cols = (lon >= -60.0) & (lon <= -10.0)
    for fl in (300, 340, 350, 370, 390):
        pa = flight_level_pressure_pa(fl)
        a, b, w = log_pressure_weights(p, pa)
        t = f[('t', levels[a])] if a == b else \
            (1 - w) * f[('t', levels[a])] + w * f[('t', levels[b])]
        tm = float(t[mask].mean())
        tas0 = tas_from_mach(0.85, tm, pa)
        tas = 0.85 * np.sqrt(1.4 * 287.05287 * t)
        d = (tas - tas0)[mask] / tas0
        along = float(np.mean(tas[row50, cols]) - tas0) / tas0
        print(f'   FL{fl:<4} {tm:6.1f}K {t[mask].min():5.1f}..{t[mask].max():5.1f}K '
              f'{tas0:5.1f} {100 * np.sqrt(np.mean(d ** 2)):8.2f}% {100 * np.abs(d).max():9.2f}% '
              f'{100 * along:+14.2f}%')


def mass_iteration() -> None:
    from scipy.integrate import solve_ivp

    from grey_quant import quantify
    from interval_planner import PlannerConfig
    from interval_planner.aircraft import openap_fuel_flow_kgps
    from interval_planner.flight import FlightSpec, plan_flight
    from wind_ingest import WindEnsemble

    rng = np.random.default_rng(0)
    lat, lon = np.arange(30.0, 61.0, 2.0), np.arange(-70.0, 1.0, 2.0)
    ivs = []
    for p, jet in ((30000.0, 20.0), (25000.0, 35.0), (20000.0, 25.0)):
        base = jet * np.cos(np.radians(lat - 45.0) * 3)[:, None] + 0 * lon
        east = base + 5.0 * rng.standard_normal((8, lat.size, lon.size))
        north = 5.0 * rng.standard_normal((8, lat.size, lon.size))
        ivs.append(quantify(WindEnsemble.one_step(lat, lon, east, north).replace(level_pa=p),
                            'grey'))
    spec = FlightSpec('A359', objective='fuel', mass_kg=250_000.0, fl_min=310, fl_max=370)
    config = PlannerConfig(dlat_deg=0.5, dlon_deg=0.5, fanout=8)
    r = plan_flight(ivs, spec, (40.0, -70.0), (52.0, 0.0), config)
    print('3. Mass iteration, A359 from 250 t, FL310..FL370, 40N 70W -> 52N 0E: fuel [kg]')
    for name, path in (('lower', r.lower), ('upper', r.upper)):
        leg_t = np.diff(path.node_time_s)
        m = spec.mass_kg
        for t, v, h in zip(leg_t, path.tas_mps[1:], path.altitude_m[1:], strict=True):
            sol = solve_ivp(lambda _, y, v=v, h=h: [-float(openap_fuel_flow_kgps(
                'A359', y[0], v, h))], (0.0, t), [m], rtol=1e-10, atol=1e-6)
            m = float(sol.y[0, -1])
        exact = spec.mass_kg - m
        first = float(np.sum(openap_fuel_flow_kgps(
            'A359', np.full(leg_t.size, spec.mass_kg), path.tas_mps[1:],
            path.altitude_m[1:]) * leg_t))
        print(f'   {name}: exact {exact:9.1f} (scipy on OpenAP, {path.time_s / 3600:.2f} h, '
              f'levels {sorted(set(path.flight_levels.tolist()))}); first pass '
              f'{100 * (first / exact - 1):+.3f} %; sweep estimate after {path.mass_passes} '
              f'passes {100 * (path.sweep_cost / exact - 1):+.4f} %; reported (burn_along) '
              f'{100 * (path.fuel_kg_total / exact - 1):+.4f} %')


def synthetic_stack() -> list:
    """The synthetic jet (paper grid) on three pressure levels, grey intervals: the jet
    strongest at 250 hPa, its axis tilting north with height."""
    import dataclasses

    from grey_quant import quantify
    from wind_ingest import SyntheticJet, synthetic_ensemble

    base = SyntheticJet()
    return [quantify(synthetic_ensemble(dataclasses.replace(
        base, jet_mps=base.jet_mps * s, jet_sd_mps=base.jet_sd_mps * s,
        axis_lat_deg=base.axis_lat_deg + shift))).replace(level_pa=p)
        for p, s, shift in ((30000.0, 0.85, -2.0), (25000.0, 1.0, 0.0), (17500.0, 0.9, 2.0))]


def paper_grid_cost() -> None:
    import time

    from interval_planner import Planner, PlannerConfig
    from interval_planner.flight import FlightSpec, plan_flight

    stack = synthetic_stack()
    planner = Planner(stack[0].lat_deg, stack[0].lon_deg, PlannerConfig())
    print('4. plan_flight on the paper grid (801 x 401, K = 20), A359, FL310..FL390 every 2000 '
          'ft (5 levels), 30N 90W -> 60N 10E')
    for objective in ('time', 'fuel', 'cost', 'time'):
        spec = FlightSpec('A359', objective=objective, cost_index_kg_per_min=30.0, fl_min=310,
                          fl_max=390)
        t0, c0 = time.perf_counter(), time.process_time()
        r = plan_flight(stack, spec, (30.0, -90.0), (60.0, 10.0), planner=planner)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        lo, hi = r.lower, r.upper
        print(f'   {objective:>4}: {wall:6.2f} s wall, {cpu:6.2f} s CPU; passes '
              f'{lo.mass_passes}/{hi.mass_passes}; time [{lo.time_s:.0f}, {hi.time_s:.0f}] s, '
              f'fuel [{lo.fuel_kg_total:.0f}, {hi.fuel_kg_total:.0f}] kg, cost '
              f'[{lo.cost:.0f}, {hi.cost:.0f}]; lower levels '
              f'{sorted(set(lo.flight_levels.tolist()))}')


def one_level_exact() -> None:

    import numpy as np

    from interval_planner import Planner, PlannerConfig
    from interval_planner import fuel_costs as fuel_mod
    from interval_planner.flight import FlightSpec, plan_flight

    stack = synthetic_stack()
    planner = Planner(stack[0].lat_deg, stack[0].lon_deg, PlannerConfig())
    route = ((30.0, -90.0), (60.0, 10.0))
    print('5. One level: the fuel plan\'s excess fuel over the time plan\'s path (the exact '
          'optimum there) [kg]')
    real = fuel_mod.costates
    for fl in (330, 370):
        exact = plan_flight(stack, FlightSpec('A359', fl_min=fl, fl_max=fl), *route,
                            planner=planner)
        row = []
        for name, weights in (('costates', real), ('none', None)):
            fuel_mod.costates = real if weights else (  # type: ignore[assignment]
                lambda table, m, *rest: np.ones_like(m))
            try:
                got = plan_flight(stack, FlightSpec('A359', objective='fuel', fl_min=fl,
                                                    fl_max=fl), *route, planner=planner)
            finally:
                fuel_mod.costates = real
            for side in ('lower', 'upper'):
                e, g = getattr(exact, side).fuel_kg_total, getattr(got, side).fuel_kg_total
                row.append(f'{name} {side} {g - e:+.1f} ({(g / e - 1) * 100:+.4f} %)')
        print(f'   FL{fl}: ' + '; '.join(row))


#: bench_openap_top.py's forecast: pressure level [hPa], jet scale, axis shift [deg].
TOP_LEVELS = ((500, 0.55, -4.0), (400, 0.75, -2.0), (300, 0.95, -1.0), (250, 1.0, 0.0),
              (200, 0.9, 1.5), (150, 0.7, 3.0))
#: The targets: the fuel plan against the time plan, the 34 members, 3-D against 2-D.
FUEL_OVER_TIME, MEMBERS_S, OVER_2D = 2.5, 5.0, 8.0


def _timed(fn, repeat: int = 3) -> tuple[float, float, object]:
    """Median wall and CPU time [s] of ``fn()`` over ``repeat`` runs (after one warm-up),
    and its last result."""
    import time

    out = fn()
    walls, cpus = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), out


def _load() -> str:
    import os

    return 'load {:.1f} {:.1f} {:.1f}'.format(*os.getloadavg())


def _without_hull(fn):
    """``fn()`` with the fuel members' hull bound off (each member's passes then bounded by
    its own first pass only, as before the hull bound): the baseline of the same run."""
    from interval_planner import flight_members

    hull = flight_members._hull_reference
    flight_members._hull_reference = lambda setup: None
    try:
        return fn()
    finally:
        flight_members._hull_reference = hull


def speed() -> None:
    import dataclasses
    import resource
    import tracemalloc

    from grey_quant import quantify
    from interval_planner import Planner, PlannerConfig, plan
    from interval_planner.aircraft import aircraft
    from interval_planner.flight import FlightSpec, plan_flight
    from interval_planner.flight_members import plan_members_3d
    from wind_ingest import SyntheticJet, synthetic_ensemble
    from wind_ingest.synthetic import synthetic_series

    base = SyntheticJet()
    ens = [synthetic_ensemble(dataclasses.replace(
        base, jet_mps=base.jet_mps * s, jet_sd_mps=base.jet_sd_mps * s,
        axis_lat_deg=base.axis_lat_deg + shift)).replace(level_pa=h * 100.0)
        for h, s, shift in TOP_LEVELS]
    mean = [quantify(e.mean(), 'hull') for e in ens]
    planner = Planner(mean[0].lat_deg, mean[0].lon_deg, PlannerConfig())
    jfk, lhr = (40.64, -73.78), (51.47, -0.45)
    m0 = 0.85 * aircraft('A359').mtow_kg
    print(f'6a. bench_openap_top\'s case: A359 {m0:.0f} kg, Mach 0.674, JFK -> LHR, FL200..'
          f'FL420 (12 levels), paper grid; median of 3 after a warm-up ({_load()})')
    wall = {}
    for objective in ('time', 'fuel', 'cost'):
        spec = FlightSpec('A359', mach=0.674, mass_kg=m0, objective=objective,
                          cost_index_kg_per_min=30.0)
        w, c, r = _timed(lambda spec=spec: plan_flight(mean, spec, jfk, lhr, planner=planner))
        wall[objective] = w
        print(f'   {objective:>4}: {w:5.2f} s wall, {c:5.2f} s CPU; passes '
              f'{r.lower.mass_passes}; fuel {r.lower.fuel_kg_total:.0f} kg, time '
              f'{r.lower.time_s:.0f} s; warnings {len(r.settings["warnings"])}')
    ratio = wall['fuel'] / wall['time']
    print(f'   fuel / time: {ratio:.2f}x (target <= {FUEL_OVER_TIME:g}x: '
          f'{"met" if ratio <= FUEL_OVER_TIME else "NOT met"}); against openap-top, solved '
          f'in the same run: bench/bench_openap_top.py ({_load()})')

    ivs = [quantify(e, 'grey') for e in ens]
    series = [synthetic_series(dataclasses.replace(  # 3 valid times, 3 h apart
        base, jet_mps=base.jet_mps * s, jet_sd_mps=base.jet_sd_mps * s,
        axis_lat_deg=base.axis_lat_deg + shift), n_steps=3).replace(level_pa=h * 100.0)
        for h, s, shift in TOP_LEVELS]
    spec = FlightSpec('A359', fl_min=290, fl_max=390)
    fuel_spec = dataclasses.replace(spec, objective='fuel')
    route = ((30.0, -90.0), (60.0, 10.0))
    two_d = quantify(ens[3], 'grey')  # 250 hPa, about FL340
    config = dataclasses.replace(PlannerConfig(), tas_mps=float(
        plan_flight(ivs, spec, *route, planner=planner).settings['level_tas_mps'][3]))
    print(f'6b. 30N 90W -> 60N 10E, paper grid, A359 at its cruise Mach, time; the 34 members '
          f'of 6 pressure levels ({_load()})')
    rows = {}
    for name, fn in (('2-D interval (250 hPa)', lambda: plan(two_d, *route, config,
                                                             planner=planner)),
                     ('3-D interval (FL290..FL390)', lambda: plan_flight(
                         ivs, spec, *route, planner=planner)),
                     ('34 members in 3-D', lambda: plan_members_3d(ens, spec, *route,
                                                                   planner=planner)),
                     ('34 members in 3-D, in time', lambda: plan_members_3d(
                         series, spec, *route, planner=planner,
                         departure=series[0].valid_times[0])),
                     ('34 members in 3-D, fuel', lambda: plan_members_3d(
                         ens, fuel_spec, *route, planner=planner)),
                     ('  the same, not by the hull', lambda: _without_hull(
                         lambda: plan_members_3d(ens, fuel_spec, *route, planner=planner)))):
        w, c, _ = _timed(fn, repeat=1 if 'members' in name else 3)
        tracemalloc.start()
        fn()
        peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
        rows[name] = w
        print(f'   {name:<30} {w:6.2f} s wall, {c:6.2f} s CPU, peak {peak:6.0f} MB held')
    print(f'   fuel members bounded by the hull: '
          f'{rows["  the same, not by the hull"] / rows["34 members in 3-D, fuel"]:.2f}x '
          'faster than each bounded by its own first pass only')
    over = rows['3-D interval (FL290..FL390)'] / rows['2-D interval (250 hPa)']
    members = rows['34 members in 3-D']
    print(f'   3-D / 2-D: {over:.1f}x (target <= {OVER_2D:g}x: '
          f'{"met" if over <= OVER_2D else "NOT met"}); 34 members {members:.2f} s (target < '
          f'{MEMBERS_S:g} s: {"met" if members < MEMBERS_S else "NOT met"}); process peak RSS '
          f'{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB ({_load()})')


def main() -> None:
    answer_help(__doc__)
    if '--speed' in sys.argv[1:]:
        speed()
        return
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else GFS
    lat, lon, fields = read_gfs(path)
    leave_one_out(lat, lon, fields)
    tas_spread(lat, lon, fields)
    mass_iteration()
    paper_grid_cost()
    one_level_exact()
    speed()


if __name__ == '__main__':
    main()
