"""The time axis of the grid documents (schema version 2), version 1 still read, and the
per-step quantification (issue 13, item 6)."""

import base64
import dataclasses
import json
from datetime import UTC, datetime

import numpy as np
import pytest

from grey_quant import QuantError, WindIntervals, quantify
from grey_quant.wire import (
    doc_to_intervals,
    intervals_to_doc,
)
from msgs_json import MessageError, decode, encode
from wind_ingest import EnsembleError, SyntheticJet, synthetic_series
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc

SMALL_JET = SyntheticJet(n_members=3)


def packed(values):
    values = np.asarray(values, '<f4')
    return {'dtype': '<f4', 'shape': list(values.shape),
            'data': base64.b64encode(values.tobytes()).decode()}


@pytest.fixture(scope='module')
def series():
    return synthetic_series(SMALL_JET, n_steps=3, step_h=6.0)


def test_a_series_round_trips_through_version_2(series):
    text = encode(ensemble_to_doc(series))
    doc = decode(text, 'msgs_json/EnsembleWindGrid')
    assert doc['version'] == 2
    assert doc['valid_times'] == [t.isoformat() for t in series.valid_times]
    back = doc_to_ensemble(doc)
    assert back.valid_times == series.valid_times
    for a, b in zip(back.steps, series.steps, strict=True):
        # float32 on the wire: equal to the float32 rounding of the original
        np.testing.assert_array_equal(a.east_mps, b.east_mps.astype('<f4'))
        np.testing.assert_array_equal(a.north_mps, b.north_mps.astype('<f4'))
        assert a.forecast_id == b.forecast_id and a.level_pa == b.level_pa


def test_intervals_are_quantified_per_step_and_round_trip(series):
    intervals = quantify(series, 'grey', 2.5)
    assert intervals.n_steps == 3
    for k, step in enumerate(series.steps):  # each step on its own members
        alone = quantify(step, 'grey', 2.5)
        np.testing.assert_array_equal(intervals.steps[k].east_hi_mps, alone.east_hi_mps)
        assert intervals.steps[k].valid_time == step.valid_time
    back = doc_to_intervals(decode(encode(intervals_to_doc(intervals))))
    assert back.valid_times == intervals.valid_times
    for a, b in zip(back.steps, intervals.steps, strict=True):
        assert np.all(a.east_lo_mps <= b.east_lo_mps) and np.all(a.east_hi_mps >= b.east_hi_mps)
        assert np.all(b.east_hi_mps - a.east_hi_mps > -1e-5)


def test_version_1_documents_are_still_read_as_one_step(series):
    """A version-1 document written by hand as the old code wrote it: no valid_times,
    arrays without the time axis."""
    step = series.step(0)
    v1 = {'schema': 'msgs_json/EnsembleWindGrid', 'version': 1, 'stamp_ns': 1,
          'forecast_id': 'old', 'source': 'x', 'valid_time': '2016-01-09T00:00:00+00:00',
          'level_pa': 25000.0, 'lat_deg': step.lat_deg.tolist(),
          'lon_deg': step.lon_deg.tolist(), 'east_mps': packed(step.east_mps[0]),
          'north_mps': packed(step.north_mps[0])}
    old = doc_to_ensemble(decode(json.dumps(v1)))
    assert len(old.steps) == 1 and old.valid_times == (datetime(2016, 1, 9, tzinfo=UTC),)
    np.testing.assert_array_equal(old.step(0).east_mps, step.east_mps.astype('<f4'))
    assert doc_to_ensemble(decode(json.dumps(v1))).forecast_id == 'old'
    iv = quantify(step)
    v1_iv = {**{k: v for k, v in intervals_to_doc(iv).items() if k != 'valid_times'},
             'version': 1}
    for name in ('east_lo_mps', 'east_hi_mps', 'north_lo_mps', 'north_hi_mps',
                 'east_mean_mps', 'north_mean_mps'):
        v1_iv[name] = packed(getattr(iv, name)[0])
    read = doc_to_intervals(decode(json.dumps(v1_iv)))
    assert read.n_steps == 1 and read.step(0).valid_time == iv.valid_time
    assert doc_to_intervals(decode(json.dumps(v1_iv))).lat_deg.size == iv.lat_deg.size


