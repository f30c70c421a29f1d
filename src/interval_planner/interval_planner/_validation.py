"""Input checks shared by the planner's entry points."""

from __future__ import annotations

import math

from interval_planner.errors import ParameterError


def check_position(position, what: str) -> tuple[float, float]:
    """Return ``position`` as a finite (lat, lon) [deg] pair, or raise ParameterError."""
    try:
        lat, lon = (float(v) for v in position)
    except (TypeError, ValueError):
        raise ParameterError(f'{what}={position!r}, expected (lat, lon) in degrees') from None
    if not (math.isfinite(lat) and math.isfinite(lon)) or not -90.0 <= lat <= 90.0:
        raise ParameterError(
            f'{what}=({lat}, {lon}), expected a finite latitude in -90..90 and longitude')
    return lat, lon
