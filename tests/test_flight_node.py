"""The planner node plans a 3-D request (issue #23, item 5): the request's aircraft and
objective, the node's 3-D parameters as its defaults, a result of version 2 and the
nav_msgs/Path poses at the altitude of their flight level."""

import time

import numpy as np
from nav_msgs.msg import Path as PathMsg
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.wire import intervals_to_doc
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
from tests.conftest import random_ensemble
from tests.test_robustness import SMALL


def test_the_node_plans_a_3d_request_and_its_paths_have_altitudes(ros):
    ens = random_ensemble(np.random.default_rng(7), n_members=4, scale_mps=8.0).replace(
        level_pa=25_000.0, forecast_id='flight-node')
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(intervals_to_doc(quantify(ens)))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False),
        Parameter('objective', value='fuel')]))
    results = ros.listen('/plan/result', RESULT_QOS)
    paths = ros.listen('/plan/path/lower', LATCHED_QOS, msg_type=PathMsg)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    request = PlanRequest('fuel-1', (41.0, -10.0), (43.5, -5.0), standing=False,
                          aircraft='A359', mass_kg=220_000.0)
    text = encode(request_to_doc(request))

    sent: list[float] = []

    def answered():
        # Sent once the node subscribes, again every 15 s until answered (a request sent
        # before discovery is lost; one per spin would queue duplicates on a loaded machine).
        if not results and requests.get_subscription_count() and (
                not sent or time.monotonic() - sent[-1] > 15.0):
            requests.publish(String(data=text))
            sent.append(time.monotonic())
        return bool(results) and bool(paths)

    assert ros.spin_until(answered, timeout_s=300.0)
    doc = decode(results[-1].data)
    assert doc['status'] == 'ok', doc.get('error')
    assert doc['version'] == 2 and doc['request_id'] == 'fuel-1'
    s = doc['settings']
    # The request's aircraft and mass, the node's objective.
    assert (s['aircraft'], s['mass_kg'], s['objective']) == ('A359', 220_000.0, 'fuel')
    lower = doc['lower']
    # One level (250 hPa = FL340): the plan at its flight level, fuel burnt along.
    assert set(lower['flight_level']) == {340}
    assert lower['fuel_kg'][0] == 0.0 and lower['fuel_kg'][-1] > 0.0
    poses = paths[-1].poses
    assert [(p.pose.position.y, p.pose.position.x) for p in poses] == [
        tuple(v) for v in lower['path']]
    np.testing.assert_allclose([p.pose.position.z for p in poses], lower['altitude_m'],
                               atol=0.05)
    np.testing.assert_allclose(lower['altitude_m'], 10_363.0, atol=1.0)  # ISA, 250 hPa


def test_the_node_plans_a_forecast_of_levels_in_3d(ros):
    from grey_quant.wire import stack_to_doc

    rng = np.random.default_rng(11)
    levels = [random_ensemble(rng, n_members=4, scale_mps=8.0).replace(
        level_pa=pa, forecast_id='levels-node') for pa in (30_000.0, 25_000.0, 20_000.0)]
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(stack_to_doc([quantify(e) for e in levels]))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('fl_step', value=40)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    paths = ros.listen('/plan/path/upper', LATCHED_QOS, msg_type=PathMsg)
    assert ros.spin_until(lambda: bool(results) and bool(paths), timeout_s=300.0)
    doc = decode(results[-1].data)
    assert doc['status'] == 'ok', doc.get('error')
    # The default request (2-D) on a forecast of three levels: the 3-D time plan at the
    # TAS, on the flight levels every 40 (fl_step) between 300 and 200 hPa.
    assert doc['version'] == 2 and doc['request_id'] == 'default'
    assert doc['forecast']['levels_pa'] == [30_000.0, 25_000.0, 20_000.0]
    assert doc['settings']['flight']['flight_levels'] == [310, 350]
    upper = doc['upper']
    assert set(upper['flight_level']) <= {310, 350} and 'fuel_kg' not in upper
    np.testing.assert_allclose(upper['tas_mps'], 250.0 * 0.514444, atol=0.01)
    np.testing.assert_allclose([p.pose.position.z for p in paths[-1].poses],
                               upper['altitude_m'], atol=0.05)
