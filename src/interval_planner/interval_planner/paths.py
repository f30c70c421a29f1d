"""Planned paths and trajectory intervals: what a plan gives, and the rounding of its documents."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True, eq=False)
class Path:
    """A planned path: flight time, length and the nodes it passes, origin first."""

    #: Flight time [s].
    time_s: float
    #: Length along the links [m].
    distance_m: float
    #: Node latitudes and longitudes [deg], origin first: one per column of the sweep with
    #: the paper's stencil, the ends of each link with a longer one.
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    #: Grid rows of the nodes.
    rows: np.ndarray
    #: Time over each node [s from departure]: the sweep's arrival times along the path.
    node_time_s: np.ndarray | None = None
    #: A 3-D plan's (:mod:`interval_planner.flight`) vertical profile, per node, origin
    #: first; None in a 2-D plan: the flight level, its pressure altitude [m], the fuel
    #: burnt since the origin [kg] (0 there), the true airspeed [m/s] and the Mach number
    #: (None when planned at a TAS) of the link into the node (at the origin: of the first
    #: link).
    flight_level: np.ndarray | None = None
    altitude_m: np.ndarray | None = None
    fuel_kg: np.ndarray | None = None
    tas_mps: np.ndarray | None = None
    mach: np.ndarray | None = None

    @property
    def is_3d(self) -> bool:
        """Whether this is a 3-D plan's path (it has a vertical profile)."""
        return self.flight_level is not None

    @property
    def fuel_total_kg(self) -> float | None:
        """Fuel burnt from origin to destination [kg] (a 3-D plan's), else None."""
        return None if self.fuel_kg is None else float(self.fuel_kg[-1])

    def to_dict(self, with_times: bool = False, arrays: bool = False) -> dict:
        """The path object of a TrajectoryInterval document; ``with_times`` adds the time
        over each node (``time_over_s``, 0.1 s); ``arrays`` gives ``path`` and
        ``time_over_s`` as float64 numpy arrays (``[n, 2]`` and ``[n]``) instead of lists."""
        if np.shape(self.lat_deg) != np.shape(self.lon_deg):
            raise ValueError(f'a path of {np.size(self.lat_deg)} latitudes and '
                             f'{np.size(self.lon_deg)} longitudes')
        nodes = np.column_stack((rounded(self.lat_deg, 6), rounded(self.lon_deg, 6)))
        doc = {'time_s': float(self.time_s), 'distance_m': float(self.distance_m),
               'path': nodes if arrays else nodes.tolist()}
        if with_times and self.node_time_s is not None:
            times = rounded(self.node_time_s, 1)
            doc['time_over_s'] = times if arrays else times.tolist()
        for name, ndigits in PROFILE_FIELDS:
            values = getattr(self, name)
            if values is None:
                continue
            if np.shape(values) != np.shape(self.lat_deg):
                raise ValueError(f'a path of {np.size(self.lat_deg)} nodes and '
                                 f'{np.size(values)} values of {name}')
            v = (np.asarray(values).astype(np.int64) if ndigits is None
                 else rounded(values, ndigits))
            doc[name] = v if arrays else v.tolist()
        return doc


#: The vertical profile's per-node fields in a document, and the digits each is rounded to
#: (None: an integer): FL, 0.1 m, 0.1 kg, 0.01 m/s, 0.0001 Mach.
PROFILE_FIELDS: tuple[tuple[str, int | None], ...] = (
    ('flight_level', None), ('altitude_m', 1), ('fuel_kg', 1), ('tas_mps', 2), ('mach', 4))


def rounded(values: npt.ArrayLike, ndigits: int) -> np.ndarray:
    """``[round(float(v), ndigits) for v in values]`` as a float64 array, the same floats,
    vectorised: numpy's ``rint(v * 10**n) / 10**n`` agrees with Python's correctly rounded
    ``round`` except next to a halfway point, where Python's is used."""
    x = np.asarray(values, dtype=np.float64).ravel()
    scale = 10.0 ** ndigits
    y = x * scale
    whole = np.rint(y)
    out = whole / scale
    # Next to halfway (|y - rint(y)| near 0.5), or beyond exact integers, NaN and infinity.
    with np.errstate(invalid='ignore'):  # inf - inf: NaN, doubtful anyway
        doubtful = (np.abs(np.abs(y - whole) - 0.5) < 1e-6) | ~(np.abs(y) <= 2.0 ** 50)
    if doubtful.any():
        for i in np.flatnonzero(doubtful).tolist():
            out[i] = round(float(x[i]), ndigits)
    return out


@dataclass(frozen=True, eq=False)
class TrajectoryInterval:
    """The result of :func:`plan`."""

    #: Path and time with every link at its shortest time (largest tailwind): T_lo.
    lower: Path
    #: Path and time with every link at its longest time (smallest tailwind): T_hi.
    upper: Path
    #: Path planned in the ensemble-mean wind.
    mean: Path
    #: Path planned with no wind.
    no_wind: Path
    #: One deterministic path per member (the probability method's baseline), if asked.
    members: tuple[Path, ...] | None
    settings: dict = field(default_factory=dict)

    @property
    def coverage(self) -> tuple[int, int] | None:
        """(members whose time lies in [T_lo, T_hi], members), or None without members."""
        if self.members is None:
            return None
        times = np.array([m.time_s for m in self.members])
        inside = (times >= self.lower.time_s) & (times <= self.upper.time_s)
        return int(inside.sum()), len(self.members)


@dataclass(frozen=True, eq=False)
class LevelPath:
    """A 3-D path: the 2-D path (nodes, time, length, time over each node) and the level
    of every node."""

    path: Path
    #: Level index (into the rule's ``flight_levels``) of every node, origin first.
    levels: np.ndarray
    #: Flight level of every node.
    flight_levels: np.ndarray
    #: Links that change level, and the penalties they add to ``time_s`` [s].
    n_changes: int
    penalty_s: float
    #: Sweep column (index into the route's columns) of every node, origin first.
    steps: np.ndarray | None = None

    @property
    def time_s(self) -> float:
        """The path's cost: flight time [s] for the time objective, penalties included."""
        return self.path.time_s

    @property
    def nodes(self) -> np.ndarray:
        """``[n, 3]``: (lat [deg], lon [deg], level index) of every node."""
        return np.column_stack((self.path.lat_deg, self.path.lon_deg, self.levels))
