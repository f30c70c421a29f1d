"""Hostile documents: every bad text is a MessageError, every absurd model is refused.

Issue 12, items 1 and 2. ``decode`` turns every way a text can be bad into a MessageError
that says what is wrong; the converters (``doc_to_ensemble``, ``doc_to_intervals``,
``request_from_doc``) raise nothing else; documents that validate but are physically absurd
are refused by the models' own checks (so a file or the library API meets them too), and
the planner's entry refuses models that got around them. Seeded fuzzing throws mutated
valid documents at all of it.
"""

import base64
import json
import random
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from grey_quant import QuantError, WindIntervals, quantify
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner import Planner, PlannerConfig, PlannerError, plan
from interval_planner.errors import ParameterError
from interval_planner.wire import PlanRequest, request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode, time_from_json, unpack_array
from tests.conftest import random_ensemble
from wind_ingest import EnsembleError, WindEnsemble
from wind_ingest.ensemble import MAX_WIND_SPEED_MPS
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc

ENSEMBLE = 'msgs_json/EnsembleWindGrid'
INTERVALS = 'msgs_json/WindIntervalGrid'
REQUEST = 'msgs_json/PlanRequest'
RESULT = 'msgs_json/TrajectoryInterval'
SMALL = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
ROUTE = ((41.0, -10.0), (43.5, -5.0))


def ensemble_doc(n_members=4, seed=0):
    ens = random_ensemble(np.random.default_rng(seed), n_members=n_members, scale_mps=8.0)
    return json.loads(encode(ensemble_to_doc(ens, stamp_ns=1)))


def intervals_doc(seed=1):
    iv = quantify(random_ensemble(np.random.default_rng(seed)))
    return json.loads(encode(intervals_to_doc(iv, stamp_ns=1)))


def request_doc():
    return json.loads(encode(request_to_doc(PlanRequest('r-1', *ROUTE, tas_mps=150.0),
                                            stamp_ns=1)))


def result_doc():
    iv = doc_to_intervals(intervals_doc())
    from interval_planner.wire import result_to_doc

    return json.loads(encode(result_to_doc(plan(iv, *ROUTE, SMALL), 'r-1')))


def packed(values):
    values = np.asarray(values, '<f4')
    return {'dtype': '<f4', 'shape': list(values.shape),
            'data': base64.b64encode(values.tobytes()).decode()}


def changed(doc, **fields):
    return json.dumps({**doc, **fields})


GOOD = {ENSEMBLE: ensemble_doc(), INTERVALS: intervals_doc(), REQUEST: request_doc(),
        RESULT: result_doc()}
CONVERT = {ENSEMBLE: doc_to_ensemble, INTERVALS: doc_to_intervals, REQUEST: request_from_doc,
           RESULT: lambda doc: doc}
REQUEST_TEXT = json.dumps(GOOD[REQUEST], separators=(',', ':'))


def nested(depth, inner='1'):
    return '[' * depth + inner + ']' * depth


# -- item 1: every bad text is a MessageError that says what is wrong --------------------

