"""Winds at flight levels (interval_planner.level_winds): log-pressure interpolation against
analytic profiles, the interval holding every member interpolated the same way, a real
forecast's level left out and rebuilt from its neighbours, and bad input."""

import math
from pathlib import Path

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner.errors import ParameterError
from interval_planner.level_winds import (
    at_flight_levels,
    at_pressure,
    flight_level_pressure_pa,
    flight_level_span,
    forecast_flight_levels,
    log_pressure_weights,
)
from interval_planner.outputs.isa import pressure_altitude_m
from wind_ingest import WindEnsemble

LAT, LON = np.arange(40.0, 43.0), np.arange(-10.0, -6.0)
DATA = Path(__file__).parent / 'data'


def stack_of(profile, pressures, n_members=1):
    """One-step ensembles whose east wind at every node is ``profile(p)`` (+ member offsets)."""
    out = []
    for p in pressures:
        east = np.full((n_members, LAT.size, LON.size), profile(p)) \
            + np.arange(n_members)[:, None, None]
        out.append(WindEnsemble.one_step(LAT, LON, east, 0.5 * east).replace(level_pa=p))
    return out


def test_isa_pressure_of_flight_levels():
    # FL340 is 34 000 ft = 10 363.2 m: 250 hPa is 33 999 ft (outputs/isa.py's docstring).
    assert pressure_altitude_m(flight_level_pressure_pa(340)) == pytest.approx(10363.2,
                                                                              abs=1e-6)
    assert flight_level_pressure_pa(340) == pytest.approx(25000.0, rel=1e-4)


def test_forecast_levels_are_labelled_by_the_2d_rule():
    # The ISA by hand: troposphere h = T0 / L (1 - (p / p0)^(R L / g)); above 11 km
    # (22 632.06 Pa, 216.65 K) h = 11 000 m + R T / g ln(p11 / p). 300 hPa: 9 164 m =
    # 30 065 ft, 250 hPa: 33 999 ft, 200 hPa: 38 661 ft; labelled to the nearest 10 flight
    # levels, as outputs.isa.flight_level labels the 2-D plans: FL300, FL340, FL390.
    r, g = 287.05287, 9.80665

    def ft(p):
        if p >= 22632.06:
            m = 288.15 / 0.0065 * (1.0 - (p / 101325.0) ** (r * 0.0065 / g))
        else:
            m = 11000.0 + r * 216.65 / g * math.log(22632.06 / p)
        return m / 0.3048

    pressures = (30000.0, 25000.0, 20000.0)
    expected = tuple(10 * int(math.floor(ft(p) / 1000.0 + 0.5)) for p in pressures)
    assert expected == (300, 340, 390)
    assert forecast_flight_levels(stack_of(lambda p: 0.0, pressures)) == expected
    # The span interpolated: FL300 lies below 300 hPa (ISA 301.4 hPa), FL301 is the first
    # whole level above 30 065 ft, FL386 the last below 38 661 ft (LEVEL_MATCH_RTOL, about
    # 20 ft here, changes neither).
    assert (math.ceil(ft(30000.0) / 100.0), math.floor(ft(20000.0) / 100.0)) == (301, 386)
    assert flight_level_span(np.array(pressures)) == (301, 386)


def test_a_field_linear_in_log_pressure_is_exact():
    levels = (40000.0, 30000.0, 25000.0, 20000.0)
    profile = lambda p: 12.0 - 9.0 * math.log(p / 1e5)  # noqa: E731
    out = at_flight_levels(stack_of(profile, levels), (260, 300, 320, 350, 370, 380))
    for fl, e in zip((260, 300, 320, 350, 370, 380), out, strict=True):
        p = flight_level_pressure_pa(fl)
        assert e.level_pa == p
        np.testing.assert_allclose(e.east_mps, profile(p), rtol=1e-13)


def test_temperature_is_interpolated_with_the_winds():
    levels = (30000.0, 25000.0, 20000.0)
    t_of = lambda p: 216.65 + 12.0 * math.log(p / 20000.0)  # noqa: E731
    stack = [e.replace(temperature_k=np.full(e.east_mps.shape, t_of(e.level_pa)))
             for e in stack_of(lambda p: 10.0, levels, n_members=2)]
    for fl, e in zip((310, 350, 380), at_flight_levels(stack, (310, 350, 380)), strict=True):
        np.testing.assert_allclose(e.temperature_k, t_of(flight_level_pressure_pa(fl)),
                                   rtol=1e-13)
        iv = quantify(e, 'hull')
        np.testing.assert_allclose(iv.temperature_k, t_of(flight_level_pressure_pa(fl)),
                                   rtol=1e-13)


