"""WindIntervals <-> the msgs_json WindIntervalGrid document.

Version 2 (written) carries the time axis: ``valid_times`` and arrays of shape [times, lat,
lon], and each step's ``provenance`` (run and step) where it is known; version 1 documents
(one valid time, [lat, lon]) are still read, as frozen (one-step) intervals.
"""

from __future__ import annotations

import time

from grey_quant.quantify import QuantError, WindIntervals
from msgs_json import MessageError, pack_array, time_from_json, time_to_json, unpack_array

__all__ = ['doc_to_intervals', 'intervals_to_doc']

SCHEMA = 'msgs_json/WindIntervalGrid'

#: The arrays of a document, and how each is rounded to float32 (an interval never shrinks).
_ARRAYS = {'east_lo_mps': 'down', 'east_hi_mps': 'up', 'north_lo_mps': 'down',
           'north_hi_mps': 'up', 'east_mean_mps': 'nearest', 'north_mean_mps': 'nearest'}


def intervals_to_doc(intervals: WindIntervals, stamp_ns: int | None = None) -> dict:
    """The WindIntervalGrid document (version 2) of every step; lower ends rounded down and
    upper ends up to float32."""
    iv = intervals
    doc: dict = {
        'schema': SCHEMA, 'version': 2,
        'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
        'forecast_id': iv.forecast_id or 'unnamed',
        'method': iv.method, 'c': iv.c, 'n_members': iv.n_members,
        'valid_time': time_to_json(iv.valid_time),
        'valid_times': [time_to_json(t) for t in iv.valid_times],
        'level_pa': iv.level_pa,
        **({'provenance': [dict(p) for p in iv.provenance]} if iv.provenance else {}),
        'lat_deg': [float(v) for v in iv.lat_deg],
        'lon_deg': [float(v) for v in iv.lon_deg],
    }
    for name, rounding in _ARRAYS.items():
        doc[name] = pack_array(getattr(iv, name), rounding)
    return doc


def doc_to_intervals(doc: dict) -> WindIntervals:
    """The WindIntervals of a decoded WindIntervalGrid document (version 1: one step).

    Parameters
    ----------
    doc : dict
        A document that passed ``msgs_json.decode(text, 'msgs_json/WindIntervalGrid')``.

    Returns
    -------
    WindIntervals
        Checked as all intervals are (axes, ranges, spacing, winds, lo <= mean <=
        hi, c), valid times strictly increasing with ``valid_time`` the first.

    Raises
    ------
    MessageError
        The only error: the arrays do not match the axes and times, or the fields are not
        valid intervals (the message names the field, what it holds and what is expected).
    """
    try:
        grid = (len(doc['lat_deg']), len(doc['lon_deg']))
        shape: tuple[int, ...] = grid
        if doc['version'] == 1:
            times = [doc['valid_time']]
        else:
            times = doc['valid_times']
            if times[0] != doc['valid_time']:
                raise MessageError(f"valid_time {doc['valid_time']!r} is not the first of "
                                   f'valid_times ({times[0]!r})')
            shape = (len(times), *grid)
        arrays = {name: unpack_array(doc[name], name, shape).reshape(len(times), *grid)
                  for name in _ARRAYS}
        return WindIntervals(doc['lat_deg'], doc['lon_deg'], **arrays, method=doc['method'],
                             c=doc['c'], n_members=doc['n_members'],
                             valid_times=tuple(time_from_json(when) for when in times),
                             level_pa=doc['level_pa'], forecast_id=doc['forecast_id'],
                             provenance=tuple(dict(p) for p in doc.get('provenance', ())))
    except (MessageError, QuantError) as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    except KeyError as exc:
        raise MessageError(f'{SCHEMA}: field {exc} is missing') from None
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise MessageError(f'{SCHEMA}: not a {SCHEMA} document ({exc})') from None

