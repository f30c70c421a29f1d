"""The three nodes in one process: latching, re-publishing, bad input, parameters."""

import json

import numpy as np
import pytest
from rclpy.exceptions import InvalidParameterValueException, ParameterException
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.node import GreyQuantNode
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner import Planner, PlannerConfig, plan
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
from tests.conftest import random_ensemble
from wind_ingest import write_netcdf
from wind_ingest.node import WindIngestNode
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc

SMALL_GRID = [Parameter('dlat_deg', value=0.25), Parameter('dlon_deg', value=0.5),
              Parameter('fanout', value=3), Parameter('tas_kt', value=250.0),
              Parameter('default_origin_deg', value=[41.0, -10.0]),
              Parameter('default_destination_deg', value=[43.5, -5.0])]


def small_ensemble(seed=0, forecast_id='small'):
    ens = random_ensemble(np.random.default_rng(seed), n_members=4, scale_mps=8.0)
    return doc_to_ensemble(decode(encode({**ensemble_to_doc(ens), 'forecast_id': forecast_id})))


def test_ingest_latches_and_republishes_on_parameter_change(ros):
    node = ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=3)]))
    got = ros.listen('/wind/ensemble', LATCHED_QOS)  # subscribes after the publication
    assert ros.spin_until(lambda: len(got) == 1)
    first = decode(got[0].data, 'msgs_json/EnsembleWindGrid')
    assert first['east_mps']['shape'] == [1, 3, 41, 101]  # [times, members, lat, lon]
    node.set_parameters([Parameter('synthetic_seed', value=7)])
    assert ros.spin_until(lambda: len(got) == 2)
    second = decode(got[1].data)
    assert second['source'] == 'synthetic:seed=7' and second['forecast_id'] != first['forecast_id']


def test_ingest_reads_a_file_and_reports_a_bad_one(ros, tmp_path):
    path = tmp_path / 'ens.nc'
    write_netcdf(small_ensemble(), path)
    node = ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('source', value='file'), Parameter('file', value=str(path)),
        Parameter('data_dir', value=str(tmp_path))]))  # run-time files must be in it
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    assert ros.spin_until(lambda: len(got) == 1)
    assert decode(got[0].data)['east_mps']['shape'] == [1, 4, 5, 6]
    node.set_parameters([Parameter('file', value=str(tmp_path / 'missing.nc'))])
    assert ros.spin_until(lambda: ros.errors('wind_ingest'))
    assert 'missing.nc: cannot open (No such file or directory)' in ros.errors('wind_ingest')[-1]
    assert len(got) == 1  # what was published stays


def test_ingest_republishes_a_changed_file(ros, tmp_path):
    path = tmp_path / 'ens.nc'
    write_netcdf(small_ensemble(0, 'first'), path)
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('source', value='file'), Parameter('file', value=str(path)),
        Parameter('poll_period_s', value=0.2)]))
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    assert ros.spin_until(lambda: len(got) == 1)
    write_netcdf(small_ensemble(1, 'second'), path)
    assert ros.spin_until(lambda: len(got) == 2)
    assert decode(got[1].data)['forecast_id'] == 'second'


def test_grey_quant_publishes_the_librarys_intervals(ros):
    ens = small_ensemble()
    pub = ros.publisher('/wind/ensemble', LATCHED_QOS)
    pub.publish(String(data=encode(ensemble_to_doc(ens))))
    node = ros.add(GreyQuantNode(context=ros.context, parameter_overrides=[
        Parameter('c', value=1.5)]))
    got = ros.listen('/wind/intervals', LATCHED_QOS)
    assert ros.spin_until(lambda: len(got) == 1)
    iv = doc_to_intervals(decode(got[0].data))
    ref = doc_to_intervals(decode(encode(intervals_to_doc(quantify(ens, 'grey', 1.5)))))
    for name in ('east_lo_mps', 'east_hi_mps', 'north_lo_mps', 'north_hi_mps'):
        np.testing.assert_array_equal(getattr(iv, name), getattr(ref, name))
    node.set_parameters([Parameter('method', value='hull')])
    assert ros.spin_until(lambda: len(got) == 2)
    assert decode(got[1].data)['method'] == 'hull'
    result = node.set_parameters([Parameter('method', value='bayes')])[0]
    assert not result.successful and "expected one of grey, hull" in result.reason


