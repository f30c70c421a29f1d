"""ICAO flight plan Item 15 routes, their rounding cost in time, and waypoint tables.

Item 15 (ICAO Doc 4444, appendix 2) is a speed/level group followed by the route:
``N0400F340 30N090W DCT 38N080W DCT ... DCT 60N010E``.

Rounding rules (:func:`round_route`):

- The route's significant points are the origin, the path's crossing of every meridian that
  is a multiple of 10 deg (NAT SUPPS, Doc 7030, 2.1.9.2.1: "half or whole degrees of
  latitude, with meridians spaced at intervals of ten degrees"), and the destination.
- A crossing's latitude is rounded to the nearest whole degree (``lat_step_deg=1``, the
  default: how east-west oceanic routes are normally filed) or half degree (``0.5``), ties
  to the north. Its longitude is the meridian itself.
- Origin and destination keep their position, rounded to the minute (the 11-character form
  below); they stand for the aerodromes of Items 13 and 16, which this planner does not know.
- Whole degrees are written in the 7-character form ``55N050W``, anything else in the
  11-character degrees-and-minutes form ``5530N05000W`` (Doc 4444: "2 figures latitude,
  N or S, 3 figures longitude, E or W" and "4 figures ... 5 figures ...").
- The 5-character ARINC 424 shorthand (``5550N`` = 55N050W) is **not** written into Item 15:
  NAT Doc 007 (flight planning attachment, "common errors") says ARINC 424 type positions are
  not to be used in flight plans, and it exists for whole degrees only (the half-degree
  ``N5050`` forms are the ones UK AIC P 060/2020 links to gross navigation errors). It is
  given beside each whole-degree point of the waypoint table, for cross-checking an FMS.
- Not applied: the NAT rule north of 70 N (meridians every 20 deg, latitudes in degrees and
  minutes), and the semicircular (odd/even) choice of cruising level.

Level: the forecast's pressure level through the ISA (:mod:`~interval_planner.outputs.isa`)
as a flight level rounded to the nearest 10 (whole thousands of feet). Without a level (or
one outside FL000..FL990) the speed/level group is left out and the route stands alone.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from os import PathLike
from pathlib import Path

import numpy as np
import numpy.typing as npt

from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.outputs.exports import format_position, thin_path
from interval_planner.outputs.isa import flight_level
from interval_planner.outputs.reflight import (
    RouteTimes,
    WindField,
    WindTimeline,
    cut_at,
    fly,
    timeline_of,
)
from interval_planner.settings import MPS_PER_KT
from interval_planner.summary import M_PER_NM

__all__ = ['Fix', 'FlightPlan', 'WAYPOINT_COLUMNS', 'arinc424_code', 'flight_plan',
           'hours_minutes_seconds', 'icao_point', 'item15', 'round_route', 'speed_level_group',
           'tas_group', 'waypoint_rows', 'write_waypoints_csv']

#: Columns of the waypoint table (CSV header), edge units: NM, kt, UTC.
WAYPOINT_COLUMNS = ('point', 'arinc424', 'lat_deg', 'lon_deg', 'leg_nm', 'leg_time_s',
                    'leg_time', 'eet', 'eto_utc', 'tailwind_kt', 'crosswind_kt')


@dataclass(frozen=True)
class Fix:
    """One significant point of a filed route."""

    #: Position [deg], as filed (rounded).
    lat_deg: float
    lon_deg: float
    #: 'origin', 'meridian' or 'destination'.
    kind: str

    @property
    def name(self) -> str:
        """The point in its ICAO form (:func:`icao_point`)."""
        return icao_point(self.lat_deg, self.lon_deg)


def _to_minute(deg: float) -> float:
    return math.floor(deg * 60.0 + 0.5) / 60.0


def icao_point(lat_deg: float, lon_deg: float) -> str:
    """A position in an ICAO Item 15 form: ``55N050W`` for whole degrees, else
    ``5530N05000W`` (degrees and minutes, rounded to the minute)."""
    lat_min = int(round(abs(lat_deg) * 60))
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    lon_min = int(round(abs(lon) * 60))
    if lat_min % 60 == 0 and lon_min % 60 == 0:
        return (f'{lat_min // 60:02d}{"N" if lat_deg >= 0 else "S"}'
                f'{lon_min // 60:03d}{"E" if lon >= 0 else "W"}')
    return format_position(lat_deg, lon_deg)


def arinc424_code(lat_deg: float, lon_deg: float) -> str | None:
    """The 5-character ARINC 424 shorthand of a whole-degree position, or None.

    ``55N050W -> 5550N``, ``55N150W -> 55N50`` (longitude 100 or more: the letter in the
    middle), letters N (north/west), E (north/east), S (south/east), W (south/west). None for
    a position that is not on whole degrees, where the shorthand would be ambiguous.
    """
    lat_min = int(round(abs(lat_deg) * 60))
    lon = (lon_deg + 180.0) % 360.0 - 180.0
    lon_min = int(round(abs(lon) * 60))
    if lat_min % 60 or lon_min % 60 or lat_min // 60 > 90:
        return None
    lat_d, lon_d = lat_min // 60, lon_min // 60
    letter = {(True, False): 'N', (True, True): 'E', (False, True): 'S',
              (False, False): 'W'}[(lat_deg >= 0, lon >= 0)]
    if lon_d < 100:
        return f'{lat_d:02d}{lon_d:02d}{letter}'
    return f'{lat_d:02d}{letter}{lon_d - 100:02d}'


def round_route(path: npt.ArrayLike, lat_step_deg: float | None = 1.0,
                spacing_deg: float = 10.0) -> list[Fix]:
    """The significant points of a path as filed (rules in the module docstring).

    Parameters
    ----------
    path : array_like [shape=(n, 2)]
        The path's nodes (lat, lon) [deg], origin first.
    lat_step_deg : float or None
        Latitude resolution of the meridian points [deg]: 1 (whole degrees) or 0.5; None
        keeps the exact crossing latitudes (the route before rounding, for comparison).
    spacing_deg : float
        Meridian spacing [deg] (10: NAT south of 70 N).

    Returns
    -------
    list of Fix
        Origin, one point per meridian crossed, destination.
    """
    if lat_step_deg not in (1.0, 0.5, None):
        raise ValueError(f'lat_step_deg={lat_step_deg}, expected 1 (whole degrees), 0.5 or '
                         'None (no rounding)')
    points = thin_path(path, spacing_deg)
    fixes = [Fix(_to_minute(points[0][0]), _to_minute(points[0][1]), 'origin')]
    for lat, lon in points[1:-1]:
        if lat_step_deg is not None:
            lat = math.floor(lat / lat_step_deg + 0.5) * lat_step_deg
        fixes.append(Fix(lat, lon, 'meridian'))
    fixes.append(Fix(_to_minute(points[-1][0]), _to_minute(points[-1][1]), 'destination'))
    return fixes


def tas_group(tas_mps: float) -> str | None:
    """``N0450``: a TAS [m/s] in whole knots, N and 4 figures, a half knot rounded up
    (450.5 kt: ``N0451``); None for one the group cannot write (not finite, below 0 or
    10 000 kt or more). The one rule of every N group (2-D and 3-D Item 15)."""
    if not math.isfinite(tas_mps):
        return None
    tas_kt = int(math.floor(tas_mps / MPS_PER_KT + 0.5))
    return f'N{tas_kt:04d}' if 0 <= tas_kt <= 9999 else None


def speed_level_group(tas_mps: float, level_pa: float | None) -> str | None:
    """``N0400F340``: TAS in knots (:func:`tas_group`) and the flight level of a pressure
    level [Pa] (F and 3 figures, :func:`~interval_planner.outputs.isa.flight_level`).

    None without a level, or for a level outside FL000..FL990 or a TAS of 10 000 kt or more,
    which the group cannot write.
    """
    speed = tas_group(tas_mps)
    if level_pa is None or speed is None:
        return None
    try:
        fl = flight_level(level_pa)
    except ValueError:
        return None
    if not 0 <= fl <= 990:
        return None
    return f'{speed}F{fl:03d}'


def item15(fixes: list[Fix], tas_mps: float, level_pa: float | None) -> str:
    """Item 15 of a route: the speed/level group (when it can be written) and the points
    joined by DCT."""
    group = speed_level_group(tas_mps, level_pa)
    route = ' DCT '.join(f.name for f in fixes)
    return route if group is None else f'{group} {route}'


@dataclass(frozen=True, eq=False)
class FlightPlan:
    """A path as filed: its points, Item 15, and the path flown cut at the filed points."""

    fixes: list[Fix]
    item15: str
    #: The planned path re-flown by the plan's rule (:func:`~interval_planner.outputs.
    #: reflight.fly`) and cut at the filed points' meridians (:func:`~interval_planner.
    #: outputs.reflight.cut_at`): section i is the path from point i to point i + 1, so the
    #: times add up to the path's flight time and the lengths to its length.
    times: RouteTimes


def flight_plan(path: npt.ArrayLike, tas_mps: float, level_pa: float | None,
                wind: WindTimeline | WindField | None = None,
                ground_speed: str = 'triangle', lat_step_deg: float | None = 1.0,
                spacing_deg: float = 10.0, radius_m: float = EARTH_RADIUS_M,
                earth: str = 'sphere', flown: RouteTimes | None = None) -> FlightPlan:
    """Round a path to its filed route, write its Item 15 and time the path at its points.

    Parameters
    ----------
    path : array_like [shape=(n, 2)]
        (lat, lon) [deg] of the planned path.
    tas_mps : float
        True airspeed [m/s].
    level_pa : float or None
        Pressure level of the forecast [Pa].
    wind : WindTimeline, MeanWind or None
        The wind the path was planned on (a MeanWind: one step; None: still air).
    ground_speed, radius_m, earth
        The plan's, as :func:`~interval_planner.outputs.reflight.fly`.
    lat_step_deg, spacing_deg
        As :func:`round_route`.
    flown : RouteTimes, optional
        The path already flown (:func:`~interval_planner.outputs.reflight.fly`, no split).
    """
    fixes = round_route(path, lat_step_deg, spacing_deg)
    points = np.asarray(path, dtype=float)
    if flown is None:
        flown = fly(points, timeline_of(wind), tas_mps, ground_speed, earth, radius_m)
    cuts = [points[0, 1], *(f.lon_deg for f in fixes[1:-1]), points[-1, 1]]
    return FlightPlan(fixes, item15(fixes, tas_mps, level_pa), cut_at(points, flown, cuts))


def hours_minutes_seconds(time_s: float) -> str:
    """``12345.4`` -> ``'3:25:45'`` (h:mm:ss, rounded to the second)."""
    if not math.isfinite(time_s):
        return 'inf'
    seconds = int(math.floor(time_s + 0.5))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


def waypoint_rows(plan: FlightPlan, departure: datetime | None = None) -> list[dict]:
    """The waypoint table of a filed route, in edge units, one dict per point
    (:data:`WAYPOINT_COLUMNS`).

    Leg values describe the planned path's section into the point (empty at the origin), as
    :attr:`FlightPlan.times` has them: distance on the plan's earth [NM], time [s and
    h:mm:ss], distance-weighted mean tailwind and crosswind [kt] (crosswind positive from
    the left). ``eet`` is the elapsed time since the origin; ``eto_utc`` the time over the
    point, ISO 8601 UTC to the second, when a (timezone-aware) ``departure`` is given.
    """
    t = plan.times
    pick = (lambda a: a) if t.leg_time_s.ndim == 1 else (lambda a: a[0])
    leg_time, tail, cross = pick(t.leg_time_s), pick(t.leg_tailwind_mps), pick(
        t.leg_crosswind_mps)
    elapsed = pick(t.elapsed_s)
    rows = []
    for i, fix in enumerate(plan.fixes):
        row = {'point': fix.name, 'arinc424': arinc424_code(fix.lat_deg, fix.lon_deg) or '',
               'lat_deg': round(fix.lat_deg, 6),
               'lon_deg': round((fix.lon_deg + 180.0) % 360.0 - 180.0, 6),
               'leg_nm': '', 'leg_time_s': '', 'leg_time': '', 'tailwind_kt': '',
               'crosswind_kt': '', 'eet': hours_minutes_seconds(elapsed[i]), 'eto_utc': ''}
        if i > 0:
            tw, cw = float(tail[i - 1]), float(cross[i - 1])  # NaN: no wind known (3-D)
            row.update(leg_nm=round(t.leg_distance_m[i - 1] / M_PER_NM, 1),
                       leg_time_s=round(float(leg_time[i - 1]), 1),
                       leg_time=hours_minutes_seconds(leg_time[i - 1]),
                       tailwind_kt='' if math.isnan(tw) else round(tw / MPS_PER_KT, 1),
                       crosswind_kt='' if math.isnan(cw) else round(cw / MPS_PER_KT, 1))
        if departure is not None and math.isfinite(elapsed[i]):
            when = departure.astimezone(UTC) + timedelta(seconds=math.floor(elapsed[i] + 0.5))
            row['eto_utc'] = when.strftime('%Y-%m-%dT%H:%M:%SZ')
        rows.append(row)
    return rows


def write_waypoints_csv(rows: list[dict], path: str | PathLike[str],
                        columns: tuple[str, ...] = WAYPOINT_COLUMNS) -> Path:
    """Write :func:`waypoint_rows` as CSV (header ``columns``: :data:`WAYPOINT_COLUMNS`, or
    a 3-D plan's :data:`~interval_planner.outputs.profile.WAYPOINT_COLUMNS_3D`); return the
    path."""
    path = Path(path)
    with path.open('w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerows(rows)
    return path
