"""Contingency and final reserve fuel (interval_planner.aircraft.reserves): the holding
against OpenAP called directly, the basic scheme's arithmetic by hand, bad input."""

import numpy as np
import pytest

from interval_planner.aircraft import AircraftError, aircraft, openap_fuel_flow_kgps
from interval_planner.aircraft.reserves import (
    fuel_breakdown,
    holding,
    holding_warnings,
    mass_warnings,
)
from interval_planner.summary import fuel_parts_text

KT = 1852.0 / 3600.0
#: ISA at 1500 ft (457.2 m), typed in: 285.178 K, 95 948 Pa; sea level 288.15 K, 101 325 Pa.
TAS_PER_IAS = np.sqrt((101325.0 / 288.15) / (95948.2 / (288.15 - 0.0065 * 457.2)))


@pytest.mark.parametrize('code, mass_kg', [('A359', 200_000.0), ('A320', 60_000.0)])
def test_holding_is_the_least_fuel_flow_of_the_holding_speeds(code, mass_kg):
    flow, ias = holding(code, mass_kg)
    assert 150 * KT <= ias <= 230 * KT
    at = openap_fuel_flow_kgps(code, mass_kg, ias * TAS_PER_IAS, 457.2)
    assert flow == pytest.approx(float(at), rel=1e-6)
    rng = np.random.default_rng(3)
    others = rng.uniform(150, 230, 40) * KT
    got = openap_fuel_flow_kgps(code, np.full(40, mass_kg), others * TAS_PER_IAS,
                                np.full(40, 457.2))
    assert np.all(got >= flow * (1 - 2e-3))  # the 2 kt grid's minimum, to its spacing
    heavier, _ = holding(code, mass_kg * 1.1)
    assert heavier > flow


def test_the_basic_scheme_by_hand():
    flow, _ = holding('A359', 200_000.0)
    long_trip = fuel_breakdown('A359', 40_000.0, 240_000.0)
    assert long_trip.landing_mass_kg == 200_000.0
    assert long_trip.contingency_kg == pytest.approx(2000.0)  # 5 % > 5 min of holding
    assert long_trip.final_reserve_kg == pytest.approx(1800.0 * flow)
    assert long_trip.block_kg == pytest.approx(40_000.0 + 2000.0 + 1800.0 * flow)
    short = fuel_breakdown('A359', 1000.0, 201_000.0)
    assert short.contingency_kg == pytest.approx(300.0 * flow)  # 5 min of holding > 50 kg
    assert long_trip.zero_fuel_mass_kg == pytest.approx(240_000.0 - long_trip.block_kg)
    text = fuel_parts_text({'fuel_breakdown': long_trip.as_dict()})
    assert text == (f' = trip 40000 + contingency 2000 + final reserve '
                    f'{1800.0 * flow:.0f}, no taxi, alternate or extra fuel; zero-fuel mass '
                    f'{240_000.0 - long_trip.block_kg:.0f} kg')
    assert fuel_parts_text({'fuel_breakdown': {'trip_kg': 'x'}}) == ''


@pytest.mark.parametrize('trip, mass, match', [
    (-1.0, 200_000.0, 'a trip fuel of -1.0 kg'), (float('nan'), 200_000.0, 'trip fuel of nan'),
    (300_000.0, 200_000.0, 'below the initial mass'), (1000.0, float('inf'), 'inf kg'),
    (5000.0, 1.0e6, 'OEW..MTOW'), (60_000.0, 150_000.0, 'OEW..MTOW')])
def test_bad_trips_are_refused_in_one_line(trip, mass, match):
    with pytest.raises(AircraftError, match=match) as e:
        fuel_breakdown('A359', trip, mass)
    assert '\n' not in str(e.value)


def test_mass_limits_the_fuel_passes_are_warned():
    """OpenAP's A359: MLW 205 000 kg, OEW 142 400 kg, 140 795 L of fuel (x 0.8025 kg/L =
    112 988 kg)."""
    ac = aircraft('A359')
    assert (ac.mlw_kg, ac.oew_kg) == (205_000.0, 142_400.0)
    assert ac.max_fuel_kg == pytest.approx(140_795 * 0.8025)
    short = fuel_breakdown('A359', 11_149.0, 238_000.0)  # landing at 226 851 kg
    (line,) = mass_warnings('A359', short)
    assert line.startswith('landing mass 226851 kg (initial mass less the least trip fuel) '
                           'above the A359 MLW 205000 kg')
    light = fuel_breakdown('A359', 40_000.0, 185_000.0)
    (line,) = mass_warnings('A359', light)
    assert f'leaves a zero-fuel mass of {light.zero_fuel_mass_kg:.0f} kg, below the A359 OEW ' \
        '142400 kg' in line and light.zero_fuel_mass_kg < 142_400.0
    long = fuel_breakdown('A359', 110_000.0, 270_000.0)
    assert any('above what the A359 tanks hold, 112988 kg' in w
               for w in mass_warnings('A359', long))
    assert mass_warnings('A359', fuel_breakdown('A359', 40_000.0, 240_000.0)) == []


def test_an_unknown_type_is_refused_in_one_line():
    with pytest.raises(AircraftError, match="'XX99'") as e:
        fuel_breakdown('XX99', 1000.0, 60_000.0)
    assert '\n' not in str(e.value)


def test_an_interval_holds_and_lands_at_its_heaviest():
    """With the least trip of a plan's paths the landing mass is the heaviest (the initial
    mass less it): the reserves are priced there (more fuel a minute) and the MLW checked
    there, while the trip is the most; a least trip outside 0 .. the trip is one line."""
    both = fuel_breakdown('A359', 40_000.0, 240_000.0, least_trip_kg=37_000.0)
    flow, _ = holding('A359', 203_000.0)
    assert both.landing_mass_kg == 203_000.0 and both.trip_kg == 40_000.0
    assert both.final_reserve_kg == pytest.approx(1800.0 * flow)
    assert both.final_reserve_kg > fuel_breakdown('A359', 40_000.0, 240_000.0).final_reserve_kg
    assert both.zero_fuel_mass_kg == pytest.approx(240_000.0 - both.block_kg)
    (line,) = mass_warnings('A359', fuel_breakdown('A359', 40_000.0, 244_000.0, 38_000.0))
    assert line.startswith('landing mass 206000 kg')  # the lower path's landing: above MLW
    for bad in (-1.0, 41_000.0, float('nan')):
        with pytest.raises(AircraftError, match='least trip fuel of') as e:
            fuel_breakdown('A359', 40_000.0, 240_000.0, bad)
        assert '\n' not in str(e.value)


def test_a_holding_at_the_speed_limit_is_reported():
    """OpenAP's A21N at 80 % of MTOW burns least at the fastest holding speed searched (230
    kt; OpenAP itself a step slower burns more): one warning line; the A359 holds at 194 kt
    and gets none."""
    ac = aircraft('A21N')
    b = fuel_breakdown('A21N', 5000.0, 0.8 * ac.mtow_kg + 5000.0)
    assert b.holding_ias_mps == pytest.approx(230 * KT)
    slower = openap_fuel_flow_kgps('A21N', b.landing_mass_kg, 228 * KT * TAS_PER_IAS, 457.2)
    assert float(slower) > b.holding_fuel_flow_kgps  # falling with speed up to the limit
    (line,) = holding_warnings('A21N', b)
    assert line.startswith('the A21N reserves are priced at 230 kt IAS') and '\n' not in line
    assert holding_warnings('A359', fuel_breakdown('A359', 40_000.0, 240_000.0)) == []
