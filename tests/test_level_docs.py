"""The documents' level axis (issue 23, item 1): EnsembleWindGrid and WindIntervalGrid
version 3 carry a stack of pressure levels and its temperature; versions 1 and 2 are still
read as one level, and a one level stack without temperature is still written as version 2."""

import base64
import json

import numpy as np
import pytest

from grey_quant import QuantError, quantify, quantify_stack
from grey_quant import wire as interval_wire
from msgs_json import READ_VERSIONS, SCHEMA_VERSIONS, MessageError, decode, encode
from wind_ingest import SyntheticJet, synthetic_series
from wind_ingest import wire as ensemble_wire
from wind_ingest.levels import stack_id
from wind_ingest.wire import declared_size_problem

LEVELS_PA = (30000.0, 25000.0, 20000.0)
WARM_PA = (30000.0, 20000.0)  # the levels with a temperature


def packed(values):
    values = np.asarray(values, '<f4')
    return {'dtype': '<f4', 'shape': list(values.shape),
            'data': base64.b64encode(values.tobytes()).decode()}


@pytest.fixture(scope='module')
def stack():
    """Three levels of a synthetic forecast (2 steps, 3 members), each its own winds (the
    series scaled per level), temperature at 300 and 200 hPa only."""
    base = synthetic_series(SyntheticJet(n_members=3), n_steps=2, step_h=6.0)
    levels = []
    for k, level_pa in enumerate(LEVELS_PA):
        temperature = None
        if level_pa in WARM_PA:
            temperature = 230.0 - 5.0 * k + 0.01 * np.arange(base.east_mps.size).reshape(
                base.shape) % 3.0
        levels.append(base.replace(east_mps=base.east_mps * (0.8 + 0.2 * k),
                                   north_mps=base.north_mps - k, level_pa=level_pa,
                                   forecast_id=f'syn.grib2:20160109T00+0h:{level_pa / 100:g}hPa',
                                   temperature_k=temperature))
    return tuple(levels)


def round_trip(doc, expected):
    return decode(encode(doc), expected)


def test_the_written_versions_are_three_and_every_version_is_read():
    for name in ('msgs_json/EnsembleWindGrid', 'msgs_json/WindIntervalGrid'):
        assert SCHEMA_VERSIONS[name] == 3 and READ_VERSIONS[name] == (1, 2, 3)


def test_an_ensemble_stack_round_trips_through_version_3(stack):
    doc = ensemble_wire.stack_to_doc(stack)
    assert doc['version'] == 3 and doc['levels_pa'] == list(LEVELS_PA)
    assert doc['east_mps']['shape'] == [3, 2, 3, *stack[0].shape[2:]]
    assert doc['temperature_levels_pa'] == list(WARM_PA)
    assert doc['temperature_k']['shape'] == [2, 2, 3, *stack[0].shape[2:]]
    assert doc['forecast_id'] == 'syn.grib2:20160109T00+0h:300..200hPa'
    assert 'level_pa' not in doc
    back = ensemble_wire.doc_to_stack(round_trip(doc, 'msgs_json/EnsembleWindGrid'))
    assert [e.level_pa for e in back] == list(LEVELS_PA)
    for a, b in zip(back, stack, strict=True):
        np.testing.assert_array_equal(a.east_mps, b.east_mps.astype('<f4'))
        np.testing.assert_array_equal(a.north_mps, b.north_mps.astype('<f4'))
        assert a.valid_times == b.valid_times and a.forecast_id == b.forecast_id
        assert a.source == b.source and a.attributes == {
            k: v for k, v in b.attributes.items() if isinstance(v, (str, int, float, bool))}
        if b.temperature_k is None:
            assert a.temperature_k is None
        else:
            np.testing.assert_array_equal(a.temperature_k, b.temperature_k.astype('<f4'))


def test_a_one_level_stack_without_temperature_stays_version_2(stack):
    plain = stack[1]
    assert plain.temperature_k is None
    doc = ensemble_wire.stack_to_doc((plain,), stamp_ns=5)
    assert doc == ensemble_wire.ensemble_to_doc(plain, stamp_ns=5) and doc['version'] == 2
    (back,) = ensemble_wire.doc_to_stack(round_trip(doc, 'msgs_json/EnsembleWindGrid'))
    assert back.level_pa == 25000.0
    iv = quantify(plain)
    assert interval_wire.stack_to_doc((iv,), stamp_ns=5) == \
        interval_wire.intervals_to_doc(iv, stamp_ns=5)