def test_a_document_reads_back_every_step(series):
    back = doc_to_ensemble(decode(encode(ensemble_to_doc(series))))
    assert back.valid_times == series.valid_times and back.shape == series.shape
    intervals = quantify(series)
    read = doc_to_intervals(decode(encode(intervals_to_doc(intervals))))
    assert read.valid_times == intervals.valid_times
    assert read.east_lo_mps.shape == intervals.east_lo_mps.shape == (3, *series.shape[2:])


def test_an_unknown_version_names_the_supported_ones(series):
    doc = {**ensemble_to_doc(series), 'version': 4}
    with pytest.raises(MessageError, match='version 4, this reader supports version 1, 2, 3'):
        decode(json.dumps(doc))


def test_interval_steps_must_be_one_forecast_in_order(series):
    a, b, _ = quantify(series).steps
    with pytest.raises(QuantError, match='expected after step 0'):
        WindIntervals.concat((b, a))
    with pytest.raises(QuantError, match="forecast_id 'other'"):
        WindIntervals.concat((a, dataclasses.replace(b, forecast_id='other')))


# -- one model per kind: the time axis is the model's (a frozen forecast is one step) -----

def test_a_step_is_a_frozen_model_of_views(series):
    """Step k of a forecast is the same type, one step long, its arrays views of the
    forecast's (no copy), its valid time the forecast's k-th."""
    step = series.step(1)
    assert type(step) is type(series) and step.n_steps == 1 and not step.in_time
    assert step.valid_times == (series.valid_times[1],)
    assert np.shares_memory(step.east_mps, series.east_mps)
    np.testing.assert_array_equal(step.east_mps[0], series.east_mps[1])
    assert series.at(series.valid_times[2]).valid_time == series.valid_times[2]
    assert [s.valid_time for s in series.steps] == list(series.valid_times)
    intervals = quantify(series)
    assert type(intervals.step(2)) is WindIntervals and intervals.step(-1).valid_time == \
        series.valid_times[-1]
    with pytest.raises(QuantError, match=r'step 3, expected 0\.\.2'):
        intervals.step(3)


def test_quantifying_a_forecast_quantifies_each_step_alone(series):
    """The intervals of the whole forecast at step k are those of step k on its own: the
    members of other steps never enter a step's interval."""
    whole = quantify(series, 'hull')
    for k in range(series.n_steps):
        alone = quantify(series.step(k), 'hull')
        np.testing.assert_array_equal(whole.east_hi_mps[k], series.east_mps[k].max(axis=0))
        np.testing.assert_array_equal(whole.step(k).north_lo_mps, alone.north_lo_mps)


def test_joined_steps_keep_what_differs_between_them_per_step(series):
    """concat joins frozen steps into one forecast; attributes all steps share stay shared,
    the others (a GRIB step's 'step') are each step's, and come back with the step."""
    parts = [s.replace(attributes={**s.attributes, 'step': str(6 * k)})
             for k, s in enumerate(series.steps)]
    joined = type(series).concat(parts)
    assert joined.attributes == series.attributes
    assert [a['step'] for a in joined.step_attributes] == ['0', '6', '12']
    assert [s.attributes['step'] for s in joined.steps] == ['0', '6', '12']
    np.testing.assert_array_equal(joined.north_mps, series.north_mps)
    with pytest.raises(EnsembleError, match='expected after step 0'):
        type(series).concat(parts[::-1])
    with pytest.raises(EnsembleError, match='step 1 has n_members 2, step 0 has 3'):
        type(series).concat([parts[0], parts[1].select([0, 1])])


def test_a_model_refuses_times_that_are_not_one_per_step(series):
    with pytest.raises(EnsembleError, match='2 valid times for 3 steps, expected one per step'):
        series.replace(valid_times=series.valid_times[:2])
    with pytest.raises(EnsembleError, match='need their valid times'):
        series.replace(valid_times=(None, *series.valid_times[1:]))
    with pytest.raises(EnsembleError, match=r'east_mps.shape=\(3, 41, 101\), must be '
                                            r'\(n_steps, n_members, 41, 101\)'):
        series.replace(east_mps=series.east_mps[0], north_mps=series.north_mps[0])


