"""Fleet planning: every flight of a day on one forecast, in one process or on a Dask cluster,
at the forecast's one valid time or in time across several.

``interval_planner fleet --synthetic --flights flights.csv -o results.jsonl`` reads a CSV of
flights, plans each one and writes one TrajectoryInterval document per line, in input order.

The library parts, usable without the command line, one idea a module:

- ``flights``: :func:`read_flights_file` reads a flights file (regular files only, within
  ``MAX_FILE_BYTES``), :func:`read_flights` parses it as CSV records: one :class:`Flight` per
  good record, one :class:`Refused` (line and reason) per bad one, in input order;
  airports resolve through :mod:`interval_planner.airports` (IATA or ICAO codes from
  ``airportsdata``, or ``lat,lon``), the resolver of ``plan`` and the PlanRequest too.
- ``engine``: every flight goes through the one request path
  (:func:`interval_planner.jobs.prepare`: the rule of time, the cut to the route, the
  limits). :class:`FleetPlanner` plans on a forecast of one valid time; flights that leave
  the same grid node the same way with the same settings share their sweeps (one sweep to
  the farthest destination column, each flight backtracked from its own, through the
  planner's ``fine_winds`` and ``backtrack_many``), results equal to
  :func:`interval_planner.jobs.plan_request`'s to the bit (tested).
  :class:`TimedFleetPlanner` plans in time (4-D), flight by flight, from each departure;
  :func:`fleet_planner` picks the engine by the number of valid times.
- ``ordering``: :func:`plan_fleet` runs the entries through an engine, in process or on
  Dask, and yields one :class:`Outcome` per entry in input order.
- ``cluster``: :class:`DaskPlanner` on a Dask cluster (TLS; a local one of worker processes
  on 127.0.0.1, or a scheduler's), through :mod:`interval_planner.dask_link`, the one Dask
  integration (the node's executor uses it too): every wait has a deadline, forecasts go to
  the workers once in a worker plugin.
- ``operations``: what operations read beside the JSONL: :class:`SummaryCsv` (one row per
  flight: airports, aircraft, departure, T_lo, T_hi, mean and no-wind time, width, arrivals,
  status, reason) and :class:`FlightPlanWriter` (each flight's Item 15 and waypoint tables,
  as ``plan --report`` writes them, ETO = departure + EET).
- ``summary`` and ``command``: the run's table and the ``fleet`` subcommand.

Dask (``distributed``) is imported only when a :class:`DaskPlanner` is made.
"""

from interval_planner.airports import resolve_airport
from interval_planner.errors import FleetError
from interval_planner.fleet.cluster import DaskPlanner
from interval_planner.fleet.command import add_fleet_arguments, run_fleet_command
from interval_planner.fleet.engine import FleetPlanner, Outcome, TimedFleetPlanner, fleet_planner
from interval_planner.fleet.flights import (
    Flight,
    Refused,
    read_flights,
    read_flights_file,
)
from interval_planner.fleet.operations import FlightPlanWriter, SummaryCsv
from interval_planner.fleet.ordering import plan_fleet
from interval_planner.fleet.summary import FleetSummary

__all__ = ['DaskPlanner', 'FleetError', 'FleetPlanner', 'FleetSummary', 'Flight',
           'FlightPlanWriter', 'Outcome', 'Refused', 'SummaryCsv', 'TimedFleetPlanner',
           'add_fleet_arguments', 'fleet_planner', 'plan_fleet', 'read_flights',
           'read_flights_file', 'resolve_airport', 'run_fleet_command']
