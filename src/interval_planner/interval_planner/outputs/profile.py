"""What a dispatcher files of a 3-D plan (a TrajectoryInterval document of version 2, whose
paths carry their vertical profile): Item 15 with its speed and level changes, waypoint
tables with flight level and fuel, the vertical profile figure, the block fuel.

Item 15 (ICAO Doc 4444, appendix 2, item 15 (c)(3)): the route's points as
:func:`~interval_planner.outputs.flightplan.round_route` files them; a change of speed or
level is written at the point where it is planned to commence: ``... 50N030W/M085F370
...``. A link that changes level is flown at its new level (:mod:`interval_planner.
vertical`), so a change starts at the node the link leaves; a filed route changes level
only at its points, so the change is filed at the last point at or before that node (the
origin for a change that starts before the first point after it). Each point files the
group of the last link that starts before the next point: a climb or descent over several
links between two points is filed, at its final level, at the first of them. The first
group is so the level held (or started towards) out of the origin. Speed: ``M085`` (Mach,
hundredths) when the plan flew a Mach, else ``N0450`` (TAS in knots); level ``F370``.

The waypoint table of a 3-D path (:data:`WAYPOINT_COLUMNS_3D`): the 2-D table's columns,
the path re-flown as the 2-D one is (:func:`~interval_planner.outputs.reflight.fly`), each
link at its own level's TAS and winds, so the tail- and crosswind are those of the level
flown (given the forecast's levels; without them the leg times are the plan's own, its
time over each node cut at the points, and the wind columns are empty), and
``flight_level`` (the level flown just past the point: of the link that
crosses its meridian, past a node on it the next link's; at the destination the level
arrived at),
``fuel_used_kg`` (burnt since the origin, linear in longitude along the link that crosses
the point) and ``fuel_remaining_kg`` (the block fuel less that).

Block fuel (the fuel on board at the origin, ``settings.block_fuel_kg``): the trip fuel, the
largest of the four filed paths' (lower, upper, mean wind, no wind: it covers every wind of
the interval and both baselines), plus contingency and final reserve
(:mod:`interval_planner.aircraft.reserves`; no taxi, alternate or extra fuel), so that
``fuel_remaining_kg`` is never below 0 on any filed path (a path that burns more than a
document's block fuel is counted against its own trip fuel). A document without
``block_fuel_kg`` (before the reserves) counts its largest trip fuel.
"""

from __future__ import annotations

import math
from os import PathLike
from typing import IO, Any

import numpy as np
import numpy.typing as npt
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from interval_planner.geodesy import EARTH_RADIUS_M, great_circle_distance_m
from interval_planner.outputs.flightplan import (
    WAYPOINT_COLUMNS,
    Fix,
    FlightPlan,
    round_route,
    tas_group,
    waypoint_rows,
)
from interval_planner.outputs.reflight import RouteTimes, cut_at
from interval_planner.summary import M_PER_NM, figure_text

__all__ = ['WAYPOINT_COLUMNS_3D', 'block_fuel_kg', 'flight_plan_3d', 'is_3d', 'item15_3d',
           'level_after', 'profile_figure', 'speed_group', 'waypoint_rows_3d']

#: The waypoint table of a 3-D path: the 2-D columns, flight level and fuel.
WAYPOINT_COLUMNS_3D = (*WAYPOINT_COLUMNS, 'flight_level', 'fuel_used_kg', 'fuel_remaining_kg')

_PROFILE_STYLE: dict[str, dict[str, Any]] = {
    'lower': {'color': '#c0392b', 'lw': 2.0, 'ls': '-', 'label': 'lower path (T_lo)'},
    'upper': {'color': '#7b241c', 'lw': 2.0, 'ls': '--', 'label': 'upper path (T_hi)'},
    'mean': {'color': '#1f4e9e', 'lw': 1.6, 'ls': '-', 'label': 'mean-wind path'},
}


#: The per-node fields of a 3-D path.
PROFILE_KEYS = ('flight_level', 'altitude_m', 'fuel_kg', 'tas_mps', 'mach', 'time_over_s')


def is_3d(doc: dict) -> bool:
    """Whether a TrajectoryInterval document is a 3-D plan's (its paths have a profile);
    ValueError (one line) for a profile that is not one value per node of its path."""
    if not (isinstance(doc.get('lower'), dict) and 'flight_level' in doc['lower']):
        return False
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        path = doc.get(name) or {}
        n = len(path.get('path') or ())
        if 'flight_level' not in path:
            raise ValueError(f'{name}: no flight_level in a 3-D plan, expected one per node')
        for key in PROFILE_KEYS:
            if key in path and len(path[key]) != n:
                raise ValueError(f'{name}/{key}: {len(path[key])} values for {n} nodes, '
                                 'expected one per node')
    return True


