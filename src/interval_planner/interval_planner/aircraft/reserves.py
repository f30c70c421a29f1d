"""The fuel a flight plan carries beyond its trip: contingency and final reserve fuel of the
basic fuel scheme for turbine aeroplanes (EASA AMC1 CAT.OP.MPA.181, after ICAO Annex 6
Part I 4.3.6.3), so that the block fuel a plan states is fuel a dispatcher can load.

- **Contingency fuel**: the higher of 5 % of the trip fuel and 5 minutes of holding at
  1500 ft above the destination aerodrome in ISA.
- **Final reserve fuel**: 30 minutes of holding at 1500 ft above the destination aerodrome
  in ISA.
- Holding: OpenAP's cruise fuel flow (``FuelFlow.enroute``, level, unaccelerated) at the
  landing mass (the initial mass less the trip fuel; of an interval's paths the heaviest,
  less the least trip) and at the holding speed of least fuel
  flow (the speed of greatest endurance, as holding is flown), searched every 2 kt of
  indicated airspeed between 150 kt and 230 kt (ICAO Doc 8168's holding speed up to
  14 000 ft); at 1500 ft in ISA the TAS is the IAS times sqrt(rho_0 / rho) (the EAS, the
  compressibility of CAS negligible there). Where that is the fastest, 230 kt (OpenAP's
  fuel flow falls with speed up to there, as for the A21N, A321 and B734 when heavy),
  :func:`holding_warnings` says so.
- The aerodrome is taken at sea level: its elevation is not in a plan. Taxi, alternate,
  additional and extra fuel depend on the operator and the alternate chosen and are not
  planned here: the block fuel stated is trip + contingency + final reserve, and says so.
- The trip fuel is the plan's: cruise from the origin to the destination at the planned
  levels (no take-off, climb to the first level, descent or approach).
- :func:`mass_warnings`: a plan whose landing mass is above the type's MLW, whose block fuel
  leaves a zero-fuel mass below its OEW, or exceeds what its tanks hold, says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interval_planner.aircraft.fuel import openap_fuel_flow_kgps
from interval_planner.aircraft.model import AircraftError, aircraft
from interval_planner.outputs.isa import pressure_at_altitude_pa, temperature_at_altitude_k
from wind_ingest.units import M_PER_FT, MPS_PER_KT

__all__ = ['CONTINGENCY_FRACTION', 'CONTINGENCY_HOLDING_S', 'FINAL_RESERVE_S',
           'HOLDING_ALTITUDE_M', 'FuelBreakdown', 'fuel_breakdown', 'holding',
           'holding_warnings', 'mass_warnings',
           'scheme_text']

#: 1500 ft [m] above the aerodrome, which is taken at sea level.
HOLDING_ALTITUDE_M = 1500.0 * M_PER_FT
#: The holding speeds searched [m/s IAS]: 150 .. 230 kt every 2 kt.
HOLDING_IAS_MPS = np.arange(150.0, 230.0 + 1e-9, 2.0) * MPS_PER_KT
CONTINGENCY_FRACTION = 0.05
CONTINGENCY_HOLDING_S = 5 * 60.0
FINAL_RESERVE_S = 30 * 60.0


def holding(code: str, mass_kg: float, altitude_m: float = HOLDING_ALTITUDE_M
            ) -> tuple[float, float]:
    """(fuel flow [kg/s], IAS [m/s]) of holding at ``mass_kg`` and ``altitude_m`` (ISA): the
    least of OpenAP's fuel flow over the holding speeds (module docstring)."""
    mass = aircraft(code).check_mass_kg(mass_kg)
    ratio = np.sqrt(_density_ratio(0.0) / _density_ratio(float(altitude_m)))
    tas = HOLDING_IAS_MPS * ratio
    flow = openap_fuel_flow_kgps(code, np.full(tas.size, mass), tas,
                                 np.full(tas.size, float(altitude_m)))
    best = int(np.argmin(np.where(np.isfinite(flow) & (flow > 0), flow, np.inf)))
    if not (np.isfinite(flow[best]) and flow[best] > 0):
        raise AircraftError(f'OpenAP gives {code} no fuel flow at {altitude_m:.0f} m and '
                            f'{mass:.0f} kg, expected one to hold there')
    return float(flow[best]), float(HOLDING_IAS_MPS[best])


def _density_ratio(altitude_m: float) -> float:
    """p / T of the ISA at ``altitude_m`` (the density but for the gas constant)."""
    return pressure_at_altitude_pa(altitude_m) / temperature_at_altitude_k(altitude_m)


@dataclass(frozen=True)
class FuelBreakdown:
    """A plan's fuel [kg] by the basic scheme (module docstring)."""

    trip_kg: float
    contingency_kg: float
    final_reserve_kg: float
    #: The holding that prices the contingency floor and the final reserve.
    holding_fuel_flow_kgps: float
    holding_ias_mps: float
    landing_mass_kg: float
    #: The initial mass less the block fuel [kg].
    zero_fuel_mass_kg: float

    @property
    def block_kg(self) -> float:
        """Trip + contingency + final reserve (no taxi, alternate or extra fuel)."""
        return self.trip_kg + self.contingency_kg + self.final_reserve_kg

    def as_dict(self) -> dict:
        """The breakdown as a result's settings carry it (SI, kg and m/s)."""
        return {'trip_kg': self.trip_kg, 'contingency_kg': self.contingency_kg,
                'final_reserve_kg': self.final_reserve_kg, 'block_kg': self.block_kg,
                'holding_fuel_flow_kgps': self.holding_fuel_flow_kgps,
                'holding_ias_mps': self.holding_ias_mps,
                'landing_mass_kg': self.landing_mass_kg,
                'zero_fuel_mass_kg': self.zero_fuel_mass_kg}


