"""What people use of a plan: charts and times figures, GeoJSON and ICAO route strings,
Item 15 flight plans with their waypoint tables, KML, a report.

Everything here works from a TrajectoryInterval document (what `/plan/result` carries and the
command line writes), so it serves live results, files and recordings alike.
"""

from interval_planner.outputs.exports import (
    format_position,
    parse_route_string,
    route_string,
    to_geojson,
)
from interval_planner.outputs.flightplan import (
    Fix,
    FlightPlan,
    arinc424_code,
    flight_plan,
    icao_point,
    item15,
    round_route,
    speed_level_group,
    waypoint_rows,
)
from interval_planner.outputs.isa import flight_level, pressure_altitude_m
from interval_planner.outputs.kml import to_kml, write_kml
from interval_planner.outputs.reflight import RouteTimes, WindTimeline, fly
from interval_planner.outputs.report import (
    MeanWind,
    RoundingCost,
    filed_routes,
    rounding_costs,
    write_flight_plans,
    write_report,
)
from interval_planner.outputs.winds_of_plan import PlanWinds, plan_winds
from interval_planner.summary import summary

__all__ = ['Fix', 'FlightPlan', 'MeanWind', 'PlanWinds', 'RoundingCost', 'RouteTimes',
           'WindTimeline', 'arinc424_code', 'filed_routes', 'flight_level',
           'flight_plan', 'fly', 'format_position', 'icao_point', 'item15',
           'parse_route_string', 'plan_winds', 'pressure_altitude_m', 'round_route',
           'rounding_costs', 'route_string', 'speed_level_group', 'summary', 'to_geojson',
           'to_kml', 'waypoint_rows', 'write_flight_plans', 'write_kml', 'write_report']
