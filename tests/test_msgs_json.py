"""The message contracts: schemas, codec, round trips, and every way a document is refused."""

import base64
import json
from datetime import datetime

import jsonschema_rs
import numpy as np
import pytest

from grey_quant import quantify
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner import PlannerConfig, plan
from interval_planner.wire import (
    PlanRequest,
    request_from_doc,
    request_to_doc,
    result_to_doc,
)
from msgs_json import SCHEMA_VERSIONS, MessageError, decode, encode, pack_array, schema
from tests.conftest import random_ensemble
from wind_ingest import SyntheticJet, synthetic_ensemble
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc


@pytest.mark.parametrize('name', [*SCHEMA_VERSIONS, 'common'])
def test_schemas_are_valid_draft_2020_12(name):
    jsonschema_rs.meta.validate(schema(name))


def test_ensemble_round_trip_is_float32_exact():
    ens = synthetic_ensemble(SyntheticJet(n_members=5))
    back = doc_to_ensemble(decode(encode(ensemble_to_doc(ens))))
    np.testing.assert_array_equal(back.east_mps, ens.east_mps.astype(np.float32))
    np.testing.assert_array_equal(back.north_mps, ens.north_mps.astype(np.float32))
    np.testing.assert_array_equal(back.lat_deg, ens.lat_deg)
    assert (back.forecast_id, back.source, back.level_pa) == (ens.forecast_id, ens.source,
                                                              ens.level_pa)
    assert back.valid_time == ens.valid_time
    # A second trip changes nothing: float32 values survive exactly.
    again = doc_to_ensemble(decode(encode(ensemble_to_doc(back))))
    np.testing.assert_array_equal(again.east_mps, back.east_mps)


def test_intervals_round_trip_never_shrinks(rng):
    ens = random_ensemble(rng, n_members=7)
    iv = quantify(ens, 'grey', c=2.5)
    back = doc_to_intervals(decode(encode(intervals_to_doc(iv))))
    assert np.all(back.east_lo_mps <= iv.east_lo_mps)
    assert np.all(back.north_lo_mps <= iv.north_lo_mps)
    assert np.all(back.east_hi_mps >= iv.east_hi_mps)
    assert np.all(back.north_hi_mps >= iv.north_hi_mps)
    np.testing.assert_allclose(back.east_lo_mps, iv.east_lo_mps, rtol=2e-7, atol=1e-12)
    assert (back.method, back.c, back.n_members) == ('grey', 2.5, 7)


def test_directed_rounding_brackets_values(rng):
    x = rng.normal(0, 100, 10000)
    down = np.frombuffer(base64.b64decode(pack_array(x, 'down')['data']), '<f4')
    up = np.frombuffer(base64.b64decode(pack_array(x, 'up')['data']), '<f4')
    assert np.all(down <= x) and np.all(up >= x)
    assert np.all(np.nextafter(down, np.float32(np.inf)) >= x)


def test_request_and_result_round_trip(rng):
    req = PlanRequest('r-1', (41.0, -10.0), (43.5, -5.0), tas_mps=120.0, members=True,
                      standing=False)
    assert request_from_doc(decode(encode(request_to_doc(req)))) == req
    ens = random_ensemble(rng, n_members=3)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    result = plan(quantify(ens, 'hull'), (41, -10), (43.5, -5), config, ensemble=ens)
    doc = decode(encode(result_to_doc(result, 'r-1')))
    assert doc['request_id'] == 'r-1' and doc['status'] == 'ok'
    assert doc['lower']['time_s'] == result.lower.time_s
    assert doc['coverage'] == {'members_inside': 3, 'members': 3}
    assert doc['members'][2]['path'] == result.members[2].to_dict()['path']


def good_request():
    return {'schema': 'msgs_json/PlanRequest', 'version': 1, 'request_id': 'a',
            'origin_deg': [30, -90], 'destination_deg': [60, 10]}


