"""Aircraft performance (interval_planner.aircraft): the fuel table's error and the mass rule's.

1. The fuel table's largest relative error against OpenAP's own ``FuelFlow.enroute`` calls,
   at 100 000 random points of each type's box (every type OpenAP knows), and the build time.
2. What the table leaves out: OpenAP's fuel flow at ISA -10 K and +10 K against ISA at the
   same pressure level (OpenAP's ``h_isa(p, dT)``), mass and TAS; and at the same Mach (the
   TAS from the temperature, which the table does take).
3. The mass falling as fuel burns, on an A359 route with a constant headwind, flown at
   M0.85 at FL350 in 80 legs of 100 km, from 0.85 MTOW: the fuel
   - exact: OpenAP itself integrated by scipy's solve_ivp (no table, rtol 1e-10),
   - burn_along (the table, RK4 leg by leg),
   - a fixed mass (every leg at the initial mass: the first pass of the iteration),
   - each leg at its start mass (explicit Euler leg by leg),
   - iterate_mass (midpoint masses from the previous pass, until < 0.1 % change).
4. The same iteration where the mass changes the path: a B744 at M0.85 from 0.85 MTOW, each
   leg at any of FL330..FL430 (step climbs for free), against the exact optimum computed
   another way: greedy, leg by leg from the true mass, each leg integrated (RK4) on OpenAP
   itself; greedy is optimal because the fuel of the rest of the route grows with the mass,
   by less than the mass itself.
5. Breguet: a table whose fuel flow is c * m (constant L/D and TSFC), against
   m0 (1 - exp(-c T)).
Run: ``.venv/bin/python bench/bench_aircraft.py``.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import answer_help  # noqa: E402

answer_help(__doc__)

from scipy.integrate import solve_ivp  # noqa: E402

from interval_planner import aircraft as perf  # noqa: E402
from interval_planner.outputs.isa import M_PER_FT, temperature_at_altitude_k  # noqa: E402

HEADWIND_MPS = 20.0
LEG_M = 100_000.0
N_LEGS = 80


def table_errors() -> None:
    print('1. fuel table against OpenAP (100 000 random points per type)')
    worst = ('', 0.0)
    rows = []
    for code in perf.known_types():
        t0 = time.perf_counter()
        table = perf.fuel_table(code)
        build_s = time.perf_counter() - t0
        err = table.max_rel_error(100_000, seed=1)
        rows.append(f'{code} {err:.1e} ({build_s * 1e3:.0f} ms, {table.ff_kgps.size} nodes)')
        if err > worst[1]:
            worst = (code, err)
    for i in range(0, len(rows), 4):
        print('   ' + '; '.join(rows[i:i + 4]))
    print(f'   largest: {worst[0]} {worst[1]:.2e} (bound {perf.TABLE_MAX_REL_ERROR:g})')


def temperature_effect() -> None:
    import openap
    ff = perf._openap_models('A359')[0]
    p_pa, mass = 23_842.0, 238_000.0  # FL350
    t_isa = temperature_at_altitude_k(35_000.0 * M_PER_FT)
    tas_isa_kt = perf.tas_from_mach(0.85, t_isa, 0.0) / openap.aero.kts
    base = ff.enroute(mass, tas_isa_kt, openap.aero.h_isa(p_pa, 0) / openap.aero.ft)
    same_tas, same_mach = [], []
    for d_t in (-10.0, 10.0):
        h_ft = openap.aero.h_isa(p_pa, d_t) / openap.aero.ft
        same_tas.append(ff.enroute(mass, tas_isa_kt, h_ft, dT=d_t) / base - 1)
        tas_kt = perf.tas_from_mach(0.85, t_isa + d_t, 0.0) / openap.aero.kts
        same_mach.append(ff.enroute(mass, tas_kt, h_ft, dT=d_t) / base - 1)
    print('2. OpenAP A359 at FL350 (23 842 Pa), 238 t, ISA -10 K / +10 K against ISA: same TAS '
          f'{same_tas[0]:+.2%} / {same_tas[1]:+.2%}; same Mach 0.85 {same_mach[0]:+.2%} / '
          f'{same_mach[1]:+.2%}')


def fixed_route() -> None:
    ac = perf.aircraft('A359')
    table = perf.fuel_table('A359')
    alt = 35_000.0 * M_PER_FT
    tas = perf.tas_from_mach(0.85, None, 23_842.0)
    gs = tas - HEADWIND_MPS
    times = np.full(N_LEGS, LEG_M / gs)
    m0 = ac.default_mass_kg()
    exact = solve_ivp(lambda _t, m: [-float(perf.openap_fuel_flow_kgps('A359', m[0], tas, alt))],
                      (0.0, float(times.sum())), [m0], rtol=1e-10, atol=1e-6)
    exact_fuel = m0 - float(exact.y[0, -1])
    burn = perf.burn_along(table, times, np.full(N_LEGS, tas), np.full(N_LEGS, alt), m0)

    def solve(masses):
        f = perf.openap_fuel_flow_kgps('A359', masses, tas, alt) * times
        return f, None

    fixed = float(solve(np.full(N_LEGS, m0))[0].sum())
    m, euler = m0, 0.0
    for t in times:
        f = float(perf.openap_fuel_flow_kgps('A359', m, tas, alt)) * t
        euler, m = euler + f, m - f
    it = perf.iterate_mass(solve, m0, N_LEGS)
    print(f'3. A359 M0.85 FL350, {N_LEGS} x 100 km, {HEADWIND_MPS:g} m/s headwind, '
          f'{times.sum() / 3600:.1f} h, m0 {m0:.0f} kg: exact {exact_fuel:.0f} kg')
    for name, fuel in (('burn_along (table)', burn.fuel_kg), ('fixed mass', fixed),
                       ('leg-start mass', euler),
                       (f'iterate_mass ({it.passes} passes)', it.fuel_kg)):
        print(f'   {name:26s} {fuel:8.0f} kg  {fuel / exact_fuel - 1:+.4%}')
    print('   passes: ' + ', '.join(f'{f:.0f}' for f in it.fuel_history_kg))


def step_climbs() -> None:
    code = 'B744'
    ac = perf.aircraft(code)
    levels_fl = np.arange(330, 431, 20)
    levels_m = levels_fl * 100 * M_PER_FT
    tas = np.array([perf.tas_from_mach(0.85, temperature_at_altitude_k(h), 0.0)
                    for h in levels_m])
    times = LEG_M / (tas - HEADWIND_MPS)
    m0 = ac.default_mass_kg()

    def ff(mass, k):
        return float(perf.openap_fuel_flow_kgps(code, mass, tas[k], levels_m[k]))

    def leg_fuel_exact(m, k, steps=8):  # RK4 on OpenAP itself
        mk, dt = m, times[k] / steps
        for _ in range(steps):
            k1 = ff(mk, k)
            k2 = ff(mk - dt / 2 * k1, k)
            k3 = ff(mk - dt / 2 * k2, k)
            k4 = ff(mk - dt * k3, k)
            mk -= dt * (k1 + 2 * k2 + 2 * k3 + k4) / 6
        return m - mk

    m, exact, exact_levels = m0, 0.0, []
    for _ in range(N_LEGS):
        fuel_by_level = [leg_fuel_exact(m, k) for k in range(levels_m.size)]
        k = int(np.argmin(fuel_by_level))
        exact_levels.append(k)
        exact += fuel_by_level[k]
        m -= fuel_by_level[k]

    def solve(masses):  # the sweep: each leg at its best level for the mass given
        fuel = perf.openap_fuel_flow_kgps(code, masses[:, None], tas, levels_m) * times
        choice = np.argmin(fuel, axis=1)
        return fuel[np.arange(masses.size), choice], choice

    it = perf.iterate_mass(solve, m0, N_LEGS)
    fixed_fuel, fixed_choice = solve(np.full(N_LEGS, m0))
    fixed_true = perf.burn_along(perf.fuel_table(code), times[fixed_choice], tas[fixed_choice],
                                 levels_m[fixed_choice], m0).fuel_kg
    same = int(np.sum(it.result == np.array(exact_levels)))
    print(f'4. {code} M0.85, {N_LEGS} x 100 km, FL330..FL430 free per leg (step climbs), m0 '
          f'{m0:.0f} kg: exact {exact:.0f} kg, FL{levels_fl[exact_levels[0]]} to '
          f'FL{levels_fl[exact_levels[-1]]}')
    print(f'   fixed mass: estimate {fixed_fuel.sum():.0f} kg {fixed_fuel.sum() / exact - 1:+.3%},'
          f' its path flown {fixed_true:.0f} kg {fixed_true / exact - 1:+.3%} '
          f'(all at FL{levels_fl[fixed_choice[0]]})')
    print(f'   iterate_mass ({it.passes} passes): {it.fuel_kg:.0f} kg '
          f'{it.fuel_kg / exact - 1:+.4%}; the exact level on {same} of {N_LEGS} legs')


def breguet() -> None:
    c = 1e-5  # 1/s: ff = c m
    mass = np.linspace(100_000.0, 300_000.0, 3)
    tas = np.array([200.0, 300.0])
    alt = np.array([9_000.0, 12_000.0])
    table = perf.FuelTable('breguet', mass, tas, alt,
                           c * mass[:, None, None] * np.ones((1, 2, 2)))
    times = np.full(40, 900.0)
    m0 = 280_000.0
    exact = m0 * (1 - math.exp(-c * times.sum()))
    burn = perf.burn_along(table, times, np.full(40, 250.0), np.full(40, 10_000.0), m0)

    def solve(masses):
        return c * masses * times, None

    it = perf.iterate_mass(solve, m0, 40)
    print(f'5. Breguet, ff = c m, c = {c:g}/s, 40 x 15 min: exact {exact:.3f} kg; burn_along '
          f'{burn.fuel_kg / exact - 1:+.1e}; fixed mass {c * m0 * times.sum() / exact - 1:+.2%};'
          f' iterate_mass ({it.passes} passes) {it.fuel_kg / exact - 1:+.2e}')


if __name__ == '__main__':
    table_errors()
    temperature_effect()
    fixed_route()
    step_climbs()
    breguet()