# (case id, text, what the error must say)
BAD_TEXTS = [
    ('int-5000-digits', '{"a": ' + '9' * 5000 + '}', 'integer of 5000 digits'),
    ('int-digits-in-field', REQUEST_TEXT.replace('"stamp_ns":1', '"stamp_ns":' + '1' * 50),
     'integer of 50 digits'),
    ('stamp-beyond-int64', REQUEST_TEXT.replace('"stamp_ns":1', f'"stamp_ns":{2**63}'),
     'at stamp_ns: 9223372036854775808 is greater than the maximum'),
    ('huge-exponent', REQUEST_TEXT.replace('150.0', '1e400'),
     "number '1e400' is beyond the float64 range"),
    ('huge-negative-exponent', REQUEST_TEXT.replace('41.0', '-1e999'),
     "number '-1e999' is beyond the float64 range"),
    ('surrogate-in-schema', '{"schema": "\\ud800"}', "at 'schema'"),
    ('surrogate-in-field', REQUEST_TEXT.replace('"r-1"', '"r\\udfff1"'),
     r"at 'request_id': 'r\\udfff1' holds the lone surrogate"),
    ('surrogate-in-key', REQUEST_TEXT.replace('"standing"', '"\\ud800"'),
     'holds the lone surrogate'),
    ('surrogate-deep', json.dumps({**GOOD[ENSEMBLE], 'attributes': {'a': ['x', 'ok\\ud83d']}})
     .replace('\\\\ud83d', '\\ud83d'), r"at 'attributes/a/1': 'ok\\ud83d' holds"),
    ('raw-surrogate', REQUEST_TEXT.replace('r-1', 'r-\ud800'),
     r"lone surrogate '\\ud800' at character \d+, expected Unicode"),
    ('deep-array', nested(100_000), 'nested deeper than the parser allows'),
    ('deep-object', '{"a":' * 100_000 + '1' + '}' * 100_000,
     'nested deeper than the parser allows'),
    ('deep-in-valid-field', json.dumps({**GOOD[ENSEMBLE], 'attributes': {}},
                                       separators=(',', ':'))
     .replace('"attributes":{}', '"attributes":{"a":' + nested(50_000) + '}'),
     'nested deeper than the parser allows'),
    ('duplicate-key', REQUEST_TEXT.replace('"version":2', '"version":2,"version":2'),
     "key 'version' appears twice in one object"),
    ('schema-is-a-list', '{"schema": ["x"], "version": 1}', re.escape("schema ['x'] is unknown")),
    ('schema-is-huge', json.dumps({'schema': 'x' * 100_000}), r"chars\) is unknown"),
    ('version-true', REQUEST_TEXT.replace('"version":2', '"version":true'),
     'version True, this reader supports version 1'),
    ('utf8-bom', '\ufeff' + REQUEST_TEXT, 'not valid JSON'),
    ('not-utf8-bytes', b'{"a": "\xff"}', 'not valid UTF-8 text'),
    ('utf16-bytes', REQUEST_TEXT.encode('utf-16'), 'not valid UTF-8 text'),
    ('surrogate-bytes', REQUEST_TEXT.replace('r-1', 'r-\ud800').encode('utf-8', 'surrogatepass'),
     'not valid UTF-8 text'),
    ('none', None, 'document is a NoneType, expected JSON text'),
    ('int', 7, 'document is a int, expected JSON text'),
    ('dict', {'schema': REQUEST}, 'document is a dict, expected JSON text'),
    ('empty', '', 'not valid JSON'),
    ('truncated', REQUEST_TEXT[:-1], 'not valid JSON'),
    ('top-level-number', '1e400', "number '1e400' is beyond"),
    ('top-level-string', '"\\ud800"', 'document is a JSON str, expected an object'),
]


@pytest.mark.parametrize(('case', 'text', 'match'), BAD_TEXTS, ids=[c[0] for c in BAD_TEXTS])
def test_every_bad_text_is_a_message_error_that_says_why(case, text, match):
    with pytest.raises(MessageError, match=match) as info:
        decode(text)
    message = str(info.value)
    assert len(message) < 600  # a value received is quoted, shortened
    message.encode('utf-8')  # publishable: the reason itself holds no lone surrogate


def test_good_texts_still_decode():
    """Surrogate pairs (not lone), bytes, non-ASCII text: all fine, and unchanged."""
    text = REQUEST_TEXT.replace('"r-1"', '"r-\\ud83d\\ude00-\u00e9"')
    assert decode(text)['request_id'] == 'r-\U0001F600-\u00e9'
    assert decode(text.encode('utf-8'))['request_id'] == 'r-\U0001F600-\u00e9'
    assert decode(bytearray(REQUEST_TEXT.encode()))['request_id'] == 'r-1'
    assert decode(REQUEST_TEXT.replace('"stamp_ns":1', f'"stamp_ns":{2**63 - 1}'))
    for name, doc in GOOD.items():
        assert decode(json.dumps(doc), name) == doc


def test_size_limit_counts_utf8_bytes():
    text = REQUEST_TEXT.replace('"r-1"', '"' + '\u00e9' * 100 + '"')
    size = len(text.encode('utf-8'))
    with pytest.raises(MessageError, match=f'document of {size} bytes exceeds the limit of '
                                           f'{size - 1} bytes'):
        decode(text, max_bytes=size - 1)
    assert decode(text, max_bytes=size)


