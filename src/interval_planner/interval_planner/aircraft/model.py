"""Aircraft types and their limits from OpenAP, the cost index, Mach to TAS.

Everything about an aircraft comes from OpenAP (``openap`` on PyPI,
docs/dependencies.md says why): its limits from ``openap.prop.aircraft``, its climb and
descent rates from the WRAP kinematic model ``openap.WRAP``. Nothing here is a performance
model of our own. Units are SI; OpenAP's calls take knots and feet, converted with OpenAP's
own constants. ``openap`` imports pandas and takes about 2 s to import, so it is imported on
first use (by :func:`aircraft`), not with this module.
"""

from __future__ import annotations

import csv
import math
import os
import warnings
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any

from interval_planner.errors import ParameterError
from interval_planner.outputs.isa import (
    M_PER_FT,
    pressure_altitude_m,
    temperature_at_altitude_k,
)

__all__ = ['DEFAULT_MASS_FRACTION', 'GAMMA_AIR', 'R_AIR_J_PER_KG_K', 'Aircraft', 'AircraftError',
           'aircraft', 'check_cost_index', 'known_types', 'tas_from_mach']

#: Default mass, as a fraction of MTOW, when none is given: an initial cruise mass.
#: OpenAP's own estimate (``openap.mass.from_range``, load factor 0.8) gives 0.77..0.83 of
#: MTOW at half a type's design range and 0.96..0.98 at the full range; 0.85 is a long flight's.
DEFAULT_MASS_FRACTION = 0.85
#: Specific heat ratio and gas constant of air [J/(kg K)], OpenAP's (``openap.aero``).
GAMMA_AIR = 1.40
R_AIR_J_PER_KG_K = 287.05287

class AircraftError(ParameterError):
    """An aircraft type, Mach, mass, level or cost index outside what the type allows."""


def _fmt_kg(x: float) -> str:
    return f'{x:,.0f}'.replace(',', ' ')


def _real(value: Any, what: str, expected: str) -> float:
    """``value`` as a finite float, or one AircraftError line."""
    if isinstance(value, bool):
        raise AircraftError(f'{what}={value!r}, expected {expected}')
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise AircraftError(f'{what}={value!r}, expected {expected}') from None
    if not math.isfinite(x):
        raise AircraftError(f'{what}={value!r}, expected {expected}')
    return x


# ---------------------------------------------------------------- the types OpenAP knows

def _openap():
    import openap  # 2 s with pandas: on first use only
    return openap


@lru_cache(maxsize=1)
def known_types() -> tuple[str, ...]:
    """The ICAO type codes OpenAP knows (its aircraft files), upper case, sorted."""
    return tuple(sorted(code.upper() for code in _openap().prop.available_aircraft()))


