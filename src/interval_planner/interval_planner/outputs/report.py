"""A report folder: map and times figures, GeoJSON, route strings, Item 15 flight plans,
waypoint tables, KML and a Markdown summary."""

from __future__ import annotations

import json
from dataclasses import dataclass
from datetime import UTC, datetime
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from interval_planner.geodesy import EARTH_RADIUS_M
from interval_planner.outputs import profile
from interval_planner.outputs.exports import PATH_NAMES, route_string, to_geojson
from interval_planner.outputs.figures import map_figure, times_figure
from interval_planner.outputs.flightplan import (
    WAYPOINT_COLUMNS,
    FlightPlan,
    flight_plan,
    speed_level_group,
    waypoint_rows,
    write_waypoints_csv,
)
from interval_planner.outputs.foxglove import write_foxglove_mcap
from interval_planner.outputs.isa import flight_level, pressure_altitude_m
from interval_planner.outputs.kml import write_kml
from interval_planner.outputs.level_profile import level_profile, level_tas_mps
from interval_planner.outputs.reflight import RouteTimes, fly
from interval_planner.outputs.winds_of_plan import PlanWinds, plan_winds
from interval_planner.summary import (
    M_PER_NM,
    fuel_parts,
    hours_minutes,
    markdown_text,
    members_line,
    printable,
    settings_line,
)
from wind_ingest.units import MPS_PER_KT

__all__ = ['MeanWind', 'RoundingCost', 'filed_routes', 'rounding_costs', 'write_flight_plans',
           'write_report']


@dataclass(frozen=True)
class MeanWind:
    """The ensemble-mean wind [m/s] on its coarse grid, for the map and the route times."""

    lat_deg: np.ndarray
    lon_deg: np.ndarray
    east_mps: np.ndarray
    north_mps: np.ndarray

    @classmethod
    def of(cls, winds: Any, step: int = 0) -> MeanWind:
        """From a WindEnsemble or WindIntervals, at one of its steps."""
        if hasattr(winds, 'east_mean_mps'):
            return cls(winds.lat_deg, winds.lon_deg, winds.east_mean_mps[step],
                       winds.north_mean_mps[step])
        return cls(winds.lat_deg, winds.lon_deg, winds.east_mps[step].mean(axis=0),
                   winds.north_mps[step].mean(axis=0))



@dataclass(frozen=True)
class RoundingCost:
    """What filing a path costs in time (and, for a 3-D plan with an aircraft, in fuel): the
    path and its routes re-flown on the path's own wind (:func:`~interval_planner.outputs.
    reflight.fly`; a 3-D plan's each piece at the level the plan flies there) [s]."""

    #: The planner's time of the path (T_lo, T_hi, mean-wind or no-wind time).
    planner_time_s: float
    #: The path itself, node by node (equal to ``planner_time_s`` to float32 rounding).
    path_time_s: float
    #: The route through the path's exact 10 deg meridian crossings (not rounded).
    exact_time_s: float
    #: The filed route with whole-degree points, and with half-degree points.
    whole_time_s: float
    half_time_s: float
    #: Lengths [m] of the path and of the exact, whole-degree and half-degree routes.
    path_distance_m: float
    exact_distance_m: float
    whole_distance_m: float
    half_distance_m: float
    #: Fuel [kg] of the plan, the path flown and the exact, whole-degree and half-degree
    #: routes: a 3-D plan's with an aircraft; None otherwise.
    planner_fuel_kg: float | None = None
    path_fuel_kg: float | None = None
    exact_fuel_kg: float | None = None
    whole_fuel_kg: float | None = None
    half_fuel_kg: float | None = None


def _level_pa(doc: dict) -> float | None:
    return (doc.get('forecast') or {}).get('level_pa')


