"""A flight planned in 3-D end to end: an aircraft, its speed rule, mass and objective, on a
forecast of several pressure levels (issue #23, items 1-4, the library side).

:func:`plan_flight` takes the forecast's levels (one :class:`~grey_quant.WindIntervals` per
pressure level, pressure descending) and a :class:`FlightSpec`, and returns the trajectory
interval for the objective chosen, lower and upper :class:`FlightPath`, each with its time,
fuel and cost. The steps:

1. **Levels.** Flight levels every ``fl_step`` from ``fl_min`` to ``fl_max`` with the winds and
   temperature interpolated in log-pressure (:func:`~interval_planner.level_winds.
   at_flight_levels`), or the forecast's own levels (``level_source='forecast'``).
2. **TAS per level.** ``Mach x sqrt(gamma R T_l)``, ``T_l`` the area- and step-mean of the
   level's temperature (the members' mean), ISA at the level's pressure where the forecast
   has none: one TAS per level, the same for the lower and upper sweeps and every member
   (docs/aircraft.md measures what the mean leaves out). Or a TAS, the same at every level.
3. **Level changes** from the type's WRAP climb and descent rates over each link
   (:func:`~interval_planner.levels.climb_steps`, at the fastest level's TAS plus the
   strongest wind in the route's window, between the levels' own pressure altitudes),
   below its ceiling; without an aircraft one level per link.
4. **Objective.** ``time``: the time sweep. ``fuel`` / ``cost``: link cost
   ``t (ff(m, TAS, h) S + CI / 60)`` (:mod:`interval_planner.fuel_costs`) at a mass profile
   iterated until the fuel changes by under 0.1 % (:func:`~interval_planner.aircraft.
   iterate_mass`), ``S`` the link's costate on the previous pass's path
   (:func:`~interval_planner.fuel_costs.costates`), each bound on its own. Fuel and cost
   are planned on one valid time; in time (several valid times) only the time objective
   is (one line refuses the others).
5. **Fuel reported** along each final path by :func:`~interval_planner.aircraft.burn_along`
   (RK4 of dm/dt = -ff), not the sweep's estimate.

:func:`plan_members_3d` plans every member of an ensemble of the same levels the same way.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import datetime
from numbers import Real
from typing import Any

import numpy as np

from grey_quant import QuantError, WindIntervals
from interval_planner._validation import check_intervals
from interval_planner.aircraft import (
    Aircraft,
    FuelTable,
    aircraft,
    burn_along,
    check_cost_index,
    fuel_table,
    max_cruise_mass_kg,
    openap_thrust_margin,
    tas_from_mach,
)
from interval_planner.aircraft.fuel import TABLE_ALT_MIN_M
from interval_planner.errors import ParameterError
from interval_planner.flight_path import FlightInterval, FlightPath, thrust_warning
from interval_planner.fuel_costs import (
    ReferencePass,
    ThrustLimited,
    plan_fuel,
    still_air_masses_kg,
)
from interval_planner.level_winds import (
    at_flight_levels,
    flight_level_span,
    forecast_flight_levels,
    level_pressures_pa,
)
from interval_planner.levels import LEVEL_SETS, LevelRule, climb_steps, flight_level_altitude_m
from interval_planner.link_costs import FrozenLinkTimes
from interval_planner.outputs.isa import (
    ISA_TOP_M,
    pressure_altitude_m,
    pressure_at_altitude_pa,
    temperature_at_altitude_k,
)
from interval_planner.planner import Planner, PlannerConfig, Route, WindBound
from interval_planner.timed import WindSeries
from interval_planner.vertical import LevelPath, VerticalPlanner
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.times import parse_time

__all__ = ['LEVEL_SOURCES', 'OBJECTIVES', 'FlightInterval', 'FlightPath', 'FlightSpec',
           'level_temperature_k', 'plan_flight', 'thrust_warning']

#: What a plan minimises: flight time [s], trip fuel [kg], or fuel + CI x time [kg].
OBJECTIVES = ('time', 'fuel', 'cost')
#: Planning levels: flight levels between the forecast's (interpolated), or its own levels.
LEVEL_SOURCES = ('flight', 'forecast')


def _one_line(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


@dataclass(frozen=True)
class FlightSpec:
    """What to fly and what to minimise; checked on building (one line per bad value).

    Defaults are filled in: with an aircraft and no TAS, ``mach`` becomes the type's cruise
    Mach and ``mass_kg`` :data:`~interval_planner.aircraft.DEFAULT_MASS_FRACTION` of MTOW.
    """

    #: ICAO type OpenAP knows (``'A359'``), or None: no aircraft (TAS and time only).
    aircraft: str | None = None
    #: Cruise Mach (default the type's), or a TAS [m/s] at every level: exactly one rule.
    mach: float | None = None
    tas_mps: float | None = None
    #: Take-off / initial cruise mass [kg], OEW..MTOW.
    mass_kg: float | None = None
    objective: str = 'time'
    #: Cost index [kg/min], the cost of a minute in fuel (objective 'cost' only).
    cost_index_kg_per_min: float = 0.0
    #: Flight levels (hundreds of feet): None for the forecast's span (and the fuel table's
    #: floor, FL200) up to the ceiling.
    fl_min: int | None = None
    fl_max: int | None = None
    fl_step: int = 20
    allowed: str = 'any'
    #: Time added to every level change [s] (for fuel and cost, costed at the reference
    #: rate: docs/method.md).
    change_penalty_s: float = 0.0
    #: 'flight': flight levels interpolated between the forecast's; 'forecast': its own.
    level_source: str = 'flight'
    #: Links whose drag exceeds OpenAP's maximum cruise thrust at the link's mass are not
    #: flown (:mod:`interval_planner.aircraft.thrust`). Off by default: the margin is then
    #: reported and warned of only (docs/aircraft.md says why: 8 of OpenAP's 37 types, the
    #: A359 among them, cannot hold their own cruise Mach at 0.85 MTOW somewhere in
    #: FL330..FL370 by its models).
    thrust_limit: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        ac = self.type
        if ac is not None:
            set_(self, 'aircraft', ac.code)
        if self.mach is not None and self.tas_mps is not None:
            raise ParameterError(f'mach={self.mach!r} and tas_mps={self.tas_mps!r}, expected '
                                 'exactly one speed rule (a Mach or a TAS)')
        if self.tas_mps is not None:
            v = self.tas_mps
            _one_line(isinstance(v, Real) and not isinstance(v, bool) and math.isfinite(v)
                      and v > 0, f'tas_mps={v!r}, expected a finite true airspeed > 0 m/s')
            set_(self, 'tas_mps', float(v))
        if ac is None:
            for name in ('mach', 'mass_kg'):
                _one_line(getattr(self, name) is None,
                          f'{name}={getattr(self, name)!r} without an aircraft, expected '
                          'aircraft= (its limits) or no ' + name)
            _one_line(self.objective == 'time',
                      f'objective={self.objective!r} without an aircraft, expected an '
                      'aircraft type for fuel or cost (or objective=\'time\')')
        else:
            if self.tas_mps is None:
                set_(self, 'mach', ac.check_mach(ac.cruise_mach if self.mach is None
                                                 else self.mach))
            set_(self, 'mass_kg', ac.check_mass_kg(ac.default_mass_kg() if self.mass_kg is None
                                                   else self.mass_kg))
        _one_line(self.objective in OBJECTIVES, f'objective={self.objective!r}, expected one '
                  f'of {", ".join(OBJECTIVES)}')
        set_(self, 'cost_index_kg_per_min', check_cost_index(self.cost_index_kg_per_min))
        for name in ('fl_min', 'fl_max', 'fl_step'):
            v = getattr(self, name)
            if v is None and name != 'fl_step':
                continue
            _one_line(isinstance(v, int | np.integer) and not isinstance(v, bool)
                      and 1 <= v <= 990, f'{name}={v!r}, expected a whole flight level '
                      '(hundreds of feet) in 1..990')
        if self.fl_min is not None and self.fl_max is not None:
            _one_line(self.fl_min <= self.fl_max, f'fl_min={self.fl_min} above fl_max='
                      f'{self.fl_max}, expected fl_min <= fl_max')
        if ac is not None:
            for name in ('fl_min', 'fl_max'):
                v = getattr(self, name)
                if v is not None:
                    ac.check_altitude_m(flight_level_altitude_m(v))
        _one_line(self.allowed in LEVEL_SETS, f'allowed={self.allowed!r}, expected one of '
                  f'{", ".join(LEVEL_SETS)}')
        p = self.change_penalty_s
        _one_line(isinstance(p, Real) and not isinstance(p, bool) and math.isfinite(p)
                  and p >= 0, f'change_penalty_s={p!r}, expected a finite time >= 0 s')
        _one_line(self.level_source in LEVEL_SOURCES, f'level_source={self.level_source!r}, '
                  f'expected one of {", ".join(LEVEL_SOURCES)}')
        _one_line(isinstance(self.thrust_limit, bool | np.bool_),
                  f'thrust_limit={self.thrust_limit!r}, expected True or False')
        _one_line(not (self.thrust_limit and ac is None), 'thrust_limit=True without an '
                  'aircraft, expected aircraft= (its thrust and drag) or thrust_limit=False')

    @property
    def type(self) -> Aircraft | None:
        """The :class:`~interval_planner.aircraft.Aircraft`, or None."""
        return None if self.aircraft is None else aircraft(self.aircraft)


def level_temperature_k(level: Any) -> tuple[float, str]:
    """The temperature of a planning level [K] and where it comes from: the mean over
    steps, (members,) and the area of its ``temperature_k``, else the ISA temperature at
    its pressure (``'isa'``)."""
    t = getattr(level, 'temperature_k', None)
    if t is not None:
        return float(np.mean(np.asarray(t, dtype=np.float64))), 'forecast'
    return temperature_at_altitude_k(pressure_altitude_m(float(level.level_pa))), 'isa'


@dataclass(frozen=True, eq=False)
class _Setup:
    spec: FlightSpec
    planner: Planner
    route: Route
    vp: VerticalPlanner
    levels: list  # winds at each planning level (WindIntervals or WindEnsemble)
    alt_m: np.ndarray
    tas_mps: np.ndarray
    table: FuelTable | None
    settings: dict
    #: [L]: the largest mass each level's thrust holds at its TAS (None without aircraft).
    max_mass_kg: np.ndarray | None = None


#: The highest flight level planned (ICAO's three digits; ``FlightSpec``'s fl_max at most).
MAX_FLIGHT_LEVEL = 990


def _below_isa_top(stack: Sequence[Any]) -> tuple[list, list[float]]:
    """The forecast's levels at or below the ISA's top (32 km, 8.68 hPa: far above any
    flight level, FL990 is 11.41 hPa), and the pressures [Pa] of those above it, left out (a
    forecast to 1 hPa, as ERA5's, is planned on its levels up to 10 hPa); raises
    ParameterError when none is left."""
    top_pa = pressure_at_altitude_pa(ISA_TOP_M)
    p = level_pressures_pa(stack)
    keep = [level for level, pa in zip(stack, p, strict=True) if pa >= top_pa]
    _one_line(bool(keep), f'forecast levels {p[0] / 100.0:g}..{p[-1] / 100.0:g} hPa, '
              f'expected at least one at or below the ISA\'s top ({top_pa / 100.0:.2f} hPa, '
              f'{ISA_TOP_M:.0f} m)')
    return keep, [float(pa) for pa in p if pa < top_pa]


def _planning_levels(stack: Sequence[Any], spec: FlightSpec) -> tuple[tuple[int, ...], list]:
    """The flight levels and the winds at each (module docstring, step 1).

    The forecast's own levels are labelled by the 2-D rule (nearest 10,
    :func:`~interval_planner.level_winds.forecast_flight_levels`) and keep their own
    pressure (winds, altitude, TAS); those labelled outside FL10..FL990, above the ceiling
    (at their own pressure altitude) or outside ``fl_min``..``fl_max`` are left out, and
    of two with one label the one nearer it is kept. Flight levels by default run from
    the lowest multiple of 10 inside the forecast's span (and at or above the fuel table's
    floor with an aircraft) to the highest whole level inside it, capped at the ceiling and
    FL990.
    """
    p = level_pressures_pa(stack)
    ac = spec.type
    ft100 = flight_level_altitude_m(1)
    ceiling_m = math.inf if ac is None else ac.ceiling_m
    ceiling_fl = ceiling_m / ft100
    #: With an aircraft, levels from the fuel table's floor (FL197) by default.
    table_fl = 0 if ac is None else math.ceil(TABLE_ALT_MIN_M / ft100)
    if spec.level_source == 'forecast' or (len(stack) == 1 and spec.fl_min is None
                                           and spec.fl_max is None):
        own = forecast_flight_levels(stack)
        lo = max(10, table_fl if spec.fl_min is None else spec.fl_min)
        hi = min(ceiling_fl, MAX_FLIGHT_LEVEL, math.inf if spec.fl_max is None
                 else spec.fl_max)
        best: dict[int, int] = {}
        for i, fl in enumerate(own):
            alt = pressure_altitude_m(float(p[i]))
            if lo <= fl <= hi and alt <= ceiling_m:
                j = best.get(fl)
                if j is None or abs(alt - fl * ft100) < abs(
                        pressure_altitude_m(float(p[j])) - fl * ft100):
                    best[fl] = i
        keep = sorted(best.values())
        span = f'FL{lo:g} to FL{math.floor(hi)}'
        _one_line(bool(keep), f'no forecast level ({", ".join(f"FL{f}" for f in own)}) in '
                  f'{span}, expected at least one')
        return tuple(own[i] for i in keep), [stack[i] for i in keep]
    low, high = flight_level_span(p)
    floor_fl = max(low, table_fl, 10)
    fl_min = spec.fl_min if spec.fl_min is not None else int(math.ceil(floor_fl / 10.0) * 10)
    top = min(high, ceiling_fl, MAX_FLIGHT_LEVEL) if spec.fl_max is None else spec.fl_max
    fls = tuple(range(fl_min, int(math.floor(top)) + 1, spec.fl_step))
    _one_line(bool(fls), f'no flight level from FL{fl_min} to FL{top:g}, expected at least one')
    return fls, at_flight_levels(stack, fls)


def _prepare(stack: Sequence[Any], spec: FlightSpec, origin, destination,
             config: PlannerConfig | None, planner: Planner | None) -> _Setup:
    _one_line(isinstance(spec, FlightSpec), f'spec is a {type(spec).__name__}, expected a '
              'FlightSpec')
    stack, too_high_pa = _below_isa_top(stack)
    fls, levels = _planning_levels(stack, spec)
    ac = spec.type
    pressure = level_pressures_pa(levels)
    alt = np.array([pressure_altitude_m(p) for p in pressure])
    temps = [level_temperature_k(level) for level in levels]
    config = PlannerConfig() if config is None else config
    if spec.tas_mps is not None:
        tas = np.full(len(fls), spec.tas_mps)
    elif spec.mach is not None:
        tas = np.array([tas_from_mach(spec.mach, t, p) for (t, _), p in zip(temps, pressure,
                                                                           strict=True)])
    else:
        tas = np.full(len(fls), float(config.tas_mps))
    config = dataclasses.replace(config, tas_mps=float(tas.max()))
    first = levels[0]
    if planner is None:
        planner = Planner(first.lat_deg, first.lon_deg, config)
    elif not planner.accepts(first.lat_deg, first.lon_deg):
        raise ParameterError('planner was built for another wind grid')
    planner = planner.for_config(config)
    route = planner.route(origin, destination)
    table = None if ac is None else fuel_table(ac.code)
    if ac is not None:
        # The fastest ground speed any link may fly: the fastest TAS plus the strongest
        # wind in the route's window (a tailwind shortens the link and the climb in it).
        gs_max = float(tas.max()) + _max_wind_speed_mps(levels, planner, route)
        up, down = climb_steps(planner, fls, ac.climb_rate_mps, ac.descent_rate_mps,
                               gs_max, alt)
        if table is not None:
            table.check_inside(float(spec.mass_kg or 0.0), tas, alt)
    else:  # one level per link
        up, down = np.ones(1, np.int64), np.ones(1, np.int64)
    ci = spec.cost_index_kg_per_min if spec.objective == 'cost' else 0.0
    penalty = spec.change_penalty_s
    if spec.objective != 'time' and table is not None and spec.mass_kg is not None:
        mid = len(fls) // 2
        penalty *= float(table.fuel_flow_kgps(spec.mass_kg, tas[mid], alt[mid])) + ci / 60.0
    rule = LevelRule(fls, up, down, spec.allowed, math.inf if ac is None else ac.ceiling_m,
                     penalty)
    vp = VerticalPlanner(planner, rule)
    max_mass = None if ac is None else max_cruise_mass_kg(ac.code, tas, alt)
    if spec.thrust_limit:
        assert ac is not None and max_mass is not None and spec.mass_kg is not None
        usable = vp.usable(route)
        if not np.any(usable & (max_mass >= spec.mass_kg)):
            fl = [fls[i] for i in np.flatnonzero(usable)]
            speed = f'Mach {spec.mach:g}' if spec.mach is not None else \
                f'TAS {float(tas[0]):g} m/s'
            raise ParameterError(
                f'{ac.code} at {spec.mass_kg:.0f} kg cannot hold {speed} at FL{fl[0]}'
                f'{"" if len(fl) == 1 else f"..FL{fl[-1]}"}: drag exceeds OpenAP\'s maximum '
                f'cruise thrust; expected a lower mass or {"Mach" if spec.mach else "TAS"}')
    settings = {
        'objective': spec.objective, 'aircraft': spec.aircraft, 'mach': spec.mach,
        'tas_rule': 'mach' if spec.mach is not None else 'tas',
        'mass_kg': spec.mass_kg, 'cost_index_kg_per_min': ci,
        'flight_levels': list(fls), 'level_source': spec.level_source,
        'forecast_levels_above_isa_top_pa': too_high_pa,
        'level_pressure_hpa': [float(p) / 100.0 for p in pressure],
        'level_altitude_m': alt.tolist(), 'level_temperature_k': [t for t, _ in temps],
        'temperature_source': [s for _, s in temps], 'level_tas_mps': tas.tolist(),
        'climb_rate_mps': None if ac is None else ac.climb_rate_mps,
        'descent_rate_mps': None if ac is None else ac.descent_rate_mps,
        'ceiling_m': None if ac is None else ac.ceiling_m, 'allowed': spec.allowed,
        'change_penalty_s': spec.change_penalty_s, 'change_penalty_cost': penalty,
        'usable_levels': vp.usable(route).tolist(),
        'direction': 'eastbound' if route.eastbound else 'westbound',
        'thrust_limit': spec.thrust_limit,
        # The largest mass each level's thrust holds [kg]: None above MTOW, 0 below OEW.
        'level_max_cruise_mass_kg': None if max_mass is None else [
            None if m == np.inf else max(float(m), 0.0) for m in max_mass]}
    return _Setup(spec, planner, route, vp, levels, alt, tas, table, settings, max_mass)


def _max_wind_speed_mps(levels: Sequence[Any], planner: Planner, route: Route) -> float:
    """The strongest wind [m/s] any link of the route may meet: the largest speed over the
    coarse nodes whose cells the route's columns interpolate from (Shepard weights are
    convex, so no interpolated wind is faster), every row, planning level, step, member
    and interval end (``max(|lo|, |hi|)`` per component: the box's fastest corner)."""
    cells = planner.shepard.col_cell[route.cols]
    c0, c1 = int(cells.min()), int(cells.max()) + 2
    top = 0.0
    for level in levels:
        if getattr(level, 'east_mps', None) is not None:
            e, n = (np.asarray(getattr(level, f'{c}_mps'))[..., c0:c1]
                    for c in ('east', 'north'))
        else:
            e, n = (np.maximum(np.abs(np.asarray(getattr(level, f'{c}_lo_mps'))[..., c0:c1]),
                               np.abs(np.asarray(getattr(level, f'{c}_hi_mps'))[..., c0:c1]))
                    for c in ('east', 'north'))
        top = max(top, float(np.max(np.hypot(e, n))))
    return top


def _flight_path(setup: _Setup, lp: LevelPath, leg_times_s: np.ndarray, sweep_cost: float,
                 passes: int | None) -> FlightPath:
    spec, lv = setup.spec, lp.levels
    node_time = np.concatenate(([0.0], np.cumsum(leg_times_s)))
    fuel = mass = None
    total = None
    if setup.table is not None and spec.mass_kg is not None:
        burn = burn_along(setup.table, leg_times_s, setup.tas_mps[lv[1:]], setup.alt_m[lv[1:]],
                          spec.mass_kg)
        fuel = np.concatenate(([0.0], np.cumsum(burn.leg_fuel_kg)))
        mass = spec.mass_kg - fuel
        total = burn.fuel_kg
    time_s = float(node_time[-1])
    cost = {'time': time_s, 'fuel': total,
            'cost': None if total is None else total + spec.cost_index_kg_per_min * time_s / 60.0
            }[spec.objective]
    n = lv.size
    margin = None if mass is None or spec.aircraft is None else openap_thrust_margin(
        spec.aircraft, mass, setup.tas_mps[lv], setup.alt_m[lv])
    return FlightPath(lp, setup.alt_m[lv], setup.tas_mps[lv],
                      None if spec.mach is None else np.full(n, spec.mach), node_time,
                      fuel, mass, time_s, total, float(time_s if cost is None else cost),
                      spec.objective, float(sweep_cost), passes, margin)


def _time_limited(setup: _Setup):
    """The time objective's thrust limit: a wrapper of its link-time hooks (links at the
    still-air mass profile, :func:`~interval_planner.fuel_costs.still_air_masses_kg`), or
    None when the spec does not limit."""
    if not setup.spec.thrust_limit:
        return None
    assert setup.table is not None and setup.max_mass_kg is not None
    m0 = float(setup.spec.mass_kg or 0.0)
    n = setup.route.cols.size - 1
    profile = still_air_masses_kg(setup.planner, setup.route, setup.tas_mps, setup.table,
                                  setup.alt_m, setup.vp.usable(setup.route), m0)
    profile = np.full(n, m0) if profile is None else profile
    return lambda hook: ThrustLimited(hook, setup.planner, profile, setup.max_mass_kg)


def _link_times(setup: _Setup, bounds: Sequence[WindBound], fine) -> FrozenLinkTimes:
    return FrozenLinkTimes(setup.planner, setup.route, setup.vp._per_level(bounds, 'bounds'),
                           fine, setup.tas_mps)


def _solve_all(setup: _Setup, bounds: Sequence[Sequence[WindBound]], share: bool = True,
               reference: ReferencePass | None = None) -> list[FlightPath]:
    """One frozen plan per item of ``bounds``, two at a time (the kernels release the GIL),
    only two hooks' winds held at once (a member's winds are its own: 31 MB a hook on the
    paper grid at 6 levels). ``share`` (the interval's two bounds): a pair's hooks are
    built first, in this thread, on one fine-wind cache (they share coarse arrays); else
    (members) each task builds its own hook and sweeps it, so that neither waits for the
    other's. ``reference`` (members) bounds each fuel or cost plan, as :func:`plan_fuel`'s.
    """
    if len(bounds) == 1:  # one sweep: its cost blocks filled in a second thread
        hook = _link_times(setup, bounds[0], None)  # (its route's columns only)
        return [_solve_frozen(setup, hook, prefetch=True)]
    out: list[FlightPath] = []
    with ThreadPoolExecutor(2) as pool:
        if not share:
            return list(pool.map(lambda b: _solve_frozen(setup, _link_times(setup, b, None),
                                                         reference=reference), bounds))
        for start in range(0, len(bounds), 2):
            fine = setup.planner.fine_winds()
            hooks = [_link_times(setup, b, fine) for b in bounds[start:start + 2]]
            out.extend(pool.map(lambda h: _solve_frozen(setup, h), hooks))
    return out


def _solve_frozen(setup: _Setup, times: FrozenLinkTimes, prefetch: bool = False,
                  reference: ReferencePass | None = None) -> FlightPath:
    vp, route, spec = setup.vp, setup.route, setup.spec
    penalty_s = spec.change_penalty_s
    if spec.objective == 'time':
        wrap = _time_limited(setup)
        lp = vp.backtrack(route, *vp.sweep(route, times if wrap is None else wrap(times),
                                           prefetch))
        return _flight_path(setup, lp, _leg_times(lp), lp.time_s, None)
    table, m0 = setup.table, spec.mass_kg
    assert table is not None and m0 is not None
    ci = spec.cost_index_kg_per_min if spec.objective == 'cost' else 0.0
    fp = plan_fuel(vp, route, times, table, setup.alt_m, m0, ci, penalty_s, prefetch=prefetch,
                   level_max_mass_kg=_level_max_mass(setup), reference=reference)
    lp, t, ff = fp.level_path, fp.link_times_s, fp.fuel_flow_kgps
    leg = t + penalty_s * (np.diff(lp.levels) != 0)
    estimate = float(np.sum(leg * (ff + ci / 60.0)))
    return _flight_path(setup, lp, leg, estimate, fp.passes)


def _level_max_mass(setup: _Setup) -> np.ndarray | None:
    """The thrust limit of each level [kg] where the spec limits, else None."""
    return setup.max_mass_kg if setup.spec.thrust_limit else None


def _leg_times(lp: LevelPath) -> np.ndarray:
    """Each link's time [s] from the sweep's times over the nodes (penalties included)."""
    t = lp.path.node_time_s
    assert t is not None
    return np.diff(t)


def _steps(first: Any, departure: datetime | None) -> np.ndarray | None:
    """The steps' times from departure [s] for a plan in time, None for a frozen one (one
    valid time, whatever the departure: a frozen forecast holds at every time)."""
    if first.n_steps == 1:
        return None
    if departure is None:
        raise ParameterError(f'{first.n_steps} valid times: a plan in time needs a departure')
    try:
        step_s = first.step_seconds(parse_time(departure, 'departure'))
    except (EnsembleError, QuantError) as exc:
        raise ParameterError(str(exc)) from None
    _one_line(bool(step_s[0] <= 0.0 <= step_s[-1]), f'departure outside the forecast: the '
              f'steps cover {step_s[0]:g} .. {step_s[-1]:g} s from departure')
    return step_s


def plan_flight(stack: Sequence[WindIntervals], spec: FlightSpec, origin: Sequence[float],
                destination: Sequence[float], config: PlannerConfig | None = None,
                planner: Planner | None = None, departure: datetime | None = None
                ) -> FlightInterval:
    """The 3-D trajectory interval of a flight for ``spec``'s objective (module docstring).

    Parameters
    ----------
    stack : sequence of WindIntervals
        The forecast's pressure levels (``level_pa`` set, pressure descending), one grid,
        the same valid times.
    spec : FlightSpec
    origin, destination : (lat, lon) [deg]
    config, planner : the planning graph (its TAS is replaced by the levels' TAS rule).
    departure : datetime, for a plan in time (several valid times; time objective only);
        ignored for one valid time (frozen).

    Raises
    ------
    ParameterError
        One line for a bad level, speed, mass, cost index, stack or route (AircraftError
        for the aircraft's limits); UnreachableError, FifoError as the 2-D plans.
    """
    levels_in = [check_intervals(iv) for iv in _as_list(stack)]
    setup = _prepare(levels_in, spec, origin, destination, config, planner)
    step_s = _steps(setup.levels[0], departure)
    settings = dict(setup.settings)
    if step_s is None:
        # A degenerate interval (one deterministic forecast: lo == hi at every level) has
        # one path: the upper bound's sweep would repeat the lower's.
        one = all(np.array_equal(iv.east_lo_mps, iv.east_hi_mps)
                  and np.array_equal(iv.north_lo_mps, iv.north_hi_mps) for iv in setup.levels)
        paths = _solve_all(setup, [[WindBound.of_intervals(iv, fast) for iv in setup.levels]
                                   for fast in ((True,) if one else (True, False))])
        lower, upper = paths[0], paths[-1]
        settings.update(time_model='frozen', degenerate_interval=one)
    else:
        _in_time_objective(spec, step_s)
        vp, route = setup.vp, setup.route
        (lo, up), ratio = vp.solve_in_time(route, [
            [WindSeries(step_s, tuple(WindBound.of_intervals(iv, fast, k)
                                      for k in range(iv.n_steps))) for iv in setup.levels]
            for fast in (True, False)], setup.tas_mps, wrap=_time_limited(setup))
        lower, upper = (_flight_path(setup, lp, _leg_times(lp), lp.time_s, None)
                        for lp in (lo, up))
        settings.update(time_model='in_time', steps_s=step_s.tolist(), fifo_bound=ratio)
    warnings = []
    for name, path in (('lower', lower), ('upper', upper)):
        settings[f'{name}_sweep_cost'] = path.sweep_cost
        settings[f'{name}_mass_passes'] = path.mass_passes
        settings[f'{name}_thrust_margin_min'] = path.thrust_margin_min
        line = thrust_warning(name, path)
        if line is not None:
            warnings.append(line)
    settings['warnings'] = warnings
    return FlightInterval(lower, upper, settings)


def _in_time_objective(spec: FlightSpec, step_s: np.ndarray) -> None:
    """Refuse fuel and cost in time (docs/method.md), in one line."""
    _one_line(spec.objective == 'time',
              f'objective={spec.objective!r} with {len(step_s)} valid times, expected '
              'objective=\'time\' in time (fuel and cost are planned on one valid time: '
              'docs/method.md)')


def _as_list(stack: Any) -> list:
    if isinstance(stack, WindIntervals | WindEnsemble):
        return [stack]
    if isinstance(stack, str | bytes) or not isinstance(stack, Sequence) or not stack:
        raise ParameterError(f'a forecast of {type(stack).__name__}, expected a sequence of '
                             'one wind field per pressure level')
    return list(stack)
