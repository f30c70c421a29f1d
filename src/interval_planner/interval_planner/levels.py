"""The level stack of the 3-D sweep (:mod:`interval_planner.vertical`): flight levels,
the allowed-level rules, the climb and descent limits per link, and their tables for the
kernels.

Levels are flight levels (hundreds of feet of pressure altitude, an identifier at the edge);
altitudes inside are metres (:func:`flight_level_altitude_m`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np
import numpy.typing as npt

from interval_planner import _kernels_merged
from interval_planner.errors import ParameterError
from interval_planner.planner import Planner
from wind_ingest.units import M_PER_FT

__all__ = ['LEVEL_SETS', 'LevelRule', 'climb_steps', 'flight_level_altitude_m',
           'semicircular']

#: The most levels of one stack (the kernels store level indices as int8).
MAX_LEVELS = 100
#: Allowed-level sets: every level of the stack, or the semicircular rule.
LEVEL_SETS = ('any', 'semicircular')


def flight_level_altitude_m(flight_level: float) -> float:
    """Pressure altitude [m] of a flight level (hundreds of feet)."""
    return float(flight_level) * 100.0 * M_PER_FT


def semicircular(flight_level: int, eastbound: bool) -> bool:
    """Whether a flight level is a cruising level of the semicircular rule in RVSM (ICAO
    Annex 2, Appendix 3, table a): tracks 000-179 deg (eastbound) fly FL 10, 30, ..., 290,
    310, ..., 410, then 450, 490, ...; tracks 180-359 deg FL 20, 40, ..., 280, 300, ...,
    400, then 430, 470, .... Tracks are true here (every link of a route crosses the
    meridians the same way, so all its tracks lie in one semicircle)."""
    fl = int(flight_level)
    if fl <= 0 or fl % 10:
        return False
    if fl <= 410:
        return (fl // 10) % 2 == (1 if eastbound else 0)
    return (fl - (450 if eastbound else 430)) % 40 == 0


def climb_steps(planner: Planner, flight_levels: Sequence[int], climb_mps: float,
                descent_mps: float, ground_speed_mps: float | None = None,
                altitudes_m: npt.ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The most levels a link may climb and descend, from the aircraft's performance.

    A link of length d flown at ``ground_speed_mps`` (default: the TAS, still air) lasts
    ``d / gs``; it may end at any level whose altitude differs from its origin level's by
    at most ``climb_mps * d / gs`` up or ``descent_mps * d / gs`` down. A tailwind shortens
    the link and the climb that fits in it: give the TAS plus the strongest tailwind for a
    limit that holds in any wind. ``altitudes_m`` gives the levels' own pressure altitudes
    [m] (a forecast's levels, labelled by the nearest 10 flight levels); by default those
    of the flight levels.

    Returns
    -------
    max_up, max_down : ndarray [shape=(L, F, n_rows), int32]
        Steps (in the stack's levels) from each origin level, by link family and
        destination row (``planner.geometry``); 0 for slots off the grid.
    """
    gs = planner.config.tas_mps if ground_speed_mps is None else float(ground_speed_mps)
    for name, v in (('climb_mps', climb_mps), ('descent_mps', descent_mps),
                    ('ground_speed_mps', gs)):
        if not (math.isfinite(v) and v >= 0) or (name == 'ground_speed_mps' and v <= 0):
            raise ParameterError(f'{name}={v}, expected a finite rate >= 0 (speed > 0)')
    fls = _levels(flight_levels)
    if altitudes_m is None:
        alt = np.array([flight_level_altitude_m(f) for f in fls])
    else:
        alt = np.asarray(altitudes_m, dtype=np.float64)
        if alt.shape != (len(fls),) or not np.all(np.isfinite(alt)) \
                or np.any(np.diff(alt) <= 0):
            raise ParameterError(f'altitudes_m of shape {alt.shape}, expected {len(fls)} '
                                 'finite altitudes increasing with the levels')
    g = planner.geometry
    link_s = g.dist_m.astype(np.float64) / gs
    up = np.zeros((alt.size,) + g.dist_m.shape, np.int32)
    down = np.zeros_like(up)
    for lev in range(alt.size):
        top = np.searchsorted(alt, alt[lev] + climb_mps * link_s, side='right') - 1
        bottom = np.searchsorted(alt, alt[lev] - descent_mps * link_s, side='left')
        up[lev] = np.where(g.valid, top - lev, 0)
        down[lev] = np.where(g.valid, lev - bottom, 0)
    return up, down


def _levels(flight_levels) -> tuple[int, ...]:
    try:
        levels = tuple(int(v) for v in flight_levels)
        if any(int(v) != v for v in flight_levels):
            raise ValueError
    except (TypeError, ValueError):
        raise ParameterError(f'flight_levels={flight_levels!r}, expected whole flight '
                             'levels (hundreds of feet)') from None
    if not levels or len(levels) > MAX_LEVELS:
        raise ParameterError(f'flight_levels of {len(levels)} levels, expected 1 to '
                             f'{MAX_LEVELS}' if levels else
                             'flight_levels=(), expected at least one level')
    if any(not 0 < v <= 990 for v in levels) or any(np.diff(levels) <= 0):
        raise ParameterError(f'flight_levels={list(levels)}, expected increasing levels in '
                             '1..990')
    return levels


