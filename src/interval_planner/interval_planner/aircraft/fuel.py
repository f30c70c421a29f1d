"""OpenAP's fuel flow, tabulated for the numba kernels, and the burn as the mass falls.

The table is ``openap.FuelFlow.enroute`` (thrust = drag from its drag polar in level,
unaccelerated flight, fuel flow from thrust through its ICAO-databank engine model) at ISA
temperature (``dT = 0``) on a uniform (mass, TAS, altitude) grid; a forecast's temperature
enters through the TAS of a Mach number (:func:`~interval_planner.aircraft.model.
tas_from_mach`). An altitude is a pressure altitude (:mod:`interval_planner.outputs.isa`).

The mass question (docs/aircraft.md): :func:`burn_along` integrates dm/dt = -ff(m, TAS, alt)
along a fixed path, leg by leg; :func:`iterate_mass` gives a sweep, whose link costs need a
mass before the path is known, a mass profile from the previous pass, repeated until the fuel
changes by less than 0.1 %.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

from interval_planner import _fuel_kernels
from interval_planner.aircraft.model import (
    Aircraft,
    AircraftError,
    _openap,
    _openap_models,
    _real,
    aircraft,
    tas_from_mach,
)
from interval_planner.errors import PlannerError
from interval_planner.outputs.isa import temperature_at_altitude_k

__all__ = ['MASS_RTOL', 'TABLE_MAX_REL_ERROR', 'Burn', 'FuelTable', 'MassIteration',
           'MassSolver', 'burn_along', 'fuel_table', 'iterate_mass', 'mid_leg_masses_kg',
           'openap_fuel_flow_kgps']

#: Bound on the fuel table's relative error against OpenAP's own calls, anywhere in the
#: table's box (measured in tests/test_aircraft.py and docs/aircraft.md: below 7e-4 for every
#: type with the default grid).
TABLE_MAX_REL_ERROR = 1e-3
#: Relative change of the fuel between two passes at which :func:`iterate_mass` stops.
MASS_RTOL = 1e-3

#: The default table's box: altitudes from this [m] (FL197) up to the type's ceiling ...
TABLE_ALT_MIN_M = 6000.0
#: ... Mach numbers from this up to MMO, over temperatures from this [K] (colder than any
#: upper-air forecast's tropopause) up to ISA + 20 K at the lowest altitude.
TABLE_MACH_MIN = 0.6
TABLE_T_COLD_K = 190.0
TABLE_T_WARM_ISA_K = 20.0
#: Default nodes on the mass axis and node spacings on the TAS [m/s] and altitude [m] axes.
TABLE_N_MASS = 25
TABLE_TAS_STEP_MPS = 2.5
TABLE_ALT_STEP_M = 150.0
#: OpenAP's atmosphere has a kink at the tropopause: the altitude axis puts a node there.
_TROPOPAUSE_M = 11_000.0



# ---------------------------------------------------------------- the fuel-flow table

#: The SHA-256 of ``_fuel_kernels.py``, compiled into ``_fuel_flow_many`` (numba keys a
#: cached kernel on its own file alone: tests/test_kernel_cache.py checks this is current).
FUEL_KERNELS_SOURCE_SHA256 = '6f45bd83af09bdbfd7fe2ff6cdaafe5a381cdfe44212d810d962608509fbcbfc'


@njit(cache=True)
def _fuel_flow_many(ff_kgps, lo, step, mass_kg, tas_mps, alt_m, out):  # pragma: no cover
    for i in range(mass_kg.shape[0]):
        out[i] = _fuel_kernels.fuel_flow_kgps(ff_kgps, lo, step, mass_kg[i], tas_mps[i],
                                              alt_m[i])


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class FuelTable:
    """OpenAP's cruise fuel flow ``FuelFlow.enroute(mass, tas, alt)`` on a uniform grid.

    The kernels take ``(ff_kgps, lo, step)`` (:attr:`kernel_args`): the values at the nodes,
    shape (n_mass, n_tas, n_alt), and each axis' first node and spacing; see
    :mod:`interval_planner._fuel_kernels`. Use :meth:`fuel_flow_kgps` from Python.
    """

    #: The type tabulated (``'A359'``), or a name for a table built from values.
    code: str
    #: Nodes of the axes: mass [kg], TAS [m/s], pressure altitude [m] (uniform, ascending).
    mass_kg: np.ndarray
    tas_mps: np.ndarray
    alt_m: np.ndarray
    #: Fuel flow at the nodes [kg/s], shape (n_mass, n_tas, n_alt).
    ff_kgps: np.ndarray
    lo: np.ndarray = field(init=False, repr=False)
    step: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        axes = []
        for name in ('mass_kg', 'tas_mps', 'alt_m'):
            a = np.asarray(getattr(self, name), dtype=np.float64)
            if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)):
                raise AircraftError(f'{name} axis of shape {a.shape}, expected >= 2 finite '
                                    'nodes')
            d = np.diff(a)
            if not (np.all(d > 0) and np.allclose(d, d[0], rtol=1e-9, atol=0.0)):
                raise AircraftError(f'{name} axis from {a[0]:g} to {a[-1]:g}, expected '
                                    'uniformly spaced ascending nodes')
            object.__setattr__(self, name, _readonly(a))
            axes.append(a)
        ff = np.asarray(self.ff_kgps, dtype=np.float64)
        shape = tuple(a.size for a in axes)
        if ff.shape != shape or not np.all(np.isfinite(ff)) or np.any(ff < 0):
            raise AircraftError(f'ff_kgps of shape {ff.shape}, expected {shape} finite '
                                'values >= 0 kg/s')
        object.__setattr__(self, 'ff_kgps', _readonly(ff))
        object.__setattr__(self, 'lo', _readonly(np.array([a[0] for a in axes])))
        object.__setattr__(self, 'step', _readonly(
            np.array([(a[-1] - a[0]) / (a.size - 1) for a in axes])))

    @property
    def kernel_args(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ff_kgps, lo, step)``, the arguments of the numba kernels."""
        return self.ff_kgps, self.lo, self.step

    def check_inside(self, mass_kg: npt.ArrayLike, tas_mps: npt.ArrayLike,
                     alt_m: npt.ArrayLike) -> None:
        """One AircraftError line for the first value outside the table's box."""
        for name, values, axis, unit in (('mass', mass_kg, self.mass_kg, 'kg'),
                                         ('TAS', tas_mps, self.tas_mps, 'm/s'),
                                         ('altitude', alt_m, self.alt_m, 'm')):
            v = np.asarray(values, dtype=np.float64)
            bad = ~((v >= axis[0]) & (v <= axis[-1]))
            if np.any(bad):
                x = v.flat[int(np.argmax(bad.ravel()))]
                raise AircraftError(f'{name} {x:g} {unit}, expected {axis[0]:g}..{axis[-1]:g} '
                                    f'{unit} (the {self.code} fuel table)')

    def fuel_flow_kgps(self, mass_kg: npt.ArrayLike, tas_mps: npt.ArrayLike,
                       alt_m: npt.ArrayLike) -> np.ndarray:
        """The table's fuel flow [kg/s] at points (arrays broadcast together).

        Raises
        ------
        AircraftError
            For a point outside the table's box.
        """
        m, v, h = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64)
                                        for x in (mass_kg, tas_mps, alt_m)))
        self.check_inside(m, v, h)
        out = np.empty(m.size)
        _fuel_flow_many(*self.kernel_args, np.ascontiguousarray(m).ravel(),
                        np.ascontiguousarray(v).ravel(), np.ascontiguousarray(h).ravel(), out)
        if not np.all(np.isfinite(out)):  # pragma: no cover - check_inside keeps it inside
            raise AircraftError(f'{int(np.sum(~np.isfinite(out)))} points outside the '
                                f'{self.code} fuel table, expected every point inside')
        return out.reshape(m.shape)

    def max_rel_error(self, n_points: int = 20_000, seed: int = 0) -> float:
        """Largest relative error against OpenAP's own calls at ``n_points`` random points
        of the box (uniform; almost surely off the nodes). Only for a type's table."""
        rng = np.random.default_rng(seed)
        pts = [rng.uniform(a[0], a[-1], n_points) for a in (self.mass_kg, self.tas_mps,
                                                            self.alt_m)]
        ref = openap_fuel_flow_kgps(self.code, *pts)
        return float(np.max(np.abs(self.fuel_flow_kgps(*pts) / ref - 1.0)))


