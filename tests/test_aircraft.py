"""interval_planner.aircraft: OpenAP types and limits, Mach to TAS, the fuel table, the mass.

The independent answers: OpenAP's own calls (the table's error, burn_along against a loop of
OpenAP calls), the speed of sound by hand (a = sqrt(gamma R T)), OpenAP's mach2tas, the ISA
table of ICAO Doc 7488, and Breguet's exponential burn for a fuel flow proportional to mass.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from interval_planner import aircraft as perf
from interval_planner.errors import ParameterError, PlannerError
from interval_planner.outputs.isa import M_PER_FT, temperature_at_altitude_k

openap = pytest.importorskip('openap')

KT = openap.aero.kts
FT = openap.aero.ft


@pytest.fixture(scope='module')
def a359():
    return perf.aircraft('A359')


@pytest.fixture(scope='module')
def table():
    return perf.fuel_table('A359')


@pytest.fixture(scope='module')
def openap_a359():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return openap.FuelFlow('a359', use_synonym=True)


def test_aircraft_from_openap(a359):
    # OpenAP's a359.yml: MTOW 280 000, OEW 142 400, MMO 0.89, ceiling 13 100 m, M0.85
    assert (a359.code, a359.mtow_kg, a359.oew_kg, a359.mmo, a359.ceiling_m, a359.cruise_mach) \
        == ('A359', 280_000.0, 142_400.0, 0.89, 13_100.0, 0.85)
    assert a359.n_engines == 2 and a359.engine == 'TRENT XWB-84'
    # WRAP has no A359: OpenAP's synonym is the B789 (constant-Mach climb 6.05, descent -7.16)
    assert (a359.kinematics_of, a359.climb_rate_mps, a359.descent_rate_mps) \
        == ('B789', 6.05, 7.16)
    assert perf.aircraft(' a359 ') is a359
    assert a359.default_mass_kg() == pytest.approx(0.85 * 280_000.0)


def test_every_type_openap_knows():
    codes = perf.known_types()
    assert len(codes) == len(openap.prop.available_aircraft()) >= 30
    for code in codes:
        ac = perf.aircraft(code)
        assert 0 < ac.oew_kg < ac.mtow_kg and 0 < ac.cruise_mach <= ac.mmo < 1
        assert ac.climb_rate_mps > 0 and ac.descent_rate_mps > 0


@pytest.mark.parametrize('code', ['X123', 'A3590', '', None, 359], ids=['unknown', 'long',
                                                                           'empty', 'none',
                                                                           'int'])
def test_unknown_type_is_one_line_listing_the_types(code):
    with pytest.raises(perf.AircraftError) as e:
        perf.aircraft(code)
    msg = str(e.value)
    assert '\n' not in msg and repr(code) in msg
    for known in ('A359', 'B77W', 'A320', 'GLF6'):
        assert known in msg.split()
    assert isinstance(e.value, ParameterError) and isinstance(e.value, ValueError)


@pytest.mark.parametrize('call, names', [
    (lambda ac: ac.check_mach(0.90), ['mach=0.9', '0.89', 'MMO']),
    (lambda ac: ac.check_mach(-0.1), ['mach=-0.1', '0.89']),
    (lambda ac: ac.check_mach(float('nan')), ['mach=nan']),
    (lambda ac: ac.check_mass_kg(300_000), ['mass_kg=300000', '142 400..280 000 kg']),
    (lambda ac: ac.check_mass_kg(100_000.0), ['mass_kg=100000', 'OEW..MTOW']),
    (lambda ac: ac.check_mass_kg('heavy'), ["mass_kg='heavy'"]),
    (lambda ac: ac.check_altitude_m(13_716.0), ['13716 m', 'FL450', '13100 m', 'ceiling']),
    (lambda ac: perf.check_cost_index(-5), ['cost_index=-5', '>= 0']),
    (lambda ac: perf.check_cost_index(float('inf')), ['cost_index=inf', '>= 0']),
    (lambda ac: perf.check_cost_index(True), ['cost_index=True']),
], ids=['mach-above-mmo', 'mach-negative', 'mach-nan', 'mass-above-mtow', 'mass-below-oew',
        'mass-text', 'level-above-ceiling', 'cost-index-negative', 'cost-index-inf',
        'cost-index-bool'])
def test_bad_input_is_one_line_naming_value_and_range(a359, call, names):
    with pytest.raises(perf.AircraftError) as e:
        call(a359)
    msg = str(e.value)
    assert '\n' not in msg
    for name in names:
        assert name in msg, msg


def test_good_input_passes(a359):
    assert a359.check_mach(0.89) == 0.89
    assert a359.check_mass_kg(142_400) == 142_400.0
    assert a359.check_altitude_m(13_100) == 13_100.0
    assert perf.check_cost_index(0) == 0.0 and perf.check_cost_index(35) == 35.0


@pytest.mark.parametrize('mach, t_k', [(0.85, 216.65), (0.78, 230.0), (0.5, 288.15),
                                       (0.85, 190.0)])
def test_tas_from_mach_is_mach_times_speed_of_sound(mach, t_k):
    # a = sqrt(gamma R T), gamma 1.4, R 287.05287 J/(kg K); 216.65 K: a = 295.07 m/s
    a = math.sqrt(1.4 * 287.05287 * t_k)
    assert perf.tas_from_mach(mach, t_k, 25_000.0) == pytest.approx(mach * a, rel=1e-12)
    if t_k == 216.65:
        assert a == pytest.approx(295.0695, abs=1e-4)


@pytest.mark.parametrize('h_m, t_k', [(-500.0, 291.4), (0.0, 288.15), (5_000.0, 255.65),
                                       (11_000.0, 216.65), (15_000.0, 216.65),
                                       (25_000.0, 221.65)])
def test_isa_temperature(h_m, t_k):
    # ICAO Doc 7488: -6.5 K/km to 11 km, isothermal to 20 km, +1 K/km above
    assert temperature_at_altitude_k(h_m) == pytest.approx(t_k, abs=1e-9)


def test_tas_from_mach_isa_where_no_temperature():
    # 250 hPa is 10 363 m in the ISA (ICAO Doc 7488): T = 288.15 - 0.0065 * 10 363 = 220.79 K
    t_isa = 288.15 - 0.0065 * 10_362.9
    assert perf.tas_from_mach(0.85, None, 25_000.0) == pytest.approx(
        0.85 * math.sqrt(1.4 * 287.05287 * t_isa), rel=1e-5)
    # above the tropopause, 216.65 K
    assert perf.tas_from_mach(0.85, None, 20_000.0) == pytest.approx(
        0.85 * math.sqrt(1.4 * 287.05287 * 216.65), rel=1e-12)


def test_tas_from_mach_agrees_with_openap_inside_its_clip():
    # OpenAP's mach2tas(M, h, dT) at dT = T - T_ISA(h), |dT| inside its -25..+15 K clip
    h = 10_000.0
    for d_t in (-20.0, 0.0, 12.0):
        t = temperature_at_altitude_k(h) + d_t
        assert perf.tas_from_mach(0.8, t, 0.0) == pytest.approx(
            float(openap.aero.mach2tas(0.8, h, dT=d_t)), rel=1e-9)


@pytest.mark.parametrize('args', [(0.0, 220.0, 25_000.0), (0.8, -5.0, 25_000.0),
                                  (0.8, None, -1.0), (0.8, None, 10.0)],
                         ids=['mach-zero', 'temperature-negative', 'pressure-negative',
                              'pressure-above-isa'])
def test_tas_from_mach_bad_input(args):
    with pytest.raises(perf.AircraftError) as e:
        perf.tas_from_mach(*args)
    assert '\n' not in str(e.value)


def test_table_box_and_grid(a359, table):
    assert table.mass_kg[0] == a359.oew_kg and table.mass_kg[-1] == a359.mtow_kg
    assert table.alt_m[0] == 6000.0 and table.alt_m[-1] >= a359.ceiling_m
    assert np.any(np.isclose(table.alt_m, 11_000.0, rtol=0, atol=1e-6))  # the tropopause
    # Mach 0.6 at 190 K up to MMO at ISA + 20 K at 6000 m
    assert table.tas_mps[0] == pytest.approx(0.6 * math.sqrt(1.4 * 287.05287 * 190.0))
    assert table.tas_mps[-1] == pytest.approx(
        0.89 * math.sqrt(1.4 * 287.05287 * (288.15 - 0.0065 * 6000.0 + 20.0)))
    assert not table.ff_kgps.flags.writeable
    assert perf.fuel_table('a359') is table  # built once per process


def test_table_nodes_are_openap(table, openap_a359):
    i, j, k = 7, 20, 33
    direct = openap_a359.enroute(table.mass_kg[i], table.tas_mps[j] / KT, table.alt_m[k] / FT)
    assert table.ff_kgps[i, j, k] == pytest.approx(float(direct), rel=1e-12)


def test_table_error_against_openap_at_random_points(table, openap_a359):
    rng = np.random.default_rng(20261220)
    n = 20_000
    m = rng.uniform(table.mass_kg[0], table.mass_kg[-1], n)
    v = rng.uniform(table.tas_mps[0], table.tas_mps[-1], n)
    h = rng.uniform(table.alt_m[0], table.alt_m[-1], n)
    ref = openap_a359.enroute(m, v / KT, h / FT)
    rel = np.abs(table.fuel_flow_kgps(m, v, h) / ref - 1.0)
    assert rel.max() < perf.TABLE_MAX_REL_ERROR
    assert rel.max() > 1e-6  # the points are off the nodes: the test can see an error


@pytest.mark.parametrize('code', ['A320', 'B744', 'GLF6', 'C550'])
def test_table_error_other_types(code):
    assert perf.fuel_table(code).max_rel_error(5_000, seed=3) < perf.TABLE_MAX_REL_ERROR


def test_table_outside_its_box_is_one_line(table):
    with pytest.raises(perf.AircraftError) as e:
        table.fuel_flow_kgps([200_000.0, 300_000.0], 250.0, 10_000.0)
    assert '\n' not in str(e.value) and 'mass 300000 kg' in str(e.value)
    with pytest.raises(perf.AircraftError, match='altitude 14000 m'):
        table.fuel_flow_kgps(200_000.0, 250.0, 14_000.0)
    with pytest.raises(perf.AircraftError, match='TAS nan'):
        table.fuel_flow_kgps(200_000.0, float('nan'), 10_000.0)


def test_table_corners_are_inside(table, openap_a359):
    # every corner of the box, where (x - lo) / step rounds to either side of the last node
    for m in table.mass_kg[[0, -1]]:
        for v in table.tas_mps[[0, -1]]:
            for h in table.alt_m[[0, -1]]:
                ref = float(openap_a359.enroute(m, v / KT, h / FT))
                assert float(table.fuel_flow_kgps(m, v, h)) == pytest.approx(ref, rel=1e-12)


def test_kernel_gives_nan_outside(table):
    from interval_planner._fuel_kernels import fuel_flow_kgps
    assert math.isnan(fuel_flow_kgps(*table.kernel_args, 1e6, 250.0, 10_000.0))
    assert fuel_flow_kgps(*table.kernel_args, 200_000.0, 250.0, 10_000.0) \
        == pytest.approx(float(table.fuel_flow_kgps(200_000.0, 250.0, 10_000.0)))


def _route():
    # 30 legs of 100 km at FL350 and FL370, M0.85 ISA, a 20 m/s headwind
    alt = np.where(np.arange(30) < 15, 35_000.0, 37_000.0) * M_PER_FT
    tas = np.array([perf.tas_from_mach(0.85, temperature_at_altitude_k(h), 0.0) for h in alt])
    return 100_000.0 / (tas - 20.0), tas, alt


def test_burn_along_against_a_loop_of_openap_calls(table, openap_a359):
    times, tas, alt = _route()
    m0 = 250_000.0
    burn = perf.burn_along(table, times, tas, alt, m0)
    # the same leg-by-leg burn on OpenAP itself: 50 explicit Euler steps per leg (first order,
    # a different scheme from burn_along's RK4; its own error is ~1e-5 of the fuel)
    m, loop = m0, []
    for t, v, h in zip(times, tas, alt, strict=True):
        start = m
        for _ in range(50):
            m -= float(openap_a359.enroute(m, v / KT, h / FT)) * t / 50
        loop.append(start - m)
    loop = np.array(loop)
    np.testing.assert_allclose(burn.leg_fuel_kg, loop, rtol=perf.TABLE_MAX_REL_ERROR)
    assert burn.fuel_kg == pytest.approx(loop.sum(), rel=perf.TABLE_MAX_REL_ERROR)
    assert burn.final_mass_kg == pytest.approx(m0 - burn.fuel_kg)
    assert burn.leg_start_mass_kg[0] == m0
    assert burn.leg_start_mass_kg[1] == pytest.approx(m0 - burn.leg_fuel_kg[0])
    assert np.all(np.diff(burn.leg_fuel_kg[:15]) < 0)  # lighter, less fuel per leg


def _breguet_table(c):
    mass = np.linspace(100_000.0, 300_000.0, 3)
    return perf.FuelTable('breguet', mass, np.array([200.0, 300.0]),
                          np.array([9_000.0, 12_000.0]),
                          c * mass[:, None, None] * np.ones((1, 2, 2)))


def test_burn_along_breguet():
    # constant L/D and TSFC: ff = c m, so m(t) = m0 exp(-c t) (the Breguet range equation)
    c, m0 = 1e-5, 280_000.0
    times = np.full(40, 900.0)
    burn = perf.burn_along(_breguet_table(c), times, np.full(40, 250.0),
                           np.full(40, 10_000.0), m0)
    assert burn.fuel_kg == pytest.approx(m0 * (1.0 - math.exp(-c * 36_000.0)), rel=1e-10)
    # leg by leg too
    np.testing.assert_allclose(burn.leg_start_mass_kg, m0 * np.exp(-c * 900.0 * np.arange(40)),
                               rtol=1e-10)


def test_iterate_mass_breguet_converges_and_its_error():
    c, m0, n = 1e-5, 280_000.0, 40
    times = np.full(n, 900.0)
    calls = []

    def solve(masses):
        calls.append(masses)
        return c * masses * times, 'path'

    it = perf.iterate_mass(solve, m0, n)
    exact = m0 * (1.0 - math.exp(-c * 36_000.0))
    np.testing.assert_array_equal(calls[0], np.full(n, m0))  # first pass: fixed mass
    assert it.fuel_history_kg[0] == pytest.approx(c * m0 * 36_000.0)  # 19 % too much
    assert it.result == 'path' and it.passes == len(calls) <= 8
    assert abs(it.fuel_history_kg[-1] - it.fuel_history_kg[-2]) <= 1e-3 * it.fuel_kg
    # the fixed point is the midpoint rule: f = c t (m0 - F_before - f/2), per leg
    # f_k = c t m_k / (1 + c t / 2), m_{k+1} = m_k - f_k: geometric, summed by hand
    r = c * 900.0 / (1.0 + c * 900.0 / 2.0)
    midpoint = m0 * (1.0 - (1.0 - r) ** n)
    assert it.fuel_kg == pytest.approx(midpoint, rel=2e-3)
    assert it.fuel_kg == pytest.approx(exact, rel=2e-3)
    assert abs(midpoint / exact - 1.0) < 1e-5  # the midpoint rule's own error


def test_iterate_mass_from_a_first_profile_breguet():
    """From a first profile near the fixed point the iteration takes fewer passes and ends
    at the same midpoint-rule fixed point (summed by hand as above), within the 0.1 %."""
    c, m0, n = 1e-5, 280_000.0, 40
    times = np.full(n, 900.0)
    calls = []

    def solve(masses):
        calls.append(masses)
        return c * masses * times, None

    r = c * 900.0 / (1.0 + c * 900.0 / 2.0)
    midpoint = m0 * (1.0 - (1.0 - r) ** n)
    plain = perf.iterate_mass(solve, m0, n)
    # A still-air-like estimate: the exact burn off by 3 %.
    burn = perf.burn_along(perf.FuelTable('lin', np.array([1e5, 3e5]), np.array([100.0, 300.0]),
                                          np.array([0.0, 1.0]), np.array(
                                              [[[c * 1e5] * 2] * 2, [[c * 3e5] * 2] * 2])),
                           times * 1.03, np.full(n, 200.0), np.full(n, 0.5), m0)
    first = perf.mid_leg_masses_kg(m0, burn.leg_fuel_kg)
    calls.clear()
    it = perf.iterate_mass(solve, m0, n, first_masses_kg=first)
    np.testing.assert_array_equal(calls[0], first)
    assert it.passes < plain.passes and it.passes >= 2
    assert it.fuel_kg == pytest.approx(midpoint, rel=1e-3)
    for bad in (np.full(n - 1, m0), np.full(n, np.nan), np.full(n, m0 + 1.0), 'x'):
        with pytest.raises(perf.AircraftError, match='first_masses_kg of shape') as e:
            perf.iterate_mass(solve, m0, n, first_masses_kg=bad)
        assert '\n' not in str(e.value)


def test_iterate_mass_on_openap_fixed_route(table, openap_a359):
    times, tas, alt = _route()
    m0 = 250_000.0

    def solve(masses):  # a fixed route: the path is the same at any mass
        return openap_a359.enroute(masses, tas / KT, alt / FT) * times, None

    it = perf.iterate_mass(solve, m0, times.size)
    exact = perf.burn_along(table, times, tas, alt, m0, substeps=16).fuel_kg
    fixed = it.fuel_history_kg[0]
    assert fixed > exact * 1.01  # a fixed mass overestimates the fuel
    assert it.fuel_kg == pytest.approx(exact, rel=perf.TABLE_MAX_REL_ERROR + 1e-4)


def test_iterate_mass_does_not_converge_is_one_line():
    passes = []

    def solve(masses):  # a fuel that flips from pass to pass: never settles
        passes.append(masses)
        return np.full(3, 1_000.0 if len(passes) % 2 else 50.0), 0

    with pytest.raises(PlannerError) as e:
        perf.iterate_mass(solve, 100_000.0, 3, max_passes=5)
    assert '\n' not in str(e.value) and '5 passes' in str(e.value)


@pytest.mark.parametrize('fuel', [np.full(2, 1.0), np.full(3, np.nan), np.full(3, -1.0),
                                  np.full(3, 5e4)],
                         ids=['wrong-shape', 'nan', 'negative', 'more-than-the-mass'])
def test_iterate_mass_refuses_a_bad_solver(fuel):
    with pytest.raises(PlannerError) as e:
        perf.iterate_mass(lambda m: (fuel, None), 100_000.0, 3)
    assert '\n' not in str(e.value) and 'expected (3,)' in str(e.value)


@pytest.mark.parametrize('passes', [0, 1, 2.5, True])
def test_iterate_mass_needs_two_passes_at_least(passes):
    with pytest.raises(perf.AircraftError, match=f'max_passes={passes!r}, expected an integer'):
        perf.iterate_mass(lambda m: (np.full(3, 1.0), None), 100_000.0, 3, max_passes=passes)


@pytest.mark.parametrize('args, text', [
    ((np.ones(3), np.full(2, 250.0), np.full(3, 1e4), 2e5), 'leg_tas_mps has 2 legs'),
    ((np.array([1.0, -1.0]), np.full(2, 250.0), np.full(2, 1e4), 2e5), 'durations >= 0'),
    ((np.ones(2), np.full(2, 250.0), np.full(2, 1e4), 3e5), 'mass 300000 kg'),
    (([], [], [], 2e5), 'leg_times_s of shape (0,)'),
    ((np.full(2, 50_000.0), np.full(2, 250.0), np.full(2, 1e4), 1.5e5), 'falls below 142400'),
], ids=['lengths', 'negative-time', 'mass-above-table', 'empty', 'fuel-runs-out'])
def test_burn_along_bad_input(table, args, text):
    with pytest.raises(perf.AircraftError) as e:
        perf.burn_along(table, *args)
    assert '\n' not in str(e.value) and text in str(e.value), str(e.value)


def test_max_climb_and_descent(a359):
    # 100 km at 230 m/s ground speed: 434.8 s at 6.05 m/s = 2630 m; capped by the ceiling
    assert a359.max_climb_m(100_000.0, 230.0, 9_000.0) == pytest.approx(6.05 * 100_000 / 230)
    assert a359.max_climb_m(100_000.0, 230.0, 12_500.0) == pytest.approx(600.0)
    assert a359.max_descent_m(100_000.0, 230.0, 10_000.0) \
        == pytest.approx(7.16 * 100_000 / 230)
    assert a359.max_climb_m(0.0, 230.0, 9_000.0) == 0.0
    with pytest.raises(perf.AircraftError, match='ground_speed_mps=0'):
        a359.max_climb_m(100_000.0, 0.0, 9_000.0)
