"""Benchmark: the 3-D fuel plan against openap-top, the open trajectory optimiser of TU Delft
(OpenAP's models, direct collocation in CasADi/IPOPT), on the same aircraft, route and wind.

The case: an A359 at 0.85 MTOW, JFK (40.64 N, 73.78 W) to LHR (51.47 N, 0.45 W), cruise only,
fuel objective. The wind: one deterministic forecast, the mean of the synthetic ensemble at 6
pressure levels (500 .. 150 hPa, the jet scaled and moved per level as ``LEVELS`` says), on its
1 deg grid (30..70 N, 90 W..10 E); no temperature (ISA).

- openap-top (``Cruise``, its default: Mach, altitude and heading free at every collocation
  node) is given the same wind as rows of (longitude, latitude, altitude, u, v), which it fits
  with a quadratic polynomial (``PolyWind``); it runs in a Python of its own (it brings CasADi,
  scikit-learn and cartopy): ``$OPENAP_TOP_PYTHON``, else ``.venv-peer/bin/python`` (made by
  ``make .venv-peer``); without one this part is skipped with the reason.
- Ours (``plan_flight``: the paper's planning grid, every 2000 ft between the forecast's levels
  interpolated in log p, one Mach) flies at openap-top's mean Mach (its time-weighted mean, so
  both fly the same speed on average; openap-top may vary it, ours may not): on its default
  levels (FL200 up to the forecast's top, 12 levels) and on a dispatcher's cruise band
  FL300..FL410 (6 levels); and, for reference, at the type's cruise Mach.
- Both routes are re-flown on the full wind field by one evaluator of this file, not by
  either planner: pieces of at most 10 km on the sphere, the wind at each piece's midpoint
  bilinear in latitude and longitude on the forecast grid and linear in ln p between levels,
  the ground speed from the wind triangle, and OpenAP's own ``FuelFlow.enroute(mass, TAS, alt,
  vs)`` (with wave drag, as openap-top flies) at the piece's mass, TAS, altitude and vertical
  speed; our level changes climb over the link that makes them.

Printed: time and fuel of each as re-flown (and as each planner reported), compute time of
each (ours: the median of 5 ``plan_flight`` after a warm-up, the grid tables built once
before; openap-top:
its setup and solve, without the import), and the two targets: fuel no worse than
openap-top's, at least 100x faster.

Run: ``.venv/bin/python bench/bench_openap_top.py [--nodes N]`` (openap-top takes 1-6 minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from benchlib import answer_help

ROOT = Path(__file__).resolve().parent.parent
ORIGIN, DESTINATION = (40.64, -73.78), (51.47, -0.45)
AIRCRAFT, MASS_FRACTION = 'A359', 0.85
#: Pressure level [hPa], the jet's strength against the synthetic case's, its axis shift [deg].
LEVELS = ((500, 0.55, -4.0), (400, 0.75, -2.0), (300, 0.95, -1.0), (250, 1.0, 0.0),
          (200, 0.9, 1.5), (150, 0.7, 3.0))
PIECE_M = 10_000.0
FUEL_TARGET, SPEED_TARGET = 1.0, 100.0
#: Plans of ours timed (after a warm-up): the median is printed.
REPEATS = 5
KT, FT, FPM = 0.514444, 0.3048, 0.3048 / 60.0


def forecast():
    """The mean wind at each level: one-member ensembles and their (degenerate) intervals."""
    from grey_quant import quantify
    from wind_ingest import SyntheticJet, synthetic_ensemble

    base, ensembles = SyntheticJet(), []
    for hpa, scale, shift in LEVELS:
        ens = synthetic_ensemble(dataclasses.replace(
            base, jet_mps=base.jet_mps * scale, jet_sd_mps=base.jet_sd_mps * scale,
            axis_lat_deg=base.axis_lat_deg + shift)).mean().replace(level_pa=hpa * 100.0)
        ensembles.append(ens)
    return ensembles, [quantify(e, 'hull') for e in ensembles]


class WindAt:
    """The forecast's wind at any point: bilinear in lat/lon, linear in ln p between levels."""

    def __init__(self, ensembles):
        from interval_planner.outputs.isa import pressure_at_altitude_pa

        self.lat, self.lon = ensembles[0].lat_deg, ensembles[0].lon_deg
        self.ln_p = np.log([e.level_pa for e in ensembles])  # descending pressure
        self.u = np.stack([e.east_mps[0, 0] for e in ensembles])
        self.v = np.stack([e.north_mps[0, 0] for e in ensembles])
        self.pressure = pressure_at_altitude_pa

    def __call__(self, lat, lon, alt_m):
        ln_p = math.log(self.pressure(alt_m))
        if not (self.ln_p[-1] <= ln_p <= self.ln_p[0]) or not (
                self.lat[0] <= lat <= self.lat[-1] and self.lon[0] <= lon <= self.lon[-1]):
            raise SystemExit(f'a route leaves the forecast at {lat:.2f}, {lon:.2f}, '
                             f'{alt_m:.0f} m: widen the case')
        k = min(int(np.searchsorted(-self.ln_p, -ln_p)), self.ln_p.size - 1)
        k = max(k, 1)
        w = (ln_p - self.ln_p[k - 1]) / (self.ln_p[k] - self.ln_p[k - 1])
        i = min(int(np.searchsorted(self.lat, lat)), self.lat.size - 1)
        j = min(int(np.searchsorted(self.lon, lon)), self.lon.size - 1)
        i, j = max(i, 1), max(j, 1)
        a = (lat - self.lat[i - 1]) / (self.lat[i] - self.lat[i - 1])
        b = (lon - self.lon[j - 1]) / (self.lon[j] - self.lon[j - 1])

        def at(f):
            g = f[:, i - 1:i + 1, j - 1:j + 1]
            g = (1 - a) * ((1 - b) * g[:, 0, 0] + b * g[:, 0, 1]) + a * (
                (1 - b) * g[:, 1, 0] + b * g[:, 1, 1])
            return (1 - w) * g[k - 1] + w * g[k]
        return at(self.u), at(self.v)