def openap_fuel_flow_kgps(code: str, mass_kg: npt.ArrayLike, tas_mps: npt.ArrayLike,
                          alt_m: npt.ArrayLike) -> np.ndarray:
    """OpenAP's own cruise fuel flow [kg/s] (``FuelFlow.enroute``, level, unaccelerated,
    ISA) of a known type at SI points: what the table tabulates."""
    openap = _openap()
    fuel_flow, _ = _openap_models(aircraft(code).code)
    m, v, h = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64)
                                    for x in (mass_kg, tas_mps, alt_m)))
    ff = fuel_flow.enroute(mass=m.ravel(), tas=v.ravel() / openap.aero.kts,
                           alt=h.ravel() / openap.aero.ft)
    return np.asarray(ff, dtype=np.float64).reshape(m.shape)


def _altitude_nodes(lo_m: float, hi_m: float, step_m: float) -> np.ndarray:
    """Uniform nodes from ``lo_m`` to at least ``hi_m``, spaced at most ``step_m``, with one
    on the tropopause when it lies inside."""
    if lo_m < _TROPOPAUSE_M < hi_m:
        step = (_TROPOPAUSE_M - lo_m) / math.ceil((_TROPOPAUSE_M - lo_m) / step_m)
    else:
        step = (hi_m - lo_m) / math.ceil((hi_m - lo_m) / step_m)
    n = math.ceil((hi_m - lo_m) / step - 1e-9) + 1
    return lo_m + step * np.arange(n)