def block_fuel_kg(doc: dict) -> float | None:
    """The plan's block fuel [kg] (module docstring), or None (no aircraft: no fuel)."""
    value = (doc.get('settings') or {}).get('block_fuel_kg')
    if value is not None:
        return float(value)
    fuel = [doc[n]['fuel_kg'][-1] for n in ('lower', 'upper', 'mean', 'no_wind')
            if 'fuel_kg' in (doc.get(n) or {})]
    return float(max(fuel)) if fuel else None


def _past(lon: np.ndarray, at: float) -> int:
    """The first node strictly past meridian ``at`` in the path's direction (the last
    node if none is)."""
    sign = 1.0 if lon[-1] >= lon[0] else -1.0
    beyond = np.flatnonzero(sign * lon > sign * at + 1e-9)
    return int(beyond[0]) if beyond.size else lon.size - 1


def level_after(lon_deg: npt.ArrayLike, values: npt.ArrayLike, at_lon_deg: float) -> Any:
    """The value (flight level, speed) of the link that crosses meridian ``at_lon_deg``,
    or just past it where a node lies on it: ``values`` of the first node past it."""
    lon = np.asarray(lon_deg, dtype=float)
    return np.asarray(values)[_past(lon, float(at_lon_deg))]


def speed_group(mach: float | None, tas_mps: float | None) -> str:
    """``M085`` for a Mach (hundredths), else ``N0450`` (TAS in knots); ValueError for
    neither or one Item 15 cannot write."""
    if mach is not None and math.isfinite(mach):
        value = int(math.floor(mach * 100.0 + 0.5))
        if not 0 < value <= 999:
            raise ValueError(f'Mach {mach}: Item 15 writes M001 .. M999')
        return f'M{value:03d}'
    if tas_mps is None or not math.isfinite(tas_mps):
        raise ValueError('a speed group needs a Mach or a TAS')
    group = tas_group(tas_mps)
    if group is None:
        raise ValueError(f'TAS {tas_mps} m/s: Item 15 writes N0000 .. N9999 kt')
    return group


def _groups(path: dict, settings: dict) -> list[str]:
    """The speed/level group of the link into every node of a path (at the origin: of the
    first link)."""
    fl = path['flight_level']
    mach = path.get('mach')
    tas = path.get('tas_mps')
    groups = []
    for k in range(len(fl)):
        m = mach[k] if mach is not None else (settings.get('mach') if tas is None else None)
        t = tas[k] if tas is not None else settings.get('tas_mps')
        groups.append(f'{speed_group(m, t)}F{int(fl[k]):03d}')
    if len(groups) > 1:
        groups[0] = groups[1]
    return groups


def _filed_groups(fixes: list[Fix], lon: np.ndarray, groups: list[str]) -> list[str]:
    """The group filed at each of ``fixes`` but the destination: the group of the last
    link that starts before the next point's meridian, so that a change is filed at the
    last point at or before the node where it starts (module docstring)."""
    if len(lon) < 2:
        return [groups[0]] * (len(fixes) - 1)
    sign = 1.0 if lon[-1] >= lon[0] else -1.0
    starts = sign * lon[:-1]
    out = []
    for nxt in fixes[1:]:
        before = np.flatnonzero(starts < sign * nxt.lon_deg - 1e-9)
        out.append(groups[int(before[-1]) + 1 if before.size else 1])
    return out


def item15_3d(fixes: list[Fix], path: dict, settings: dict) -> str:
    """Item 15 of a 3-D path's filed ``fixes``: the first group, then the points joined
    by DCT, each at or after which a change of speed or level starts with ``/`` and its
    new group (module docstring)."""
    lon = np.asarray(path['path'], dtype=float)[:, 1]
    filed = _filed_groups(fixes, lon, _groups(path, settings))
    current = filed[0]
    parts = [f'{current} {fixes[0].name}']
    for fix, group in zip(fixes[1:-1], filed[1:], strict=True):
        parts.append(fix.name if group == current else f'{fix.name}/{group}')
        current = group
    parts.append(fixes[-1].name)
    return ' DCT '.join(parts)


def _own_times(path: dict, radius_m: float) -> RouteTimes:
    """A 3-D path's legs node to node as its plan flew them: great-circle lengths, the
    times between its times over the nodes, no winds (NaN)."""
    pts = np.asarray(path['path'], dtype=float)
    dist = great_circle_distance_m(pts[:-1, 0], pts[:-1, 1], pts[1:, 0], pts[1:, 1],
                                   radius_m)
    over = path.get('time_over_s')
    if over is None:  # no times over nodes: the path's time spread by length
        share = dist / max(float(dist.sum()), 1e-9)
        times = share * float(path['time_s'])
    else:
        times = np.diff(np.asarray(over, dtype=float))
    nan = np.full(dist.shape, np.nan)
    return RouteTimes(np.asarray(dist, dtype=float), times, nan, nan.copy())