def small_ensemble_doc():
    ens = random_ensemble(np.random.default_rng(1), n_members=2)
    return ensemble_to_doc(ens)


def mutate(doc, path, value):
    doc = json.loads(json.dumps(doc))
    target = doc
    for key in path[:-1]:
        target = target[key]
    if value is KeyError:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return json.dumps(doc)


BAD_DOCUMENTS = {
    'not-json': ('{"schema": ', 'not valid JSON'),
    'not-object': ('[1, 2]', 'document is a JSON list, expected an object'),
    'nan-literal': (json.dumps(good_request()).replace('30', 'NaN'),
                    'NaN is not allowed'),
    'infinity-literal': (json.dumps(good_request()).replace('-90', '-Infinity'),
                         '-Infinity is not allowed'),
    'unknown-schema': (mutate(good_request(), ['schema'], 'msgs_json/Weather'),
                       "schema 'msgs_json/Weather' is unknown"),
    'wrong-version': (mutate(good_request(), ['version'], 4),
                      'msgs_json/PlanRequest version 4, this reader supports version 1, 2, 3'),
    'missing-field': (mutate(good_request(), ['request_id'], KeyError),
                      'at \\(document\\): "request_id" is a required property'),
    'wrong-type': (mutate(good_request(), ['origin_deg'], 'north'),
                   'at origin_deg: "north" is not of type "array"'),
    'short-position': (mutate(good_request(), ['origin_deg'], [30]),
                       'at origin_deg: \\[30\\] has less than 2 items'),
    'extra-field': (mutate(good_request(), ['colour'], 'red'),
                    'Additional properties are not allowed'),
}


@pytest.mark.parametrize('case', BAD_DOCUMENTS, ids=list(BAD_DOCUMENTS))
def test_bad_documents_are_refused_with_a_reason(case):
    text, match = BAD_DOCUMENTS[case]
    with pytest.raises(MessageError, match=match):
        decode(text)


def test_expected_schema_is_enforced():
    with pytest.raises(MessageError, match="schema 'msgs_json/PlanRequest', expected "
                                           "'msgs_json/EnsembleWindGrid'"):
        decode(json.dumps(good_request()), 'msgs_json/EnsembleWindGrid')


def test_size_limit():
    text = json.dumps(good_request())
    with pytest.raises(MessageError, match=f'document of {len(text)} bytes exceeds the limit '
                                           'of 100 bytes'):
        decode(text, max_bytes=100)
    assert decode(text, max_bytes=len(text))['request_id'] == 'a'


@pytest.mark.parametrize(('field', 'value', 'match'), [
    ('shape', [1, 2, 5, 7], r'east_mps has shape \[1, 2, 5, 7\], expected \[1, 2, 5, 6\]'),
    ('shape', [2, 5, 6], r'east_mps has shape \[2, 5, 6\], expected \[times, members, lat, '
     r'lon\] = \[1, members, 5, 6\]'),
    ('data', 'AAAA', 'east_mps: data holds 3 bytes, shape \\[1, 2, 5, 6\\] of float32 needs 240'),
    ('data', '!!!!', 'east_mps: data is not valid base64'),
    ('data', 'AAA', 'east_mps: data is not valid base64'),
    ('data', 'AAAA\n', 'east_mps: data is not valid base64'),
    ('data', 'AAAA====', 'east_mps: data is not valid base64'),
    ('data', 'AAAé', 'east_mps: data is not valid base64'),
    ('data', base64.b64encode(np.full(60, np.nan, '<f4').tobytes()).decode(),
     'east_mps holds 60 non-finite values'),
], ids=['shape-vs-axes', 'version-1-shape', 'short-data', 'bad-base64', 'bad-padding',
        'newline', 'surplus-padding', 'non-ascii', 'nan-in-array'])
def test_bad_arrays_are_refused(field, value, match):
    doc = decode(mutate(small_ensemble_doc(), ['east_mps', field], value))
    with pytest.raises(MessageError, match=match):
        doc_to_ensemble(doc)


