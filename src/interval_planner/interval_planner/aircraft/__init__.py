"""Aircraft performance from OpenAP: types and limits (:mod:`.model`), the fuel flow
tabulated for the numba kernels and the burn as the mass falls (:mod:`.fuel`), the thrust
limit in cruise (:mod:`.thrust`).

``openap`` takes about 2 s to import and is imported on first use, so importing this package
is cheap; it is not imported by ``interval_planner`` itself. docs/aircraft.md has the model,
the table's measured error and the mass rule.
"""

from interval_planner.aircraft.fuel import (
    MASS_RTOL,
    TABLE_MAX_REL_ERROR,
    Burn,
    FuelTable,
    MassIteration,
    MassSolver,
    burn_along,
    fuel_table,
    iterate_mass,
    mid_leg_masses_kg,
    openap_fuel_flow_kgps,
)
from interval_planner.aircraft.model import (
    DEFAULT_MASS_FRACTION,
    Aircraft,
    AircraftError,
    aircraft,
    check_cost_index,
    known_types,
    tas_from_mach,
)
from interval_planner.aircraft.thrust import max_cruise_mass_kg, openap_thrust_margin

__all__ = ['DEFAULT_MASS_FRACTION', 'MASS_RTOL', 'TABLE_MAX_REL_ERROR', 'Aircraft',
           'AircraftError', 'Burn', 'FuelTable', 'MassIteration', 'MassSolver', 'aircraft',
           'burn_along', 'check_cost_index', 'fuel_table', 'iterate_mass', 'known_types',
           'max_cruise_mass_kg', 'mid_leg_masses_kg', 'openap_fuel_flow_kgps',
           'openap_thrust_margin', 'tas_from_mach']
