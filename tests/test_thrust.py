"""The thrust limit in cruise (interval_planner.aircraft.thrust, FlightSpec.thrust_limit):
the margin and the largest mass held against OpenAP's own Thrust.cruise and Drag.clean
calls, the margin reported on a path, its warning line, the one-line refusal when no level
is left, and the limited plan against the plan on the levels the thrust holds."""

import warnings
from datetime import timedelta

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import PlannerConfig
from interval_planner.aircraft import (
    aircraft,
    max_cruise_mass_kg,
    openap_thrust_margin,
    tas_from_mach,
)
from interval_planner.errors import ParameterError
from interval_planner.flight import FlightSpec, plan_flight
from interval_planner.flight_members import plan_members_3d
from interval_planner.levels import flight_level_altitude_m
from interval_planner.outputs.isa import pressure_at_altitude_pa, temperature_at_altitude_k
from tests.test_flight import SMALL, T0, A, B, ensembles, one_line
from wind_ingest import WindEnsemble

KT, FT = 0.514444, 0.3048


@pytest.fixture(scope='module')
def openap_a359():
    openap = pytest.importorskip('openap')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return openap.Drag('a359'), openap.Thrust('a359'), openap


def isa_tas(mach, fl):
    h = flight_level_altitude_m(fl)
    return tas_from_mach(mach, temperature_at_altitude_k(h), pressure_at_altitude_pa(h)), h


def test_margin_is_openap_thrust_over_drag(openap_a359):
    """The brief's case: an A359 at 238 t (0.85 MTOW) at Mach 0.85: drag above the maximum
    cruise thrust at FL290, FL370, FL410, marginal at FL330 (OpenAP's own calls)."""
    drag, thrust, openap = openap_a359
    m = 0.85 * aircraft('A359').mtow_kg
    for fl, sign in ((290, -1), (330, -1), (370, -1), (410, -1)):
        tas, h = isa_tas(0.85, fl)
        kt, ft = tas / openap.aero.kts, h / openap.aero.ft
        want = float(thrust.cruise(tas=kt, alt=ft)) / float(drag.clean(mass=m, tas=kt,
                                                                        alt=ft)) - 1
        got = float(openap_thrust_margin('A359', m, tas, h))
        assert got == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert np.sign(got) == sign
    assert abs(float(openap_thrust_margin('A359', m, *isa_tas(0.85, 330)))) < 0.01
    # Arrays broadcast.
    tas, h = isa_tas(0.85, 370)
    out = openap_thrust_margin('A359', np.array([200e3, 238e3]), tas, h)
    assert out.shape == (2,) and out[0] > out[1]


def test_max_cruise_mass_against_openap(openap_a359):
    drag, thrust, openap = openap_a359
    ac = aircraft('A359')
    for mach, fl in ((0.85, 330), (0.85, 370), (0.8, 350), (0.75, 390)):
        tas, h = isa_tas(mach, fl)
        kt, ft = tas / openap.aero.kts, h / openap.aero.ft
        m = float(max_cruise_mass_kg('A359', tas, h))
        assert ac.oew_kg < m < ac.mtow_kg
        t = float(thrust.cruise(tas=kt, alt=ft))
        assert float(drag.clean(mass=m, tas=kt, alt=ft)) <= t
        assert float(drag.clean(mass=m + 2.0, tas=kt, alt=ft)) > t
        # The drag grows with the mass (the bisection's premise) over OEW..MTOW.
        masses = np.linspace(ac.oew_kg, ac.mtow_kg, 50)
        assert np.all(np.diff(np.asarray(drag.clean(mass=masses, tas=kt, alt=ft))) > 0)
    # Slow and low: the MTOW is held (no limit); fast and high: not even the OEW.
    assert max_cruise_mass_kg('A359', *isa_tas(0.75, 290)) == np.inf
    assert max_cruise_mass_kg('A359', 300.0, flight_level_altitude_m(410)) == -np.inf


def test_no_level_left_is_one_line(rng):
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    spec = FlightSpec('A359', mach=0.85, mass_kg=238_000.0, fl_min=310, fl_max=370,
                      thrust_limit=True)
    with pytest.raises(ParameterError, match=r"^A359 at 238000 kg cannot hold Mach 0.85 at "
                       r"FL310..FL370: drag exceeds OpenAP's maximum cruise thrust; expected "
                       r"a lower mass or Mach$") as exc:
        plan_flight(ivs, spec, A, B, PlannerConfig(**SMALL))
    one_line(exc)
    with pytest.raises(ParameterError, match='thrust_limit=1, expected True or False'):
        FlightSpec('A359', thrust_limit=1)  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match='thrust_limit=True without an aircraft'):
        FlightSpec(tas_mps=230.0, thrust_limit=True)