def test_encode_refuses_what_decode_would():
    bad = {**good_request(), 'origin_deg': [float('nan'), 1.0]}
    with pytest.raises(MessageError):
        encode(bad)
    with pytest.raises(MessageError, match='holds non-finite values'):
        pack_array([1.0, float('inf')])


def test_valid_time_is_iso_with_offset():
    doc = small_ensemble_doc()
    doc['valid_time'] = datetime(2016, 1, 9, 12).astimezone().isoformat()
    doc['valid_times'] = [doc['valid_time']]
    assert doc_to_ensemble(decode(encode(doc))).valid_time.utcoffset() is not None


def small_result_doc(rng):
    ens = random_ensemble(rng, n_members=3)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    result = plan(quantify(ens, 'hull'), (41, -10), (43.5, -5), config, ensemble=ens)
    return result_to_doc(result, 'r-1', {'forecast_id': 'f', 'source': None,
                                         'valid_time': None, 'level_pa': None,
                                         'n_members': 3})


def test_encode_writes_the_document_json_reads_back(rng):
    """encode's text (orjson, field by field) is JSON that the standard library reads as
    the same document: floats to the bit, non-ASCII text, nulls, a large array's base64."""
    ens = random_ensemble(np.random.default_rng(3), n_members=40, lat=(20.0, 70.0),
                          lon=(-80.0, 20.0), step=0.5)
    grid = ensemble_to_doc(ens)
    grid['source'] = 'Météo — "nullable" \\ test\n'
    assert len(grid['east_mps']['data']) > 1 << 16
    result = small_result_doc(rng)
    result['lower']['time_s'] = 1e-7
    result['upper']['distance_m'] = 2.5e22
    for doc in (grid, result, good_request()):
        text = encode(doc)
        assert json.loads(text) == doc
        assert decode(text) == doc
    assert 'Météo' in encode(grid)  # written as UTF-8, not escaped
    assert encode(good_request()) == json.dumps(good_request(), separators=(',', ':'))


def test_packed_base64_is_written_as_it_is_and_a_replaced_one_as_any_string():
    """A packed array's base64 goes into the text as pack_array wrote it (one copy); a
    ``data`` put in its place afterwards is written as any string is, escaped; either way
    the text reads back as the document, and the size limit counts UTF-8 bytes."""
    ens = random_ensemble(np.random.default_rng(5), n_members=3, lat=(20.0, 30.0),
                          lon=(-10.0, 5.0), step=0.5)
    doc = ensemble_to_doc(ens)
    doc['source'] = 'Météo — "quoted" \\ end\n'
    text = encode(doc)
    assert json.loads(text) == doc
    for name in ('east_mps', 'north_mps'):
        shape = json.dumps(doc[name]['shape'], separators=(',', ':'))
        assert f'"{name}":{{"dtype":"<f4","shape":{shape},"data":"{doc[name]["data"]}"}}' \
            in text
    doc['east_mps']['data'] = 'not "base64" \\ é\n'
    doc['north_mps'] = dict(doc['north_mps'])  # a plain dict of the same items
    again = encode(doc)
    assert json.loads(again) == doc
    assert '"data":"not \\"base64\\" \\\\ é\\n"' in again
    size = len(again.encode('utf-8'))
    assert size > len(again)  # (non-ASCII: more bytes than characters)
    assert encode(doc, max_bytes=size) == again
    with pytest.raises(MessageError, match=f'of {size} bytes exceeds the limit of {size - 1}'):
        encode(doc, max_bytes=size - 1)


@pytest.mark.parametrize('value', [float('nan'), float('inf'), -float('inf')])
@pytest.mark.parametrize('where', [('settings', 'tas_mps'), ('settings', 'extra'),
                                   ('forecast', 'level_pa'), ('lower', 'time_s')])
