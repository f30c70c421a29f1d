"""Airports: an ICAO or IATA code, or a ``lat,lon`` text, as a position; the one resolver of
``plan``, the PlanRequest intake and the fleet.

Codes resolve through the ``airportsdata`` package (never a hand-typed table): a code of 3
letters is IATA (``JFK``), one of 4 letters or digits ICAO (``KJFK``); any case. A text with
a comma is a position in degrees (latitude -90..90, longitude -180..360). Every refusal is one
:class:`~interval_planner.errors.ParameterError` line naming the value and what is expected;
an unknown code also names the ``airportsdata`` version that does not hold it.
"""

from __future__ import annotations

import math
import re
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from interval_planner.errors import ParameterError

__all__ = ['Endpoint', 'airports', 'airports_version', 'code_kind', 'resolve_airport',
           'resolve_endpoint']

#: What each kind of code looks like (upper case): IATA 3 letters, ICAO 4 letters or digits.
CODE_FORMS = {'IATA': re.compile(r'^[A-Z]{3}$'), 'ICAO': re.compile(r'^[A-Z0-9]{4}$')}
#: What the errors say a code is.
EXPECTED = ('an airport code (IATA: 3 letters, e.g. JFK; ICAO: 4 letters or digits, e.g. '
            'KJFK) or lat,lon in degrees')

_tables: dict[str, Mapping[str, Mapping[str, Any]]] = {}
_lock = threading.Lock()

Table = Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class Endpoint:
    """A route's end: its position [deg], and the airport code it was given as (upper case;
    None for a position)."""

    position_deg: tuple[float, float]
    code: str | None = None


def airports(kind: str = 'ICAO') -> Table:
    """The ``airportsdata`` table of ``kind`` (``'ICAO'`` or ``'IATA'``), loaded once."""
    if kind not in CODE_FORMS:
        raise ParameterError(f'airport table {kind!r}, expected ICAO or IATA')
    with _lock:
        table = _tables.get(kind)
        if table is None:
            import airportsdata
            table = _tables[kind] = airportsdata.load(kind)  # type: ignore[arg-type]
        return table


def airports_version() -> str:
    """The version of the ``airportsdata`` package in use."""
    from importlib.metadata import version
    return version('airportsdata')


def code_kind(text: str) -> str | None:
    """``'IATA'`` or ``'ICAO'`` for a text shaped as that kind of code (any case, spaces
    around ignored), None otherwise."""
    code = text.strip().upper()
    for kind, form in CODE_FORMS.items():
        if form.match(code):
            return kind
    return None


def _position(value: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in value.split(','))
    except ValueError:
        raise ParameterError(f'{value!r} is no lat,lon in degrees') from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90
            and -180 <= lon <= 360):
        raise ParameterError(f'{value!r}: expected latitude -90..90 and longitude '
                             '-180..360 deg')
    return lat, lon


def resolve_endpoint(text: str, table: Table | None = None) -> Endpoint:
    """The :class:`Endpoint` of an airport code or a ``lat,lon`` text.

    Parameters
    ----------
    text : str
        ``KJFK``, ``jfk``, ``40.64,-73.78``.
    table : mapping, optional
        Code -> ``{'lat', 'lon', ...}`` used for codes of either kind instead of
        ``airportsdata`` (tests).

    Raises
    ------
    ParameterError
        An empty text, one that is no code nor position, an unknown code, or a position
        outside latitude -90..90 and longitude -180..360.
    """
    if not isinstance(text, str):
        raise ParameterError(f'{text!r}: expected {EXPECTED}')
    value = text.strip()
    if not value:
        raise ParameterError(f'{text!r} is empty, expected {EXPECTED}')
    if ',' in value:
        return Endpoint(_position(value))
    code = value.upper()
    kind = code_kind(code)
    if kind is None:
        raise ParameterError(f'{value[:40]!r}: expected {EXPECTED}')
    entry = (airports(kind) if table is None else table).get(code)
    if entry is None:
        raise ParameterError(f'unknown airport {code!r} (a {len(code)}-character code is '
                             f'{kind}; not in airportsdata {airports_version()})')
    return Endpoint((float(entry['lat']), float(entry['lon'])), code)


def resolve_airport(text: str, table: Table | None = None) -> tuple[float, float]:
    """(lat, lon) [deg] of an airport code or a ``lat,lon`` text (:func:`resolve_endpoint`)."""
    return resolve_endpoint(text, table).position_deg
