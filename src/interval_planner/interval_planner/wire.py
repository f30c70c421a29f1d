"""Plan requests and results <-> the msgs_json PlanRequest and TrajectoryInterval documents."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from datetime import datetime
from numbers import Real
from typing import Any

import numpy as np

from grey_quant import WindIntervals
from interval_planner._validation import check_position
from interval_planner.airports import Endpoint, code_kind, resolve_endpoint
from interval_planner.errors import ParameterError
from interval_planner.paths import PROFILE_FIELDS
from interval_planner.planner import GROUND_SPEED_MODELS, TrajectoryInterval
from msgs_json import SCHEMA_VERSIONS, MessageError, encode, time_to_json
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.times import parse_time

__all__ = ['PATH_RULES', 'PlanRequest', 'encode_result', 'error_doc', 'forecast_info',
           'parse_departure', 'request_from_doc', 'request_to_doc', 'result_to_doc']

REQUEST_SCHEMA = 'msgs_json/PlanRequest'
RESULT_SCHEMA = 'msgs_json/TrajectoryInterval'
#: The PlanRequest fields of a 3-D plan (version 3 of the document), and their types.
FLIGHT_FIELDS: dict[str, type] = {
    'aircraft': str, 'mach': float, 'mass_kg': float, 'objective': str,
    'cost_index_kg_per_min': float, 'fl_min': int, 'fl_max': int, 'fl_step': int,
    'level_rule': str}
#: The PlanRequest version without them (written for a 2-D request, which older planners
#: read), and the TrajectoryInterval version without a vertical profile (a 2-D plan's).
REQUEST_VERSION_2D = 2
RESULT_VERSION_2D = 1


@dataclass(frozen=True)
class PlanRequest:
    """One request; ``tas_mps`` and ``members`` of None take the planner's defaults.

    Raises
    ------
    ParameterError
        On building it: an empty ``request_id``, an origin or destination outside latitudes
        -90..90 and longitudes -180..360 [deg], a TAS that is no finite number, an unknown
        ground-speed model, a departure that is no timezone-aware datetime, an airport code
        that is no IATA (3 letters) or ICAO (4 letters or digits) code. The TAS range is
        :class:`PlannerConfig`'s to check, the departure's the forecast's.

    ``origin_code`` and ``destination_code`` say that an end was given as an airport code
    (:func:`from_ends` resolves it; its position is then the code's): the document carries
    the code instead of the position, and the result echoes it.
    """

    request_id: str
    origin_deg: tuple[float, float]
    destination_deg: tuple[float, float]
    #: True airspeed [m/s]; None: the planner's default.
    tas_mps: float | None = None
    members: bool | None = None
    #: Re-plan whenever new intervals arrive.
    standing: bool = True
    #: Ground-speed model ('paper' or 'triangle'); None: the planner's default.
    ground_speed: str | None = None
    #: Departure (timezone-aware): a forecast of several valid times is planned in time
    #: from it; None: the planner's default departure, else the forecast's first time.
    departure_time: datetime | None = None
    #: The airport codes the ends were given as (upper case), or None: a position.
    origin_code: str | None = None
    destination_code: str | None = None
    #: A 3-D plan (:mod:`interval_planner.flight`, on a forecast of several levels), asked
    #: for by any of these; None: the planner's default. Checked by
    #: :class:`interval_planner.flight.FlightSpec` when planned (here only their types).
    #: The aircraft type (ICAO designator), its Mach, its initial mass [kg].
    aircraft: str | None = None
    mach: float | None = None
    mass_kg: float | None = None
    #: 'time', 'fuel' or 'cost', and the cost index of 'cost' [kg of fuel per minute].
    objective: str | None = None
    cost_index_kg_per_min: float | None = None
    #: The flight levels planned on: lowest, highest, spacing [FL], and the level rule
    #: ('any' or 'semicircular').
    fl_min: int | None = None
    fl_max: int | None = None
    fl_step: int | None = None
    level_rule: str | None = None

    @classmethod
    def from_ends(cls, request_id: str, origin: str | Endpoint | tuple[float, float],
                  destination: str | Endpoint | tuple[float, float],
                  **fields: Any) -> PlanRequest:
        """A request whose ends are each an airport code or ``lat,lon`` text
        (:func:`interval_planner.airports.resolve_endpoint`), an Endpoint, or a position.

        Raises
        ------
        ParameterError
            An end that is no code or position, an unknown code, or what the constructor
            refuses.
        """
        ends = [resolve_endpoint(e) if isinstance(e, str) else e if isinstance(e, Endpoint)
                else Endpoint(tuple(e))  # type: ignore[arg-type]  # PlanRequest checks it
                for e in (origin, destination)]
        return cls(request_id, ends[0].position_deg, ends[1].position_deg, **fields,
                   origin_code=ends[0].code, destination_code=ends[1].code)

    def __post_init__(self):
        if not isinstance(self.request_id, str) or not self.request_id:
            raise ParameterError(f'request_id={self.request_id!r}, expected a non-empty str')
        for name in ('origin_deg', 'destination_deg'):
            object.__setattr__(self, name, check_position(getattr(self, name), name))
        tas = self.tas_mps
        if tas is not None and (isinstance(tas, bool) or not isinstance(tas, Real)
                                or not math.isfinite(tas)):
            raise ParameterError(f'tas_mps={tas!r}, expected None or a finite speed in m/s')
        for name in ('members', 'standing'):
            value = getattr(self, name)
            if not isinstance(value, bool) and not (name == 'members' and value is None):
                raise ParameterError(f'{name}={value!r}, expected a bool')
        if self.ground_speed is not None and self.ground_speed not in GROUND_SPEED_MODELS:
            raise ParameterError(f'ground_speed={self.ground_speed!r}, expected None or one of '
                                 f'{", ".join(GROUND_SPEED_MODELS)}')
        when = self.departure_time
        if when is not None and (not isinstance(when, datetime) or when.tzinfo is None):
            raise ParameterError(f'departure_time={when!r}, expected None or a timezone-aware '
                                 'datetime')
        for name in ('origin_code', 'destination_code'):
            code = getattr(self, name)
            if code is None:
                continue
            if not isinstance(code, str) or code_kind(code) is None:
                raise ParameterError(f'{name}={code!r}, expected None or an airport code (IATA: '
                                     '3 letters; ICAO: 4 letters or digits)')
            object.__setattr__(self, name, code.strip().upper())
        for name, kind in FLIGHT_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            if kind is str:
                if not isinstance(value, str) or not value.strip():
                    raise ParameterError(f'{name}={value!r}, expected None or a non-empty '
                                         'string')
            elif kind is int:
                if (isinstance(value, bool) or not isinstance(value, Real)
                        or not math.isfinite(float(value)) or float(value) % 1.0):
                    raise ParameterError(f'{name}={value!r}, expected None or a whole flight '
                                         'level')
                object.__setattr__(self, name, int(float(value)))
            elif (isinstance(value, bool) or not isinstance(value, Real)
                  or not math.isfinite(value)):
                raise ParameterError(f'{name}={value!r}, expected None or a finite number')

    @property
    def flight_fields(self) -> dict[str, Any]:
        """The 3-D fields this request sets (by name); empty: a 2-D request."""
        return {name: getattr(self, name) for name in FLIGHT_FIELDS
                if getattr(self, name) is not None}


def request_from_doc(doc: dict) -> PlanRequest:
    """The PlanRequest of a decoded PlanRequest document.

    Raises
    ------
    MessageError
        The only error: a field that is not a valid request (named, with its value).
    """
    try:
        departure = doc.get('departure_time')
        return PlanRequest.from_ends(
            doc['request_id'], _end(doc, 'origin'), _end(doc, 'destination'),
            tas_mps=doc.get('tas_mps'), members=doc.get('members'),
            standing=doc.get('standing', True), ground_speed=doc.get('ground_speed'),
            departure_time=None if departure is None else parse_departure(departure),
            **{name: doc[name] for name in FLIGHT_FIELDS if name in doc})
    except ParameterError as exc:
        raise MessageError(f'{REQUEST_SCHEMA}: {exc}') from None
    except KeyError as exc:
        raise MessageError(f'{REQUEST_SCHEMA}: field {exc} is missing') from None
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise MessageError(f'{REQUEST_SCHEMA}: not a {REQUEST_SCHEMA} document ({exc})') \
            from None


def _end(doc: dict, name: str) -> Endpoint:
    """A route's end of a request document: its airport code (version 2), resolved, or its
    position."""
    if name in doc:
        code = doc[name]
        if not isinstance(code, str) or ',' in code:
            raise ParameterError(f'{name} {code!r}: expected an airport code (IATA: 3 letters; '
                                 'ICAO: 4 letters or digits)')
        try:
            return resolve_endpoint(code)
        except ParameterError as exc:
            raise ParameterError(f'{name} {exc}') from None
    return Endpoint(tuple(doc[f'{name}_deg']))  # checked by PlanRequest


def request_to_doc(request: PlanRequest, stamp_ns: int | None = None) -> dict:
    """The PlanRequest document of a request (the version this code writes): each end as
    its airport code where it was given as one, else as its position.

    Raises
    ------
    ParameterError
        An end whose code does not resolve to its position (the reader would plan the
        code's).
    """
    version = SCHEMA_VERSIONS[REQUEST_SCHEMA] if request.flight_fields else REQUEST_VERSION_2D
    doc: dict = {'schema': REQUEST_SCHEMA, 'version': version,
                 'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
                 'request_id': request.request_id}
    for name in ('origin', 'destination'):
        code = getattr(request, f'{name}_code')
        if code is not None:
            # The reader resolves the code again: it must be this position, or the document
            # would plan another one (a request built with a code and a position that
            # disagree, or positions from another airport table).
            position = getattr(request, f'{name}_deg')
            resolved = resolve_endpoint(code).position_deg
            if not np.allclose(resolved, position, rtol=0.0, atol=1e-9):
                raise ParameterError(
                    f'{name}_code {code} is at {list(resolved)}, not {name}_deg '
                    f'{list(position)}: a request document carries an end as one or the other')
            doc[name] = code
        else:
            doc[f'{name}_deg'] = [float(v) for v in getattr(request, f'{name}_deg')]
    doc['standing'] = request.standing
    if request.tas_mps is not None:
        doc['tas_mps'] = float(request.tas_mps)
    if request.members is not None:
        doc['members'] = bool(request.members)
    if request.ground_speed is not None:
        doc['ground_speed'] = request.ground_speed
    if request.departure_time is not None:
        doc['departure_time'] = request.departure_time.isoformat()
    doc.update(request.flight_fields)
    return doc


def parse_departure(text: str) -> datetime:
    """A departure from ISO 8601 text (``2016-01-09T03:00Z``; without a zone: UTC), in UTC.

    Raises ParameterError naming the text and the expected form.
    """
    try:
        return parse_time(text, 'departure')
    except EnsembleError as exc:
        raise ParameterError(str(exc)) from None


def _header(request_id: str, forecast_id: str, status: str, version: int = RESULT_VERSION_2D
            ) -> dict:
    return {'schema': RESULT_SCHEMA, 'version': version, 'stamp_ns': time.time_ns(),
            'request_id': request_id, 'forecast_id': forecast_id or 'unnamed',
            'status': status}


def result_to_doc(result: TrajectoryInterval, request_id: str, forecast: dict | None = None,
                  compute_s: float | None = None, arrays: bool = False) -> dict:
    """The TrajectoryInterval document of a plan (``arrays``: the paths' node and time lists
    as numpy arrays, for :func:`encode_result`). A 3-D plan's paths carry their vertical
    profile (:data:`interval_planner.paths.PROFILE_FIELDS`, version 2 of the document); a
    2-D plan's document is version 1, as before."""
    doc = _header(request_id, result.settings.get('forecast_id', ''), 'ok',
                  SCHEMA_VERSIONS[RESULT_SCHEMA] if result.lower.is_3d else RESULT_VERSION_2D)
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        doc[name] = getattr(result, name).to_dict(with_times=True, arrays=arrays)
    if result.members is not None:
        doc['members'] = [{**p.to_dict(arrays=arrays), 'member': i}
                          for i, p in enumerate(result.members)]
        coverage = result.coverage
        assert coverage is not None  # members were planned
        inside, total = coverage
        doc['coverage'] = {'members_inside': inside, 'members': total}
    doc['settings'] = result.settings
    if forecast is not None:
        doc['forecast'] = forecast
    if compute_s is not None:
        doc['compute_s'] = float(compute_s)
    return doc


@dataclass(frozen=True)
class PathRules:
    """What the schema asks of a path's arrays (common.schema.json, ``path`` and
    ``position``), checked with numpy by :func:`encode_result`; a test pins them to the
    schema."""

    min_nodes: int = 2
    lat_deg: tuple[float, float] = (-90.0, 90.0)
    lon_deg: tuple[float, float] = (-180.0, 360.0)
    min_times: int = 2
    min_time_over_s: float = 0.0
    #: The ranges of a 3-D path's profile (FL, m, kg, m/s, Mach).
    profile: dict = field(default_factory=lambda: {
        'flight_level': (0, 999), 'altitude_m': (-1000.0, 30000.0),
        'fuel_kg': (0.0, 1e6), 'tas_mps': (0.0, 1000.0), 'mach': (0.0, 5.0)})


PATH_RULES = PathRules()


def encode_result(result: TrajectoryInterval, request_id: str, forecast: dict | None = None,
                  compute_s: float | None = None, extra: dict | None = None) -> str:
    """``encode(result_to_doc(...))`` (with ``extra`` fields added), the same text, a few
    times faster: the paths' nodes and times go to the writer as numpy arrays, checked here
    against the schema's rules for them (:data:`PATH_RULES`), and the schema validates the
    rest of the document on a stand-in whose paths are cut to their first two nodes.

    Raises
    ------
    MessageError
        As :func:`msgs_json.encode`, naming the path and the value out of range.
    """
    doc = result_to_doc(result, request_id, forecast, compute_s, arrays=True)
    if extra:
        doc.update(extra)
    stand_in = dict(doc)
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        stand_in[name] = _checked_path(doc[name], name)
    if 'members' in doc:
        stand_in['members'] = [_checked_path(p, f'members/{k}')
                               for k, p in enumerate(doc['members'])]
    return encode(doc, validated_as=stand_in)


def _checked_path(path: dict, where: str) -> dict:
    """Check a path's arrays against :data:`PATH_RULES`; the path with its first two nodes
    and times as lists (for the schema's other rules)."""
    nodes = path['path']
    if nodes.ndim != 2 or nodes.shape[1] != 2 or nodes.shape[0] < PATH_RULES.min_nodes:
        raise MessageError(f'{RESULT_SCHEMA}: at {where}/path: {nodes.shape[0]} nodes, expected '
                           f'at least {PATH_RULES.min_nodes} [lat, lon] pairs')
    for column, (low, high) in enumerate((PATH_RULES.lat_deg, PATH_RULES.lon_deg)):
        values = nodes[:, column]
        bad = ~((values >= low) & (values <= high))  # NaN too
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise MessageError(f'{RESULT_SCHEMA}: at {where}/path/{k}/{column}: '
                               f'{float(values[k])!r} outside {low:g}..{high:g}')
    out = {**path, 'path': nodes[:2].tolist()}
    times = path.get('time_over_s')
    if times is not None:
        low = PATH_RULES.min_time_over_s
        bad = ~((times >= low) & np.isfinite(times))
        if times.ndim != 1 or times.size < PATH_RULES.min_times:
            raise MessageError(f'{RESULT_SCHEMA}: at {where}/time_over_s: {times.size} times, '
                               f'expected at least {PATH_RULES.min_times}')
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise MessageError(f'{RESULT_SCHEMA}: at {where}/time_over_s/{k}: '
                               f'{float(times[k])!r}, expected a finite number >= {low:g}')
        out['time_over_s'] = times[:2].tolist()
    for name, _ in PROFILE_FIELDS:
        values = path.get(name)
        if values is None:
            continue
        low, high = PATH_RULES.profile[name]
        if values.shape != (nodes.shape[0],):
            raise MessageError(f'{RESULT_SCHEMA}: at {where}/{name}: {values.size} values, '
                               f'expected one per node ({nodes.shape[0]})')
        bad = ~((values >= low) & (values <= high))
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise MessageError(f'{RESULT_SCHEMA}: at {where}/{name}/{k}: {values[k]!r} '
                               f'outside {low:g}..{high:g}')
        out[name] = values[:2].tolist()
    return out


def error_doc(request_id: str, forecast_id: str, message: str) -> dict:
    """The TrajectoryInterval document of a request that could not be planned."""
    return {**_header(request_id, forecast_id, 'error'), 'error': message}


def forecast_info(winds: WindEnsemble | WindIntervals | tuple) -> dict:
    """Provenance of a forecast for a result's ``forecast`` field, with every valid time (one
    for a frozen forecast) and, where it is known, each step's ``provenance``: its valid
    time, run and step (a series of analyses: a run per step, each at step 0). A forecast
    of several levels (a tuple, one per level) is its first level's, with ``levels_pa``
    (every level's pressure) and no ``level_pa``."""
    if isinstance(winds, tuple):  # a forecast of several levels: its first, every level
        return {**forecast_info(winds[0]),
                'level_pa': winds[0].level_pa if len(winds) == 1 else None,
                'levels_pa': [level.level_pa for level in winds]}
    x = winds
    info = {'forecast_id': x.forecast_id,
            'source': getattr(x, 'source', None),
            'valid_time': time_to_json(x.valid_time),
            'level_pa': x.level_pa, 'n_members': x.n_members,
            'valid_times': [time_to_json(t) for t in winds.valid_times]}
    if x.provenance:
        info['provenance'] = [{'valid_time': time_to_json(t), **p}
                              for t, p in zip(x.valid_times, x.provenance, strict=True)]
    return info
