"""WindIntervals <-> the msgs_json WindIntervalGrid document.

Version 2 (written) carries the time axis: ``valid_times`` and arrays of shape [times, lat,
lon], and each step's ``provenance`` (run and step) where it is known; version 1 documents
(one valid time, [lat, lon]) are still read, as frozen (one-step) intervals.

Version 3 carries a level axis: the intervals of a stack of pressure levels (each level
quantified on its own, :func:`grey_quant.quantify.quantify_stack`), ``levels_pa`` (pressure
descending) and arrays of shape [levels, times, lat, lon], and the members' mean air
temperature where the levels have one (``temperature_k`` over ``temperature_levels_pa``).
:func:`stack_to_doc` writes it for several levels or a temperature (one level without
temperature stays version 2); :func:`doc_to_stack` reads every version.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from grey_quant.quantify import QuantError, WindIntervals
from msgs_json import (
    MessageError,
    one_level,
    pack_array,
    time_from_json,
    time_to_json,
    unpack_array,
    valid_times_of,
)
from wind_ingest.errors import EnsembleError
from wind_ingest.levels import check_stack, stack_id
from wind_ingest.wire import LEVELS_VERSION, levels_array, temperature_levels

__all__ = ['doc_to_intervals', 'doc_to_stack', 'intervals_to_doc', 'stack_to_doc']

SCHEMA = 'msgs_json/WindIntervalGrid'

#: The arrays of a document, and how each is rounded to float32 (an interval never shrinks).
_ARRAYS = {'east_lo_mps': 'down', 'east_hi_mps': 'up', 'north_lo_mps': 'down',
           'north_hi_mps': 'up', 'east_mean_mps': 'nearest', 'north_mean_mps': 'nearest'}


def intervals_to_doc(intervals: WindIntervals, stamp_ns: int | None = None) -> dict:
    """The WindIntervalGrid document of every step (version 2, or where the intervals have a
    temperature version 3 of one level); lower ends rounded down and upper ends up to
    float32."""
    if intervals.temperature_k is not None:
        return stack_to_doc((intervals,), stamp_ns)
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


def stack_to_doc(stack: Sequence[WindIntervals], stamp_ns: int | None = None) -> dict:
    """The WindIntervalGrid document of the intervals of a stack of pressure levels:
    version 3 with its level axis (a one-level stack without temperature: version 2).
    Lower ends rounded down and upper ends up to float32; the forecast id as the
    ensemble's (:func:`wind_ingest.wire.stack_to_doc`).

    Raises
    ------
    MessageError
        A stack that :func:`wind_ingest.levels.check_stack` refuses, or whose levels were
        quantified otherwise (method, c) or have other provenance.
    """
    try:
        stack = check_stack(stack)
    except (EnsembleError, QuantError) as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    if len(stack) == 1 and stack[0].temperature_k is None:
        return intervals_to_doc(stack[0], stamp_ns)
    first = stack[0]
    for k, iv in enumerate(stack[1:], start=1):
        for name in ('method', 'c', 'provenance'):
            if getattr(iv, name) != getattr(first, name):
                raise MessageError(f'{SCHEMA}: level {k} of the stack has {name} '
                                   f'{getattr(iv, name)!r}, level 0 {getattr(first, name)!r}: '
                                   'the levels of one document share it')
    ids = [iv.forecast_id or 'unnamed' for iv in stack]
    levels_pa = [iv.level_pa for iv in stack]
    own = stack_id(ids, levels_pa)
    warm = [iv for iv in stack if iv.temperature_k is not None]
    doc: dict = {
        'schema': SCHEMA, 'version': LEVELS_VERSION,
        'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
        'forecast_id': own, 'method': first.method, 'c': first.c,
        'n_members': first.n_members,
        'valid_time': time_to_json(first.valid_time),
        'valid_times': [time_to_json(t) for t in first.valid_times],
        'levels_pa': levels_pa,
        **({'level_forecast_ids': ids} if any(i != own for i in ids) else {}),
        **({'provenance': [dict(p) for p in first.provenance]} if first.provenance else {}),
        'lat_deg': [float(v) for v in first.lat_deg],
        'lon_deg': [float(v) for v in first.lon_deg],
    }
    for name, rounding in _ARRAYS.items():
        # float64 across levels: the rounding towards an end needs the exact values
        doc[name] = pack_array(np.stack([getattr(iv, name) for iv in stack]), rounding)
    if warm:
        doc['temperature_levels_pa'] = [iv.level_pa for iv in warm]
        doc['temperature_k'] = pack_array(levels_array([iv.temperature_k for iv in warm]))
    return doc


def doc_to_stack(doc: dict) -> tuple[WindIntervals, ...]:
    """The intervals of each pressure level of a decoded WindIntervalGrid document: version
    3 one per level, pressure descending (versions 1 and 2: one level).

    Raises
    ------
    MessageError
        The only error: as :func:`doc_to_intervals`, and for levels that are no stack,
        temperature levels that are not levels of the document, arrays without the level
        axis.
    """
    if doc.get('version') != LEVELS_VERSION:
        return (doc_to_intervals(doc),)
    try:
        levels = list(doc['levels_pa'])
        grid = (len(doc['lat_deg']), len(doc['lon_deg']))
        times = valid_times_of(doc)
        per_level = (len(times), *grid)
        arrays = {name: unpack_array(doc[name], name, (len(levels), *per_level))
                  for name in _ARRAYS}
        temperature = temperature_levels(doc, levels, per_level)
        ids = doc.get('level_forecast_ids') or [doc['forecast_id']] * len(levels)
        if len(ids) != len(levels):
            raise MessageError(f'level_forecast_ids holds {len(ids)} ids for {len(levels)} '
                               'levels, expected one per level')
        valid_times = tuple(time_from_json(when) for when in times)
        provenance = tuple(dict(p) for p in doc.get('provenance', ()))
        stack = tuple(WindIntervals(
            doc['lat_deg'], doc['lon_deg'], **{name: a[k] for name, a in arrays.items()},
            method=doc['method'], c=doc['c'], n_members=doc['n_members'],
            valid_times=valid_times, level_pa=level, forecast_id=ids[k],
            provenance=provenance, temperature_k=temperature.get(k))
            for k, level in enumerate(levels))
        return check_stack(stack)
    except (MessageError, QuantError, EnsembleError) as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    except KeyError as exc:
        raise MessageError(f'{SCHEMA}: field {exc} is missing') from None
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise MessageError(f'{SCHEMA}: not a {SCHEMA} document ({exc})') from None


def doc_to_intervals(doc: dict) -> WindIntervals:
    """The WindIntervals of a decoded WindIntervalGrid document (version 1: one step;
    version 3: of one level, see :func:`doc_to_stack`).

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
    if doc.get('version') == LEVELS_VERSION:
        return one_level(doc_to_stack(doc), SCHEMA, doc['levels_pa'])
    try:
        grid = (len(doc['lat_deg']), len(doc['lon_deg']))
        shape: tuple[int, ...] = grid
        if doc['version'] == 1:
            times = [doc['valid_time']]
        else:
            times = valid_times_of(doc)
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