def test_encode_refuses_non_finite_numbers_wherever_they_are(rng, value, where):
    """orjson would write NaN and Infinity as null, and a schema that allows null (or
    anything) there would not notice: encode refuses them, naming the field."""
    doc = small_result_doc(rng)
    doc[where[0]][where[1]] = [1.0, {'x': value}] if where[1] == 'extra' else value
    with pytest.raises(MessageError, match=where[0]):
        encode(doc)


def test_encode_writes_what_orjson_cannot(rng):
    """Integers beyond 64 bits and lone surrogates: json.dumps writes them (decode refuses
    the surrogate, as it refuses any text that is no Unicode)."""
    doc = small_result_doc(rng)
    doc['settings']['big'] = 10 ** 30
    assert json.loads(encode(doc))['settings']['big'] == 10 ** 30
    doc['settings']['big'] = 'lone \ud800'
    with pytest.raises(MessageError, match='surrogate'):
        decode(encode(doc))


def test_pack_array_refuses_values_beyond_float32():
    with pytest.raises(MessageError, match='non-finite values \\(or values beyond float32\\)'):
        pack_array([1.0, 1e39])
    small = np.array([[1.5, -2.25]], dtype=np.float32)
    assert pack_array(small) == pack_array(small.astype(np.float64))


# -- encode_result: a result's paths written from their arrays --------------------------


def _result_with_members(rng):
    ens = random_ensemble(rng, n_members=3)
    config = PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    return plan(quantify(ens, 'hull'), (41, -10), (43.5, -5), config, ensemble=ens)


def test_encode_result_writes_what_encode_writes(rng, monkeypatch):
    """The fast writer's text is encode(result_to_doc(...))'s, byte for byte (the stamp
    held fixed), members and extra fields included."""
    import interval_planner.wire as wire

    monkeypatch.setattr(wire.time, 'time_ns', lambda: 1_700_000_000_000_000_000)
    result = _result_with_members(rng)
    forecast = {'forecast_id': 'f', 'source': None, 'valid_time': None, 'level_pa': 25000.0,
                'n_members': 3}
    signer = {'forecast_signer': {'key_id': '0123456789abcdef', 'name': 'ingest'}}
    slow = encode({**result_to_doc(result, 'r-1', forecast, 0.25), **signer})
    assert wire.encode_result(result, 'r-1', forecast, 0.25, signer) == slow
    assert len(decode(slow)['members']) == 3


@pytest.mark.parametrize(('path', 'field', 'index', 'value', 'match'), [
    ('lower', 'lat_deg', 3, 90.5, r'at lower/path/3/0: 90\.5 outside -90\.\.90'),
    ('upper', 'lat_deg', 0, float('nan'), r'at upper/path/0/0: nan outside'),
    ('mean', 'lon_deg', 1, 360.25, r'at mean/path/1/1: 360\.25 outside -180\.\.360'),
    ('no_wind', 'lon_deg', 2, -float('inf'), r'at no_wind/path/2/1: -inf outside'),
    ('lower', 'node_time_s', 2, -1.0, r'at lower/time_over_s/2: -1\.0, expected a finite'),
    ('upper', 'node_time_s', 1, float('inf'), r'at upper/time_over_s/1: inf, expected'),
    ('members', 'lat_deg', 1, -91.0, r'at members/1/path/1/0: -91\.0 outside'),
], ids=['lat-high', 'lat-nan', 'lon-high', 'lon-inf', 'time-negative', 'time-inf',
        'member-lat'])
def test_encode_result_refuses_what_the_schema_refuses(rng, path, field, index, value, match):
    """A value the schema refuses in a path's arrays: refused by the fast writer too,
    naming where, as encode refuses it."""
    import dataclasses

    from interval_planner.wire import encode_result

    result = _result_with_members(rng)

    def spoiled(p):
        values = np.array(getattr(p, field), dtype=np.float64)
        values[index] = value
        return dataclasses.replace(p, **{field: values})

    if path == 'members':
        result = dataclasses.replace(result, members=(
            result.members[0], spoiled(result.members[1]), *result.members[2:]))
    else:
        result = dataclasses.replace(result, **{path: spoiled(getattr(result, path))})
    with pytest.raises(MessageError):
        encode(result_to_doc(result, 'r-1'))
    with pytest.raises(MessageError, match=match):
        encode_result(result, 'r-1')


