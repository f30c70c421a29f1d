"""Times, once for the whole project: the one ISO 8601 parser, how times are printed, and the
one rule of time that says from when a request is planned.

The parser (:func:`parse_time`): ISO 8601 text or a datetime; a time without a zone is UTC;
the result is timezone-aware, in UTC. A time that is no time, or that a datetime cannot hold
in UTC (``9999-12-31T23:59-23:59``), is refused with the text and the expected form.

The rule of time (:func:`departure_for`):

- a forecast of one valid time is planned as the paper does, on that frozen wind; a
  departure is recorded (it dates the waypoints), never checked against the valid time;
- a forecast of several valid times is planned in time from the departure, by default its
  first valid time; a departure outside first .. last valid time is refused with the range
  the forecast covers (:func:`departure_outside`).

The planner node, ``plan``, ``fleet`` and the Dask workers all apply it through
:func:`interval_planner.jobs.prepare`, so the same departure gets the same answer and the
same refusal text everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from datetime import UTC, datetime

from wind_ingest.errors import EnsembleError

__all__ = ['EXAMPLE', 'departure_for', 'departure_outside', 'iso_z', 'parse_time',
           'times_listing']

#: The form every time is written in, shown in error messages.
EXAMPLE = '2016-01-09T03:00Z'


def parse_time(value: datetime | str, what: str = 'time') -> datetime:
    """A timezone-aware UTC datetime from ISO 8601 text or a datetime (no zone: UTC).

    Parameters
    ----------
    value : datetime or str
        ``2016-01-09T03:00Z``, ``2016-01-09T04:00+01:00``, ``2016-01-09 03:00`` (UTC).
    what : str
        What the time is (``'departure'``, ``'valid time'``): it starts the error message.

    Raises
    ------
    EnsembleError
        Not a time, or out of what a datetime holds in UTC; the message names the value and
        the expected form.
    """
    if isinstance(value, str):
        text = value.strip()
        try:
            value = datetime.fromisoformat(text)
        except ValueError:
            raise EnsembleError(f'{what} {text[:64]!r}, expected ISO 8601 such as '
                                f'{EXAMPLE}') from None
    if not isinstance(value, datetime):
        raise EnsembleError(f'{what} {value!r}, expected a datetime or ISO 8601 text such as '
                            f'{EXAMPLE}')
    if value.tzinfo is None:
        return value.replace(tzinfo=UTC)
    try:
        return value.astimezone(UTC)
    except OverflowError:
        raise EnsembleError(f'{what} {value.isoformat()!r} is out of range, expected a time '
                            'between years 1 and 9999 in UTC') from None


def departure_for(valid_times: Sequence[datetime | None], departure: datetime | None,
                  forecast_id: str | None = None) -> datetime | None:
    """The departure a plan on a forecast of these valid times is made from (the module's
    rule): ``departure`` as given for one valid time, else the first valid time by default.

    Raises
    ------
    EnsembleError
        A departure outside a forecast of several valid times (:func:`departure_outside`).
    """
    if len(valid_times) <= 1:
        return departure
    if departure is None:
        if valid_times[0] is None:
            raise EnsembleError('the forecast has no valid time; give a departure')
        return valid_times[0]
    problem = departure_outside(valid_times, departure, forecast_id)
    if problem is not None:
        raise EnsembleError(problem)
    return departure


def departure_outside(valid_times: Sequence[datetime | None], departure: datetime,
                      forecast_id: str | None = None) -> str | None:
    """Why ``departure`` lies outside a forecast of these valid times, naming the range it
    covers (None: inside, first and last valid time included)."""
    first, last = valid_times[0], valid_times[-1]
    if first is not None and last is not None and first <= departure <= last:
        return None
    name = f' {forecast_id}' if forecast_id else ''
    span = (f'which covers {iso_z(first)} .. {iso_z(last)}' if first and last
            else 'which has no valid time')
    return f'departure {iso_z(departure)} outside the forecast{name}, {span}'


def iso_z(when: datetime | None) -> str:
    """A time as ``2016-01-09T00:00Z`` (UTC, minutes; seconds where there are any)."""
    if when is None:
        return 'none'
    utc = when.astimezone(UTC) if when.tzinfo else when
    return utc.strftime('%Y-%m-%dT%H:%M:%SZ' if utc.second else '%Y-%m-%dT%H:%MZ')


def times_listing(times: Sequence[datetime | None], most: int = 6) -> str:
    """``t0, t1, ...`` of valid times (:func:`iso_z`); the first and last few of long lists."""
    shown = [iso_z(t) for t in times]
    if len(shown) > most:
        shown = [*shown[:most - 2], '...', *shown[-2:]]
    return ', '.join(shown)
