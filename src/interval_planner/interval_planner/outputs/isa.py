"""The ICAO standard atmosphere (ISA, ICAO Doc 7488): pressure altitude and flight levels.

A flight level is the pressure altitude in hundreds of feet: the height in the ISA at which
the standard pressure equals the pressure at the aircraft. The layers used here are the
first three of the ISA (geopotential altitude, with ``g0``):

=========  ===============  ==================  ============
layer      base altitude    base temperature    lapse rate
=========  ===============  ==================  ============
0          0 m              288.15 K            -0.0065 K/m
1          11 000 m         216.65 K            0 (isothermal)
2          20 000 m         216.65 K            +0.001 K/m
=========  ===============  ==================  ============

up to 32 000 m (about 8.7 hPa). In a layer with lapse ``L`` (temperature ``T = Tb + L (h -
hb)``) the hydrostatic equation of a perfect gas gives ``p = pb (T / Tb)^(-g0 / (R L))``, and
in an isothermal layer ``p = pb exp(-g0 (h - hb) / (R Tb))``; the inverses of these are
:func:`pressure_altitude_m`. The base pressures follow from the same formulas (22 632.04 Pa
at 11 km, 5 474.89 Pa at 20 km).
"""

from __future__ import annotations

import math

from wind_ingest.units import M_PER_FT

__all__ = ['G0_MPS2', 'ISA_TOP_M', 'M_PER_FT', 'P0_PA', 'R_J_PER_KG_K', 'T0_K', 'flight_level',
           'pressure_altitude_m', 'pressure_at_altitude_pa', 'temperature_at_altitude_k']

#: Standard gravity [m/s^2].
G0_MPS2 = 9.80665
#: Specific gas constant of dry air in the ISA [J/(kg K)].
R_J_PER_KG_K = 287.05287
#: Sea-level pressure and temperature of the ISA [Pa], [K].
P0_PA = 101_325.0
T0_K = 288.15

#: (base altitude [m], base temperature [K], lapse rate [K/m]) of each layer, and the top.
_LAYERS = ((0.0, T0_K, -0.0065), (11_000.0, 216.65, 0.0), (20_000.0, 216.65, 0.001))
#: The top of the layers implemented [m] (8.68 hPa).
ISA_TOP_M = 32_000.0


def _layer_pressure_pa(p_base_pa: float, t_base_k: float, lapse_k_per_m: float,
                       dh_m: float) -> float:
    if lapse_k_per_m == 0.0:
        return p_base_pa * math.exp(-G0_MPS2 * dh_m / (R_J_PER_KG_K * t_base_k))
    ratio = (t_base_k + lapse_k_per_m * dh_m) / t_base_k
    return p_base_pa * ratio ** (-G0_MPS2 / (R_J_PER_KG_K * lapse_k_per_m))


def _base_pressures_pa() -> tuple[float, ...]:
    out = [P0_PA]
    for (h0, t0, lapse), (h1, _, _) in zip(_LAYERS, _LAYERS[1:], strict=False):
        out.append(_layer_pressure_pa(out[-1], t0, lapse, h1 - h0))
    return tuple(out)


_BASE_PA = _base_pressures_pa()
_TOP_PA = _layer_pressure_pa(_BASE_PA[-1], _LAYERS[-1][1], _LAYERS[-1][2],
                             ISA_TOP_M - _LAYERS[-1][0])


def _layer_of(altitude_m: float) -> int:
    """The ISA layer holding a geopotential altitude [m] (below 0 m: the first).

    Raises
    ------
    ValueError
        Above 32 000 m, the top of the layers implemented.
    """
    if not math.isfinite(altitude_m) or altitude_m > ISA_TOP_M:
        raise ValueError(f'altitude {altitude_m} m, expected at most {ISA_TOP_M:.0f} m (the ISA '
                         'layers implemented)')
    return next((i for i in range(len(_LAYERS) - 1, 0, -1) if altitude_m >= _LAYERS[i][0]), 0)


def pressure_at_altitude_pa(altitude_m: float) -> float:
    """ISA pressure [Pa] at a geopotential altitude [m] (below 0 m: the first layer extended).

    Raises
    ------
    ValueError
        Above 32 000 m, the top of the layers implemented.
    """
    i = _layer_of(altitude_m)
    h_base, t_base, lapse = _LAYERS[i]
    return _layer_pressure_pa(_BASE_PA[i], t_base, lapse, altitude_m - h_base)


def temperature_at_altitude_k(altitude_m: float) -> float:
    """ISA temperature [K] at a geopotential altitude [m] (below 0 m: the first layer extended).

    ``11 000 m -> 216.65 K``, ``0 m -> 288.15 K``.

    Raises
    ------
    ValueError
        Above 32 000 m, the top of the layers implemented.
    """
    h_base, t_base, lapse = _LAYERS[_layer_of(altitude_m)]
    return t_base + lapse * (altitude_m - h_base)


def pressure_altitude_m(pressure_pa: float) -> float:
    """Pressure altitude [m]: the ISA geopotential altitude of a pressure [Pa].

    ``250 hPa -> 10 363 m``, ``300 hPa -> 9 164 m``; above the sea-level pressure 101 325 Pa
    the altitude is negative (the first layer extended downwards).

    Raises
    ------
    ValueError
        For a pressure that is not finite and positive, or below 868 Pa (above 32 km).
    """
    if not (math.isfinite(pressure_pa) and pressure_pa > 0):
        raise ValueError(f'pressure {pressure_pa} Pa, expected a finite pressure > 0')
    if pressure_pa < _TOP_PA:
        raise ValueError(f'pressure {pressure_pa:g} Pa, expected at least {_TOP_PA:.1f} Pa '
                         f'(the ISA layers implemented end at {ISA_TOP_M:.0f} m)')
    i = max(k for k in range(len(_LAYERS)) if pressure_pa <= _BASE_PA[k] or k == 0)
    h_base, t_base, lapse = _LAYERS[i]
    p_base = _BASE_PA[i]
    if lapse == 0.0:
        return h_base + R_J_PER_KG_K * t_base / G0_MPS2 * math.log(p_base / pressure_pa)
    exponent = -R_J_PER_KG_K * lapse / G0_MPS2
    return h_base + t_base / lapse * ((pressure_pa / p_base) ** exponent - 1.0)


def flight_level(pressure_pa: float, step: int = 10) -> int:
    """The flight level of a pressure level, rounded to the nearest multiple of ``step``.

    FL = pressure altitude [ft] / 100, rounded half up to a multiple of ``step`` (10: whole
    thousands of feet, the levels flown; 250 hPa = 33 999 ft -> FL340, 300 hPa = 30 065 ft ->
    FL300).

    Parameters
    ----------
    pressure_pa : float
        Pressure [Pa].
    step : int
        Rounding step in flight levels (hundreds of feet), >= 1.

    Raises
    ------
    ValueError
        As :func:`pressure_altitude_m`, or for a step < 1.
    """
    if step < 1:
        raise ValueError(f'step={step}, expected >= 1 flight level')
    hundreds_ft = pressure_altitude_m(pressure_pa) / M_PER_FT / 100.0
    return int(math.floor(hundreds_ft / step + 0.5)) * step