def test_encode_result_refuses_a_path_of_one_node(rng):
    import dataclasses

    from interval_planner.wire import encode_result

    result = _result_with_members(rng)
    lower = result.lower
    one = dataclasses.replace(lower, lat_deg=lower.lat_deg[:1], lon_deg=lower.lon_deg[:1],
                              rows=lower.rows[:1], node_time_s=lower.node_time_s[:1])
    result = dataclasses.replace(result, lower=one)
    with pytest.raises(MessageError):
        encode(result_to_doc(result, 'r-1'))
    with pytest.raises(MessageError, match='at lower/path: 1 nodes, expected at least 2'):
        encode_result(result, 'r-1')


def test_path_rules_are_the_schemas():
    """encode_result checks a path's arrays with numpy by PATH_RULES: they must say what
    the schema says (if this fails, the schema changed: change PATH_RULES and its check)."""
    from interval_planner.wire import PATH_RULES

    defs = schema('common')['$defs']
    position, path = defs['position'], defs['path']['properties']
    lat, lon = position['prefixItems']
    assert {k for k in position if k != 'description'} == {'type', 'items', 'minItems',
                                                            'maxItems', 'prefixItems'}
    assert position['items'] == {'type': 'number'}
    assert (position['minItems'], position['maxItems']) == (2, 2)
    assert lat == {'type': 'number', 'minimum': PATH_RULES.lat_deg[0],
                   'maximum': PATH_RULES.lat_deg[1]}
    assert lon == {'type': 'number', 'minimum': PATH_RULES.lon_deg[0],
                   'maximum': PATH_RULES.lon_deg[1]}
    assert {k: v for k, v in path['path'].items() if k != 'description'} == {
        'type': 'array', 'items': {'$ref': '#/$defs/position'},
        'minItems': PATH_RULES.min_nodes}
    assert {k: v for k, v in path['time_over_s'].items() if k != 'description'} == {
        'type': 'array', 'items': {'type': 'number', 'minimum': PATH_RULES.min_time_over_s},
        'minItems': PATH_RULES.min_times}


@pytest.mark.parametrize('value', [np.float32('nan'), np.float16('inf'), np.float64('-inf'),
                                   np.array([1.0, np.nan])],
                         ids=['float32-nan', 'float16-inf', 'float64-inf', 'array-nan'])
def test_encode_refuses_non_finite_numpy_values_in_free_form_fields(rng, value):
    doc = small_result_doc(rng)
    doc['forecast']['x'] = value
    with pytest.raises(MessageError, match='forecast holds NaN or Infinity'):
        encode(doc)


def test_encode_refuses_what_is_no_json_and_writes_arrays_when_orjson_cannot(rng):
    """A dataclass or a datetime (which orjson alone would write) is refused; a document
    orjson cannot write (an integer beyond 64 bits) is written by json.dumps, numpy arrays
    (a strided view too) as lists."""
    import dataclasses
    from datetime import UTC, datetime

    @dataclasses.dataclass
    class Thing:
        x: float = 1.0

    for odd in (Thing(), datetime(2016, 1, 9, tzinfo=UTC)):
        doc = small_result_doc(rng)
        doc['settings']['odd'] = odd
        with pytest.raises(MessageError, match='not JSON serializable'):
            encode(doc)
    doc = small_result_doc(rng)
    doc['settings'].update(big=2 ** 70, strided=np.arange(6.0).reshape(3, 2)[:, :1])
    written = json.loads(encode(doc))['settings']
    assert written['big'] == 2 ** 70 and written['strided'] == [[0.0], [2.0], [4.0]]