@dataclass(frozen=True, eq=False)
class LevelRule:
    """The level stack and how a path may use it."""

    #: The levels, flight levels (hundreds of feet of pressure altitude), increasing; level
    #: index 0 is the lowest.
    flight_levels: tuple[int, ...]
    #: The most steps (in the stack) a link may climb / descend: an int, or an int array
    #: broadcast to (L, F, n_rows), by origin level, link family and destination row
    #: (:func:`climb_steps`).
    max_up_steps: int | np.ndarray = 1
    max_down_steps: int | np.ndarray = 1
    #: Allowed levels: 'any' or 'semicircular' (by the route's direction).
    allowed: str = 'any'
    #: The aircraft's ceiling, pressure altitude [m]: higher levels are never flown.
    ceiling_m: float = math.inf
    #: Added to the cost of every link that changes level [s for the time objective].
    change_penalty_s: float = 0.0
    #: Level index the path must start / end at; None: the best usable one.
    start_level: int | None = None
    end_level: int | None = None

    def __post_init__(self):
        object.__setattr__(self, 'flight_levels', _levels(self.flight_levels))
        if self.allowed not in LEVEL_SETS:
            raise ParameterError(f'allowed={self.allowed!r}, expected one of '
                                 f'{", ".join(LEVEL_SETS)}')
        for name, expected in (('ceiling_m', 'a height > 0 m (inf: none)'),
                               ('change_penalty_s', 'a finite cost >= 0 s')):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Real) or math.isnan(v) or v < 0 or (
                    name == 'ceiling_m' and v == 0) or (
                    name == 'change_penalty_s' and not math.isfinite(v)):
                raise ParameterError(f'{name}={v!r}, expected {expected}')
        for name in ('max_up_steps', 'max_down_steps'):
            try:
                v = np.asarray(getattr(self, name))
            except ValueError:  # ragged
                raise ParameterError(f'{name} is ragged, expected whole steps >= 0 (one '
                                     'number, or an array per link)') from None
            if v.size == 0 or v.dtype.kind not in 'iu' or v.min() < 0:
                raise ParameterError(f'{name}={_short(v)}, expected whole steps >= 0')
        n = len(self.flight_levels)
        for name in ('start_level', 'end_level'):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer)
                                  or not 0 <= v < n):
                raise ParameterError(f'{name}={v!r}, expected a level index in 0..{n - 1} '
                                     'or None')

    def usable(self, eastbound: bool) -> np.ndarray:
        """The levels a route of this direction may fly: allowed and below the ceiling."""
        return np.array([flight_level_altitude_m(fl) <= self.ceiling_m
                         and (self.allowed == 'any' or semicircular(fl, eastbound))
                         for fl in self.flight_levels])


def _reach(steps: np.ndarray, side: int, verb: str) -> np.ndarray:
    """``[L, F, n_rows]`` int8: how many levels just below (``side`` -1, from ``max_up``) or
    above (+1, from ``max_down``) each level may change to it over each link; raises
    ParameterError where a farther level may but a nearer one may not (the levels in reach
    must be the nearest ones, as with any climb or descent rate)."""
    out = np.zeros(steps.shape, np.int8)
    lev, src = _kernels_merged.level_reach(np.ascontiguousarray(steps, np.int64), side, out)
    if lev >= 0:
        raise ParameterError(
            f'level {src} may {verb} level {lev} over a link but a level between '
            'them may not: the levels in reach of a link must be the nearest ones')
    return out


def _runs(from_below: np.ndarray, from_above: np.ndarray, offset: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """(run_ptr, runs) of ``_kernels_3d.relax_block``: the destination rows of each level and
    family, on the grid, cut where the reach changes."""
    n_lev, n_fam, n_rows = from_below.shape
    off = np.asarray(offset, dtype=np.int64)
    j0, j1 = np.maximum(0, off), np.minimum(n_rows, n_rows + off)  # [F]: rows on the grid
    j = np.arange(n_rows)
    on = (j[None, :] >= j0[:, None]) & (j[None, :] < j1[:, None])  # [F, n_rows]
    changed = np.ones(from_below.shape, np.bool_)
    changed[:, :, 1:] = (from_below[:, :, 1:] != from_below[:, :, :-1]) \
        | (from_above[:, :, 1:] != from_above[:, :, :-1])
    first = j[None, :] == j0[:, None]
    start = on[None] & (changed | first[None])  # [L, F, n_rows]: a run starts here
    lev, fam, row = np.nonzero(start)  # in (level, family, row) order
    group = lev * n_fam + fam
    end = np.empty_like(row)
    end[:-1] = np.where(group[1:] == group[:-1], row[1:], j1[fam[:-1]])
    end[-1:] = j1[fam[-1:]]
    runs = np.stack([row, end, from_below[lev, fam, row], from_above[lev, fam, row]], axis=1)
    ptr = np.zeros(n_lev * n_fam + 1, np.int64)
    ptr[1:] = np.cumsum(np.bincount(group, minlength=n_lev * n_fam))
    return ptr, runs.astype(np.int64).reshape(-1, 4)


def _short(v: np.ndarray) -> str:
    return repr(v.item()) if v.size == 1 else f'an array of min {v.min() if v.size else None}'