@dataclass(frozen=True)
class Aircraft:
    """One aircraft type as OpenAP describes it (SI units)."""

    #: ICAO type designator, upper case (``'A359'``).
    code: str
    #: OpenAP's name of the type (``'Airbus A350-900'``).
    name: str
    #: Maximum take-off mass and operating empty mass [kg].
    mtow_kg: float
    oew_kg: float
    #: Maximum operating Mach number.
    mmo: float
    #: Cruise Mach (OpenAP's aircraft file), the default Mach.
    cruise_mach: float
    #: Certified ceiling [m] (pressure altitude).
    ceiling_m: float
    #: OpenAP's default engine and the number of engines.
    engine: str
    n_engines: int
    #: WRAP's mean vertical rates at constant Mach, climb and descent, both > 0 [m/s].
    climb_rate_mps: float
    descent_rate_mps: float
    #: The types whose drag polar, WRAP kinematics and fuel model OpenAP uses for this one
    #: (OpenAP's synonyms where it has none of its own; ``'default'`` for its generic fuel
    #: model scaled to the engine's take-off fuel flow).
    drag_polar_of: str
    kinematics_of: str
    fuel_model_of: str
    #: Maximum landing mass [kg] and the fuel the tanks hold [kg] (OpenAP's capacity in
    #: litres times its 0.8025 kg/L), None where OpenAP has none.
    mlw_kg: float | None = None
    max_fuel_kg: float | None = None

    def default_mass_kg(self) -> float:
        """The mass used when none is given: :data:`DEFAULT_MASS_FRACTION` of MTOW [kg]."""
        return DEFAULT_MASS_FRACTION * self.mtow_kg

    def check_mach(self, mach: Any) -> float:
        """``mach`` as a float in (0, MMO], or one line naming it and the type's MMO."""
        expected = f'a Mach number in 0..{self.mmo:g} (the {self.code} MMO)'
        m = _real(mach, 'mach', expected)
        if not 0.0 < m <= self.mmo:
            raise AircraftError(f'mach={m:g}, expected {expected}')
        return m

    def check_mass_kg(self, mass_kg: Any) -> float:
        """``mass_kg`` as a float in OEW..MTOW, or one line naming it and the range."""
        expected = (f'a mass in the {self.code} OEW..MTOW, {_fmt_kg(self.oew_kg)}..'
                    f'{_fmt_kg(self.mtow_kg)} kg')
        m = _real(mass_kg, 'mass_kg', expected)
        if not self.oew_kg <= m <= self.mtow_kg:
            raise AircraftError(f'mass_kg={m:g}, expected {expected}')
        return m

    def check_altitude_m(self, altitude_m: Any) -> float:
        """A level's pressure altitude [m] as a float in 0..ceiling, or one line naming it
        (with its flight level) and the ceiling."""
        ceiling_fl = self.ceiling_m / M_PER_FT / 100.0
        expected = (f'a level at most the {self.code} ceiling {self.ceiling_m:.0f} m '
                    f'(FL{ceiling_fl:.0f})')
        h = _real(altitude_m, 'altitude_m', expected)
        if not 0.0 <= h <= self.ceiling_m:
            raise AircraftError(f'level at {h:g} m (FL{h / M_PER_FT / 100.0:.0f}), expected '
                                f'{expected}')
        return h

    def max_climb_m(self, ground_distance_m: float, ground_speed_mps: float,
                    altitude_m: float) -> float:
        """The most height [m] the type can gain on a link: WRAP's constant-Mach climb rate
        for the link's flight time (distance over ground speed), capped at the ceiling.

        The ground speed, not the TAS, sets the time over a ground distance (a headwind
        gives more time to climb). WRAP's rate is a mean over observed flights, the same at
        every altitude (OpenAP has no altitude-dependent climb rate).
        """
        time_s = self._link_time_s(ground_distance_m, ground_speed_mps)
        return max(0.0, min(self.climb_rate_mps * time_s, self.ceiling_m - altitude_m))

    def max_descent_m(self, ground_distance_m: float, ground_speed_mps: float,
                      altitude_m: float) -> float:
        """The most height [m] the type can lose on a link at WRAP's constant-Mach descent
        rate (as :meth:`max_climb_m`), floored at 0 m."""
        time_s = self._link_time_s(ground_distance_m, ground_speed_mps)
        return max(0.0, min(self.descent_rate_mps * time_s, altitude_m))

    @staticmethod
    def _link_time_s(ground_distance_m: float, ground_speed_mps: float) -> float:
        d = _real(ground_distance_m, 'ground_distance_m', 'a finite distance >= 0 m')
        gs = _real(ground_speed_mps, 'ground_speed_mps', 'a finite ground speed > 0 m/s')
        if d < 0:
            raise AircraftError(f'ground_distance_m={d:g}, expected a finite distance >= 0 m')
        if gs <= 0:
            raise AircraftError(f'ground_speed_mps={gs:g}, expected a finite ground speed '
                                '> 0 m/s')
        return d / gs


def _unknown_type_line(code: Any) -> str:
    return (f'aircraft {code!r} unknown, expected one of the {len(known_types())} types '
            f'OpenAP knows: {" ".join(known_types())}')


def _fuel_model_of(code: str) -> str:
    path = os.path.join(os.path.dirname(_openap().__file__), 'data', 'fuel', 'fuel_models.csv')
    with open(path, newline='') as f:
        codes = {row['typecode'].upper() for row in csv.DictReader(f)}
    return code if code in codes else 'default'