def _uniform_nodes(lo: float, hi: float, step: float) -> np.ndarray:
    n = max(2, math.ceil((hi - lo) / step - 1e-9) + 1)
    return np.linspace(lo, hi, n)


def fuel_table(code: str, *, alt_range_m: tuple[float, float] | None = None,
               tas_range_mps: tuple[float, float] | None = None,
               n_mass: int = TABLE_N_MASS, tas_step_mps: float = TABLE_TAS_STEP_MPS,
               alt_step_m: float = TABLE_ALT_STEP_M) -> FuelTable:
    """OpenAP's cruise fuel flow of a type, tabulated for the kernels.

    The default box: mass OEW..MTOW; altitude :data:`TABLE_ALT_MIN_M`..ceiling; TAS from
    Mach :data:`TABLE_MACH_MIN` at :data:`TABLE_T_COLD_K` to MMO at ISA + 20 K at the lowest
    altitude. With the default grid (25 masses, 2.5 m/s, 150 m, some 60 000 nodes, 0.5 MB),
    the table is within :data:`TABLE_MAX_REL_ERROR` of OpenAP everywhere in the box.
    The default table of a type is built once per process (about 50 ms).

    Raises
    ------
    AircraftError
        An unknown type, or a box or grid that is empty or outside the type's limits.
    """
    ac = aircraft(code)
    if alt_range_m is None and tas_range_mps is None and (n_mass, tas_step_mps, alt_step_m) \
            == (TABLE_N_MASS, TABLE_TAS_STEP_MPS, TABLE_ALT_STEP_M):
        return _default_table(ac.code)
    return _build_table(ac, alt_range_m, tas_range_mps, n_mass, tas_step_mps, alt_step_m)