def rounding_costs(doc: dict, winds: PlanWinds | MeanWind | None
                   ) -> tuple[dict[str, FlightPlan], dict[str, RoundingCost]]:
    """Filed routes (whole degrees) of the four paths and what rounding costs.

    Every time is the one re-flight (:func:`~interval_planner.outputs.reflight.fly`: the
    plan's link rule, ground-speed model and earth, in time from the plan's departure) on
    the wind each path was planned on (:func:`~interval_planner.outputs.winds_of_plan.
    plan_winds`): the path node by node, its routes cut into pieces of one grid column. The
    rounding cost of a filed route is its time minus that of the route through the exact
    meridian crossings.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document with status ok.
    winds : PlanWinds, MeanWind or None
        What to fly on (:func:`~interval_planner.outputs.winds_of_plan.plan_winds`; a MeanWind
        or None is turned into one).

    Returns
    -------
    (dict of str to FlightPlan, dict of str to RoundingCost)
        Both by path name (lower, upper, mean, no_wind).
    """
    winds = winds if isinstance(winds, PlanWinds) else plan_winds(doc, winds)
    if profile.is_3d(doc) and winds.flight_levels is None:  # no levels' winds to fly on
        return profile_plans(doc), {}
    column_deg = doc['settings'].get('dlon_deg', 0.25)
    flyer = _Flyer(doc, winds)
    plans, costs = {}, {}
    for name in PATH_NAMES:
        path = np.asarray(doc[name]['path'], dtype=float)
        flown = flyer.fly(name, path)
        filed = {step: flyer.filed(name, path, step, flown) for step in (None, 1.0, 0.5)}
        t = {step: flyer.fly(name, [(f.lat_deg, f.lon_deg) for f in filed[step].fixes],
                             column_deg) for step in filed}
        plans[name] = filed[1.0]
        fuel = {}
        if flown.leg_fuel_kg is not None:
            fuel = {'planner_fuel_kg': float(doc[name]['fuel_kg'][-1]),
                    'path_fuel_kg': flown.fuel_kg, 'exact_fuel_kg': t[None].fuel_kg,
                    'whole_fuel_kg': t[1.0].fuel_kg, 'half_fuel_kg': t[0.5].fuel_kg}
        costs[name] = RoundingCost(
            doc[name]['time_s'], float(flown.time_s), float(t[None].time_s),
            float(t[1.0].time_s), float(t[0.5].time_s), flown.distance_m, t[None].distance_m,
            t[1.0].distance_m, t[0.5].distance_m, **fuel)
    return plans, costs


class _Flyer:
    """How a plan's paths and routes are re-flown: the plan's link rule, ground-speed model
    and earth on ``winds``; a 3-D plan's each piece at its level (the path's
    :func:`~interval_planner.outputs.level_profile.level_profile`, each level's TAS), a 2-D
    plan's at its one TAS."""

    def __init__(self, doc: dict, winds: PlanWinds):
        s = self.settings = doc['settings']
        self.doc, self.winds = doc, winds
        self.model, self.earth = s.get('ground_speed', 'paper'), s.get('earth', 'sphere')
        self.radius = s.get('earth_radius_m', EARTH_RADIUS_M)
        self.three_d = winds.flight_levels is not None
        self.levels = ({name: level_profile(doc, name) for name in PATH_NAMES}
                       if self.three_d else {})
        self.tas = level_tas_mps(doc) if self.three_d else s['tas_mps']

    def fly(self, name: str, points: Any, split_deg: float | None = None) -> RouteTimes:
        """Path ``name``'s nodes (``split_deg`` None) or a route of it (pieces of at most
        ``split_deg`` of longitude) flown on its wind."""
        return fly(points, self.winds.paths[name], self.tas, self.model, self.earth,
                   self.radius, split_deg=split_deg, levels=self.levels.get(name))

    def filed(self, name: str, path: np.ndarray, step: float | None, flown: RouteTimes
              ) -> FlightPlan:
        """The filed route of ``path`` with points every ``step`` degrees (None: the exact
        meridian crossings), its table cut from ``flown`` (the path re-flown)."""
        if self.three_d:
            return profile.flight_plan_3d(self.doc[name], self.settings, step, flown=flown)
        return _filed(self.doc, path, self.winds.paths[name], step, flown)