def test_one_ensemble_with_temperature_is_a_one_level_version_3(stack):
    warm = stack[0]
    doc = ensemble_wire.ensemble_to_doc(warm)
    assert doc['version'] == 3 and doc['levels_pa'] == [30000.0]
    back = ensemble_wire.doc_to_ensemble(round_trip(doc, 'msgs_json/EnsembleWindGrid'))
    np.testing.assert_array_equal(back.temperature_k, warm.temperature_k.astype('<f4'))
    with pytest.raises(MessageError, match=r'EnsembleWindGrid: holds 3 pressure levels '
                                           r'\(\[30000.0, 25000.0, 20000.0\] Pa\), expected one: '
                                           r'read it as a stack \(doc_to_stack\)'):
        ensemble_wire.doc_to_ensemble(ensemble_wire.stack_to_doc(stack))


def test_old_documents_are_read_as_a_one_level_stack(stack):
    step = stack[1].step(0)
    v1 = {'schema': 'msgs_json/EnsembleWindGrid', 'version': 1, 'stamp_ns': 1,
          'forecast_id': 'old', 'source': 'x', 'valid_time': '2016-01-09T00:00:00+00:00',
          'level_pa': 25000.0, 'lat_deg': step.lat_deg.tolist(),
          'lon_deg': step.lon_deg.tolist(), 'east_mps': packed(step.east_mps[0]),
          'north_mps': packed(step.north_mps[0])}
    (old,) = ensemble_wire.doc_to_stack(decode(json.dumps(v1)))
    assert old.level_pa == 25000.0 and old.forecast_id == 'old' and old.temperature_k is None
    np.testing.assert_array_equal(old.east_mps, step.east_mps.astype('<f4'))
    v2 = ensemble_wire.ensemble_to_doc(stack[1])
    (read,) = ensemble_wire.doc_to_stack(round_trip(v2, 'msgs_json/EnsembleWindGrid'))
    assert read.valid_times == stack[1].valid_times
    iv = quantify(stack[1])
    (back,) = interval_wire.doc_to_stack(round_trip(interval_wire.intervals_to_doc(iv),
                                                    'msgs_json/WindIntervalGrid'))
    assert back.level_pa == 25000.0 and back.n_steps == 2


def test_interval_stacks_round_trip_and_never_shrink(stack):
    intervals = quantify_stack(stack, 'grey', 2.5)
    assert [iv.level_pa for iv in intervals] == list(LEVELS_PA)
    for iv, e in zip(intervals, stack, strict=True):  # each level on its own members
        np.testing.assert_array_equal(iv.east_hi_mps, quantify(e, 'grey', 2.5).east_hi_mps)
    doc = interval_wire.stack_to_doc(intervals)
    assert doc['version'] == 3 and doc['east_lo_mps']['shape'] == [3, 2, *stack[0].shape[2:]]
    assert doc['temperature_k']['shape'] == [2, 2, *stack[0].shape[2:]]
    back = interval_wire.doc_to_stack(round_trip(doc, 'msgs_json/WindIntervalGrid'))
    for a, b, e in zip(back, intervals, stack, strict=True):
        assert a.level_pa == b.level_pa and a.forecast_id == b.forecast_id
        assert np.all(a.east_lo_mps <= b.east_lo_mps) and np.all(a.east_hi_mps >= b.east_hi_mps)
        assert np.all(a.north_lo_mps <= b.north_lo_mps)
        assert np.all(a.north_hi_mps >= b.north_hi_mps)
        assert np.max(a.east_hi_mps - b.east_hi_mps) < 1e-4
        if e.temperature_k is None:
            assert a.temperature_k is None
        else:  # the members' mean, to float32
            np.testing.assert_allclose(a.temperature_k, e.temperature_k.mean(axis=1),
                                       rtol=1e-7)
    with pytest.raises(MessageError, match='WindIntervalGrid: holds 3 pressure levels'):
        interval_wire.doc_to_intervals(round_trip(doc, 'msgs_json/WindIntervalGrid'))