@cache
def _default_table(code: str) -> FuelTable:
    return _build_table(aircraft(code), None, None, TABLE_N_MASS, TABLE_TAS_STEP_MPS,
                        TABLE_ALT_STEP_M)


def _build_table(ac: Aircraft, alt_range_m, tas_range_mps, n_mass: int, tas_step_mps: float,
                 alt_step_m: float) -> FuelTable:
    if alt_range_m is None:
        alt_range_m = (min(TABLE_ALT_MIN_M, ac.ceiling_m / 2), ac.ceiling_m)
    alt_lo, alt_hi = (_real(x, 'alt_range_m', 'two altitudes in 0..ceiling m')
                      for x in alt_range_m)
    if not 0.0 <= alt_lo < alt_hi <= ac.ceiling_m:
        raise AircraftError(f'alt_range_m=({alt_lo:g}, {alt_hi:g}), expected lo < hi in '
                            f'0..{ac.ceiling_m:.0f} m (the {ac.code} ceiling)')
    if tas_range_mps is None:
        t_warm_k = temperature_at_altitude_k(alt_lo) + TABLE_T_WARM_ISA_K
        tas_range_mps = (tas_from_mach(TABLE_MACH_MIN, TABLE_T_COLD_K, 0.0),
                         tas_from_mach(ac.mmo, t_warm_k, 0.0))
    tas_lo, tas_hi = (_real(x, 'tas_range_mps', 'two speeds > 0 m/s') for x in tas_range_mps)
    if not 0.0 < tas_lo < tas_hi:
        raise AircraftError(f'tas_range_mps=({tas_lo:g}, {tas_hi:g}), expected 0 < lo < hi '
                            'm/s')
    if isinstance(n_mass, bool) or not isinstance(n_mass, int) or n_mass < 2:
        raise AircraftError(f'n_mass={n_mass!r}, expected an integer >= 2')
    for name, s in (('tas_step_mps', tas_step_mps), ('alt_step_m', alt_step_m)):
        if _real(s, name, 'a step > 0') <= 0:
            raise AircraftError(f'{name}={s!r}, expected a step > 0')
    mass = np.linspace(ac.oew_kg, ac.mtow_kg, n_mass)
    tas = _uniform_nodes(tas_lo, tas_hi, tas_step_mps)
    alt = _altitude_nodes(alt_lo, alt_hi, alt_step_m)
    mm, vv, hh = np.meshgrid(mass, tas, alt, indexing='ij')
    return FuelTable(ac.code, mass, tas, alt, openap_fuel_flow_kgps(ac.code, mm, vv, hh))


# ---------------------------------------------------------------- mass along a path

@dataclass(frozen=True)
class Burn:
    """The fuel of a fixed path with the mass falling as the fuel burns."""

    #: Fuel burnt on each leg [kg], shape (n_legs,).
    leg_fuel_kg: np.ndarray
    #: Mass at the start of each leg [kg], shape (n_legs,).
    leg_start_mass_kg: np.ndarray
    #: Total fuel [kg] and the mass at the end of the last leg [kg].
    fuel_kg: float
    final_mass_kg: float