@pytest.mark.parametrize(('obj', 'match'), [
    ('AAAA', "east_mps is 'AAAA', expected"),
    ({'dtype': '<f8', 'shape': [1], 'data': 'AAAAAAAAAAA='},
     re.escape('expected {"dtype": "<f4"')),
    ({'dtype': '<f4', 'shape': [True], 'data': 'AAAAAA=='}, r'shape \[True\], expected int'),
    ({'dtype': '<f4', 'shape': [-1, -1], 'data': 'AAAAAA=='}, 'expected integers >= 0'),
    ({'dtype': '<f4', 'shape': [2**40, 2**40], 'data': 'AAAAAA=='}, 'data holds 4 bytes'),
], ids=['not-a-dict', 'float64', 'bool-shape', 'negative-shape', 'huge-shape'])
def test_unpack_array_refuses_anything_but_a_packed_array(obj, match):
    with pytest.raises(MessageError, match=match):
        unpack_array(obj, 'east_mps')


@pytest.mark.parametrize(('text', 'match'), [
    ('yesterday', "valid_time 'yesterday' is not an ISO 8601 time"),
    (20160109, 'valid_time 20160109 is a int, expected an ISO 8601 time'),
])
def test_valid_time_must_parse(text, match):
    with pytest.raises(MessageError, match=match):
        time_from_json(text)


# -- item 2: documents that validate but are absurd --------------------------------------

def _grid(doc, lat, lon, **winds):
    """``doc`` on another grid: every array refilled with the given values (or zeros)."""
    out = {**doc, 'lat_deg': list(lat), 'lon_deg': list(lon)}
    for name, value in doc.items():
        if isinstance(value, dict) and 'dtype' in value:
            lead = value['shape'][:-2]
            out[name] = packed(np.broadcast_to(winds.get(name, 0.0),
                                               (*lead, len(lat), len(lon))))
    return out


IV, ENS = GOOD[INTERVALS], GOOD[ENSEMBLE]
T0, T6 = '2016-01-09T00:00:00+00:00', '2016-01-09T06:00:00+00:00'
LAT, LON = IV['lat_deg'], IV['lon_deg']
N_LAT, N_LON = len(LAT), len(LON)
ALL_1E30 = {name: 1e30 for name in ('east_lo_mps', 'east_hi_mps', 'north_lo_mps',
                                    'north_hi_mps', 'east_mean_mps', 'north_mean_mps')}