def test_a_step_field_is_one_object_so_fine_winds_interpolate_it_once(series):
    """The planner's fine-wind cache is keyed by an array's identity: the bounds of the
    lower and upper sweeps share their views, so each coarse field is interpolated once."""
    from interval_planner.planner import Planner, WindBound

    intervals = quantify(series.step(0))
    assert intervals.step_field('east_lo_mps', 0) is intervals.step_field('east_lo_mps', 0)
    planner = Planner(intervals.lat_deg, intervals.lon_deg)
    fine = planner.fine_winds()
    bounds = [WindBound.of_intervals(intervals, fast=True),
              WindBound.of_intervals(intervals, fast=False)]
    route = planner.route((30, -90), (60, 10))
    planner.sweep_winds(route, bounds, fine)
    assert len(fine) == 4  # north lo and hi, east lo and hi: each once for both sweeps


def test_concat_with_release_joins_the_same_and_lets_the_parts_go():
    """``release`` copies each part into the joined arrays and drops it from the caller's
    list (so a large forecast is not held twice); the result equals numpy's own join."""
    series = synthetic_series(SyntheticJet(n_members=2), n_steps=3)
    parts = [series.step(k).replace(east_mps=series.east_mps[k:k + 1].copy(),
                                    north_mps=series.north_mps[k:k + 1].copy())
             for k in range(3)]
    kept = list(parts)
    joined = type(series).concat(parts, release=True)
    assert parts[1:] == [None, None]
    np.testing.assert_array_equal(joined.east_mps, np.concatenate([p.east_mps for p in kept]))
    np.testing.assert_array_equal(joined.north_mps, np.concatenate([p.north_mps for p in kept]))
    assert joined.valid_times == series.valid_times
    again = list(kept)
    assert type(series).concat(again).valid_times == series.valid_times
    assert again == kept  # without release the caller's list is left alone


def test_the_steps_of_one_read_only_array_join_without_a_copy():
    """Parts that are the consecutive steps of one read-only array, all of them in order (a
    reader's steps), join as that array itself; any other parts are copied, and an array
    that is still writable is never taken in (its owner could change it afterwards)."""
    series = synthetic_series(SyntheticJet(n_members=2), n_steps=3)
    assert not series.east_mps.flags.writeable
    joined = type(series).concat(list(series.steps))
    assert joined.east_mps is series.east_mps and joined.north_mps is series.north_mps
    assert joined.valid_times == series.valid_times
    # Not all of its steps: a copy, equal to numpy's own join of them.
    parts = [series.step(0), series.step(2)]
    two = type(series).concat(parts)
    assert not np.shares_memory(two.east_mps, series.east_mps)
    np.testing.assert_array_equal(two.east_mps, series.east_mps[[0, 2]])
    # Steps of a writable array: copied, and the array stays writable.
    east, north = series.east_mps.copy(), series.north_mps.copy()
    own = [series.step(k).replace(east_mps=east[k:k + 1], north_mps=north[k:k + 1])
           for k in range(3)]
    copied = type(series).concat(own)
    assert not np.shares_memory(copied.east_mps, east) and east.flags.writeable
    np.testing.assert_array_equal(copied.east_mps, east)
    np.testing.assert_array_equal(copied.north_mps, north)


def test_one_step_parts_with_their_own_step_attributes_join():
    """A frozen part may carry its provenance as ``step_attributes`` (one dict): joined, each
    part's own attributes merged with its shared ones, what all share stays shared."""
    series = synthetic_series(SyntheticJet(n_members=2), n_steps=3)
    runs = ['2016-01-09T00:00+00:00', '2016-01-09T00:00+00:00', '2016-01-09T06:00+00:00']
    parts = [series.step(k).replace(attributes={**series.attributes, 'run': runs[k]},
                                    step_attributes=({'step': str(6 * k)},))
             for k in range(3)]
    assert all(p.n_steps == 1 and p.step_attributes for p in parts)
    kept = list(parts)
    for release in (False, True):
        joined = type(series).concat(parts, release=release)
        assert joined.attributes == series.attributes
        assert joined.step_attributes == tuple({'run': runs[k], 'step': str(6 * k)}
                                               for k in range(3))
        assert joined.provenance == joined.step_attributes
        assert [s.attributes['step'] for s in joined.steps] == ['0', '6', '12']
        np.testing.assert_array_equal(joined.east_mps, series.east_mps)
        assert joined.valid_times == series.valid_times
        if release:  # the caller's list is let go part by part, as for plain parts
            assert all(p is None for p in parts[1:])
        else:
            assert parts == kept
    # Two parts that each hold one step attribute only, nothing shared but the series'.
    a, b = (series.step(k).replace(step_attributes=({'step': str(k)},)) for k in (0, 1))
    assert type(series).concat([a, b]).step_attributes == ({'step': '0'}, {'step': '1'})