def fuel_breakdown(code: str, trip_kg: float, initial_mass_kg: float,
                   least_trip_kg: float | None = None) -> FuelBreakdown:
    """The contingency and final reserve of a trip burning ``trip_kg`` from
    ``initial_mass_kg``. ``least_trip_kg`` (default ``trip_kg``): the least trip of the
    plan's paths (an interval's lower path); the landing mass, held at and checked against
    the MLW, is the heaviest, the initial mass less it, so that the reserve (more fuel a
    minute when heavier) and the MLW check hold for every path, as the trip (the most) does.
    """
    trip, m0 = float(trip_kg), float(initial_mass_kg)
    least = trip if least_trip_kg is None else float(least_trip_kg)
    if not (np.isfinite(trip) and trip >= 0 and np.isfinite(m0) and m0 > trip):
        raise AircraftError(f'a trip fuel of {trip_kg!r} kg from {initial_mass_kg!r} kg, '
                            'expected a finite trip >= 0 below the initial mass')
    if not (np.isfinite(least) and 0 <= least <= trip):
        raise AircraftError(f'a least trip fuel of {least_trip_kg!r} kg, expected 0 .. the '
                            f'trip fuel {trip:g} kg')
    aircraft(code).check_mass_kg(m0)
    flow, ias = holding(code, m0 - least)
    contingency = max(CONTINGENCY_FRACTION * trip, CONTINGENCY_HOLDING_S * flow)
    final = FINAL_RESERVE_S * flow
    return FuelBreakdown(trip, contingency, final, flow, ias, m0 - least,
                         m0 - trip - contingency - final)


def holding_warnings(code: str, breakdown: FuelBreakdown) -> list[str]:
    """One line where the holding that prices the reserves is at the fastest speed searched
    (230 kt IAS, ICAO Doc 8168's limit up to 14 000 ft): OpenAP's fuel flow for the type
    falls with speed up to there, so its speed of least fuel flow may lie at or above what
    a holding may fly, and the reserves are priced at the limit."""
    top = float(HOLDING_IAS_MPS[-1])
    if breakdown.holding_ias_mps < top - 1e-9:
        return []
    return [f'the {aircraft(code).code} reserves are priced at {top / MPS_PER_KT:.0f} kt IAS '
            f'({breakdown.holding_fuel_flow_kgps:.3f} kg/s at {breakdown.landing_mass_kg:.0f} '
            'kg), the fastest holding speed up to 14 000 ft (ICAO Doc 8168): OpenAP\'s fuel '
            'flow falls with speed up to there, so the type\'s speed of least fuel flow may lie '
            'at or above it']


def mass_warnings(code: str, breakdown: FuelBreakdown) -> list[str]:
    """One line for each mass limit of the type a plan's fuel passes: a landing mass above
    its MLW, a zero-fuel mass (initial mass less the block fuel) below its OEW, a block
    fuel above what its tanks hold."""
    ac, b, out = aircraft(code), breakdown, []
    if ac.mlw_kg is not None and b.landing_mass_kg > ac.mlw_kg:
        out.append(f'landing mass {b.landing_mass_kg:.0f} kg (initial mass less the least trip '
                   f'fuel) above the {ac.code} MLW {ac.mlw_kg:.0f} kg: expected a lower initial '
                   'mass, or the excess burnt or dumped before landing')
    if b.zero_fuel_mass_kg < ac.oew_kg:
        out.append(f'block fuel {b.block_kg:.0f} kg leaves a zero-fuel mass of '
                   f'{b.zero_fuel_mass_kg:.0f} kg, below the {ac.code} OEW {ac.oew_kg:.0f} kg: '
                   f'expected an initial mass of at least {ac.oew_kg + b.block_kg:.0f} kg')
    if ac.max_fuel_kg is not None and b.block_kg > ac.max_fuel_kg:
        out.append(f'block fuel {b.block_kg:.0f} kg above what the {ac.code} tanks hold, '
                   f'{ac.max_fuel_kg:.0f} kg (OpenAP\'s capacity at 0.8025 kg/L)')
    return out


def scheme_text() -> str:
    """The scheme in words, for the summary and the report."""
    return (f'contingency: {CONTINGENCY_FRACTION:.0%} of the trip, at least '
            f'{CONTINGENCY_HOLDING_S / 60:.0f} min of holding; final reserve: '
            f'{FINAL_RESERVE_S / 60:.0f} min of holding at '
            f'{HOLDING_ALTITUDE_M / M_PER_FT:.0f} ft; no taxi, alternate or extra fuel; the trip '
            'is cruise from the origin to the destination (no climb, descent or approach)')