def test_a_level_without_temperature_counts_at_its_isa_temperature():
    # t at 300 and 200 hPa, none at 250 hPa: between 300 and 250 hPa the 250 hPa level
    # counts at its ISA temperature (288.15 K - 6.5 K/km x 10.363 km = 220.79 K), weighted
    # in ln p.
    levels = (30000.0, 25000.0, 20000.0)
    stack = stack_of(lambda p: 10.0, levels)
    stack = [e if e.level_pa == 25000.0 else e.replace(temperature_k=np.full(
        e.east_mps.shape, 230.0)) for e in stack]
    (e,) = at_flight_levels(stack, (320,))
    p = flight_level_pressure_pa(320)
    w = math.log(30000.0 / p) / math.log(30000.0 / 25000.0)
    isa_250 = 288.15 - 0.0065 * pressure_altitude_m(25000.0)
    assert isa_250 == pytest.approx(220.79, abs=0.01)
    np.testing.assert_allclose(e.temperature_k, (1 - w) * 230.0 + w * isa_250, rtol=1e-13)
    (own,) = at_flight_levels(stack, (340,))  # the 250 hPa level itself: none, as it is
    assert own.temperature_k is None


def test_a_jet_profile_within_the_interpolation_bound():
    """u(x) = 20 + 40 exp(-((x - x_j) / 0.35)^2), x = ln p: linear interpolation over a
    layer of width h errs by at most h^2 / 8 max |u''|, and here by more than 0."""
    xj = math.log(25000.0)
    u = lambda p: 20.0 + 40.0 * math.exp(-((math.log(p) - xj) / 0.35) ** 2)  # noqa: E731
    levels = (50000.0, 40000.0, 30000.0, 25000.0, 20000.0, 15000.0)
    stack = stack_of(u, levels)
    x = np.linspace(math.log(15000.0), math.log(50000.0), 4001)
    d1 = np.abs(np.gradient(40.0 * np.exp(-((x - xj) / 0.35) ** 2), x))
    d2 = np.abs(np.gradient(np.gradient(40.0 * np.exp(-((x - xj) / 0.35) ** 2), x), x))
    worst = 0.0
    for fl in range(240, 450, 10):
        p = flight_level_pressure_pa(fl)
        a, b, _ = log_pressure_weights(np.array(levels), p)
        err = abs(float(at_flight_levels(stack, (fl,))[0].east_mps[0, 0, 0, 0]) - u(p))
        if a == b:  # a forecast level within LEVEL_MATCH_RTOL: its value, shifted in ln p
            assert err <= abs(math.log(p / levels[a])) * d1.max() * 1.001
        else:
            h = math.log(levels[a] / levels[b])
            assert err <= h * h / 8 * d2.max() * 1.001 + 1e-12
        worst = max(worst, err)
    assert worst > 0.1


def test_the_interpolated_interval_holds_every_member_interpolated():
    rng = np.random.default_rng(3)
    levels = (30000.0, 25000.0, 20000.0)
    ens = [WindEnsemble.one_step(LAT, LON, 20 + 8 * rng.standard_normal((7, 3, 4)),
                                 8 * rng.standard_normal((7, 3, 4))).replace(level_pa=p)
           for p in levels]
    fls = (310, 330, 350, 370)
    from_intervals = at_flight_levels([quantify(e, 'hull') for e in ens], fls)
    from_members = [quantify(e, 'hull') for e in at_flight_levels(ens, fls)]
    for iv, mem in zip(from_intervals, from_members, strict=True):
        for comp in ('east', 'north'):
            assert np.all(getattr(iv, f'{comp}_lo_mps') <= getattr(mem, f'{comp}_lo_mps')
                          + 1e-12)
            assert np.all(getattr(iv, f'{comp}_hi_mps') >= getattr(mem, f'{comp}_hi_mps')
                          - 1e-12)
            np.testing.assert_allclose(getattr(iv, f'{comp}_mean_mps'),
                                       getattr(mem, f'{comp}_mean_mps'), atol=1e-12)