def planner_result(ros, **wait):
    got = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: len(got) >= wait.get('count', 1))
    return [json.loads(m.data) for m in got]


def test_late_planner_gets_latched_intervals_and_plans_the_default(ros):
    ens = small_ensemble()
    ros.publisher('/wind/ensemble', LATCHED_QOS).publish(
        String(data=encode(ensemble_to_doc(ens))))
    iv_doc = intervals_to_doc(quantify(ens, 'grey'))
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=encode(iv_doc)))
    ros.spin_for(0.5)  # the planner joins late
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=SMALL_GRID))
    doc, = planner_result(ros)
    decode(json.dumps(doc), 'msgs_json/TrajectoryInterval')
    config = PlannerConfig(tas_mps=250 * 1852 / 3600, fanout=3, dlat_deg=0.25, dlon_deg=0.5)
    iv = doc_to_intervals(decode(encode(iv_doc)))
    ref = plan(iv, (41, -10), (43.5, -5), config, ensemble=ens,
               planner=Planner(iv.lat_deg, iv.lon_deg, config))
    assert doc['request_id'] == 'default' and doc['forecast_id'] == 'small'
    assert doc['lower']['time_s'] == ref.lower.time_s
    assert doc['upper']['time_s'] == ref.upper.time_s
    assert doc['coverage'] == {'members_inside': 4, 'members': 4}


def test_requests_are_answered_with_their_id(ros):
    ens = small_ensemble()
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(intervals_to_doc(quantify(ens, 'hull')))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL_GRID, Parameter('plan_default', value=False), Parameter('members', value=False)]))
    paths = ros.listen('/plan/path/lower', LATCHED_QOS, msg_type=__import__(
        'nav_msgs.msg', fromlist=['Path']).Path)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    ros.spin_for(0.5)
    requests.publish(String(data=encode(request_to_doc(
        PlanRequest('west-1', (43, -5), (41, -10), tas_mps=150.0, standing=False)))))
    requests.publish(String(data=encode(request_to_doc(
        PlanRequest('far-1', (43, -5), (60, 10), standing=False)))))
    docs = planner_result(ros, count=2)
    by_id = {d['request_id']: d for d in docs}
    assert by_id['west-1']['status'] == 'ok'
    assert by_id['west-1']['settings']['direction'] == 'westbound'
    assert by_id['west-1']['settings']['tas_mps'] == 150.0
    assert by_id['far-1']['status'] == 'error'
    assert 'destination (60, 10) lies outside the planning grid' in by_id['far-1']['error']
    assert ros.spin_until(lambda: paths)
    path = paths[-1]
    assert path.header.frame_id == 'wgs84'
    assert (path.poses[0].pose.position.x, path.poses[0].pose.position.y) == (-5.0, 43.0)


@pytest.mark.parametrize(('topic', 'node_cls'), [
    ('/wind/ensemble', GreyQuantNode), ('/wind/intervals', IntervalPlannerNode),
    ('/wind/ensemble', IntervalPlannerNode), ('/plan/request', IntervalPlannerNode)],
    ids=['quant-ensemble', 'planner-intervals', 'planner-ensemble', 'planner-request'])
