"""Fleet planning: every flight of a day on one forecast, in one process or on a Dask cluster,
at the forecast's one valid time or in time across several.

``interval_planner fleet --synthetic --flights flights.csv -o results.jsonl`` reads a CSV of
flights, plans each one and writes one TrajectoryInterval document per line, in input order.

The library parts, usable without the command line:

- :func:`read_flights` reads and checks the CSV: one :class:`Flight` per good line, one
  :class:`Refused` (line number and reason) per bad one, in input order;
  :func:`resolve_airport` turns an ICAO code (through the ``airportsdata`` package) or a
  ``lat,lon`` text into a position.
- :class:`FleetPlanner` plans flights on one forecast. Flights that leave the same grid node
  in the same direction at the same TAS (and the same ground-speed model and members choice)
  share their sweeps: a layered Bellman sweep gives the earliest arrival at every node of
  every column it passes, so one sweep to the farthest destination column serves every such
  flight, each backtracked from its own destination; the results are those of
  :func:`interval_planner.planner.plan` to the bit (tested). The fine-grid winds are
  interpolated once per forecast.
- :class:`TimedFleetPlanner` plans flights in time (4-D) on a forecast of several valid
  times, each from its own ``departure`` (required there, and within the valid times),
  through :func:`interval_planner.jobs.plan_request`, the planner node's job: one flight at
  a time. :func:`fleet_planner` picks the engine by the number of valid times.
- :func:`plan_fleet` runs a list of entries through an engine, in-process (the default) or on
  Dask (:class:`DaskPlanner`), and yields one :class:`Outcome` per entry, in input order, as
  soon as it and every entry before it are done.
- :class:`DaskPlanner` connects to a Dask scheduler (or starts a local cluster of worker
  processes on 127.0.0.1), sends what depends on the forecast to every worker once per
  forecast (a worker plugin, so a worker that joins later or replaces a dead one gets it too;
  every valid time of a forecast in time), and plans batches of flights. (The planner node
  plans one request at a time on a cluster through :mod:`interval_planner.executor`.)

Dask (``distributed``) is imported only when a :class:`DaskPlanner` is made.
"""

from interval_planner.errors import FleetError
from interval_planner.fleet.cluster import DaskPlanner
from interval_planner.fleet.command import add_fleet_arguments, run_fleet_command
from interval_planner.fleet.engine import FleetPlanner, Outcome, TimedFleetPlanner, fleet_planner
from interval_planner.fleet.flights import Flight, Refused, read_flights, resolve_airport
from interval_planner.fleet.ordering import plan_fleet
from interval_planner.fleet.summary import FleetSummary

__all__ = ['DaskPlanner', 'FleetError', 'FleetPlanner', 'FleetSummary', 'Flight', 'Outcome',
           'Refused', 'TimedFleetPlanner', 'add_fleet_arguments', 'fleet_planner', 'plan_fleet',
           'read_flights', 'resolve_airport', 'run_fleet_command']
