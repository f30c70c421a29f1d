"""Plan requests and results <-> the msgs_json PlanRequest and TrajectoryInterval documents."""

from __future__ import annotations

import time
from dataclasses import dataclass

from interval_planner.planner import TrajectoryInterval
from msgs_json import time_to_json

__all__ = ['PlanRequest', 'error_doc', 'forecast_info', 'request_from_doc', 'request_to_doc',
           'result_to_doc']


@dataclass(frozen=True)
class PlanRequest:
    """One request; ``tas_mps`` and ``members`` of None take the planner's defaults."""

    request_id: str
    origin_deg: tuple[float, float]
    destination_deg: tuple[float, float]
    tas_mps: float | None = None
    members: bool | None = None
    #: Re-plan whenever new intervals arrive.
    standing: bool = True
    #: Ground-speed model ('paper' or 'triangle'); None: the planner's default.
    ground_speed: str | None = None


def request_from_doc(doc: dict) -> PlanRequest:
    """The PlanRequest of a decoded PlanRequest document."""
    return PlanRequest(doc['request_id'], tuple(doc['origin_deg']),
                       tuple(doc['destination_deg']), doc.get('tas_mps'), doc.get('members'),
                       doc.get('standing', True), doc.get('ground_speed'))


def request_to_doc(request: PlanRequest, stamp_ns: int | None = None) -> dict:
    doc = {'schema': 'msgs_json/PlanRequest', 'version': 1,
           'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
           'request_id': request.request_id,
           'origin_deg': [float(v) for v in request.origin_deg],
           'destination_deg': [float(v) for v in request.destination_deg],
           'standing': request.standing}
    if request.tas_mps is not None:
        doc['tas_mps'] = float(request.tas_mps)
    if request.members is not None:
        doc['members'] = bool(request.members)
    if request.ground_speed is not None:
        doc['ground_speed'] = request.ground_speed
    return doc


def _header(request_id: str, forecast_id: str, status: str) -> dict:
    return {'schema': 'msgs_json/TrajectoryInterval', 'version': 1, 'stamp_ns': time.time_ns(),
            'request_id': request_id, 'forecast_id': forecast_id or 'unnamed',
            'status': status}


def result_to_doc(result: TrajectoryInterval, request_id: str, forecast: dict | None = None,
                  compute_s: float | None = None) -> dict:
    """The TrajectoryInterval document of a plan."""
    doc = _header(request_id, result.settings.get('forecast_id', ''), 'ok')
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        doc[name] = getattr(result, name).to_dict()
    if result.members is not None:
        doc['members'] = [{**p.to_dict(), 'member': i} for i, p in enumerate(result.members)]
        inside, total = result.coverage
        doc['coverage'] = {'members_inside': inside, 'members': total}
    doc['settings'] = result.settings
    if forecast is not None:
        doc['forecast'] = forecast
    if compute_s is not None:
        doc['compute_s'] = float(compute_s)
    return doc


def error_doc(request_id: str, forecast_id: str, message: str) -> dict:
    """The TrajectoryInterval document of a request that could not be planned."""
    return {**_header(request_id, forecast_id, 'error'), 'error': message}


def forecast_info(ensemble_or_intervals) -> dict:
    """Provenance of the winds for a result's ``forecast`` field."""
    x = ensemble_or_intervals
    return {'forecast_id': x.forecast_id,
            'source': getattr(x, 'source', None),
            'valid_time': time_to_json(x.valid_time),
            'level_pa': x.level_pa, 'n_members': x.n_members}