def _filed(doc: dict, path: np.ndarray, wind: Any, step: float | None, flown: Any
           ) -> FlightPlan:
    """The filed route of ``path`` with points every ``step`` degrees (None: the exact
    meridian crossings), its table cut from ``flown`` (the path re-flown)."""
    s = doc['settings']
    return flight_plan(path, s['tas_mps'], _level_pa(doc), wind, s.get('ground_speed', 'paper'),
                       step, radius_m=s.get('earth_radius_m', EARTH_RADIUS_M),
                       earth=s.get('earth', 'sphere'), flown=flown)


def filed_routes(doc: dict, winds: PlanWinds | Any = None) -> dict[str, FlightPlan]:
    """The filed route (whole degrees) of each path of a result, its table the path re-flown
    on the wind it was planned on: what the report's ``item15.txt`` and waypoint tables show
    (:func:`rounding_costs` makes the same ones beside the routes it compares them with).
    A 3-D plan's are flown level by level on its forecast's levels; given none (a MeanWind,
    None), its tables are the plan's own times (:func:`profile_plans`).

    ``winds``: a :class:`~interval_planner.outputs.winds_of_plan.PlanWinds`, or what
    :func:`~interval_planner.outputs.winds_of_plan.plan_winds` takes (the forecast, a MeanWind,
    None for still air)."""
    winds = winds if isinstance(winds, PlanWinds) else plan_winds(doc, winds)
    if profile.is_3d(doc) and winds.flight_levels is None:  # no levels' winds to fly on
        return profile_plans(doc)
    flyer = _Flyer(doc, winds)
    plans = {}
    for name in PATH_NAMES:
        path = np.asarray(doc[name]['path'], dtype=float)
        plans[name] = flyer.filed(name, path, 1.0, flyer.fly(name, path))
    return plans


def write_flight_plans(doc: dict, folder: str | PathLike[str], winds: PlanWinds | Any = None,
                       plans: dict[str, FlightPlan] | None = None,
                       departure: datetime | None = None
                       ) -> tuple[dict[str, Path], dict[str, list[dict]], str]:
    """Write a result's Item 15 routes (``item15.txt``, one line per path) and waypoint
    tables (``waypoints_<path>.csv``) into ``folder``, as the report does.

    ``winds`` as :func:`filed_routes` takes it (unused where ``plans`` are given). The ETOs
    are the departure (``departure``; else the plan's ``settings.departure_time``, recorded
    on a frozen forecast too; else the forecast's valid time) plus each point's EET.

    Returns
    -------
    files, tables, note
        The files by key (``item15``, ``waypoints_<path>``), the waypoint rows by path, and
        where the departure came from.
    """
    depart, depart_note = _departure(doc, departure)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    three_d = profile.is_3d(doc)
    if plans is None:
        plans = filed_routes(doc, winds)
    files = {'item15': folder / 'item15.txt',
             **{f'waypoints_{n}': folder / f'waypoints_{n}.csv' for n in PATH_NAMES}}
    files['item15'].write_text(''.join(f'{name:8s} {p.item15}\n' for name, p in plans.items()),
                               encoding='utf-8')
    if three_d:
        block = profile.block_fuel_kg(doc)
        tables = {name: profile.waypoint_rows_3d(p, doc[name], block, depart)
                  for name, p in plans.items()}
    else:
        tables = {name: waypoint_rows(p, depart) for name, p in plans.items()}
    columns = profile.WAYPOINT_COLUMNS_3D if three_d else WAYPOINT_COLUMNS
    for name, rows in tables.items():
        write_waypoints_csv(rows, files[f'waypoints_{name}'], columns)
    return files, tables, depart_note