# (case id, schema, document, what the error must say): each validates against the schema
# or is refused by it with the bound, and the conversion names the field.
ABSURD = [
    ('intervals-wind-1e30', INTERVALS, _grid(IV, LAT, LON, **ALL_1E30),
     'east_lo_mps reaches 1000000015047466219876688855040.0 m/s, expected at most 200 m/s'),
    ('intervals-wind-201', INTERVALS, _grid(IV, LAT, LON, east_lo_mps=-201.0,
                                            east_mean_mps=-200.0, east_hi_mps=-199.0),
     'east_lo_mps reaches 201.0 m/s, expected at most 200 m/s'),
    ('intervals-lat-1000', INTERVALS, _grid(IV, np.linspace(-1000, 1000, N_LAT), LON),
     'at lat_deg/0: -1000.0 is less than the minimum of -90'),
    ('intervals-lon-span', INTERVALS, _grid(IV, LAT, np.linspace(-180, 360, N_LON)),
     'lon_deg spans -180..360, must lie within -180..360 and span at most 360 deg'),
    ('intervals-lon-east', INTERVALS, _grid(IV, LAT, np.linspace(200, 400, N_LON)),
     'at lon_deg/5: 400.0 is greater than the maximum of 360'),
    ('intervals-fine-spacing', INTERVALS, _grid(IV, 40 + 0.001 * np.arange(N_LAT), LON),
     'lat_deg is spaced 0.001 deg, expected at least 0.01 deg'),
    ('intervals-uneven', INTERVALS, _grid(IV, [40.0, 41.0, 42.0, 43.0, 45.0], LON),
     'lat_deg must be evenly spaced, got steps from 1 to 2'),
    ('intervals-decreasing', INTERVALS, _grid(IV, LAT[::-1], LON),
     'lat_deg must be strictly increasing'),
    ('intervals-repeated', INTERVALS, _grid(IV, [40.0] * N_LAT, LON),
     'lat_deg must be strictly increasing, got steps 0'),
    ('intervals-lo-above-hi', INTERVALS, _grid(IV, LAT, LON, east_lo_mps=5.0, east_hi_mps=4.0,
                                               east_mean_mps=4.5),
     'east_lo_mps exceeds east_hi_mps at 30 nodes, first at step 0, lat 40, lon -10'),
    ('intervals-mean-outside', INTERVALS, _grid(IV, LAT, LON, north_lo_mps=-1.0,
                                                north_hi_mps=1.0, north_mean_mps=3.0),
     r'north_mean_mps lies outside \[north_lo_mps, north_hi_mps\] at 30 nodes'),
    ('intervals-shape', INTERVALS, {**IV, 'east_lo_mps': packed(np.zeros((1, N_LON, N_LAT)))},
     rf'east_lo_mps has shape \[1, {N_LON}, {N_LAT}\], expected \[1, {N_LAT}, {N_LON}\]'),
    ('intervals-times-shape', INTERVALS,
     {**IV, 'east_lo_mps': packed(np.zeros((2, N_LAT, N_LON)))},
     rf'east_lo_mps has shape \[2, {N_LAT}, {N_LON}\], expected \[1, {N_LAT}, {N_LON}\]'),
    ('intervals-first-time', INTERVALS, {**IV, 'valid_time': T0, 'valid_times': [T6]},
     r"valid_time '2016-01-09T00:00:00\+00:00' is not the first of valid_times"),
    ('intervals-version-1-with-times', INTERVALS, {**IV, 'version': 1},
     'valid_times'),
    ('intervals-c-20', INTERVALS, {**IV, 'c': 20.0}, 'at c: 20.0 is greater than the maximum'),
    ('intervals-c-tiny', INTERVALS, {**IV, 'c': 1e-9}, 'at c: 1e-9 is less than the minimum'),
    ('intervals-hull-with-c', INTERVALS, {**IV, 'method': 'hull'},
     'c=2.5 with the hull, expected None'),
    ('intervals-grey-without-c', INTERVALS, {**IV, 'c': None},
     'grey coefficient c=None, expected 0.01 <= c <= 10'),
    ('intervals-no-members', INTERVALS, {**IV, 'n_members': 0},
     'at n_members: 0 is less than the minimum of 1'),
    ('intervals-valid-time', INTERVALS, {**IV, 'valid_time': 'soon', 'valid_times': ['soon']},
     "valid_time 'soon' is not an ISO 8601 time"),
    ('intervals-level', INTERVALS, {**IV, 'level_pa': 2e5},
     'at level_pa: 200000.0 is greater than the maximum of 110000'),
    ('ensemble-wind-1e30', ENSEMBLE, _grid(ENS, LAT, LON, north_mps=-1e30),
     'north_mps reaches 1000000015047466219876688855040.0 m/s, expected at most 200'),
    ('ensemble-lat-91', ENSEMBLE, _grid(ENS, np.linspace(87, 91, N_LAT), LON),
     'at lat_deg/4: 91.0 is greater than the maximum of 90'),
    ('ensemble-lon-span', ENSEMBLE, _grid(ENS, LAT, np.linspace(-180, 200, N_LON)),
     'lon_deg spans -180..200, must lie within -180..360 and span at most 360 deg'),
    ('ensemble-fine-spacing', ENSEMBLE, _grid(ENS, LAT, 0.005 * np.arange(N_LON)),
     'lon_deg is spaced 0.005 deg, expected at least 0.01 deg'),
    ('ensemble-members-differ', ENSEMBLE, {**ENS, 'north_mps': packed(np.zeros((1, 3, 5, 6)))},
     r'north_mps has shape \[1, 3, 5, 6\], expected \[1, 4, 5, 6\]'),
    ('ensemble-times-unsorted', ENSEMBLE,
     {**ENS, 'valid_time': T6, 'valid_times': [T6, T0],
      'east_mps': packed(np.zeros((2, 4, 5, 6))), 'north_mps': packed(np.zeros((2, 4, 5, 6)))},
     'valid times unsorted'),
    ('ensemble-times-twice', ENSEMBLE,
     {**ENS, 'valid_time': T0, 'valid_times': [T0, T0],
      'east_mps': packed(np.zeros((2, 4, 5, 6))), 'north_mps': packed(np.zeros((2, 4, 5, 6)))},
     'appears twice'),
    ('ensemble-axes-too-long', ENSEMBLE, {**ENS, 'lat_deg': [0.0] * 18002},
     'at lat_deg: .* has more than 18001 items'),
    ('request-lat-91', REQUEST, {**GOOD[REQUEST], 'origin_deg': [91.0, 0.0]},
     'at origin_deg/0: 91.0 is greater than the maximum of 90'),
    ('request-lon-400', REQUEST, {**GOOD[REQUEST], 'destination_deg': [40.0, 400.0]},
     'at destination_deg/1: 400.0 is greater than the maximum of 360'),
    ('request-lon-west', REQUEST, {**GOOD[REQUEST], 'destination_deg': [40.0, -181.0]},
     'at destination_deg/1: -181.0 is less than the minimum of -180'),
    ('request-departure-teatime', REQUEST, {**GOOD[REQUEST], 'departure_time': 'teatime!!!'},
     "departure 'teatime!!!', expected ISO 8601 such as 2016-01-09T03:00Z"),
    ('request-departure-short', REQUEST, {**GOOD[REQUEST], 'departure_time': '2016'},
     "at departure_time: \"2016\" is shorter than 10 characters"),
    ('request-departure-number', REQUEST, {**GOOD[REQUEST], 'departure_time': 1452297600},
     'at departure_time: 1452297600 is not of type "string"'),
    ('request-departure-huge', REQUEST, {**GOOD[REQUEST], 'departure_time': '2' * 65},
     'at departure_time: .* is longer than 64 characters'),
]


