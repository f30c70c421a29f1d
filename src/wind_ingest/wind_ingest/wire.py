"""WindEnsemble <-> the msgs_json EnsembleWindGrid document.

Version 2 (written) carries the time axis: ``valid_times`` and winds of shape [times,
members, lat, lon], and, where steps differ in them (a series of analyses, steps of several
runs), ``step_attributes`` (each step's run and step); version 1 documents (one valid time,
[members, lat, lon]) are still read, as a frozen (one-step) ensemble.
"""

from __future__ import annotations

import time

from msgs_json import MessageError, pack_array, time_from_json, time_to_json, unpack_array
from wind_ingest.ensemble import WindEnsemble
from wind_ingest.errors import EnsembleError

__all__ = ['declared_size_problem', 'doc_to_ensemble', 'ensemble_to_doc']

SCHEMA = 'msgs_json/EnsembleWindGrid'


def ensemble_to_doc(ensemble: WindEnsemble, stamp_ns: int | None = None) -> dict:
    """The EnsembleWindGrid document (version 2) of every step of ``ensemble`` (float32)."""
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
            members = shape[0] if doc.get('version') == 1 else shape[1]
    except (KeyError, IndexError, TypeError):
        return None
    if isinstance(members, int) and members > max_members:
        return f'{members} members, expected at most {max_members} (max_members)'
    if nodes > max_wind_nodes:
        return f'{nodes} wind-grid nodes, expected at most {max_wind_nodes} (max_wind_nodes)'
    return None


def doc_to_ensemble(doc: dict) -> WindEnsemble:
    """The WindEnsemble of a decoded EnsembleWindGrid document (version 1: one step).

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
    try:
        n_lat, n_lon = len(doc['lat_deg']), len(doc['lon_deg'])
        if doc['version'] == 1:
            times = [doc['valid_time']]
            n_members = doc['east_mps']['shape'][0]
            shape: tuple[int, ...] = (n_members, n_lat, n_lon)
        else:
            times = doc['valid_times']
            if times[0] != doc['valid_time']:
                raise MessageError(f"valid_time {doc['valid_time']!r} is not the first of "
                                   f'valid_times ({times[0]!r})')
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