@cache
def _openap_models(code: str):
    """OpenAP's FuelFlow and WRAP of a known type, with its synonyms where it has no model of
    its own (the synonym warnings are recorded in :class:`Aircraft` instead)."""
    openap = _openap()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        fuel_flow = openap.FuelFlow(code.lower(), use_synonym=True)
        wrap = openap.WRAP(code.lower(), use_synonym=True)
    return fuel_flow, wrap


@cache
def _aircraft(code: str) -> Aircraft:
    openap = _openap()
    props = openap.prop.aircraft(code.lower())
    fuel_flow, wrap = _openap_models(code)
    return Aircraft(
        code=code, name=str(props['aircraft']),
        mtow_kg=float(props['mtow']), oew_kg=float(props['oew']), mmo=float(props['mmo']),
        cruise_mach=float(props['cruise']['mach']), ceiling_m=float(props['ceiling']),
        engine=str(fuel_flow.engine_type), n_engines=int(props['engine']['number']),
        climb_rate_mps=float(wrap.climb_vs_conmach()['default']),
        descent_rate_mps=abs(float(wrap.descent_vs_conmach()['default'])),
        drag_polar_of=str(fuel_flow.drag.polar.get('aircraft', code)),
        kinematics_of=str(wrap.ac).upper(), fuel_model_of=_fuel_model_of(code),
        mlw_kg=_optional_kg(props.get('mlw')),
        max_fuel_kg=None if _optional_kg(props.get('mfc')) is None
        else float(props['mfc']) * JET_FUEL_KG_PER_L)


#: OpenAP's density of jet fuel (``openap.mass``: litres to kg).
JET_FUEL_KG_PER_L = 0.8025


def _optional_kg(value: Any) -> float | None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) and v > 0 else None


def aircraft(code: Any) -> Aircraft:
    """The aircraft type ``code`` (ICAO designator, any case) as OpenAP describes it.

    Raises
    ------
    AircraftError
        One line naming the code and listing every type OpenAP knows.
    """
    if not isinstance(code, str) or code.strip().upper() not in known_types():
        raise AircraftError(_unknown_type_line(code))
    return _aircraft(code.strip().upper())


def check_cost_index(cost_index: Any) -> float:
    """A cost index as a float >= 0, or one line naming it and the range expected.

    The cost index weighs the cost of time against the cost of fuel (0: fuel only).
    """
    expected = 'a finite cost index >= 0'
    ci = _real(cost_index, 'cost_index', expected)
    if ci < 0:
        raise AircraftError(f'cost_index={ci:g}, expected {expected}')
    return ci


def tas_from_mach(mach: float, temperature_k: float | None, pressure_pa: float) -> float:
    """True airspeed [m/s] of a Mach number: ``M sqrt(gamma R T)``.

    Parameters
    ----------
    mach : float
        Mach number (> 0).
    temperature_k : float or None
        Static air temperature [K] (the forecast's); None for the ISA temperature at the
        pressure altitude of ``pressure_pa``.
    pressure_pa : float
        Static pressure [Pa] of the level (used only for the ISA temperature).

    Notes
    -----
    The speed of sound is ``sqrt(gamma R T)`` with OpenAP's constants. OpenAP's own
    ``openap.aero.mach2tas(M, h, dT)`` gives the same TAS for ``dT = T - T_ISA(h)`` but clips
    ``dT`` to -25..+15 K, which a forecast's temperature can leave (a tropical tropopause is
    near ISA - 25 K): so the formula is written out here rather than called there.

    Raises
    ------
    AircraftError
        A Mach <= 0, a temperature that is not finite and positive, a pressure outside the ISA
        layers.
    """
    m = _real(mach, 'mach', 'a Mach number > 0')
    if m <= 0:
        raise AircraftError(f'mach={m:g}, expected a Mach number > 0')
    if temperature_k is None:
        p = _real(pressure_pa, 'pressure_pa', 'a finite pressure > 0 Pa')
        try:
            t = temperature_at_altitude_k(pressure_altitude_m(p))
        except ValueError as e:
            raise AircraftError(str(e)) from None
    else:
        t = _real(temperature_k, 'temperature_k', 'a finite temperature > 0 K')
        if t <= 0:
            raise AircraftError(f'temperature_k={t:g}, expected a finite temperature > 0 K')
    return m * math.sqrt(GAMMA_AIR * R_AIR_J_PER_KG_K * t)