def test_a_real_level_left_out_is_rebuilt_from_its_neighbours():
    """ECMWF operational, 15 Dec 2011 (tests/data): 250 hPa from 300 and 200 hPa (and 300
    from 400 and 250) against the forecast's own values, over the file's whole area; log-p
    beats the nearer neighbour and, at 250 hPa, interpolation linear in p."""
    from wind_ingest.load import load_forecast

    path = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'
    lev = {h: load_forecast(path, level_hpa=h) for h in (400, 300, 250, 200)}
    for target, (below, above) in ((250, (300, 200)), (300, (400, 250))):
        got = at_pressure([lev[below], lev[above]], target * 100.0)
        truth = lev[target]
        err = np.hypot(got.east_mps - truth.east_mps, got.north_mps - truth.north_mps)
        rms = float(np.sqrt(np.mean(err ** 2)))
        nearer = lev[below] if math.log(below / target) < math.log(target / above) \
            else lev[above]
        rms_near = float(np.sqrt(np.mean((nearer.east_mps - truth.east_mps) ** 2
                                         + (nearer.north_mps - truth.north_mps) ** 2)))
        w = (below - target) / (below - above)
        lin_e = (1 - w) * lev[below].east_mps + w * lev[above].east_mps
        lin_n = (1 - w) * lev[below].north_mps + w * lev[above].north_mps
        rms_lin = float(np.sqrt(np.mean((lin_e - truth.east_mps) ** 2
                                        + (lin_n - truth.north_mps) ** 2)))
        assert rms < 0.75 * rms_near, (target, rms, rms_near)
        assert rms < 6.0, (target, rms)
        if target == 250:
            assert rms < rms_lin, (rms, rms_lin)


@pytest.mark.parametrize('stack_p, fls, match', [
    ((30000.0, 25000.0), (290, 320), r'FL290 \(ISA 314.8 hPa\) outside the forecast\'s '
                                     'levels 300..250 hPa, expected flight levels between '
                                     'FL301 and FL340'),
    ((25000.0,), (330, 350), r'flight levels \[330, 350\] from a one-level forecast'),
    ((25000.0,), (320,), r'flight levels \[320\] from a one-level forecast'),
    ((25000.0, 30000.0), (320,), 'expected pressure descending'),
    ((30000.0, 25000.0), (330, 310), 'expected increasing levels'),
])
def test_bad_levels_are_one_line(stack_p, fls, match):
    with pytest.raises(ParameterError, match=match) as exc:
        at_flight_levels(stack_of(lambda p: 1.0, stack_p), fls)
    assert '\n' not in str(exc.value)


def test_a_one_level_forecast_gives_its_own_level():
    out = at_flight_levels(stack_of(lambda p: 7.0, (25000.0,)), (340,))
    assert out[0].level_pa == flight_level_pressure_pa(340)
    assert np.all(out[0].east_mps == 7.0)


def test_grids_must_agree():
    a, b = stack_of(lambda p: 1.0, (30000.0, 25000.0))
    other = WindEnsemble.one_step(LAT[:2], LON, np.ones((1, 2, 4)), np.ones((1, 2, 4))
                                  ).replace(level_pa=25000.0)
    with pytest.raises(ParameterError, match=r'^level 250 hPa \(stack item 1\) is on a grid of '
                                                r'2 x 4 nodes.*level 300 hPa on 3 x 4'):
        at_flight_levels([a, other], (320,))
    with pytest.raises(ParameterError, match='expected a finite pressure'):
        at_pressure([a, b], float('nan'))


def test_a_forecast_level_label_is_that_level_at_its_own_pressure():
    # 300 / 250 / 200 hPa are FL300 / FL340 / FL390 by the 2-D rule (nearest 10), though the
    # ISA pressures of FL300 (301.7 hPa) and FL390 (196.8 hPa) lie outside 300..200 hPa:
    # asked for, they are the end levels themselves; FL320 is interpolated.
    levels = (30000.0, 25000.0, 20000.0)
    profile = lambda p: 12.0 - 9.0 * math.log(p / 1e5)  # noqa: E731
    stack = stack_of(profile, levels)
    assert forecast_flight_levels(stack) == (300, 340, 390)
    out = at_flight_levels(stack, (300, 320, 390))
    assert [e.level_pa for e in out] == [30000.0, flight_level_pressure_pa(320), 20000.0]
    assert out[0] is not None and np.all(out[0].east_mps == stack[0].east_mps)
    np.testing.assert_allclose(out[1].east_mps, profile(flight_level_pressure_pa(320)),
                               rtol=1e-13)
    with pytest.raises(ParameterError, match=r'FL400 .* or the forecast\'s own \(FL300, '
                       r'FL340, FL390\)') as exc:
        at_flight_levels(stack, (390, 400))
    assert '\n' not in str(exc.value)
    (one,) = at_flight_levels(stack[:1], (300,))  # a one-level forecast: its own label
    assert one.level_pa == 30000.0