@pytest.mark.parametrize(('case', 'name', 'doc', 'match'), ABSURD, ids=[c[0] for c in ABSURD])
def test_absurd_documents_are_refused_naming_the_field(case, name, doc, match):
    with pytest.raises(MessageError, match=match) as info:
        CONVERT[name](decode(json.dumps(doc), name))
    assert name in str(info.value)  # the schema, then the field


@pytest.mark.parametrize('case', [c for c in ABSURD if c[1] != REQUEST], ids=[
    c[0] for c in ABSURD if c[1] != REQUEST])
def test_the_converters_refuse_them_too_without_the_schema(case):
    """A library caller that skips decode's schema still gets a MessageError, never more."""
    _, name, doc, _ = case
    with pytest.raises(MessageError):
        CONVERT[name](json.loads(json.dumps(doc)))


def test_the_cases_of_the_issue_are_refused():
    """Winds of 1e30 m/s (planned to 6e-24 s before) and latitudes -1000..1000 (a 40001-row
    planning grid before): refused by the schema, the converter, the model and the planner."""
    zeros = np.zeros((1, N_LAT, N_LON))  # one step
    huge = np.full((1, N_LAT, N_LON), 1e30)
    with pytest.raises(QuantError, match='east_lo_mps reaches .* expected at most 200 m/s'):
        WindIntervals(LAT, LON, -huge, huge, -huge, huge, zeros, zeros, 'hull', None, 4)
    lat = np.linspace(-1000, 1000, N_LAT)
    with pytest.raises(QuantError, match='lat_deg spans -1000..1000, must lie within -90..90'):
        WindIntervals(lat, LON, zeros, zeros, zeros, zeros, zeros, zeros, 'hull', None, 4)
    with pytest.raises(ParameterError, match='wind grid: lat_deg spans -1000..1000'):
        Planner(lat, LON, SMALL)
    text = json.dumps({**_grid(IV, LAT, LON), 'lat_deg': list(lat)})
    with pytest.raises(MessageError, match='less than the minimum of -90'):
        decode(text)


def test_the_models_hold_the_checks_whatever_builds_them():
    lat, lon = np.array(LAT), np.array(LON)
    winds = np.zeros((2, N_LAT, N_LON))
    with pytest.raises(EnsembleError, match='east_mps reaches 250.0 m/s, expected at most 200'):
        WindEnsemble.one_step(lat, lon, winds + 250.0, winds)
    with pytest.raises(EnsembleError, match='first at step 0, member 1, lat 42, lon -7'):
        bad = winds.copy()
        bad[1, 2, 3] = np.nan
        WindEnsemble.one_step(lat, lon, winds, bad)
    with pytest.raises(EnsembleError, match='level_pa=0.0, expected None or a pressure'):
        WindEnsemble.one_step(lat, lon, winds, winds, level_pa=0.0)
    with pytest.raises(EnsembleError, match="valid_time='2016-01-09', expected a datetime"):
        WindEnsemble.one_step(lat, lon, winds, winds, valid_time='2016-01-09')
    with pytest.raises(EnsembleError, match='lon_deg spans 0..360.5'):
        WindEnsemble.one_step(lat, np.linspace(0, 360.5, N_LON), winds, winds)
    # A whole globe with its first meridian repeated is a real layout: accepted.
    globe = WindEnsemble.one_step(lat, np.linspace(0, 360, N_LON), winds, winds)
    assert globe.lon_deg[-1] - globe.lon_deg[0] == 360.0
    assert MAX_WIND_SPEED_MPS == 200.0
    # The bound itself is allowed: it is a bound, not an error.
    assert WindEnsemble.one_step(lat, lon, winds + 200.0, winds - 200.0).n_members == 2