def flight_plan_3d(path: dict, settings: dict, lat_step_deg: float | None = 1.0,
                   spacing_deg: float = 10.0, flown: RouteTimes | None = None) -> FlightPlan:
    """A 3-D path as filed: its points (:func:`~interval_planner.outputs.flightplan.
    round_route`), Item 15 with its changes, and the path's times cut at the points: those
    of ``flown`` (the path re-flown level by level, :func:`~interval_planner.outputs.
    reflight.fly`, with its winds) or, without it, the plan's own (no winds)."""
    points = np.asarray(path['path'], dtype=float)
    fixes = round_route(points, lat_step_deg, spacing_deg)
    radius = settings.get('earth_radius_m', EARTH_RADIUS_M)
    cuts = [points[0, 1], *(f.lon_deg for f in fixes[1:-1]), points[-1, 1]]
    times = cut_at(points, _own_times(path, radius) if flown is None else flown, cuts)
    return FlightPlan(fixes, item15_3d(fixes, path, settings), times)


def _fuel_at(path: dict, lon_at: float) -> float | None:
    fuel = path.get('fuel_kg')
    if fuel is None:
        return None
    lon = np.asarray(path['path'], dtype=float)[:, 1]
    sign = 1.0 if lon[-1] >= lon[0] else -1.0
    return float(np.interp(sign * lon_at, sign * lon, np.asarray(fuel, dtype=float)))


def waypoint_rows_3d(plan: FlightPlan, path: dict, block_fuel: float | None,
                     departure: Any = None) -> list[dict]:
    """The waypoint table of a filed 3-D path (:data:`WAYPOINT_COLUMNS_3D`, module
    docstring): :func:`~interval_planner.outputs.flightplan.waypoint_rows` with the level
    and fuel of each point; fuel values to 0.1 kg, empty without an aircraft."""
    rows = waypoint_rows(plan, departure)
    lon = np.asarray(path['path'], dtype=float)[:, 1]
    fl = path['flight_level']
    last = len(plan.fixes) - 1
    if block_fuel is not None and path.get('fuel_kg') is not None:  # never below 0
        block_fuel = max(float(block_fuel), float(path['fuel_kg'][-1]))
    for i, (row, fix) in enumerate(zip(rows, plan.fixes, strict=True)):
        at = float(lon[-1]) if i == last else fix.lon_deg
        row['flight_level'] = int(fl[-1]) if i == last else int(level_after(lon, fl, at))
        fuel = path.get('fuel_kg')
        used = (None if fuel is None else 0.0 if i == 0 else float(fuel[-1]) if i == last
                else _fuel_at(path, at))
        row['fuel_used_kg'] = '' if used is None else round(used, 1)
        row['fuel_remaining_kg'] = ('' if used is None or block_fuel is None
                                    else round(block_fuel - used, 1))
    return rows


def _along_nm(path: dict, radius_m: float) -> np.ndarray:
    pts = np.asarray(path['path'], dtype=float)
    dist = great_circle_distance_m(pts[:-1, 0], pts[:-1, 1], pts[1:, 0], pts[1:, 1],
                                   radius_m)
    return np.concatenate([[0.0], np.cumsum(dist)]) / M_PER_NM


def profile_figure(doc: dict, path: str | PathLike[str] | IO | None = None,
                   fmt: str | None = None, dpi: float = 100.0) -> Figure:
    """The vertical profile: flight level against the distance flown [NM] of the lower,
    upper and mean-wind paths (each link drawn at its level, a change as a step at the
    node where it is made). ``dpi``: resolution of the 9 x 4.2 in figure."""
    fig = Figure(figsize=(9, 4.2), dpi=dpi, layout='constrained')
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    radius = doc['settings'].get('earth_radius_m', EARTH_RADIUS_M)
    levels: list[int] = []
    for name, style in _PROFILE_STYLE.items():
        p = doc[name]
        x, fl = _along_nm(p, radius), np.asarray(p['flight_level'], dtype=float)
        levels += [int(v) for v in fl]
        ax.step(x, fl, where='pre', **style)
    low, high = min(levels), max(levels)
    ax.set_ylim(low - 15, high + 15)
    ax.set_xlabel('distance flown [NM]')
    ax.set_ylabel('flight level [FL]')
    aircraft = doc['settings'].get('aircraft')
    ax.set_title('Vertical profile' + (f' ({figure_text(aircraft)})' if aircraft else '')
                 + f" - {figure_text(doc['forecast_id'])}", fontsize=10)
    ax.legend(fontsize=8, loc='lower center', framealpha=0.9)
    ax.grid(alpha=0.3)
    if path is not None:
        fig.savefig(path, format=fmt)
    return fig