def test_a_stack_quantified_otherwise_per_level_is_refused(stack):
    a = quantify(stack[0], 'grey', 2.5)
    b = quantify(stack[1], 'hull')
    with pytest.raises(MessageError, match="level 1 of the stack has method 'hull', level 0 "
                                           "'grey': the levels of one document share it"):
        interval_wire.stack_to_doc((a, b))
    with pytest.raises(QuantError, match='expected pressure descending'):
        quantify_stack(stack[::-1])


def _v3(stack):
    return json.loads(encode(ensemble_wire.stack_to_doc(stack)))


@pytest.mark.parametrize('change, match', [
    (lambda d: d.update(temperature_levels_pa=[30000.0]),
     r'temperature_k has shape \[2, 2, 3, .*\], expected \[1, 2, 3, '),
    (lambda d: d.update(temperature_levels_pa=[30000.0, 50000.0]),
     r'temperature_levels_pa \[30000.0, 50000.0\], expected levels of levels_pa'),
    (lambda d: d.update(temperature_levels_pa=[20000.0, 30000.0]),
     r'temperature_levels_pa \[20000.0, 30000.0\], expected the order of levels_pa'),
    (lambda d: d.pop('temperature_levels_pa'), 'temperature_levels_pa'),
    (lambda d: d.update(level_pa=25000.0), r'at \(document\)'),
    (lambda d: d.pop('levels_pa'), 'levels_pa'),
    (lambda d: d.update(levels_pa=[20000.0, 25000.0, 30000.0], temperature_levels_pa=[20000.0,
                                                                                      30000.0]),
     r'levels of the stack are 20000, 25000, 30000 Pa, expected pressure descending'),
    (lambda d: d.update(level_forecast_ids=['a', 'b']),
     'level_forecast_ids holds 2 ids for 3 levels, expected one per level'),
    (lambda d: d.update(east_mps=d['north_mps'] | {'shape': d['north_mps']['shape'][1:]}),
     r'east_mps has shape \[2, 3, .*\], expected \[levels, times, members, lat, lon\]'),
    (lambda d: d.update(temperature_k=packed(np.full(d['temperature_k']['shape'], -50.0))),
     r'temperature_k reaches -50.0 K, expected 150..350 K \(Celsius\?\)'),
], ids=['t-count', 't-level-absent', 't-order', 't-without-levels', 'level_pa-in-v3',
        'no-levels_pa', 'ascending', 'ids', 'no-level-axis', 'celsius'])
def test_bad_version_3_documents_are_refused_in_one_line(stack, change, match):
    doc = _v3(stack)
    change(doc)
    with pytest.raises(MessageError, match=match) as info:
        ensemble_wire.doc_to_stack(decode(json.dumps(doc), 'msgs_json/EnsembleWindGrid'))
    assert '\n' not in str(info.value)


def test_version_2_documents_may_not_carry_the_level_fields(stack):
    doc = json.loads(encode(ensemble_wire.ensemble_to_doc(stack[1])))
    doc['levels_pa'] = [25000.0]
    with pytest.raises(MessageError, match='levels_pa'):
        decode(json.dumps(doc))
    intervals = json.loads(encode(interval_wire.intervals_to_doc(quantify(stack[1]))))
    intervals['temperature_k'] = intervals['east_mean_mps']
    with pytest.raises(MessageError, match='temperature'):
        decode(json.dumps(intervals))


def test_declared_sizes_of_version_3_count_members_on_their_axis(stack):
    doc = _v3(stack)
    assert declared_size_problem(doc, max_members=3, max_wind_nodes=10**6) is None
    assert declared_size_problem(doc, max_members=2, max_wind_nodes=10**6) == \
        '3 members, expected at most 2 (max_members)'


def test_the_stack_id():
    assert stack_id(['a', 'a'], [30000.0, 25000.0]) == 'a'
    assert stack_id(['f:r:300hPa', 'f:r:250hPa'], [30000.0, 25000.0]) == 'f:r:300..250hPa'
    assert stack_id(['f:300hPa:g', 'f:250hPa:g'], [30000.0, 25000.0]) == 'f:300..250hPa:g'
    assert stack_id(['a', 'b', 'c'], [3.0, 2.0, 1.0]) == 'a+2 levels'
    assert len(stack_id(['x' * 256, 'y'], [2.0, 1.0])) <= 256
