"""The time axis of the grid documents (schema version 2), version 1 still read, and the
per-step quantification (issue 13, item 6)."""

import base64
import dataclasses
import json
from datetime import UTC, datetime

import numpy as np
import pytest

from grey_quant import IntervalSeries, QuantError, quantify, quantify_series
from grey_quant.wire import (
    doc_to_interval_series,
    doc_to_intervals,
    intervals_to_doc,
)
from grey_quant.wire import series_to_doc as intervals_series_to_doc
from msgs_json import MessageError, decode, encode
from wind_ingest import SyntheticJet, synthetic_series
from wind_ingest.wire import doc_to_ensemble, doc_to_series, series_to_doc

SMALL_JET = SyntheticJet(n_members=3)


def packed(values):
    values = np.asarray(values, '<f4')
    return {'dtype': '<f4', 'shape': list(values.shape),
            'data': base64.b64encode(values.tobytes()).decode()}


@pytest.fixture(scope='module')
def series():
    return synthetic_series(SMALL_JET, n_steps=3, step_h=6.0)


def test_a_series_round_trips_through_version_2(series):
    text = encode(series_to_doc(series))
    doc = decode(text, 'msgs_json/EnsembleWindGrid')
    assert doc['version'] == 2
    assert doc['valid_times'] == [t.isoformat() for t in series.valid_times]
    back = doc_to_series(doc)
    assert back.valid_times == series.valid_times
    for a, b in zip(back.steps, series.steps, strict=True):
        # float32 on the wire: equal to the float32 rounding of the original
        np.testing.assert_array_equal(a.east_mps, b.east_mps.astype('<f4'))
        np.testing.assert_array_equal(a.north_mps, b.north_mps.astype('<f4'))
        assert a.forecast_id == b.forecast_id and a.level_pa == b.level_pa


def test_intervals_are_quantified_per_step_and_round_trip(series):
    intervals = quantify_series(series, 'grey', 2.5)
    assert intervals.n_steps == 3
    for k, step in enumerate(series.steps):  # each step on its own members
        alone = quantify(step, 'grey', 2.5)
        np.testing.assert_array_equal(intervals.steps[k].east_hi_mps, alone.east_hi_mps)
        assert intervals.steps[k].valid_time == step.valid_time
    back = doc_to_interval_series(decode(encode(intervals_series_to_doc(intervals))))
    assert back.valid_times == intervals.valid_times
    for a, b in zip(back.steps, intervals.steps, strict=True):
        assert np.all(a.east_lo_mps <= b.east_lo_mps) and np.all(a.east_hi_mps >= b.east_hi_mps)
        assert np.all(b.east_hi_mps - a.east_hi_mps > -1e-5)


def test_version_1_documents_are_still_read_as_one_step(series):
    """A version-1 document written by hand as the old code wrote it: no valid_times,
    arrays without the time axis."""
    step = series.first
    v1 = {'schema': 'msgs_json/EnsembleWindGrid', 'version': 1, 'stamp_ns': 1,
          'forecast_id': 'old', 'source': 'x', 'valid_time': '2016-01-09T00:00:00+00:00',
          'level_pa': 25000.0, 'lat_deg': step.lat_deg.tolist(),
          'lon_deg': step.lon_deg.tolist(), 'east_mps': packed(step.east_mps),
          'north_mps': packed(step.north_mps)}
    old = doc_to_series(decode(json.dumps(v1)))
    assert len(old.steps) == 1 and old.valid_times == [datetime(2016, 1, 9, tzinfo=UTC)]
    np.testing.assert_array_equal(old.first.east_mps, step.east_mps.astype('<f4'))
    assert doc_to_ensemble(decode(json.dumps(v1))).forecast_id == 'old'
    iv = quantify(step)
    v1_iv = {**{k: v for k, v in intervals_to_doc(iv).items() if k != 'valid_times'},
             'version': 1}
    for name in ('east_lo_mps', 'east_hi_mps', 'north_lo_mps', 'north_hi_mps',
                 'east_mean_mps', 'north_mean_mps'):
        v1_iv[name] = packed(getattr(iv, name))
    read = doc_to_interval_series(decode(json.dumps(v1_iv)))
    assert read.n_steps == 1 and read.first.valid_time == iv.valid_time
    assert doc_to_intervals(decode(json.dumps(v1_iv))).lat_deg.size == iv.lat_deg.size


def test_a_reader_of_one_step_refuses_several(series):
    with pytest.raises(MessageError, match='3 valid times, expected one here'):
        doc_to_ensemble(decode(encode(series_to_doc(series))))
    intervals = quantify_series(series)
    with pytest.raises(MessageError, match='3 valid times, expected one here'):
        doc_to_intervals(decode(encode(intervals_series_to_doc(intervals))))


def test_an_unknown_version_names_the_supported_ones(series):
    doc = {**series_to_doc(series), 'version': 3}
    with pytest.raises(MessageError, match='version 3, this reader supports version 1, 2'):
        decode(json.dumps(doc))


def test_interval_steps_must_be_one_forecast_in_order(series):
    a, b, _ = quantify_series(series).steps
    with pytest.raises(QuantError, match='expected after step 0'):
        IntervalSeries((b, a))
    with pytest.raises(QuantError, match="forecast_id 'other'"):
        IntervalSeries((a, dataclasses.replace(b, forecast_id='other')))
