"""Can the aircraft hold its speed? OpenAP's maximum cruise thrust against its drag.

In level, unaccelerated cruise thrust equals drag; the engines give at most
``openap.Thrust.cruise(tas, alt)`` (OpenAP's maximum cruise thrust, ISA), and the drag is
``openap.Drag.clean(mass, tas, alt)`` (its clean drag polar, no wave drag, as the fuel table's
``FuelFlow.enroute``). The **thrust margin** is ``max cruise thrust / drag - 1``: below 0
the type cannot hold that TAS at that level and mass (OpenAP's models say so; openap-top's
optimiser, on the same models, refuses such a state).

The drag grows with the mass (the induced drag, with the lift), the thrust does not depend
on it, so at one TAS and altitude there is one largest mass that can be held:
:func:`max_cruise_mass_kg` finds it by bisection on OpenAP's own calls, and a link is within
the limit when its mass is at most its level's.
"""

from __future__ import annotations

import warnings
from functools import cache, lru_cache

import numpy as np
import numpy.typing as npt

from interval_planner.aircraft.model import _openap, aircraft

__all__ = ['max_cruise_mass_kg', 'openap_thrust_margin']


@cache
def _models(code: str):
    openap = _openap()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return openap.Drag(code.lower(), use_synonym=True), \
            openap.Thrust(code.lower(), use_synonym=True)


def _margin(code: str, m, v, h) -> np.ndarray:
    openap = _openap()
    drag, thrust = _models(code)
    kt, ft = v / openap.aero.kts, h / openap.aero.ft
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        t = np.asarray(thrust.cruise(tas=kt, alt=ft), dtype=np.float64)
        d = np.asarray(drag.clean(mass=m, tas=kt, alt=ft), dtype=np.float64)
    return t / d - 1.0


def openap_thrust_margin(code: str, mass_kg: npt.ArrayLike, tas_mps: npt.ArrayLike,
                         alt_m: npt.ArrayLike) -> np.ndarray:
    """``Thrust.cruise(tas, alt) / Drag.clean(mass, tas, alt) - 1`` of a known type at SI
    points (arrays broadcast; ISA, pressure altitude): below 0 the type cannot hold the
    TAS there."""
    code = aircraft(code).code
    m, v, h = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64)
                                    for x in (mass_kg, tas_mps, alt_m)))
    return _margin(code, m.ravel(), v.ravel(), h.ravel()).reshape(m.shape)


def max_cruise_mass_kg(code: str, tas_mps: npt.ArrayLike, alt_m: npt.ArrayLike, *,
                       tol_kg: float = 1.0) -> np.ndarray:
    """The largest mass [kg] in OEW..MTOW at which the type's drag at that TAS and altitude
    is within its maximum cruise thrust (bisection to ``tol_kg`` on OpenAP's calls, the
    margin at the mass returned >= 0); ``-inf`` where even the OEW's drag exceeds it,
    ``+inf`` where the MTOW's does not."""
    ac = aircraft(code)
    v, h = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (tas_mps, alt_m)))
    shape = v.shape
    out = _max_cruise_mass_kg(ac.code, tuple(v.ravel().tolist()), tuple(h.ravel().tolist()),
                              float(tol_kg))
    return out.reshape(shape)


@lru_cache(maxsize=256)
def _max_cruise_mass_kg(code: str, tas_mps: tuple[float, ...], alt_m: tuple[float, ...],
                        tol_kg: float) -> np.ndarray:
    """:func:`max_cruise_mass_kg` on flat points, kept for the next plan of the same type,
    speeds and levels (17 bisection steps of OpenAP's calls: 18 ms at 12 levels); the
    array returned is read-only."""
    ac = aircraft(code)
    v, h = np.array(tas_mps), np.array(alt_m)
    lo, hi = np.full(v.size, ac.oew_kg), np.full(v.size, ac.mtow_kg)
    at_lo, at_hi = _margin(ac.code, lo, v, h), _margin(ac.code, hi, v, h)
    while np.any(hi - lo > tol_kg):
        mid = 0.5 * (lo + hi)
        ok = _margin(ac.code, mid, v, h) >= 0.0
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    out = np.where(at_hi >= 0.0, np.inf, np.where(at_lo < 0.0, -np.inf, lo))
    out.flags.writeable = False
    return out