def profile_plans(doc: dict) -> dict[str, FlightPlan]:
    """A 3-D plan's filed routes (whole degrees), Item 15 with its speed and level changes
    and the plan's own times (:func:`~interval_planner.outputs.profile.flight_plan_3d`, no
    re-flight: what a 3-D report shows without its forecast's levels)."""
    return {name: profile.flight_plan_3d(doc[name], doc['settings']) for name in PATH_NAMES}


def _departure(doc: dict, departure: datetime | None) -> tuple[datetime | None, str]:
    if departure is not None:
        if departure.tzinfo is None:
            raise ValueError(f'departure {departure} has no timezone, expected e.g. UTC')
        return departure, 'the departure time given'
    planned = (doc.get('settings') or {}).get('departure_time')
    if planned is not None:
        return datetime.fromisoformat(planned), "the plan's departure time"
    valid = (doc.get('forecast') or {}).get('valid_time')
    if valid is None:
        return None, 'none (the forecast has no valid time): no ETO'
    when = datetime.fromisoformat(valid)
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return when, "the forecast's valid time (no departure time was given)"


def write_report(doc: dict, folder: str | PathLike[str], wind: MeanWind | None = None,
                 svg: bool = False, route_spacing_deg: float = 10.0, dpi: float = 100.0,
                 departure: datetime | None = None, forecast: Any = None) -> dict[str, Path]:
    """Write the report of a TrajectoryInterval document into ``folder``; return its files.

    Parameters
    ----------
    doc : dict
        A TrajectoryInterval document with status ok.
    folder : path
        The report folder (created if missing).
    wind : MeanWind, optional
        The mean wind drawn on the map (default: the forecast's step nearest the
        departure); without ``forecast`` also the wind every path but the no-wind one is
        re-flown on (without either: still air).
    forecast : WindEnsemble or WindIntervals, or a sequence of them, optional
        The forecast the plan was made on: each path is re-flown on the winds its plan used,
        in time from the plan's departure for a plan in time
        (:func:`~interval_planner.outputs.winds_of_plan.plan_winds`); for a 3-D plan its
        pressure levels (each link re-flown at its own level; without them the 3-D report
        shows the plan's own times, no winds and no rounding costs). The map shows the
        middle level's mean wind.
    svg : bool
        The map as SVG too.
    route_spacing_deg : float
        Meridian spacing of ``routes.txt`` [deg].
    dpi : float
        Resolution of the PNG figures [dots per inch] (100: 1200 x 720 px for the map).
    departure : datetime, optional
        Departure time (timezone-aware) for the ETOs; default the plan's departure time
        (``settings.departure_time``), else the forecast's valid time. A plan in time is
        reported from its own departure only.

    Raises
    ------
    ValueError
        A document whose status is not ok, a departure without a timezone or other than a
        plan in time's, a forecast without the plan's valid times.
    """
    if doc.get('status') != 'ok':
        raise ValueError(f"request {printable(doc.get('request_id'))} has status "
                         f"{doc.get('status')!r} ({printable(doc.get('error', ''))}): nothing "
                         'to report')
    if not (np.isfinite(dpi) and dpi > 0):
        raise ValueError(f'dpi={dpi}, expected > 0 dots per inch')
    depart, depart_note = _departure(doc, departure)
    winds = plan_winds(doc, forecast if forecast is not None else wind)
    if (winds.time_model == 'in_time' and depart is not None and winds.departure is not None
            and depart != winds.departure):
        raise ValueError(f'departure {depart.isoformat()} for a plan made in time from '
                         f'{winds.departure.isoformat()}: its report flies from that departure')
    if wind is None and forecast is not None:
        wind = _map_wind(forecast, winds.departure)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = {'map': folder / 'map.png', 'times': folder / 'times.png',
             'geojson': folder / 'routes.geojson', 'routes': folder / 'routes.txt',
             'item15': folder / 'item15.txt', 'kml': folder / 'routes.kml',
             'foxglove': folder / 'routes.foxglove.mcap',
             **{f'waypoints_{n}': folder / f'waypoints_{n}.csv' for n in PATH_NAMES},
             'summary': folder / 'report.md', 'result': folder / 'plan.json'}
    map_figure(doc, wind, files['map'], dpi=dpi)
    times_figure(doc, files['times'], dpi=dpi)
    if svg:
        files['map_svg'] = folder / 'map.svg'
        map_figure(doc, wind, files['map_svg'], fmt='svg')
    files['geojson'].write_text(json.dumps(to_geojson(doc)) + '\n', encoding='utf-8')
    routes = {name: route_string(doc[name]['path'], route_spacing_deg) for name in PATH_NAMES}
    files['routes'].write_text(''.join(f'{name:8s} {text}\n' for name, text in routes.items()),
                               encoding='utf-8')
    if profile.is_3d(doc):
        files['profile'] = folder / 'profile.png'
        profile.profile_figure(doc, files['profile'], dpi=dpi)
    plans, costs = rounding_costs(doc, winds)
    _, tables, _ = write_flight_plans(doc, folder, winds, plans, departure)
    write_kml(doc, files['kml'], plans, depart)
    write_foxglove_mcap(doc, files['foxglove'])  # open in Foxglove: the Map panel
    files['result'].write_text(json.dumps(doc, indent=1) + '\n', encoding='utf-8')
    files['summary'].write_text(
        _markdown(doc, routes, plans, costs, tables, winds, depart_note, files),
        encoding='utf-8')
    return files