def test_requests_are_checked_as_they_are_built():
    with pytest.raises(ParameterError, match=r'origin_deg=\(91.0, 0.0\), expected a finite '
                                             'latitude in -90..90 and longitude in -180..360'):
        PlanRequest('r', (91.0, 0.0), (40.0, 0.0))
    with pytest.raises(ParameterError, match='request_id=\'\', expected a non-empty str'):
        PlanRequest('', *ROUTE)
    with pytest.raises(ParameterError, match="tas_mps='fast', expected None or a finite"):
        PlanRequest('r', *ROUTE, tas_mps='fast')
    with pytest.raises(ParameterError, match="ground_speed='warp', expected None or one of"):
        PlanRequest('r', *ROUTE, ground_speed='warp')
    with pytest.raises(MessageError, match='msgs_json/PlanRequest: origin_deg=.*expected a '
                                           'finite latitude'):
        request_from_doc({**GOOD[REQUEST], 'origin_deg': [float('nan'), 0.0]})
    with pytest.raises(MessageError, match="msgs_json/PlanRequest: field 'request_id' is "
                                           'missing'):
        request_from_doc({'origin_deg': [0, 0]})
    req = request_from_doc(decode(REQUEST_TEXT))
    assert (req.origin_deg, req.destination_deg, req.tas_mps) == (*ROUTE, 150.0)


def test_the_planner_refuses_models_that_got_around_their_checks():
    ens = doc_to_ensemble(decode(json.dumps(ENS)))
    iv = quantify(ens)
    good = plan(iv, *ROUTE, SMALL, ensemble=ens)
    # Edited after it was built (WindIntervals arrays stay writable).
    saved = iv.east_hi_mps[0, 1, 2]
    iv.east_hi_mps[0, 1, 2] = 1e30
    with pytest.raises(ParameterError, match='intervals: east_hi_mps reaches .* at step 0, '
                                             'lat 41, lon -8'):
        plan(iv, *ROUTE, SMALL)
    iv.east_hi_mps[0, 1, 2] = saved
    assert plan(iv, *ROUTE, SMALL).lower.time_s == good.lower.time_s
    # Its fields swapped behind the frozen dataclass.
    object.__setattr__(iv, 'lat_deg', np.linspace(-1000, 1000, N_LAT))
    with pytest.raises(ParameterError, match='intervals: lat_deg spans -1000..1000'):
        plan(iv, *ROUTE, SMALL)
    # An ensemble whose read-only arrays were made writable and edited.
    ens.north_mps.setflags(write=True)
    ens.north_mps[0, 3, 0, 0] = np.inf
    with pytest.raises(ParameterError, match='ensemble: north_mps has 1 non-finite values, '
                                             'first at step 0, member 3, lat 40, lon -10'):
        plan(quantify(doc_to_ensemble(decode(json.dumps(ENS)))), *ROUTE, SMALL, ensemble=ens)
    # Something that only looks like intervals.
    with pytest.raises(ParameterError, match='intervals is a dict, expected '
                                             'grey_quant.WindIntervals'):
        plan(vars(quantify(doc_to_ensemble(decode(json.dumps(ENS))))), *ROUTE, SMALL)