def _unit(lat, lon):
    la, lo = np.radians(lat), np.radians(lon)
    return np.array([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)])


def refly(lat, lon, alt_m, mach, mass_kg, wind: WindAt, fuel_flow) -> tuple[float, float]:
    """Time [s] and fuel [kg] of a route (points with altitude and Mach), cut in pieces."""
    from interval_planner.geodesy import EARTH_RADIUS_M
    from interval_planner.outputs.isa import temperature_at_altitude_k

    time_s = fuel_kg = 0.0
    for n in range(len(lat) - 1):
        p, q = _unit(lat[n], lon[n]), _unit(lat[n + 1], lon[n + 1])
        angle = math.acos(min(1.0, max(-1.0, float(p @ q))))
        pieces = max(1, math.ceil(angle * EARTH_RADIUS_M / PIECE_M))
        for s in range(pieces):
            f0, f1 = s / pieces, (s + 1) / pieces
            fm = 0.5 * (f0 + f1)

            def point(f, p=p, q=q, angle=angle):
                if angle == 0.0:
                    x = p
                else:
                    x = (math.sin((1 - f) * angle) * p + math.sin(f * angle) * q) / math.sin(angle)
                return math.degrees(math.asin(x[2])), math.degrees(math.atan2(x[1], x[0]))
            (la0, lo0), (la1, lo1), (lam, lom) = point(f0), point(f1), point(fm)
            h0 = alt_m[n] + f0 * (alt_m[n + 1] - alt_m[n])
            h1 = alt_m[n] + f1 * (alt_m[n + 1] - alt_m[n])
            hm = 0.5 * (h0 + h1)
            m = mach[n] + fm * (mach[n + 1] - mach[n])
            tas = m * math.sqrt(1.4 * 287.05287 * temperature_at_altitude_k(hm))
            y = math.sin(math.radians(lo1 - lo0)) * math.cos(math.radians(la1))
            x = (math.cos(math.radians(la0)) * math.sin(math.radians(la1))
                 - math.sin(math.radians(la0)) * math.cos(math.radians(la1))
                 * math.cos(math.radians(lo1 - lo0)))
            course = math.atan2(y, x)
            u, v = wind(lam, lom, hm)
            tail = u * math.sin(course) + v * math.cos(course)
            cross = u * math.cos(course) - v * math.sin(course)
            gs = math.sqrt(tas * tas - cross * cross) + tail
            dt = angle * EARTH_RADIUS_M / pieces / gs
            vs = (h1 - h0) / dt
            ff = float(fuel_flow.enroute(mass_kg, tas / KT, hm / FT, vs / FPM))
            ff = float(fuel_flow.enroute(mass_kg - 0.5 * ff * dt, tas / KT, hm / FT, vs / FPM))
            time_s += dt
            fuel_kg += ff * dt
            mass_kg -= ff * dt
    return time_s, fuel_kg


def peer_python() -> str | None:
    env = os.environ.get('OPENAP_TOP_PYTHON')
    if env:
        return env
    local = ROOT / '.venv-peer' / 'bin' / 'python'
    return str(local) if local.exists() else None


def run_openap_top(python: str, ensembles, mass_fraction: float, nodes: int) -> dict:
    from interval_planner.outputs.isa import pressure_altitude_m

    rows = []
    for e in ensembles:
        h = pressure_altitude_m(e.level_pa)
        for i, la in enumerate(e.lat_deg):
            for j, lo in enumerate(e.lon_deg):
                rows.append((float(lo), float(la), h, float(e.east_mps[0, 0, i, j]),
                             float(e.north_mps[0, 0, i, j])))
    with tempfile.TemporaryDirectory() as tmp:
        job, out = Path(tmp) / 'job.json', Path(tmp) / 'out.json'
        job.write_text(json.dumps({'aircraft': AIRCRAFT, 'origin': ORIGIN,
                                   'destination': DESTINATION, 'm0': mass_fraction,
                                   'nodes': nodes, 'wind': rows}))
        subprocess.run([python, str(ROOT / 'bench' / 'peer_openap_top.py'), str(job),
                        str(out)], check=True, timeout=1800)
        return json.loads(out.read_text())