_LABELS = {'lower': 'lower (T_lo)', 'upper': 'upper (T_hi)', 'mean': 'mean wind',
           'no_wind': 'no wind'}


def _level_text(doc: dict) -> str:
    level = _level_pa(doc)
    if level is None:
        return 'the forecast has no pressure level: the speed/level group is left out'
    group = speed_level_group(doc['settings']['tas_mps'], level)
    if group is None:
        return (f'level {level / 100:g} hPa has no flight level FL000..FL990: the speed/level '
                'group is left out')
    return (f'speed N = TAS {doc["settings"]["tas_kt"]:.0f} kt; level {level / 100:g} hPa = '
            f'{pressure_altitude_m(level):.0f} m ISA pressure altitude = FL'
            f'{flight_level(level):03d} (rounded to the nearest 10)')


def _signed(time_s: float) -> str:
    return f'{time_s:+.0f} s'


def _map_wind(forecast: Any, departure: datetime | None) -> MeanWind:
    """The mean wind of the forecast's step nearest the departure (the first without one);
    of a forecast of levels, its middle level's."""
    if isinstance(forecast, list | tuple):
        forecast = forecast[len(forecast) // 2]
    steps = list(forecast.steps)
    if departure is not None and all(s.valid_time is not None for s in steps):
        steps.sort(key=lambda s: abs((s.valid_time - departure).total_seconds()))
    return MeanWind.of(steps[0])


def _steps_table(doc: dict) -> list[str]:
    """The forecast's steps with their runs (the result's ``forecast.provenance``): a table
    of valid time, run and step; none where the result does not say them."""
    forecast = doc.get('forecast')
    provenance = forecast.get('provenance') if isinstance(forecast, dict) else None
    rows = [p for p in provenance if isinstance(p, dict)] if isinstance(provenance, list) else []
    if not rows:
        return []
    lines = ['', '## Forecast steps', '', 'Each valid time and the run it comes from (a series '
             'of analyses: a run per valid time, at step 0).', '',
             '| valid | run | step |', '|---|---|---|']
    for p in rows:
        step = p.get('step')
        lines.append(f"| {markdown_text(str(p.get('valid_time') or 'unknown'))} | "
                     f"{markdown_text(str(p.get('run') or 'unknown'))} | "
                     f"{markdown_text(str(step)) + ' h' if step is not None else 'unknown'} |")
    return lines


def _markdown(doc, routes, plans, costs, tables, winds, depart_note, files) -> str:
    """The report's Markdown; every string of ``doc`` in it is :func:`~interval_planner.
    summary.markdown_text` (data, never structure)."""
    valid = doc.get('forecast', {}).get('valid_time')
    lines = [f"# Trajectory interval: {markdown_text(doc['request_id'])}", '',
             settings_line(doc, markdown_text)
             + (f'; valid {markdown_text(valid)}' if valid else '') + '.', '',
             '| path | flight time | distance |', '|---|---|---|']
    for name, label in _LABELS.items():
        p = doc[name]
        lines.append(f"| {label} | {p['time_s']:.0f} s ({hours_minutes(p['time_s'])}) | "
                     f"{p['distance_m'] / 1000:.0f} km ({p['distance_m'] / M_PER_NM:.0f} NM) |")
    members = members_line(doc)
    if members is not None:
        lines += ['', members[0].upper() + members[1:] + '.']
    lines += _steps_table(doc)
    three_d = profile.is_3d(doc)
    reflown = not three_d or winds.flight_levels is not None
    if three_d:
        lines += _fuel_lines(doc, reflown)
    if reflown:
        wind_text = f'the winds of each path ({markdown_text(winds.source)})'
        model = doc['settings'].get('ground_speed', 'paper')
        earth = doc['settings'].get('earth', 'sphere')
        lines += ['', '## Re-flight', '',
                  f'Every time below re-flies the paths and routes by the planner\'s own link '
                  f'rule (ground speed {markdown_text(model)}, earth {markdown_text(earth)}), '
                  f'on {wind_text}. {winds.describe()}.'  # times and numbers only
                  + (_levels_flown(doc) if three_d else '')]
    level_text = ('Speed and level: the group flown out of the origin, and a change at the '
                  'last point at or before the node where it starts, that point `/` its '
                  'group (`50N030W/M085F370`)' if three_d else _level_text(doc))
    lines += ['', '## Flight plan routes (ICAO Item 15)', '',
              f'{level_text}. Points: origin, every 10 deg meridian crossed, at the '
              'nearest whole degree of latitude (7-character form `55N050W`; other positions '
              'as degrees and minutes, `5530N05000W`), destination, joined by `DCT`. The '
              'ARINC 424 shorthand (`5550N`) is not used in Item 15 (NAT Doc 007); it is in '
              'the waypoint tables.', '']
    lines += [f'- {name}: `{plan.item15}`' for name, plan in plans.items()]
    lines += (_rounding_lines(costs, three_d)
              + _tables_lines(tables, depart_note, three_d, reflown))
    lines += ['', '## Routes (ICAO lat/lon waypoints, every 10 deg of longitude)', '']
    lines += [f'- {name}: `{text}`' for name, text in routes.items()]
    lines += ['', '## Figures', '', f"![map]({files['map'].name})", '',
              f"![member times]({files['times'].name})", '']
    if 'profile' in files:
        lines += [f"![vertical profile]({files['profile'].name})", '']
    lines += [f"Files: {', '.join(f'`{p.name}`' for p in files.values())}.", '']
    return '\n'.join(lines)


def _levels_flown(doc: dict) -> str:
    """What the 3-D re-flight flies at each level (numbers only: safe in Markdown)."""
    flight = doc['settings'].get('flight') or {}
    tas = level_tas_mps(doc)
    each = ', '.join(f'FL{int(f):03d} {v / MPS_PER_KT:.0f} kt' for f, v in zip(
        flight.get('flight_levels') or (), tas, strict=False))
    penalty = float(flight.get('change_penalty_s') or 0.0)
    return (f' Each link of a path is flown at the flight level of the node it ends at (a '
            f'change of level is flown at its new level, as the plan flies it), a piece of a '
            f"filed route at the level of the path's link under its middle longitude; at "
            f"that level's TAS ({each}) on that level's winds"
            + (f', {penalty:g} s added at each change of level' if penalty else '')
            + '; with an aircraft the fuel burnt from the plan\'s initial mass as the plan '
            'burns it.')


def _fuel_lines(doc: dict, reflown: bool = False) -> list[str]:
    """A 3-D plan's aircraft, objective and fuel (the block fuel first)."""
    s = doc['settings']
    block = profile.block_fuel_kg(doc)
    speed = (f"Mach {s['mach']:g}" if s.get('mach') is not None
             else f"TAS {s['tas_kt']:.0f} kt")
    lines = ['', '## Levels and fuel', '',
             f"3-D plan: aircraft {markdown_text(s.get('aircraft') or 'none')}, {speed}, "
             f"objective {markdown_text(s.get('objective', 'time'))}"
             + (f" (cost index {s['cost_index_kg_per_min']:g} kg/min)"
                if s.get('objective') == 'cost' else '')
             + (f", initial mass {s['mass_kg']:.0f} kg" if s.get('mass_kg') else '') + '. '
             + ('The times and fuel above and here are the plan\'s own; the rounding costs '
                'and the legs of the waypoint tables (times, winds) re-fly every path level '
                'by level (see Re-flight), their fuel columns are the plan\'s.'
                if reflown else 'Times are the plan\'s own (each link on its level\'s '
                'winds), not re-flown: the report was given no forecast of the plan\'s '
                'levels, so the waypoint tables have no winds and there is no rounding '
                'cost.'), '']
    parts = fuel_parts(s)
    if block is not None and parts is not None:
        from interval_planner.aircraft.reserves import scheme_text

        lines += [f'**Block fuel: {block:.0f} kg** = trip fuel {parts["trip_kg"]:.0f} kg '
                  '(the largest of the lower, upper, mean-wind and no-wind paths) + '
                  f'contingency {parts["contingency_kg"]:.0f} kg + final reserve '
                  f'{parts["final_reserve_kg"]:.0f} kg ({scheme_text()}). Holding: '
                  f'{parts["holding_fuel_flow_kgps"] * 3600:.0f} kg/h at '
                  f'{parts["holding_ias_mps"] / MPS_PER_KT:.0f} kt IAS and '
                  f'{parts["landing_mass_kg"]:.0f} kg (OpenAP). Zero-fuel mass '
                  f'{parts["zero_fuel_mass_kg"]:.0f} kg.', '']
    elif block is not None:
        lines += [f'**Block fuel: {block:.0f} kg** (the largest trip fuel of the lower, '
                  'upper, mean-wind and no-wind paths; no taxi, contingency or reserve '
                  'fuel).', '']
    lines += ['| path | levels | trip fuel |', '|---|---|---|']
    for name, label in _LABELS.items():
        p = doc[name]
        fl = p['flight_level']
        fuel = f"{p['fuel_kg'][-1]:.0f} kg" if 'fuel_kg' in p else 'n/a'
        lines.append(f'| {label} | FL{min(fl):03d} .. FL{max(fl):03d} | {fuel} |')
    return lines


def _rounding_lines(costs: dict, three_d: bool = False) -> list[str]:
    if not costs:
        return []
    lines = ['', '### What the rounding costs', '',
              'Each path flown node by node, its routes cut into pieces of one grid column '
              '(see Re-flight). "Planner" is the plan\'s own time (for the lower and upper '
              'paths the interval bound, for the no-wind path still air); "exact" is the '
              "route through the path's exact 10 deg meridian crossings; the rounding cost "
              "is a filed route's time minus the exact route's, and the distances are "
              'changes against the path.'
              + (' Every route is flown at the levels the path flies (see Re-flight), so the '
                 'rounding cost is of the lateral rounding only.' if three_d else ''), '',
              '| path | planner | path flown | exact | whole degrees | half degrees | '
              'rounding cost (whole, half) | distance (exact, whole, half) |',
              '|---|---|---|---|---|---|---|---|']
    for name, c in costs.items():
        change = ', '.join(f'{(d - c.path_distance_m) / M_PER_NM:+.1f}' for d in (
            c.exact_distance_m, c.whole_distance_m, c.half_distance_m))
        lines.append(
            f'| {_LABELS[name]} | {c.planner_time_s:.0f} s | {c.path_time_s:.0f} s | '
            f'{c.exact_time_s:.0f} s | {c.whole_time_s:.0f} s | {c.half_time_s:.0f} s | '
            f'{_signed(c.whole_time_s - c.exact_time_s)}, '
            f'{_signed(c.half_time_s - c.exact_time_s)} | {change} NM |')
    fuel = {name: c for name, c in costs.items() if c.path_fuel_kg is not None}
    if fuel:
        lines += ['', 'In fuel (the same flights, each piece burning at its mass, TAS and '
                  'level; "planner" is the plan\'s trip fuel):', '',
                  '| path | planner | path flown | exact | whole degrees | half degrees | '
                  'rounding fuel (whole, half) |', '|---|---|---|---|---|---|---|']
        for name, c in fuel.items():
            lines.append(
                f'| {_LABELS[name]} | {c.planner_fuel_kg:.0f} kg | {c.path_fuel_kg:.0f} kg | '
                f'{c.exact_fuel_kg:.0f} kg | {c.whole_fuel_kg:.0f} kg | '
                f'{c.half_fuel_kg:.0f} kg | {_signed_kg(c.whole_fuel_kg - c.exact_fuel_kg)}, '
                f'{_signed_kg(c.half_fuel_kg - c.exact_fuel_kg)} |')
    return lines


def _signed_kg(fuel_kg: float) -> str:
    return f'{fuel_kg:+.0f} kg'


def _tables_lines(tables: dict, depart_note: str, three_d: bool, reflown: bool = True
                  ) -> list[str]:
    flown = ('flown as the plan flew them (its times over the nodes; no winds: each link '
             'is on its own level)' if not reflown else 'flown as in Re-flight'
             + (" (each link on its own level's winds: the tail- and crosswind of the level "
                'flown)' if three_d else '') + '; crosswind positive from the left. What '
             'flying the filed route itself takes is in "What the rounding costs"')
    lines = ['', '## Waypoint tables (whole-degree routes)', '',
             f'Departure: {depart_note}. Leg values are of the planned path\'s section '
             'into the point (so the EETs end at the plan\'s own time, and the legs add up '
             f'to its length), {flown}.'
             + (' FL: the level flown from the point on (at the destination, the level '
                'arrived at); fuel used since the origin, fuel remaining of the block fuel.'
                if three_d else '')]
    extra = ' FL | fuel used [kg] | fuel remaining [kg] |' if three_d else ''
    for name, rows in tables.items():
        lines += ['', f'### {_LABELS[name]}', '',
                  '| point | ARINC 424 | lat | lon | leg [NM] | leg time | EET | ETO (UTC) '
                  '| tailwind [kt] | crosswind [kt] |' + extra,
                  '|---' * (13 if three_d else 10) + '|']
        for r in rows:
            lines.append(f"| {r['point']} | {r['arinc424']} | {r['lat_deg']:g} | "
                         f"{r['lon_deg']:g} | {r['leg_nm']} | {r['leg_time']} | {r['eet']} | "
                         f"{r['eto_utc']} | {r['tailwind_kt']} | {r['crosswind_kt']} |"
                         + (f" {r['flight_level']} | {r['fuel_used_kg']} | "
                            f"{r['fuel_remaining_kg']} |" if three_d else ''))
    return lines
