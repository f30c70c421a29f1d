"""The result of a 3-D flight plan (:func:`interval_planner.flight.plan_flight`): a
:class:`FlightPath` per bound with what the aircraft does at every node (altitude, TAS, time,
fuel, mass, thrust margin), the :class:`FlightInterval` of the two, and the warning line of
a path that flies beyond OpenAP's maximum cruise thrust. Imported from
:mod:`interval_planner.flight` as well."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from interval_planner.vertical import LevelPath

__all__ = ['FlightInterval', 'FlightPath', 'thrust_warning']


@dataclass(frozen=True, eq=False)
class FlightPath:
    """A 3-D path with what the aircraft does along it, per node (origin first)."""

    #: The sweep's path: nodes, levels, flight levels, level changes.
    level_path: LevelPath
    #: Pressure altitude [m], TAS [m/s] and Mach (None at a given TAS) of every node.
    altitude_m: np.ndarray
    tas_mps: np.ndarray
    mach: np.ndarray | None
    #: Time over every node [s from departure] (level-change penalties included).
    node_time_s: np.ndarray
    #: Cumulative fuel burnt (0 at the origin) and mass [kg]: ``burn_along``, the RK4
    #: integral; None without an aircraft.
    fuel_kg: np.ndarray | None
    mass_kg: np.ndarray | None
    #: Flight time [s] and trip fuel [kg].
    time_s: float
    fuel_kg_total: float | None
    #: The objective's value on the reported time and fuel: time [s], fuel [kg] or
    #: fuel + CI x time [kg]; and the objective.
    cost: float
    objective: str
    #: The sweep's own value of its objective (its fuel from the mass profile), and the
    #: passes of the mass iteration (None for time).
    sweep_cost: float
    mass_passes: int | None = None
    #: OpenAP's maximum cruise thrust / drag - 1 at every node (its mass, TAS, altitude;
    #: :func:`~interval_planner.aircraft.openap_thrust_margin`), None without an aircraft:
    #: below 0 the type cannot hold the speed there.
    thrust_margin: np.ndarray | None = None

    @property
    def thrust_margin_min(self) -> float | None:
        """The least thrust margin along the path (None without an aircraft)."""
        return None if self.thrust_margin is None else float(self.thrust_margin.min())

    @property
    def thrust_margin_min_node(self) -> int | None:
        """The node (index, origin 0) of the least thrust margin."""
        return None if self.thrust_margin is None else int(np.argmin(self.thrust_margin))

    @property
    def flight_levels(self) -> np.ndarray:
        return self.level_path.flight_levels


@dataclass(frozen=True, eq=False)
class FlightInterval:
    """The trajectory interval of a flight: lower (fast wind ends) and upper paths."""

    lower: FlightPath
    upper: FlightPath
    settings: dict = field(default_factory=dict)


def thrust_warning(name: str, path: FlightPath) -> str | None:
    """One line when a path flies where OpenAP's drag exceeds its maximum cruise thrust
    (a margin below 0), else None."""
    low = path.thrust_margin_min
    if low is None or low >= 0.0:
        return None
    assert path.thrust_margin is not None and path.mass_kg is not None
    i = path.thrust_margin_min_node
    assert i is not None
    bad = int(np.count_nonzero(path.thrust_margin < 0.0))
    return (f'{name} path: drag exceeds OpenAP\'s maximum cruise thrust at {bad} of '
            f'{path.thrust_margin.size} nodes (least margin {100 * low:+.1f} % at node {i}, '
            f'FL{int(path.flight_levels[i])}, {path.mass_kg[i]:.0f} kg, TAS '
            f'{path.tas_mps[i]:.1f} m/s); FlightSpec(thrust_limit=True) plans within it')