def main() -> None:
    answer_help(__doc__)
    parser = argparse.ArgumentParser()
    parser.add_argument('--nodes', type=int, default=40,
                        help='openap-top collocation nodes (default 40)')
    args = parser.parse_args()
    warnings.simplefilter('ignore')
    import openap

    from interval_planner import Planner, PlannerConfig
    from interval_planner.aircraft import aircraft
    from interval_planner.flight import FlightSpec, plan_flight

    ensembles, stack = forecast()
    ac = aircraft(AIRCRAFT)
    mass0 = MASS_FRACTION * ac.mtow_kg
    wind = WindAt(ensembles)
    fuel_flow = openap.FuelFlow(AIRCRAFT.lower(), use_synonym=True, wave_drag=True)
    print(f'{AIRCRAFT} at {mass0:.0f} kg ({MASS_FRACTION} MTOW), {ORIGIN} -> {DESTINATION}, '
          f'cruise, fuel objective; wind at {[h for h, _, _ in LEVELS]} hPa')

    python = peer_python()
    theirs = None
    if python is None:
        print('openap-top: skipped: no Python with openap-top (set OPENAP_TOP_PYTHON or run '
              '`make .venv-peer`)')
    else:
        theirs = run_openap_top(python, ensembles, MASS_FRACTION, args.nodes)
        tr = theirs['trajectory']
        if tr is None or theirs['status'] not in ('Solve_Succeeded', 'Solved_To_Acceptable_Level'):
            print(f'openap-top: no solution ({theirs["status"]}) in {theirs["solve_s"]:.1f} s')
            theirs = None

    planner = Planner(stack[0].lat_deg, stack[0].lon_deg, PlannerConfig())
    machs = [('cruise Mach', ac.cruise_mach, None, None)]
    if theirs is not None:
        tr = theirs['trajectory']
        dt = np.diff(tr['ts'])
        mean_mach = float(np.sum(dt * 0.5 * (np.array(tr['mach'][1:]) + tr['mach'][:-1]))
                          / np.sum(dt))
        machs[:0] = [("openap-top's mean Mach", round(mean_mach, 3), None, None),
                     ("openap-top's mean Mach, FL300..FL410", round(mean_mach, 3), 300, 410)]
        alt = np.array(tr['altitude']) * FT
        t_s, f_kg = refly(tr['latitude'], tr['longitude'], alt, tr['mach'], mass0, wind,
                          fuel_flow)
        print(f'openap-top: solve {theirs["solve_s"]:.1f} s ({theirs["status"]}, {args.nodes} '
              f'nodes); reported {tr["ts"][-1]:.0f} s, {tr["mass"][0] - tr["mass"][-1]:.0f} kg;'
              f' re-flown {t_s:.0f} s, {f_kg:.0f} kg; Mach {min(tr["mach"]):.3f}..'
              f'{max(tr["mach"]):.3f} (mean {mean_mach:.3f}), FL{alt.min() / FT / 100:.0f}..'
              f'FL{alt.max() / FT / 100:.0f}')
        theirs.update(refly_time_s=t_s, refly_fuel_kg=f_kg)

    for label, mach, fl_min, fl_max in machs:
        spec = FlightSpec(AIRCRAFT, mach=mach, mass_kg=mass0, objective='fuel', fl_min=fl_min,
                          fl_max=fl_max)
        plan_flight(stack, spec, ORIGIN, DESTINATION, planner=planner)  # warm-up
        walls = []
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            r = plan_flight(stack, spec, ORIGIN, DESTINATION, planner=planner)
            walls.append(time.perf_counter() - t0)
        ours_s = float(np.median(walls))
        fp = r.lower
        p = fp.level_path.path
        t_s, f_kg = refly(p.lat_deg, p.lon_deg, fp.altitude_m, np.full(p.lat_deg.size, mach),
                          mass0, wind, fuel_flow)
        print(f'ours at {label} {mach}: plan {ours_s * 1000:.0f} ms (median of {REPEATS}); '
              f'reported '
              f'{fp.time_s:.0f} s, {fp.fuel_kg_total:.0f} kg; re-flown {t_s:.0f} s, '
              f'{f_kg:.0f} kg; levels {sorted(set(fp.flight_levels.tolist()))}')
        if theirs is not None and label != 'cruise Mach':
            ratio = f_kg / theirs['refly_fuel_kg']
            speed = theirs['solve_s'] / ours_s
            print(f'  fuel ours / openap-top, both re-flown: {ratio:.4f} (target <= '
                  f'{FUEL_TARGET:g}: {"met" if ratio <= FUEL_TARGET else "NOT met"}); time '
                  f'{t_s / theirs["refly_time_s"]:.4f}; compute openap-top / ours: {speed:.0f}x '
                  f'(target >= {SPEED_TARGET:g}x: '
                  f'{"met" if speed >= SPEED_TARGET else "NOT met"})')
    sys.stdout.flush()


if __name__ == '__main__':
    main()
