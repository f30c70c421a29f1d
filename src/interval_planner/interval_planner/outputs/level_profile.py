"""Where a 3-D plan's path flies each level, for re-flying it
(:func:`~interval_planner.outputs.reflight.fly`): the :class:`LevelProfile` of a path (each
node's level, each level's altitude, the change penalty, the aircraft's fuel table and
initial mass) and the TAS of each level, both read from the plan's document.

A link of the path is flown at the level of the node it ends at; a piece of a filed route at
the level of the path's link that its middle longitude lies on; a piece whose level differs
from the one before it leaves the change penalty later. A 2-D plan has no profile (one level).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ['LevelProfile', 'level_profile', 'level_tas_mps']


@dataclass(frozen=True, eq=False)
class LevelProfile:
    """Where a 3-D path flies each level (module docstring): what
    :func:`~interval_planner.outputs.reflight.fly` needs besides the per-level winds and TAS
    to fly the path, or a filed route of it, level by level."""

    #: Longitude of each node of the path [deg], ``(n_nodes,)``, in the path's order.
    lon_deg: np.ndarray
    #: Each node's level, an index into the per-level arrays (winds, TAS, altitude),
    #: ``(n_nodes,)``; link k (node k to node k + 1) is flown at ``node_level[k + 1]``.
    node_level: np.ndarray
    #: Each level's pressure altitude [m], ``(n_levels,)`` (the fuel flow's altitude).
    altitude_m: np.ndarray
    #: Time added to every change of level [s] (the plan's ``change_penalty_s``).
    change_penalty_s: float = 0.0
    #: The aircraft's fuel table (:func:`~interval_planner.aircraft.fuel_table`) and the
    #: initial mass [kg]: each piece's fuel burnt from it; None: no fuel.
    fuel_table: Any = None
    mass_kg: float | None = None

    def __post_init__(self):
        lon = np.asarray(self.lon_deg, dtype=np.float64).reshape(-1)
        level = np.asarray(self.node_level).reshape(-1)
        alt = np.asarray(self.altitude_m, dtype=np.float64).reshape(-1)
        if lon.size < 2 or level.shape != lon.shape or not np.isfinite(lon).all():
            raise ValueError(f'a level profile of {lon.size} longitudes and {level.size} '
                             'levels, expected one finite longitude and level per node (>= 2)')
        if not (np.issubdtype(level.dtype, np.integer) and level.min() >= 0
                and level.max() < alt.size):
            raise ValueError(f'node levels {level.tolist()[:8]}..., expected indices into the '
                             f'{alt.size} levels')
        p = self.change_penalty_s
        if not (np.isfinite(p) and p >= 0):
            raise ValueError(f'change_penalty_s={p!r}, expected a finite time >= 0 s')
        object.__setattr__(self, 'lon_deg', lon)
        object.__setattr__(self, 'node_level', level.astype(np.int64))
        object.__setattr__(self, 'altitude_m', alt)

    @property
    def n_levels(self) -> int:
        """How many levels the per-level arrays have."""
        return int(self.altitude_m.size)

    def piece_levels(self, points_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The level of each piece between consecutive ``points_deg`` (lat, lon) [deg], and
        whether it changes level (against the piece before it; the first against the
        origin node's level): the level of the path's link that the piece's middle
        longitude lies on (a piece before or past the path: the first or last link)."""
        lon = self.lon_deg
        sign = 1.0 if lon[-1] >= lon[0] else -1.0
        mid = sign * 0.5 * (points_deg[:-1, 1] + points_deg[1:, 1])
        link = np.clip(np.searchsorted(sign * lon, mid, side='right') - 1, 0, lon.size - 2)
        level = self.node_level[link + 1]
        before = np.concatenate([self.node_level[:1], level[:-1]])
        return level, level != before


def level_profile(doc: dict, name: str) -> LevelProfile:
    """The :class:`LevelProfile` of path ``name`` of a 3-D plan's document: its nodes'
    levels as indices into ``settings.flight.flight_levels`` (the order of
    :attr:`~interval_planner.outputs.winds_of_plan.PlanWinds.flight_levels` and
    :func:`level_tas_mps`), each level's altitude (``level_altitude_m``), the change
    penalty, and the fuel table of the aircraft and the initial mass where the path has fuel.

    Raises
    ------
    ValueError
        A path of a level the plan's levels do not list (one line), or no levels.
    """
    s = doc.get('settings') or {}
    flight = s.get('flight') or {}
    fls = [int(f) for f in flight.get('flight_levels') or ()]
    path = doc[name]
    node_fl = [int(f) for f in path.get('flight_level') or ()]
    if not fls or not node_fl:
        raise ValueError(f'{name}: a 3-D path without flight levels, expected '
                         'settings.flight.flight_levels and one flight_level per node')
    index = {f: i for i, f in enumerate(fls)}
    missing = sorted(set(node_fl) - set(index))
    if missing:
        raise ValueError(f'{name}: flight level(s) {missing} not among the plan\'s levels '
                         f'{fls}, expected a path of those levels')
    alt = flight.get('level_altitude_m')
    if alt is None or len(alt) != len(fls):
        from interval_planner.levels import flight_level_altitude_m

        alt = [flight_level_altitude_m(f) for f in fls]
    table, mass = None, s.get('mass_kg', flight.get('mass_kg'))
    if s.get('aircraft') and mass is not None and path.get('fuel_kg') is not None:
        from interval_planner.aircraft import fuel_table  # only a flight with fuel

        table = fuel_table(str(s['aircraft']))
    lon = np.asarray(path['path'], dtype=float)[:, 1]
    return LevelProfile(lon, np.array([index[f] for f in node_fl], dtype=np.int64),
                        np.asarray(alt, dtype=float),
                        float(flight.get('change_penalty_s') or 0.0), table,
                        None if table is None or mass is None else float(mass))


def level_tas_mps(doc: dict) -> np.ndarray:
    """The TAS a 3-D plan flew at each of its levels [m/s] (``settings.flight.
    level_tas_mps``, else the one ``settings.tas_mps``), in the order of its
    ``flight_levels``."""
    s = doc.get('settings') or {}
    flight = s.get('flight') or {}
    tas = flight.get('level_tas_mps')
    if tas is None:
        if s.get('tas_mps') is None:
            raise ValueError('a 3-D plan without settings.flight.level_tas_mps or '
                             'settings.tas_mps, expected the TAS it flew')
        tas = [float(s['tas_mps'])] * len(flight.get('flight_levels') or (0,))
    return np.asarray(tas, dtype=float)
