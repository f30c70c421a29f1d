"""WindEnsemble <-> the msgs_json EnsembleWindGrid document.

Version 2 (written) carries the time axis: ``valid_times`` and winds of shape [times,
members, lat, lon], and, where steps differ in them (a series of analyses, steps of several
runs), ``step_attributes`` (each step's run and step); version 1 documents (one valid time,
[members, lat, lon]) are still read, as a frozen (one-step) ensemble.

Version 3 carries a level axis: a stack of pressure levels (:mod:`wind_ingest.levels`),
``levels_pa`` (pressure descending) and winds of shape [levels, times, members, lat, lon],
and the air temperature where the levels have it (``temperature_k`` [levels with it, times,
members, lat, lon] with ``temperature_levels_pa`` naming them). :func:`stack_to_doc` writes
it for a stack of several levels or one with temperature (a one-level stack without
temperature stays version 2, which older readers read); :func:`doc_to_stack` reads every
version (versions 1 and 2 as a one-level stack).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from msgs_json import (
    MessageError,
    one_level,
    pack_array,
    time_from_json,
    time_to_json,
    unpack_array,
    valid_times_of,
)
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError
from wind_ingest.levels import check_stack, stack_id

__all__ = ['declared_size_problem', 'doc_to_ensemble', 'doc_to_stack', 'ensemble_to_doc',
           'stack_to_doc']

SCHEMA = 'msgs_json/EnsembleWindGrid'
#: The version with a level axis.
LEVELS_VERSION = 3


def ensemble_to_doc(ensemble: WindEnsemble, stamp_ns: int | None = None) -> dict:
    """The EnsembleWindGrid document of every step of ``ensemble`` (float32): version 2, or
    where it has a temperature (which version 2 cannot carry) version 3 of one level."""
    if ensemble.temperature_k is not None:
        return stack_to_doc((ensemble,), stamp_ns)
    return {
        'schema': SCHEMA, 'version': 2,
        'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
        'forecast_id': ensemble.forecast_id or 'unnamed',
        'source': ensemble.source,
        'valid_time': time_to_json(ensemble.valid_time),
        'valid_times': [time_to_json(t) for t in ensemble.valid_times],
        'level_pa': ensemble.level_pa,
        'attributes': _scalars(ensemble.attributes),
        **({'step_attributes': [_scalars(a) for a in ensemble.step_attributes]}
           if ensemble.step_attributes else {}),
        'lat_deg': [float(v) for v in ensemble.lat_deg],
        'lon_deg': [float(v) for v in ensemble.lon_deg],
        'east_mps': pack_array(ensemble.east_mps.astype('<f4')),
        'north_mps': pack_array(ensemble.north_mps.astype('<f4')),
    }


def stack_to_doc(stack: Sequence[WindEnsemble], stamp_ns: int | None = None) -> dict:
    """The EnsembleWindGrid document of a stack of pressure levels (float32): version 3
    with its level axis, or a one-level stack without temperature as version 2.

    The stack's ``forecast_id`` is :func:`wind_ingest.levels.stack_id` of its levels' ids
    (each level's own in ``level_forecast_ids`` where they differ from it); ``source`` is
    the first level's; ``attributes`` and ``step_attributes`` are those every level shares.

    Raises
    ------
    MessageError
        For a stack that :func:`wind_ingest.levels.check_stack` refuses.
    """
    try:
        stack = check_stack(stack)
    except EnsembleError as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    if len(stack) == 1 and stack[0].temperature_k is None:
        return ensemble_to_doc(stack[0], stamp_ns)
    first = stack[0]
    ids = [e.forecast_id or 'unnamed' for e in stack]
    levels_pa = [e.level_pa for e in stack]
    own = stack_id(ids, levels_pa)
    warm = [e for e in stack if e.temperature_k is not None]
    per_step = shared_step_attributes([e.step_attributes for e in stack])
    return {
        'schema': SCHEMA, 'version': LEVELS_VERSION,
        'stamp_ns': time.time_ns() if stamp_ns is None else int(stamp_ns),
        'forecast_id': own, 'source': first.source,
        'valid_time': time_to_json(first.valid_time),
        'valid_times': [time_to_json(t) for t in first.valid_times],
        'levels_pa': levels_pa,
        **({'level_forecast_ids': ids} if any(i != own for i in ids) else {}),
        'attributes': _scalars(shared_attributes([e.attributes for e in stack])),
        **({'step_attributes': [_scalars(a) for a in per_step]} if per_step else {}),
        'lat_deg': [float(v) for v in first.lat_deg],
        'lon_deg': [float(v) for v in first.lon_deg],
        'east_mps': pack_array(levels_array([e.east_mps for e in stack])),
        'north_mps': pack_array(levels_array([e.north_mps for e in stack])),
        **({'temperature_levels_pa': [e.level_pa for e in warm],
            'temperature_k': pack_array(levels_array([e.temperature_k for e in warm]))}
           if warm else {}),
    }


def levels_array(arrays: Sequence[np.ndarray | None]) -> np.ndarray:
    """The levels' arrays (all of one shape) as one float32 array with a leading level axis,
    filled level by level (no float64 copy of the whole)."""
    present = [a for a in arrays if a is not None]
    out = np.empty((len(present), *present[0].shape), '<f4')
    for k, values in enumerate(present):
        out[k] = values
    return out


def shared_attributes(attributes: Sequence[dict]) -> dict:
    """The items that every dict of ``attributes`` holds with the same value."""
    first = attributes[0]
    return {k: v for k, v in first.items() if all(k in a and a[k] == v for a in attributes)}


def shared_step_attributes(per_level: Sequence[tuple[dict, ...]]) -> tuple[dict, ...]:
    """Each step's attributes that every level shares (empty where none has any)."""
    if not any(per_level):
        return ()
    n_steps = max(len(s) for s in per_level)
    steps = [s or ({},) * n_steps for s in per_level]
    out = tuple(shared_attributes([s[k] for s in steps]) for k in range(n_steps))
    return out if any(out) else ()


def temperature_levels(doc: dict, levels_pa: list, shape: tuple[int, ...]
                       ) -> dict[int, np.ndarray]:
    """A version-3 document's temperature by level index: ``temperature_k`` (of ``shape``
    per level) over ``temperature_levels_pa``, each a level of ``levels_pa`` once, in its
    order; empty where the document has none."""
    t_levels = doc.get('temperature_levels_pa')
    if t_levels is None:
        return {}
    where = []
    for level in t_levels:
        if level not in levels_pa or levels_pa.index(level) in where:
            raise MessageError(f'temperature_levels_pa {t_levels}, expected levels of '
                               f'levels_pa {levels_pa}, each once')
        where.append(levels_pa.index(level))
    if where != sorted(where):
        raise MessageError(f'temperature_levels_pa {t_levels}, expected the order of levels_pa '
                           f'{levels_pa}')
    values = unpack_array(doc['temperature_k'], 'temperature_k', (len(t_levels), *shape))
    return {k: values[i] for i, k in enumerate(where)}


def _scalars(attributes: dict) -> dict:
    """The attributes a document carries: those of scalar values."""
    return {str(k): v for k, v in attributes.items() if isinstance(v, (str, int, float, bool))}


def declared_size_problem(doc: dict, max_members: int, max_wind_nodes: int) -> str | None:
    """Why a decoded EnsembleWindGrid or WindIntervalGrid document is too large for these
    limits, read from what it declares (its axes, its arrays' ``shape``, ``n_members``),
    before any array is decoded (None: within them, or nothing declared to check; the
    decoding checks the rest). The words are those of the nodes' checks on the model."""
    try:
        nodes = len(doc['lat_deg']) * len(doc['lon_deg'])
        members = doc.get('n_members')
        if members is None:  # an ensemble: members are the arrays' member axis
            shape = doc['east_mps']['shape']
            version = doc.get('version')
            members = shape[0 if version == 1 else 1 if version == 2 else 2]
    except (KeyError, IndexError, TypeError):
        return None
    if isinstance(members, int) and members > max_members:
        return f'{members} members, expected at most {max_members} (max_members)'
    if nodes > max_wind_nodes:
        return f'{nodes} wind-grid nodes, expected at most {max_wind_nodes} (max_wind_nodes)'
    return None


def doc_to_stack(doc: dict) -> tuple[WindEnsemble, ...]:
    """The stack of pressure levels of a decoded EnsembleWindGrid document: version 3 one
    ensemble per level, pressure descending (versions 1 and 2: one level).

    Raises
    ------
    MessageError
        The only error: as :func:`doc_to_ensemble`, and for levels that are no stack
        (:func:`wind_ingest.levels.check_stack`), temperature levels that are not levels of
        the document, arrays without the level axis.
    """
    if doc.get('version') != LEVELS_VERSION:
        return (doc_to_ensemble(doc),)
    try:
        levels = list(doc['levels_pa'])
        n_lat, n_lon = len(doc['lat_deg']), len(doc['lon_deg'])
        times = valid_times_of(doc)
        declared = doc['east_mps']['shape']
        if len(declared) != 5:
            raise MessageError(f'east_mps has shape {declared}, expected [levels, times, '
                               f'members, lat, lon] = [{len(levels)}, {len(times)}, members, '
                               f'{n_lat}, {n_lon}]')
        per_level = (len(times), declared[2], n_lat, n_lon)
        east = unpack_array(doc['east_mps'], 'east_mps', (len(levels), *per_level))
        north = unpack_array(doc['north_mps'], 'north_mps', (len(levels), *per_level))
        temperature = temperature_levels(doc, levels, per_level)
        ids = doc.get('level_forecast_ids') or [doc['forecast_id']] * len(levels)
        if len(ids) != len(levels):
            raise MessageError(f'level_forecast_ids holds {len(ids)} ids for {len(levels)} '
                               'levels, expected one per level')
        valid_times = tuple(time_from_json(when) for when in times)
        stack = tuple(WindEnsemble(
            doc['lat_deg'], doc['lon_deg'], east[k], north[k], valid_times, level_pa=level,
            source=doc['source'], forecast_id=ids[k], attributes=dict(doc.get('attributes', {})),
            step_attributes=tuple(dict(a) for a in doc.get('step_attributes', ())),
            temperature_k=temperature.get(k)) for k, level in enumerate(levels))
        return check_stack(stack)
    except (MessageError, EnsembleError) as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    except KeyError as exc:
        raise MessageError(f'{SCHEMA}: field {exc} is missing') from None
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise MessageError(f'{SCHEMA}: not a {SCHEMA} document ({exc})') from None


def doc_to_ensemble(doc: dict) -> WindEnsemble:
    """The WindEnsemble of a decoded EnsembleWindGrid document (version 1: one step;
    version 3: of one level, see :func:`doc_to_stack`).

    Parameters
    ----------
    doc : dict
        A document that passed ``msgs_json.decode(text, 'msgs_json/EnsembleWindGrid')``.

    Returns
    -------
    WindEnsemble
        Checked as every ensemble is (axes, ranges, spacing, winds within
        ``MAX_WIND_SPEED_MPS``, level, valid times strictly increasing, ``valid_time`` the
        first of them).

    Raises
    ------
    MessageError
        The only error: the arrays do not match the axes and times, or the fields are not a
        valid forecast (the message names the field, what it holds and what is expected).
    """
    if doc.get('version') == LEVELS_VERSION:
        return one_level(doc_to_stack(doc), SCHEMA, doc['levels_pa'])
    try:
        n_lat, n_lon = len(doc['lat_deg']), len(doc['lon_deg'])
        if doc['version'] == 1:
            times = [doc['valid_time']]
            n_members = doc['east_mps']['shape'][0]
            shape: tuple[int, ...] = (n_members, n_lat, n_lon)
        else:
            times = valid_times_of(doc)
            declared = doc['east_mps']['shape']
            if len(declared) != 4:
                raise MessageError(f'east_mps has shape {declared}, expected [times, members, '
                                   f'lat, lon] = [{len(times)}, members, {n_lat}, {n_lon}]')
            n_members = declared[1]
            shape = (len(times), n_members, n_lat, n_lon)
        full = (len(times), n_members, n_lat, n_lon)
        east = unpack_array(doc['east_mps'], 'east_mps', shape).reshape(full)
        north = unpack_array(doc['north_mps'], 'north_mps', shape).reshape(full)
        return WindEnsemble(doc['lat_deg'], doc['lon_deg'], east, north,
                            tuple(time_from_json(when) for when in times),
                            level_pa=doc['level_pa'], source=doc['source'],
                            forecast_id=doc['forecast_id'],
                            attributes=dict(doc.get('attributes', {})),
                            step_attributes=tuple(dict(a)
                                                  for a in doc.get('step_attributes', ())))
    except (MessageError, EnsembleError) as exc:
        raise MessageError(f'{SCHEMA}: {exc}') from None
    except KeyError as exc:
        raise MessageError(f'{SCHEMA}: field {exc} is missing') from None
    except (AttributeError, IndexError, TypeError, ValueError) as exc:
        raise MessageError(f'{SCHEMA}: not a {SCHEMA} document ({exc})') from None