def _legs(leg_times_s, leg_tas_mps, leg_alt_m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    out = []
    n = None
    for name, x in (('leg_times_s', leg_times_s), ('leg_tas_mps', leg_tas_mps),
                    ('leg_alt_m', leg_alt_m)):
        try:
            a = np.array(x, dtype=np.float64).ravel() if np.ndim(x) <= 1 else None
        except (TypeError, ValueError):
            a = None
        if a is None or a.size == 0 or not np.all(np.isfinite(a)):
            raise AircraftError(f'{name} of shape {np.shape(x)}, expected a 1-D array of '
                                'finite values, one per leg')
        if n is not None and a.size != n:
            raise AircraftError(f'{name} has {a.size} legs, expected {n} (as leg_times_s)')
        n = a.size
        out.append(a)
    if np.any(out[0] < 0):
        raise AircraftError(f'leg_times_s has {out[0].min():g} s, expected durations >= 0 s')
    return out[0], out[1], out[2]


def burn_along(table: FuelTable, leg_times_s: npt.ArrayLike, leg_tas_mps: npt.ArrayLike,
               leg_alt_m: npt.ArrayLike, initial_mass_kg: float, *, substeps: int = 4
               ) -> Burn:
    """Fuel of a fixed path, the mass falling leg by leg as the fuel burns.

    On each leg (constant TAS and altitude for its duration) the mass obeys
    dm/dt = -ff(m, TAS, alt), integrated with ``substeps`` Runge-Kutta (4th order) steps: on
    10-minute legs 4 steps differ from 64 by 3e-9 of the fuel, so the result is exact for
    the table, whose own error against OpenAP is at most
    :data:`TABLE_MAX_REL_ERROR`.

    Parameters
    ----------
    table : FuelTable
    leg_times_s, leg_tas_mps, leg_alt_m : array_like [shape=(n_legs,)]
        Each leg's flight time [s] (its ground length over its ground speed), TAS [m/s] and
        pressure altitude [m].
    initial_mass_kg : float
        Mass at the start of the first leg [kg].

    Raises
    ------
    AircraftError
        Legs of different lengths, values outside the table, or a mass that falls below the
        table's lowest (the type's OEW: more fuel than the aircraft could carry).
    """
    times, tas, alt = _legs(leg_times_s, leg_tas_mps, leg_alt_m)
    m0 = _real(initial_mass_kg, 'initial_mass_kg', 'a finite mass in the table')
    table.check_inside(m0, tas, alt)
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise AircraftError(f'substeps={substeps!r}, expected an integer >= 1')
    fuel = np.empty(times.size)
    bad = _fuel_kernels.burn_rk4(*table.kernel_args, times, tas, alt, m0, substeps, fuel)
    if bad >= 0:
        burnt = float(np.sum(fuel[:bad]))
        raise AircraftError(
            f'mass falls below {table.mass_kg[0]:g} kg (the {table.code} OEW, the table\'s '
            f'lowest) on leg {bad + 1} of {times.size} after {burnt:.0f} kg of fuel, expected '
            f'an initial mass {m0:g} kg that carries the whole path\'s fuel')
    start = m0 - np.concatenate(([0.0], np.cumsum(fuel)[:-1]))
    return Burn(fuel, start, float(fuel.sum()), float(m0 - fuel.sum()))


#: A path-cost solver for :func:`iterate_mass`: given the mass on each leg [kg], shape
#: (n_legs,), it returns the fuel of each leg of the path it finds best [kg] and anything it
#: wants back (the path).
MassSolver = Callable[[np.ndarray], tuple[Sequence[float] | np.ndarray, Any]]


@dataclass(frozen=True)
class MassIteration:
    """The result of :func:`iterate_mass`."""

    #: What the solver returned with the last pass's fuel (its path).
    result: Any
    #: Fuel of each leg in the last pass [kg] and its total [kg].
    leg_fuel_kg: np.ndarray
    fuel_kg: float
    #: The mass profile the last pass was solved with [kg] (the middle of each leg).
    leg_mass_kg: np.ndarray
    #: Total fuel of each pass [kg]; the first is at constant initial mass.
    fuel_history_kg: tuple[float, ...]

    @property
    def passes(self) -> int:
        return len(self.fuel_history_kg)


def mid_leg_masses_kg(initial_mass_kg: float, leg_fuel_kg: np.ndarray) -> np.ndarray:
    """The mass in the middle of each leg [kg] when the legs burn ``leg_fuel_kg``:
    m0 - (fuel of the legs before) - (half the leg's own)."""
    f = np.asarray(leg_fuel_kg, dtype=np.float64)
    return initial_mass_kg - (np.cumsum(f) - 0.5 * f)


def iterate_mass(solve: MassSolver, initial_mass_kg: float, n_legs: int, *,
                 rtol: float = MASS_RTOL, max_passes: int = 20,
                 first_masses_kg: npt.ArrayLike | None = None) -> MassIteration:
    """A sweep's mass profile by iteration: solve, take the masses of the path found, solve
    again, until the total fuel changes by less than ``rtol`` (0.1 %).

    The first pass flies every leg at ``initial_mass_kg`` (or at ``first_masses_kg``, an
    estimate of the profile: fewer passes when it is close); each next pass gets the mass in
    the middle of each leg of the previous pass's path (:func:`mid_leg_masses_kg`), so each
    leg's fuel ff(m_mid) * t is the midpoint rule of dm/dt = -ff: for a fixed path the fixed
    point is within a second-order term of :func:`burn_along` (docs/aircraft.md measures it).

    Parameters
    ----------
    solve : callable
        ``solve(leg_mass_kg) -> (leg_fuel_kg, result)``: the sweep at those masses.
    initial_mass_kg : float
        The take-off or initial cruise mass [kg].
    n_legs : int
        The number of legs (layers) of every path.

    Raises
    ------
    PlannerError
        No convergence in ``max_passes`` passes, or a solver that returns fuel of the wrong
        shape, not finite, or negative, or more than the initial mass.
    """
    m0 = _real(initial_mass_kg, 'initial_mass_kg', 'a finite mass > 0 kg')
    if m0 <= 0:
        raise AircraftError(f'initial_mass_kg={m0:g}, expected a finite mass > 0 kg')
    if isinstance(n_legs, bool) or not isinstance(n_legs, int) or n_legs < 1:
        raise AircraftError(f'n_legs={n_legs!r}, expected an integer >= 1')
    if not (isinstance(rtol, float | int) and 0 < rtol < 1):
        raise AircraftError(f'rtol={rtol!r}, expected a relative change in (0, 1)')
    if isinstance(max_passes, bool) or not isinstance(max_passes, int) or max_passes < 2:
        raise AircraftError(f'max_passes={max_passes!r}, expected an integer >= 2 (two '
                            'passes compare the fuel)')
    masses = np.full(n_legs, m0)
    if first_masses_kg is not None:
        try:
            first = np.array(first_masses_kg, dtype=np.float64)
        except (TypeError, ValueError):
            first = np.full(1, np.nan)
        if first.shape != (n_legs,) or not np.all(np.isfinite(first) & (first > 0)
                                                  & (first <= m0)):
            raise AircraftError(f'first_masses_kg of shape {first.shape}, expected ({n_legs},) '
                                f'finite masses in 0..{m0:g} kg')
        masses = first
    history: list[float] = []
    for _ in range(max_passes):
        leg_fuel_raw, result = solve(masses.copy())
        leg_fuel = np.asarray(leg_fuel_raw, dtype=np.float64)
        if leg_fuel.shape != (n_legs,) or not np.all(np.isfinite(leg_fuel)) \
                or np.any(leg_fuel < 0) or leg_fuel.sum() >= m0:
            raise PlannerError(f'the solver returned fuel of shape {leg_fuel.shape} '
                               f'(total {np.sum(leg_fuel):g} kg), expected ({n_legs},) finite '
                               f'values >= 0 kg adding up to less than {m0:g} kg')
        fuel = float(leg_fuel.sum())
        history.append(fuel)
        if len(history) > 1 and abs(fuel - history[-2]) <= rtol * fuel:
            return MassIteration(result, leg_fuel, fuel, masses, tuple(history))
        masses = mid_leg_masses_kg(m0, leg_fuel)
    raise PlannerError(f'the mass iteration changed the fuel by {abs(history[-1] - history[-2]):g}'
                       f' kg in its last pass after {max_passes} passes, expected under '
                       f'{rtol:g} of it')
