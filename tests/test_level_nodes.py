"""The nodes with a forecast of several pressure levels (issue 23, item 1): the ingest node's
``levels`` parameter publishes one stack (EnsembleWindGrid version 3), the quantifier
quantifies each level and publishes the stack of intervals (WindIntervalGrid version 3)."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.node import GreyQuantNode
from grey_quant.wire import doc_to_stack as intervals_of
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS
from tests.conftest import random_ensemble
from tests.level_fixtures import T_LEVELS_HPA, expected, write_levels_grib
from wind_ingest.node import WindIngestNode
from wind_ingest.wire import doc_to_stack as ensembles_of
from wind_ingest.wire import ensemble_to_doc


@pytest.fixture(scope='module')
def grib_levels(tmp_path_factory):
    return write_levels_grib(tmp_path_factory.mktemp('levels') / 'levels.grib2')


def ingest(ros, path, *params):
    return ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('source', value='file'), Parameter('file', value=str(path)),
        Parameter('poll_period_s', value=0.0), *params]))


def test_the_pipeline_carries_every_level_and_its_temperature(ros, grib_levels):
    ingest(ros, grib_levels, Parameter('levels', value='300,200'))
    ros.add(GreyQuantNode(context=ros.context, parameter_overrides=[Parameter('c', value=2.0)]))
    ensembles = ros.listen('/wind/ensemble', LATCHED_QOS)
    intervals = ros.listen('/wind/intervals', LATCHED_QOS)
    assert ros.spin_until(lambda: ensembles and intervals)
    doc = decode(ensembles[0].data, 'msgs_json/EnsembleWindGrid')
    assert doc['version'] == 3 and doc['levels_pa'] == [30000.0, 20000.0]
    assert doc['temperature_levels_pa'] == [30000.0]
    stack = ensembles_of(doc)
    for e, level in zip(stack, (300, 200), strict=True):  # the file's values (IEEE, exact)
        np.testing.assert_array_equal(e.east_mps, expected('u', level))
        np.testing.assert_array_equal(e.north_mps, expected('v', level))
        if level in T_LEVELS_HPA:
            np.testing.assert_array_equal(e.temperature_k, expected('t', level))
        else:
            assert e.temperature_k is None
    iv_doc = decode(intervals[0].data, 'msgs_json/WindIntervalGrid')
    assert iv_doc['version'] == 3 and iv_doc['forecast_id'] == doc['forecast_id']
    got = intervals_of(iv_doc)
    assert [iv.level_pa for iv in got] == [30000.0, 20000.0]
    for iv, e in zip(got, stack, strict=True):  # each level quantified alone, by the library
        ref = quantify(e, 'grey', 2.0)
        assert np.all(iv.east_lo_mps <= ref.east_lo_mps)
        assert np.all(iv.east_hi_mps >= ref.east_hi_mps)
        np.testing.assert_allclose(iv.east_hi_mps, ref.east_hi_mps, atol=1e-4)
        np.testing.assert_allclose(iv.north_lo_mps, ref.north_lo_mps, atol=1e-4)
        assert (iv.temperature_k is None) == (e.temperature_k is None)
        if e.temperature_k is not None:  # the two members' mean, to float32
            np.testing.assert_allclose(iv.temperature_k, e.temperature_k.mean(axis=1),
                                       rtol=1e-7)


def test_no_levels_publishes_one_level_as_before(ros, grib_levels):
    ingest(ros, grib_levels, Parameter('level_hpa', value=200.0))
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    assert ros.spin_until(lambda: got)
    doc = decode(got[0].data)
    assert doc['version'] == 2 and doc['level_pa'] == 20000.0  # no t at 200 hPa: version 2


def test_bad_levels_are_one_diagnostic_line_and_the_last_stack_stays(ros, grib_levels):
    node = ingest(ros, grib_levels, Parameter('levels', value='all'))
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    assert ros.spin_until(lambda: got)
    assert decode(got[0].data)['levels_pa'] == [30000.0, 25000.0, 20000.0]
    node.set_parameters([Parameter('levels', value='850,250')])
    assert ros.spin_until(lambda: ros.errors('wind_ingest'))
    error = ros.errors('wind_ingest')[-1]
    assert 'levels.grib2: no u/v at 850 hPa; it has u/v at 300, 250, 200 hPa' in error
    assert '\n' not in error
    node.set_parameters_atomically([Parameter('levels', value='250'),
                                    Parameter('level_hpa', value=250.0)])
    assert ros.spin_until(lambda: 'give one of them' in ros.errors('wind_ingest')[-1])
    assert 'level_hpa=250 and levels 250 hPa: give one of them' in ros.errors('wind_ingest')[-1]
    result = node.set_parameters([Parameter('levels', value='high')])[0]
    assert not result.successful
    assert "levels 'high', expected pressure levels in hPa separated by commas" in result.reason
    assert len(got) == 1  # what was published stays


def test_the_synthetic_source_refuses_levels(ros):
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=2), Parameter('levels', value='250,300')]))
    assert ros.spin_until(lambda: ros.errors('wind_ingest'))
    assert 'the synthetic ensemble has one level' in ros.errors('wind_ingest')[-1]


def test_the_quantifier_still_reads_and_writes_one_level_as_version_2(ros):
    ens = random_ensemble(np.random.default_rng(3), n_members=3, scale_mps=8.0)
    ros.publisher('/wind/ensemble', LATCHED_QOS).publish(
        String(data=encode(ensemble_to_doc(ens))))
    ros.add(GreyQuantNode(context=ros.context))
    got = ros.listen('/wind/intervals', LATCHED_QOS)
    assert ros.spin_until(lambda: got)
    assert decode(got[0].data)['version'] == 2