def test_plausible_documents_plan_as_before():
    """A document at the edge of every bound still plans; the round trip changes nothing."""
    ens = random_ensemble(np.random.default_rng(5), n_members=6, scale_mps=8.0)
    back = doc_to_ensemble(decode(encode(ensemble_to_doc(ens))))
    np.testing.assert_array_equal(back.east_mps, ens.east_mps.astype('<f4'))
    iv = doc_to_intervals(decode(encode(intervals_to_doc(quantify(back)))))
    direct = plan(quantify(back), *ROUTE, SMALL, ensemble=back)
    wired = plan(iv, *ROUTE, SMALL, ensemble=back)
    assert wired.lower.time_s <= direct.lower.time_s <= direct.upper.time_s \
        <= wired.upper.time_s
    assert wired.lower.time_s == pytest.approx(direct.lower.time_s, rel=1e-6)
    assert [m.time_s for m in wired.members] == [m.time_s for m in direct.members]
    # Winds at +-200 m/s exactly, a 0.01 deg grid, the poles, a 360 deg span: accepted.
    edge = _grid(IV, np.linspace(-90, 90, N_LAT), np.linspace(-180, 180, N_LON),
                 east_lo_mps=-200.0, east_hi_mps=200.0)
    assert doc_to_intervals(decode(json.dumps(edge))).east_hi_mps.max() == 200.0
    fine = _grid(IV, 40 + 0.01 * np.arange(N_LAT), -10 + 0.01 * np.arange(N_LON))
    assert doc_to_intervals(decode(json.dumps(fine))).lat_deg.size == N_LAT


# -- fuzzing -----------------------------------------------------------------------------

FUZZ_SETTINGS = settings(max_examples=400, deadline=None, derandomize=True,
                         suppress_health_check=[HealthCheck.too_slow])
HOSTILE_NUMBERS = ['9' * 5000, '-' + '9' * 41, '1e400', '-1e400', '1e30', '-1e30', '1e-400',
                   '18446744073709551616', '201', '-90.0000001', '360.5', '0', '-0', '1E309']
HOSTILE_VALUES = [None, True, False, 0, -1, 2**63, 1e30, -1e30, 1e-30, '', 'x' * 300,
                  '\ud800', [], {}, [[[]]], [1e30] * 3, {'dtype': '<f4'}, [None, None],
                  {'a': {'b': {'c': None}}}, 'NaN', [0.0, 0.0], [-1000.0, 1000.0]]
NUMBER = r'-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?'


def _mutate_text(text: str, rng: random.Random, how: str) -> str | bytes:
    """One textual mutation of a valid document (rng picks where)."""
    if how == 'bit-flip':
        raw = bytearray(text.encode())
        for _ in range(rng.randint(1, 4)):
            raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
        return bytes(raw)
    if how == 'truncate':
        return text[:rng.randrange(len(text))]
    if how == 'huge-number':
        spans = [m.span() for m in re.finditer(NUMBER, text)]
        a, b = rng.choice(spans)
        return text[:a] + rng.choice(HOSTILE_NUMBERS) + text[b:]
    if how == 'surrogate':
        quotes = [i for i, ch in enumerate(text) if ch == '"']
        at = rng.choice(quotes) + 1
        lone = rng.choice(['\\ud800', '\\udfff', '\\ud83d', '\ud800'])
        return text[:at] + lone + text[at:]
    if how == 'deep':
        colons = [i for i, ch in enumerate(text) if ch == ':']
        at = rng.choice(colons) + 1
        depth = rng.choice([20, 900, 1100, 50_000])
        return text[:at] + nested(depth, '0') + ',"zz":' + text[at:]
    raise AssertionError(how)


def _mutate_doc(doc: dict, rng: random.Random) -> dict:
    """One structural mutation: a field (at any depth) swapped for another type or value."""
    doc = json.loads(json.dumps(doc))
    parent, key = doc, rng.choice(sorted(doc))
    while isinstance(parent[key], (dict, list)) and parent[key] and rng.random() < 0.5:
        parent = parent[key]
        key = rng.choice(sorted(parent) if isinstance(parent, dict) else range(len(parent)))
    choice = rng.random()
    if choice < 0.15 and isinstance(parent, dict):
        del parent[key]
    elif choice < 0.3 and isinstance(parent[key], dict) and 'data' in parent[key]:
        shape = parent[key]['shape']
        scale = rng.choice([1.0, 1e30, 201.0, -1e10])
        values = np.random.default_rng(rng.randrange(2**32)).normal(0, 1, shape) * scale
        parent[key] = packed(values if rng.random() < 0.7 else values.reshape(-1))
    elif choice < 0.45 and isinstance(parent[key], list) and parent[key] and \
            all(isinstance(v, (int, float)) for v in parent[key]):
        values = np.asarray(parent[key], float)
        op = rng.choice(['reverse', 'scale', 'shift', 'repeat', 'jitter'])
        values = {'reverse': values[::-1], 'scale': values * rng.choice([1e-4, 10.0, 1e6]),
                  'shift': values + rng.choice([-400.0, -180.0, 180.0, 360.0]),
                  'repeat': np.repeat(values[:1], values.size),
                  'jitter': values + np.linspace(0, 1e-3, values.size) ** 2}[op]
        parent[key] = [float(v) for v in values]
    else:
        parent[key] = rng.choice(HOSTILE_VALUES)
    return doc


