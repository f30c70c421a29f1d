"""The planner node's ROS parameters, as one table, and what the node makes of them (no ROS).

:data:`PARAMETERS` declares them (``ros_common.params.declare_all``) and gives ``--help`` and
the documentation's table; the planner settings among them come from
:data:`interval_planner.settings.SETTINGS`. Parameters that are read at start only (the
limits, the default request, the executor) are read-only: a run-time set is refused with the
reason instead of being ignored. The settings and ``default_departure`` may change at run
time; the next job uses them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from datetime import datetime
from typing import Any

from grey_quant.limits import MAX_MEMBERS, MAX_WIND_NODES
from interval_planner.dask_link import MAX_TIMEOUT_S, MIN_TIMEOUT_S
from interval_planner.errors import PlannerError
from interval_planner.plan3d import FlightDefaults
from interval_planner.planner import PlannerConfig
from interval_planner.scheduler import Limits, Scheduler
from interval_planner.settings import SETTINGS, config_kwargs
from interval_planner.wire import PlanRequest, parse_departure
from msgs_json import DEFAULT_MAX_BYTES
from ros_common.params import Param, ros_type

__all__ = ['EXECUTORS', 'FLIGHT_PARAMETERS', 'OTHER_PARAMETERS', 'PARAMETERS',
           'SETTING_PARAMETERS', 'departure', 'flight_defaults', 'request_config',
           'start_limits']

EXECUTORS = ('local', 'dask')
_LIMITS = Limits()
_MIB = 2**20


def departure(text: str) -> datetime | None:
    """``default_departure``: None when empty; PlannerError when it is no ISO 8601 time."""
    return parse_departure(text) if text else None


def _departure_problem(text: str) -> str | None:
    try:
        departure(text)
    except PlannerError as exc:
        return str(exc)
    return None


#: The planner settings as parameters: each the default of requests that do not say.
SETTING_PARAMETERS: tuple[Param, ...] = tuple(
    Param(s.name, ros_type(s.type), s.default,
          f'Default {s.help}{f" [{s.unit}]" if s.unit else ""}.', range=s.range,
          choices=s.choices) for s in SETTINGS)
#: The node's other parameters.
OTHER_PARAMETERS: tuple[Param, ...] = (
    Param('default_origin_deg', 'double[]', (30.0, -90.0), 'Default request origin [lat, lon].',
          read_only=True),
    Param('default_destination_deg', 'double[]', (60.0, 10.0),
          'Default request destination [lat, lon].', read_only=True),
    Param('default_departure', 'string', '', 'Departure of requests without departure_time '
          'on a forecast of several valid times (ISO 8601, e.g. 2016-01-09T03:00Z); empty: '
          "the forecast's first valid time.",
          check=_departure_problem),
    Param('plan_default', 'bool', True,
          'Plan the default request as soon as intervals arrive.', read_only=True),
    Param('members', 'bool', Scheduler.members_default,
          'Plan every ensemble member too (the probability-method baseline).', read_only=True),
    Param('members_wait_s', 'double', Scheduler.members_wait_s, 'How long new intervals wait '
          'for their ensemble when members are asked for [s]; after it they are planned '
          'without members.', range=(0.0, 600.0), read_only=True),
    Param('max_standing_requests', 'integer', _LIMITS.max_standing, 'Standing requests kept '
          '(oldest dropped first); also the one-off requests that may wait for intervals.',
          range=(1, 100000), read_only=True),
    Param('max_queued_jobs', 'integer', 10000,
          'Inputs waiting for the planner before new ones are refused.',
          range=(1, 1_000_000), read_only=True),
    Param('max_message_bytes', 'integer', DEFAULT_MAX_BYTES,
          'Largest input document accepted [bytes].', range=(1024, 2**31 - 1),
          read_only=True),
    Param('max_members', 'integer', MAX_MEMBERS, 'Largest ensemble accepted [members].',
          range=(1, 100000), read_only=True),
    Param('max_wind_nodes', 'integer', MAX_WIND_NODES,
          'Largest wind grid accepted [lat x lon nodes].', range=(4, 2**31 - 1),
          read_only=True),
    Param('max_grid_nodes', 'integer', _LIMITS.max_grid_nodes,
          'Largest planning grid of a job [nodes].', range=(4, 2**31 - 1), read_only=True),
    Param('max_job_mb', 'integer', _LIMITS.max_job_bytes // _MIB,
          'Largest estimated memory of a job [MiB].', range=(1, 2**20), read_only=True),
    Param('max_job_links', 'integer', _LIMITS.max_link_evaluations,
          'Largest estimated work of a job [link evaluations].', range=(1, 10**15),
          read_only=True),
    Param('executor', 'string', 'local', 'Where plans run: "local" (this process) or "dask" '
          '(the cluster at dask_scheduler).', choices=EXECUTORS, read_only=True),
    Param('dask_scheduler', 'string', '', 'Address of the Dask scheduler, tls://HOST:PORT '
          'with the dask_tls_* files, or tcp://HOST:PORT on loopback (executor "dask").',
          read_only=True),
    Param('dask_tls_ca', 'string', '', "The Dask cluster's CA (PEM), for a tls:// scheduler.",
          read_only=True),
    Param('dask_tls_cert', 'string', '', "This client's certificate (PEM) on the Dask "
          'cluster.', read_only=True),
    Param('dask_tls_key', 'string', '', "This client's private key (PEM, mode 600) on the "
          'Dask cluster.', read_only=True),
    Param('dask_allow_plain_tcp', 'bool', False, 'Take a tcp:// Dask scheduler off loopback: '
          'whoever reaches it runs code in this node (Dask moves pickles).', read_only=True),
    Param('dask_timeout_s', 'double', 10.0, 'How long to try to reach the Dask scheduler at '
          'start [s].', range=(MIN_TIMEOUT_S, MAX_TIMEOUT_S), read_only=True),
    Param('dask_job_timeout_s', 'double', 300.0, 'Longest a job may wait on the Dask cluster '
          'for its answer; then it is planned locally (dask_fallback) or answered with an '
          'error, and a late answer is dropped [s].', range=(1.0, 86400.0), read_only=True),
    Param('dask_fallback', 'bool', True, 'Plan locally when the Dask scheduler cannot be '
          'reached (true), or exit at start (false).', read_only=True),
    Param('state_file', 'string', '', 'Journal of standing and unanswered requests, so they '
          'survive a restart (a JSON file; ~ and $VARIABLES expanded, its folder made); '
          'empty: none (the shipped parameters files set one).', read_only=True),
)
def _aircraft_problem(code: str) -> str | None:
    if not code:
        return None
    from interval_planner.aircraft import AircraftError, aircraft
    try:
        aircraft(code)
    except AircraftError as exc:
        return str(exc)
    return None


#: The defaults of a request's 3-D fields (docs/contracts.md#3-d-plans-planrequest-version-3-
#: trajectoryinterval-version-2); an empty or 0 value leaves the field to the flight planner.
FLIGHT_PARAMETERS: tuple[Param, ...] = (
    Param('aircraft', 'string', '', 'Aircraft type of requests that name none (an ICAO '
          'designator OpenAP knows, e.g. A359): set, every request is planned in 3-D; empty: '
          'none (a request is 3-D with a 3-D field of its own, or on a forecast of several '
          'levels).', check=_aircraft_problem),
    Param('mach', 'double', 0.0, "Mach of 3-D requests that give none; 0: the type's cruise "
          'Mach.', range=(0.0, 5.0)),
    Param('mass_kg', 'double', 0.0, 'Initial mass of 3-D requests that give none [kg]; 0: '
          "0.85 of the type's MTOW.", range=(0.0, 1e6)),
    Param('objective', 'string', 'time', 'Objective of 3-D requests that give none: time, '
          'fuel or cost (fuel + cost index x time).', choices=('time', 'fuel', 'cost')),
    Param('cost_index_kg_per_min', 'double', 0.0, 'Cost index of 3-D requests that give '
          'none [kg of fuel per minute].', range=(0.0, 1e5)),
    Param('fl_min', 'integer', 0, "Lowest flight level of 3-D requests that give none; 0: "
          "the lowest multiple of 10 at or above the forecast's lowest level and, with an "
          "aircraft, the fuel table's floor FL197 (FL200 at least).", range=(0, 990)),
    Param('fl_max', 'integer', 0, "Highest flight level of 3-D requests that give none; 0: "
          "the forecast's highest below the type's ceiling.", range=(0, 990)),
    Param('fl_step', 'integer', 20, 'Spacing of the flight levels of 3-D requests that give '
          'none [FL].', range=(1, 990)),
    Param('level_rule', 'string', 'any', 'Levels 3-D requests that give no rule may fly: any, '
          'or semicircular (eastbound odd thousands of feet, westbound even).',
          choices=('any', 'semicircular')),
)
PARAMETERS = (*SETTING_PARAMETERS, *OTHER_PARAMETERS, *FLIGHT_PARAMETERS)


def flight_defaults(values: Mapping[str, Any]) -> FlightDefaults:
    """The 3-D defaults of requests from the parameters' current ``values`` (by name)."""
    def given(name: str) -> Any:
        value = values[name]
        return None if value in ('', 0, 0.0) else value

    return FlightDefaults(given('aircraft'), given('mach'), given('mass_kg'),
                          values['objective'], values['cost_index_kg_per_min'],
                          given('fl_min'), given('fl_max'), values['fl_step'],
                          values['level_rule'])


def start_limits(values: Mapping[str, Any]) -> Limits:
    """The scheduler's limits from the start values of the parameters."""
    return Limits(max_members=values['max_members'], max_wind_nodes=values['max_wind_nodes'],
                  max_grid_nodes=values['max_grid_nodes'],
                  max_job_bytes=values['max_job_mb'] * _MIB,
                  max_link_evaluations=values['max_job_links'],
                  max_standing=values['max_standing_requests'],
                  max_pending=values['max_standing_requests'])


def request_config(values: Mapping[str, Any], request: PlanRequest) -> PlannerConfig:
    """The planner configuration of ``request``: the settings' current ``values`` (by name),
    with the request's own airspeed and ground-speed model where it has them."""
    config = PlannerConfig(**config_kwargs({s.name: values[s.name] for s in SETTINGS}))
    return dataclasses.replace(
        config, tas_mps=request.tas_mps if request.tas_mps is not None else config.tas_mps,
        ground_speed=request.ground_speed or config.ground_speed)
