"""3-D plan documents for the output tests (GeoJSON, KML, Foxglove), and what their altitudes
must be, worked out by hand.

:func:`plan_doc_3d` plans an A359 at minimum time on the synthetic jet at three levels
(300, 250, 200 hPa: FL300..FL390 every 2000 ft) on a coarse grid, members included, and
returns the TrajectoryInterval document (version 2) as it goes over the wire. On the paper's
North Atlantic case the lower and mean-wind paths climb from FL310 to FL330 on the way, so
their altitudes change along the path.
"""

from __future__ import annotations

import copy

import numpy as np

from grey_quant.quantify import quantify_stack
from interval_planner.flight_cli import synthetic_stack
from interval_planner.jobs import plan_request
from interval_planner.planner import PlannerConfig
from interval_planner.wire import PlanRequest, result_to_doc
from msgs_json import decode, encode
from wind_ingest import SyntheticJet

PATHS = ('lower', 'upper', 'mean', 'no_wind')
#: The per-node vertical profile of a 3-D plan's path.
PROFILE_KEYS = ('flight_level', 'altitude_m', 'fuel_kg', 'tas_mps', 'mach')
#: International foot [m] (exact, by definition).
M_PER_FT = 0.3048
#: The documents round altitude_m to 0.1 m: within this of FL x 100 ft [m].
ALTITUDE_ROUNDING_M = 0.05 + 1e-9


def fl_altitude_m(flight_level):
    """The ISA pressure altitude [m] of flight levels: FL x 100 ft, by hand."""
    return np.asarray(flight_level, dtype=float) * 100.0 * M_PER_FT


def plan_doc_3d(origin, destination, jet: SyntheticJet | None = None,
                config: PlannerConfig | None = None, request_id: str = 'plan-3d') -> dict:
    """The decoded document of an A359 time-optimal 3-D plan, members included."""
    jet = jet if jet is not None else SyntheticJet(n_members=4)
    config = config if config is not None else PlannerConfig(dlat_deg=0.5, dlon_deg=1.0,
                                                             fanout=4)
    stack = synthetic_stack(jet)
    request = PlanRequest(request_id, tuple(map(float, origin)),
                          tuple(map(float, destination)), aircraft='A359', objective='time',
                          members=True)
    result = plan_request(request, quantify_stack(stack), config, ensemble=stack)
    return decode(encode(result_to_doc(result, 'outputs-3d-test')))


def without_profile(doc: dict) -> dict:
    """The document with the vertical profile taken off every path: the same paths as a
    2-D plan's."""
    flat = copy.deepcopy(doc)
    for path in [flat[n] for n in PATHS] + flat.get('members', []):
        for key in PROFILE_KEYS:
            path.pop(key, None)
    return flat