def _check_model(model):
    """A document that converts is a model within every bound; intervals also plan."""
    if isinstance(model, (WindEnsemble, WindIntervals)):
        assert -90 <= model.lat_deg[0] < model.lat_deg[-1] <= 90
        assert model.lon_deg[-1] - model.lon_deg[0] <= 360
        assert min(np.diff(model.lat_deg).min(), np.diff(model.lon_deg).min()) >= 0.01 * (1 - 1e-6)
        arrays = ([model.east_mps, model.north_mps] if isinstance(model, WindEnsemble) else
                  [model.east_lo_mps, model.east_hi_mps, model.north_lo_mps,
                   model.north_hi_mps, model.east_mean_mps, model.north_mean_mps])
        assert all(np.abs(a).max() <= MAX_WIND_SPEED_MPS for a in arrays)
    if isinstance(model, WindIntervals) and model.lat_deg.size * model.lon_deg.size <= 100:
        try:
            result = plan(model, *ROUTE, SMALL)
        except PlannerError:
            return
        assert 0 < result.lower.time_s <= result.upper.time_s < np.inf
    if isinstance(model, PlanRequest):
        assert -90 <= model.origin_deg[0] <= 90 and -180 <= model.origin_deg[1] <= 360


FUZZ = {'inputs': 0, 'refused': 0, 'accepted': 0}


def _attempt(name, text):
    FUZZ['inputs'] += 1
    try:
        model = CONVERT[name](decode(text, name))
    except MessageError as exc:
        FUZZ['refused'] += 1
        str(exc).encode('utf-8')  # the reason can be published
        return
    FUZZ['accepted'] += 1
    _check_model(model)


@FUZZ_SETTINGS
@given(name=st.sampled_from(sorted(GOOD)), seed=st.integers(0, 2**32 - 1),
       how=st.sampled_from(['bit-flip', 'truncate', 'huge-number', 'surrogate', 'deep']))
def test_fuzz_text_mutations_give_a_model_or_a_message_error(name, seed, how):
    """Bit flips, truncation, huge numbers, lone surrogates, deep nesting in valid texts."""
    _attempt(name, _mutate_text(json.dumps(GOOD[name]), random.Random(seed), how))


@FUZZ_SETTINGS
@given(name=st.sampled_from(sorted(GOOD)), seed=st.integers(0, 2**32 - 1),
       n=st.integers(1, 3))
def test_fuzz_field_mutations_give_a_model_or_a_message_error(name, seed, n):
    """Type swaps, dropped fields, absurd arrays and axes, at any depth, 1 to 3 at once."""
    rng = random.Random(seed)
    doc = GOOD[name]
    for _ in range(n):
        doc = _mutate_doc(doc, rng)
    _attempt(name, json.dumps(doc))
    FUZZ['inputs'] += 1
    try:  # and straight into the converter, as a library caller that skips decode would
        _check_model(CONVERT[name](doc))
    except MessageError:
        pass


def test_fuzz_tried_enough_and_refused_most(capsys):
    """Runs after the fuzz tests (file order): both ran, and the mutations were hostile."""
    if FUZZ['inputs'] == 0:
        pytest.skip('the fuzz tests were not selected')
    with capsys.disabled():
        print(f"\nhostile fuzzing: {FUZZ['inputs']} inputs, {FUZZ['refused']} refused by "
              f"decode + conversion, {FUZZ['accepted']} converted to valid models")
    assert FUZZ['inputs'] >= 1000
    assert FUZZ['refused'] >= FUZZ['inputs'] // 4 and FUZZ['accepted'] >= 20