def test_malformed_input_is_reported_and_the_next_good_one_served(ros, topic, node_cls):
    node = ros.add(node_cls(context=ros.context, parameter_overrides=(
        SMALL_GRID if node_cls is IntervalPlannerNode else [])))
    qos = REQUEST_QOS if topic == '/plan/request' else LATCHED_QOS
    out_topic = '/wind/intervals' if node_cls is GreyQuantNode else '/plan/result'
    out = ros.listen(out_topic, RESULT_QOS if out_topic == '/plan/result' else LATCHED_QOS)
    pub = ros.publisher(topic, qos)
    ens = small_ensemble()
    if node_cls is IntervalPlannerNode and topic != '/wind/intervals':
        ros.publisher('/wind/intervals', LATCHED_QOS).publish(
            String(data=encode(intervals_to_doc(quantify(ens, 'grey')))))
        assert ros.spin_until(lambda: len(out) == 1)  # the default request
    ros.spin_for(0.3)
    before = len(out)
    pub.publish(String(data='{"schema": "msgs_json/EnsembleWindGrid", "version": 9}'))
    assert ros.spin_until(lambda: ros.errors(node.get_name()))
    assert 'version 9' in ros.errors(node.get_name())[-1] or 'schema' in \
        ros.errors(node.get_name())[-1]
    good = {'/wind/ensemble': encode(ensemble_to_doc(ens)),
            '/wind/intervals': encode(intervals_to_doc(quantify(ens, 'hull'))),
            '/plan/request': encode(request_to_doc(PlanRequest('ok-1', (41, -10), (43, -5))))}
    pub.publish(String(data=good[topic]))
    assert ros.spin_until(lambda: len(out) > before)


@pytest.mark.parametrize(('node_cls', 'override', 'exc'), [
    (GreyQuantNode, Parameter('c', value=-1.0), InvalidParameterValueException),
    (GreyQuantNode, Parameter('method', value='bayes'), ParameterException),
    (WindIngestNode, Parameter('source', value='ftp'), ParameterException),
    (IntervalPlannerNode, Parameter('fanout', value=0), InvalidParameterValueException),
], ids=['negative-c', 'unknown-method', 'unknown-source', 'zero-fanout'])
def test_bad_parameter_override_stops_the_node_at_start(ros, node_cls, override, exc):
    with pytest.raises(exc):
        node_cls(context=ros.context, parameter_overrides=[override])


def test_all_three_nodes_on_one_executor(ros):
    """The one-process deployment (pipeline_bringup.pipeline) wires up as separate ones do."""
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=5)]))
    ros.add(GreyQuantNode(context=ros.context))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        Parameter('dlat_deg', value=0.5), Parameter('dlon_deg', value=1.0),
        Parameter('fanout', value=4)]))
    doc, = planner_result(ros)
    assert doc['status'] == 'ok' and doc['forecast_id'] == 'synthetic-jet-2016-5'
    assert doc['coverage']['members'] == 5
    assert doc['lower']['time_s'] <= doc['upper']['time_s']


def test_real_51_member_geostrophic_ensemble_plans_through_the_pipeline(ros):
    """ECMWF ENS z500 (51 members) -> geostrophic winds -> grey intervals -> plan."""
    from pathlib import Path

    grib = Path(__file__).parent / 'data' / 'ecmwf_ens51_z500_20120920T00_step96_metview.grib'
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('source', value='file'), Parameter('file', value=str(grib)),
        Parameter('geostrophic', value=True), Parameter('area', value='25,65,-50,20')]))
    ros.add(GreyQuantNode(context=ros.context))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        Parameter('dlat_deg', value=0.25), Parameter('dlon_deg', value=0.5),
        Parameter('fanout', value=6), Parameter('default_origin_deg', value=[45.0, -45.0]),
        Parameter('default_destination_deg', value=[50.0, 15.0])]))
    doc, = planner_result(ros)
    assert doc['status'] == 'ok', doc.get('error')
    assert doc['forecast_id'].endswith('500hPa:geostrophic')
    assert doc['forecast']['n_members'] == 51
    assert doc['coverage']['members'] == 51
    times = np.array([m['time_s'] for m in doc['members']])
    inside = (times >= doc['lower']['time_s']) & (times <= doc['upper']['time_s'])
    assert doc['coverage']['members_inside'] == int(inside.sum())  # grey: not guaranteed
    assert doc['lower']['time_s'] < doc['upper']['time_s']