def test_margin_on_the_path_and_the_warning(rng, openap_a359):
    """Off by default: the plan flies where the drag exceeds the thrust, and says so; the
    margin of every node is OpenAP's at that node's mass, TAS and altitude."""
    drag, thrust, openap = openap_a359
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    spec = FlightSpec('A359', mach=0.85, mass_kg=238_000.0, fl_min=350, fl_max=370)
    r = plan_flight(ivs, spec, A, B, PlannerConfig(**SMALL))
    for name in ('lower', 'upper'):
        p = getattr(r, name)
        kt, ft = p.tas_mps / openap.aero.kts, p.altitude_m / openap.aero.ft
        want = np.asarray(thrust.cruise(tas=kt, alt=ft)) / np.asarray(
            drag.clean(mass=p.mass_kg, tas=kt, alt=ft)) - 1
        np.testing.assert_allclose(p.thrust_margin, want, rtol=1e-12, atol=1e-12)
        assert p.thrust_margin_min == pytest.approx(float(want.min()), abs=1e-12)
        assert p.thrust_margin_min_node == int(np.argmin(want))
        assert p.thrust_margin_min < 0
        assert r.settings[f'{name}_thrust_margin_min'] == p.thrust_margin_min
    lines = r.settings['warnings']
    assert len(lines) == 2 and all('\n' not in x for x in lines)
    assert lines[0].startswith("lower path: drag exceeds OpenAP's maximum cruise thrust at ")
    assert 'thrust_limit=True' in lines[0]
    assert r.settings['thrust_limit'] is False
    limits = r.settings['level_max_cruise_mass_kg']
    assert limits == pytest.approx([float(max_cruise_mass_kg('A359', *isa_tas(0.85, fl)))
                                    for fl in (350, 370)], abs=1e-6)
    # A level it can hold: no warning.
    ok = plan_flight(ivs, FlightSpec('A359', mach=0.75, mass_kg=200_000.0, fl_min=310,
                                     fl_max=330), A, B, PlannerConfig(**SMALL))
    assert ok.settings['warnings'] == [] and ok.lower.thrust_margin_min > 0


@pytest.mark.parametrize('objective', ['time', 'fuel'])
def test_limited_plan_is_the_plan_on_the_levels_held(rng, objective):
    """Mach 0.8 from 250 t: OpenAP holds FL310..FL350 over the whole (short) flight and
    not FL370 anywhere on it (its largest mass is 240 t), so
    the limited plan on FL310..FL370 is the plan on FL310..FL350."""
    ivs = [quantify(e, 'hull') for e in ensembles(rng)]
    config = PlannerConfig(**SMALL)
    kw = dict(mach=0.8, mass_kg=250_000.0, objective=objective, fl_min=310)
    limits = [float(max_cruise_mass_kg('A359', *isa_tas(0.8, fl))) for fl in (350, 370)]
    assert limits[0] > 250_000.0
    held = plan_flight(ivs, FlightSpec('A359', fl_max=350, **kw), A, B, config)
    limited = plan_flight(ivs, FlightSpec('A359', fl_max=370, thrust_limit=True, **kw), A, B,
                          config)
    free = plan_flight(ivs, FlightSpec('A359', fl_max=370, **kw), A, B, config)
    for name in ('lower', 'upper'):
        h, lim, f = (getattr(x, name) for x in (held, limited, free))
        assert lim.mass_kg[-1] > limits[1]  # FL370 is never held on this flight
        assert set(lim.flight_levels.tolist()) <= {310, 330, 350}
        assert lim.thrust_margin_min >= 0
        if name == "lower":  # without the limit the plan flies FL370
            assert 370 in f.flight_levels.tolist()
        assert lim.cost >= f.cost * (1 - 1e-3)  # a constraint never helps
        if objective == 'time':
            assert np.array_equal(lim.level_path.path.rows, h.level_path.path.rows)
            assert np.array_equal(lim.flight_levels, h.flight_levels)
            assert lim.time_s == h.time_s
        else:
            assert lim.fuel_kg_total == pytest.approx(h.fuel_kg_total, rel=1e-3)
    members = plan_members_3d(ensembles(rng, n_members=2), FlightSpec(
        'A359', fl_max=370, thrust_limit=True, **kw), A, B, config)
    assert all(set(m.flight_levels.tolist()) <= {310, 330, 350} for m in members)


def test_limited_plan_in_time(rng):
    steps = [ensembles(rng), ensembles(rng)]
    ivs = [type(quantify(steps[0][0], 'hull')).concat([
        quantify(steps[k][lev], 'hull').replace(valid_times=(T0 + timedelta(hours=3 * k),))
        for k in range(2)]) for lev in range(3)]
    kw = dict(mach=0.8, mass_kg=250_000.0, fl_min=310)
    held = plan_flight(ivs, FlightSpec('A359', fl_max=350, **kw), A, B,
                       PlannerConfig(**SMALL), departure=T0)
    limited = plan_flight(ivs, FlightSpec('A359', fl_max=370, thrust_limit=True, **kw), A, B,
                          PlannerConfig(**SMALL), departure=T0)
    assert limited.settings['time_model'] == 'in_time'
    for name in ('lower', 'upper'):
        h, lim = getattr(held, name), getattr(limited, name)
        assert np.array_equal(lim.flight_levels, h.flight_levels) and lim.time_s == h.time_s
    # Members in time: the same.
    ens = [WindEnsemble.concat([steps[k][lev].replace(valid_times=(T0 + timedelta(hours=3 * k),))
                                for k in range(2)]) for lev in range(3)]
    config = PlannerConfig(**SMALL)
    held_m = plan_members_3d(ens, FlightSpec('A359', fl_max=350, **kw), A, B, config,
                             departure=T0)
    lim_m = plan_members_3d(ens, FlightSpec('A359', fl_max=370, thrust_limit=True, **kw), A, B,
                            config, departure=T0)
    for h, lim in zip(held_m, lim_m, strict=True):
        assert np.array_equal(lim.flight_levels, h.flight_levels) and lim.time_s == h.time_s
