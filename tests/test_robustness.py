"""Robustness: the bad-input catalogue on library and nodes, fuzzing, faults, load, shutdown."""

import base64
import dataclasses
import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant import quantify
from grey_quant.node import GreyQuantNode
from grey_quant.wire import doc_to_intervals, intervals_to_doc
from interval_planner import Planner, PlannerConfig, PlannerError, plan
from interval_planner.node import IntervalPlannerNode
from interval_planner.settings import BY_NAME
from interval_planner.wire import PlanRequest, request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS, local_ros_env
from tests.conftest import random_ensemble
from tests.ros_helpers import ShmWatch
from wind_ingest import WindEnsemble
from wind_ingest.wire import doc_to_ensemble, ensemble_to_doc

REPO = Path(__file__).resolve().parents[1]
SMALL = [Parameter('dlat_deg', value=0.25), Parameter('dlon_deg', value=0.5),
         Parameter('fanout', value=3), Parameter('tas_kt', value=250.0),
         Parameter('default_origin_deg', value=[41.0, -10.0]),
         Parameter('default_destination_deg', value=[43.5, -5.0])]


def ensemble_doc(seed=0, forecast_id='good', n_members=4):
    ens = random_ensemble(np.random.default_rng(seed), n_members=n_members, scale_mps=8.0)
    return {**ensemble_to_doc(ens), 'forecast_id': forecast_id}


def packed(values):
    values = np.asarray(values, '<f4')
    return {'dtype': '<f4', 'shape': list(values.shape),
            'data': base64.b64encode(values.tobytes()).decode()}


def mutated(doc, **changes):
    doc = json.loads(json.dumps(doc))
    for key, value in changes.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    return json.dumps(doc)


# (case id, text, what the error must say): each is refused by decode + conversion.
ENSEMBLE_CATALOGUE = [
    ('malformed-json', '{"schema": "msgs_json/EnsembleWindGrid", ', 'not valid JSON'),
    ('wrong-schema', mutated(ensemble_doc(), schema='msgs_json/PlanRequest'),
     "schema 'msgs_json/PlanRequest', expected 'msgs_json/EnsembleWindGrid'"),
    ('wrong-version', mutated(ensemble_doc(), version=7), 'version 7'),
    ('missing-field', mutated(ensemble_doc(), east_mps=None), '"east_mps" is a required'),
    ('wrong-array-length', mutated(ensemble_doc(), east_mps={
        **ensemble_doc()['east_mps'], 'data': base64.b64encode(b'\0' * 8).decode()}),
     'data holds 8 bytes'),
    ('nan-literal', json.dumps(ensemble_doc()).replace('"level_pa": null', '"level_pa": NaN'),
     'NaN is not allowed'),
    ('infinity-in-array', mutated(ensemble_doc(), east_mps=packed(
        np.full((1, 4, 5, 6), np.inf))), 'holds 120 non-finite values'),
    ('absurd-wind', mutated(ensemble_doc(), north_mps=packed(np.full((1, 4, 5, 6), 900.0))),
     'reaches 900.0 m/s, expected at most 200'),
    ('empty-ensemble', mutated(ensemble_doc(), east_mps=packed(np.zeros((1, 0, 5, 6))),
                               north_mps=packed(np.zeros((1, 0, 5, 6)))), 'no members'),
    ('one-column', mutated(ensemble_doc(), lon_deg=[-10.0]), 'lon_deg: [-10.0] has less than 2'),
    ('unsorted-axis', mutated(ensemble_doc(), lat_deg=[40.0, 42.0, 41.0, 43.0, 44.0]),
     'lat_deg must be strictly increasing'),
]


@pytest.mark.parametrize(('case', 'text', 'match'), ENSEMBLE_CATALOGUE,
                         ids=[c[0] for c in ENSEMBLE_CATALOGUE])
def test_ensemble_catalogue_library(case, text, match):
    with pytest.raises(MessageError) as info:
        doc_to_ensemble(decode(text, 'msgs_json/EnsembleWindGrid'))
    assert match in str(info.value)


def test_oversized_message_library():
    text = json.dumps(ensemble_doc())
    with pytest.raises(MessageError, match=f'document of {len(text)} bytes exceeds the limit'):
        decode(text, max_bytes=len(text) - 1)


def test_single_member_is_planned_not_refused():
    ens = doc_to_ensemble(decode(json.dumps(ensemble_doc(n_members=1))))
    result = plan(quantify(ens), (41, -10), (43.5, -5),
                  PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5),
                  ensemble=ens)
    assert result.lower.time_s == result.upper.time_s == result.members[0].time_s


REQUEST_CATALOGUE = [
    ('outside', {'origin_deg': [10.0, -10.0]}, 'origin (10, -10) lies outside the planning'),
    ('equal', {'destination_deg': [41.0, -10.0]}, 'fall in the same grid column'),
    # (A headwind above TAS, unreachable: tests/test_bellman.py; TAS itself is bounded by
    # the settings table to 50 .. 770 kt, refused by the schema below that.)
]


@pytest.mark.parametrize(('case', 'fields', 'match'), REQUEST_CATALOGUE,
                         ids=[c[0] for c in REQUEST_CATALOGUE])
def test_request_catalogue_library(case, fields, match):
    doc = json.loads(encode(request_to_doc(PlanRequest('r', (41.0, -10.0), (43.5, -5.0)))))
    req = request_from_doc(decode(json.dumps({**doc, **fields})))
    ens = doc_to_ensemble(decode(json.dumps(ensemble_doc())))
    config = PlannerConfig(tas_mps=req.tas_mps or 120.0, fanout=3, dlat_deg=0.25,
                           dlon_deg=0.5)
    with pytest.raises(PlannerError, match=re.escape(match)):
        plan(quantify(ens), req.origin_deg, req.destination_deg, config)


@pytest.mark.parametrize(('case', 'text', 'match'), ENSEMBLE_CATALOGUE,
                         ids=[c[0] for c in ENSEMBLE_CATALOGUE])
def test_ensemble_catalogue_on_the_running_node(ros, case, text, match):
    """grey_quant reports each bad ensemble, keeps its last intervals latched untouched,
    and serves the next good ensemble."""
    node = ros.add(GreyQuantNode(context=ros.context))
    pub = ros.publisher('/wind/ensemble', LATCHED_QOS)
    out = ros.listen('/wind/intervals', LATCHED_QOS)
    pub.publish(String(data=encode(ensemble_doc(0, 'first'))))
    assert ros.spin_until(lambda: len(out) == 1)
    pub.publish(String(data=text))
    assert ros.spin_until(lambda: ros.errors('grey_quant'))
    assert match in ros.errors('grey_quant')[-1]
    ros.spin_for(0.2)
    assert len(out) == 1
    late = ros.listen('/plan/late', LATCHED_QOS)  # placeholder topic: keep the probe busy
    del late
    # A late subscriber still gets the last good intervals, bit for bit.
    from rclpy.node import Node

    late_node = ros.add(Node('late', context=ros.context))
    late_msgs = []
    late_node.create_subscription(String, '/wind/intervals', late_msgs.append, LATCHED_QOS)
    assert ros.spin_until(lambda: late_msgs)
    assert late_msgs[0].data == out[0].data
    pub.publish(String(data=encode(ensemble_doc(1, 'second'))))
    assert ros.spin_until(lambda: len(out) == 2)
    assert json.loads(out[1].data)['forecast_id'] == 'second'
    assert node.diagnostics.counts['rejected'] == 1


@pytest.mark.parametrize(('case', 'fields', 'match'), REQUEST_CATALOGUE + [
    ('missing-field', {'destination_deg': None}, '"destination_deg" is a required'),
    ('nan', {'tas_mps': 'NaN'}, 'NaN is not allowed'),
    ('oversized', {'request_id': 'x' * 300}, 'longer than 256'),
], ids=[c[0] for c in REQUEST_CATALOGUE] + ['missing-field', 'nan', 'oversized'])
def test_request_catalogue_on_the_running_node(ros, case, fields, match):
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=encode(intervals_to_doc(
        quantify(doc_to_ensemble(decode(json.dumps(ensemble_doc()))))))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: len(results) == 1)  # the default request
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    ros.spin_for(0.3)
    doc = json.loads(encode(request_to_doc(PlanRequest('bad', (41.0, -10.0), (43.5, -5.0)))))
    for key, value in fields.items():
        if value is None:
            doc.pop(key)
        else:
            doc[key] = value
    text = json.dumps(doc).replace('"NaN"', 'NaN')
    requests.publish(String(data=text))
    assert ros.spin_until(lambda: ros.errors('interval_planner'))
    assert match in ros.errors('interval_planner')[-1]
    if case != 'oversized':  # a readable id is answered: the client is not left waiting
        assert ros.spin_until(lambda: any(d['request_id'] == 'bad' for d in ros.docs(
            '/plan/result')))
        answer, = (d for d in ros.docs('/plan/result') if d['request_id'] == 'bad')
        assert answer['status'] == 'error' and match in answer['error']
    requests.publish(String(data=encode(request_to_doc(PlanRequest('good', (41.0, -10.0),
                                                                   (43.5, -5.0))))))
    assert ros.spin_until(lambda: any(d['request_id'] == 'good' for d in ros.docs(
        '/plan/result')))
    first = ros.docs('/plan/result')[0]
    assert first['request_id'] == 'default' and first['status'] == 'ok'
    if case == 'oversized':  # an id that cannot be echoed gets no answer, only the report
        assert 'bad' not in {d['request_id'][:3] for d in ros.docs('/plan/result')}


# -- fuzzing ---------------------------------------------------------------------------

FUZZ = {'inputs': 0}

json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=False,
                                                                       allow_infinity=False)
    | st.text(max_size=20),
    lambda children: st.lists(children, max_size=5) | st.dictionaries(
        st.text(max_size=10), children, max_size=5), max_leaves=20)

GOOD = {
    'msgs_json/EnsembleWindGrid': (ensemble_doc(), doc_to_ensemble),
    'msgs_json/WindIntervalGrid': (intervals_to_doc(quantify(
        random_ensemble(np.random.default_rng(2)))), doc_to_intervals),
    'msgs_json/PlanRequest': (request_to_doc(PlanRequest('f', (41.0, -10.0), (43.5, -5.0))),
                              request_from_doc),
}


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(schema=st.sampled_from(sorted(GOOD)), key=st.text(max_size=15), value=json_values,
       drop=st.booleans())
def test_fuzz_decode_and_convert_raise_only_message_errors(schema, key, value, drop):
    """Mutated documents: either a valid model or a MessageError, never anything else."""
    FUZZ['inputs'] += 1
    doc, convert = GOOD[schema]
    doc = json.loads(json.dumps(doc))
    keys = sorted(doc)
    target = keys[hash(key) % len(keys)] if key else key
    if drop and target in doc:
        del doc[target]
    else:
        doc[target] = value
    try:
        convert(decode(json.dumps(doc), schema))
    except MessageError:
        pass


@settings(max_examples=300, deadline=None)
@given(raw=st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_fuzz_raw_bytes(raw):
    FUZZ['inputs'] += 1
    try:
        decode(raw)
    except MessageError:
        pass


FUZZ_PLANNER = Planner(np.arange(40.0, 45.0), np.arange(-10.0, -4.0),
                       PlannerConfig(tas_mps=120.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5))
FUZZ_INTERVALS = quantify(random_ensemble(np.random.default_rng(3)))
coordinates = st.floats(-200, 200, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(origin=st.tuples(st.floats(-90, 90), coordinates),
       destination=st.tuples(st.floats(-90, 90), coordinates),
       tas=st.floats(*BY_NAME['tas_kt'].range_si))
def test_fuzz_plan_requests(origin, destination, tas):
    """Any request the schema admits plans or gives a PlannerError, nothing else."""
    FUZZ['inputs'] += 1
    planner = FUZZ_PLANNER.for_config(dataclasses.replace(FUZZ_PLANNER.config, tas_mps=tas))
    try:
        result = plan(FUZZ_INTERVALS, origin, destination, planner.config, planner=planner)
    except PlannerError:
        return
    assert 0 < result.lower.time_s <= result.upper.time_s


def test_fuzz_count_is_recorded(capsys):
    """Runs after the fuzz tests (file order): report how many inputs they tried."""
    with capsys.disabled():
        print(f"\nfuzzing tried {FUZZ['inputs']} inputs")
    assert FUZZ['inputs'] >= 900


# -- faults ----------------------------------------------------------------------------

def test_planner_started_before_ingest_waits_then_plans(ros):
    from wind_ingest.node import WindIngestNode

    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        Parameter('dlat_deg', value=0.5), Parameter('dlon_deg', value=1.0),
        Parameter('fanout', value=4)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    ros.spin_for(1.0)
    assert not results
    ros.add(GreyQuantNode(context=ros.context))
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=3)]))
    assert ros.spin_until(lambda: results, timeout_s=30)
    assert json.loads(results[0].data)['status'] == 'ok'


def test_new_forecasts_while_planning_each_get_a_result_in_order(ros):
    """Three forecasts back to back while the planner is busy with members."""
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members_wait_s', value=10.0)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    pub_e = ros.publisher('/wind/ensemble', LATCHED_QOS)
    pub_i = ros.publisher('/wind/intervals', LATCHED_QOS)
    ros.spin_for(0.5)
    for k, name in enumerate(('f1', 'f2', 'f3')):
        doc = ensemble_doc(k, name)
        pub_e.publish(String(data=encode(doc)))
        ens = doc_to_ensemble(decode(json.dumps(doc)))
        pub_i.publish(String(data=encode(intervals_to_doc(quantify(ens)))))
    assert ros.spin_until(lambda: len(results) >= 3, timeout_s=30)
    docs = ros.docs('/plan/result')
    assert [d['forecast_id'] for d in docs] == ['f1', 'f2', 'f3']
    assert all(d['coverage']['members'] == 4 for d in docs)


def test_burst_of_200_requests_gets_200_results(ros):
    ens = doc_to_ensemble(decode(json.dumps(ensemble_doc())))
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(
        String(data=encode(intervals_to_doc(quantify(ens)))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    ros.spin_for(0.5)
    rng = np.random.default_rng(7)
    for i in range(200):
        requests.publish(String(data=encode(request_to_doc(PlanRequest(
            f'r{i:03d}', (float(rng.uniform(40, 44)), -10.0), (float(rng.uniform(40, 44)), -5.0),
            standing=False)))))
    assert ros.spin_until(lambda: len(results) >= 200, timeout_s=60)
    ros.spin_for(0.3)
    ids = [d['request_id'] for d in ros.docs('/plan/result')]
    assert sorted(ids) == [f'r{i:03d}' for i in range(200)]  # none lost, none twice
    assert ids == sorted(ids)  # answered in order


def run_module(module, env, *params):
    return subprocess.Popen([sys.executable, '-m', module, '--ros-args', *params], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def test_killed_node_restarts_from_latched_state(ros_domain):
    from tests.ros_helpers import RosHarness

    env = local_ros_env(ros_domain)
    small = ['-p', 'dlat_deg:=0.25', '-p', 'dlon_deg:=0.5', '-p', 'fanout:=5']
    procs = [run_module('wind_ingest.node', env, '-p', 'synthetic_members:=5'),
             run_module('grey_quant.node', env),
             run_module('interval_planner.node', env, *small)]
    ros = RosHarness(domain_id=ros_domain)
    killed = procs[1]
    watch = ShmWatch(lambda: [killed.pid] if killed.poll() is None else [])
    try:
        results = ros.listen('/plan/result', RESULT_QOS)
        assert ros.spin_until(lambda: results, timeout_s=60)
        watch.sample()
        procs[1].send_signal(signal.SIGKILL)
        procs[1].wait(10)
        watch.stop()
        watch.remove_left()  # the SIGKILLed node's segment and ports, only those
        procs[1] = run_module('grey_quant.node', env)  # restarted: gets the latched ensemble
        assert ros.spin_until(lambda: len(results) >= 2, timeout_s=60)
        docs = ros.docs('/plan/result')
        assert docs[1]['forecast_id'] == docs[0]['forecast_id']
        assert docs[1]['lower'] == docs[0]['lower']
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                p.wait(30)
        ros.close()
        watch.stop()
        watch.remove_left()


BURST = """
import sys, time, json, rclpy
from rclpy.node import Node
from std_msgs.msg import String
from msgs_json import encode
from ros_common.ros import REQUEST_QOS, RESULT_QOS
from interval_planner.wire import PlanRequest, request_to_doc
rclpy.init(); node = Node('burst'); got = []
node.create_subscription(String, '/plan/result', got.append, RESULT_QOS)
pub = node.create_publisher(String, '/plan/request', REQUEST_QOS)
end = time.time() + 60
while not got and time.time() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
for i in range(30):
    pub.publish(String(data=encode(request_to_doc(PlanRequest(
        f's{i}', (30.0, -90.0), (60.0, 10.0), standing=False)))))
while len(got) < 3 and time.time() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(len(got), flush=True)
node.destroy_node(); rclpy.shutdown()
"""


def test_shutdown_in_the_middle_of_a_plan_is_clean(ros_domain):
    """SIGINT while the planner works through a burst: exit 0, no traceback, and none of
    the Fast DDS shared-memory files these processes made left behind by its owner (every
    process here exits cleanly). Other ROS processes on the machine make and leave their own
    files: only those that this test's processes made and locked are looked at."""
    env = local_ros_env(ros_domain)
    procs = [run_module('wind_ingest.node', env, '-p', 'synthetic_members:=5'),
             run_module('grey_quant.node', env),
             run_module('interval_planner.node', env, '-p', 'members:=true')]
    watch = ShmWatch(lambda: [p.pid for p in procs if p.poll() is None])
    try:
        burst = subprocess.Popen([sys.executable, '-c', BURST], env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(burst)
        out, err = burst.communicate(timeout=120)
        assert int(out.split()[-1]) >= 3, err
        assert procs[2].poll() is None
        watch.sample()  # the planner's files, for sure before it is stopped
        started = time.monotonic()
        procs[2].send_signal(signal.SIGINT)  # 30 paper-grid plans with members are queued
        assert procs[2].wait(30) == 0
        assert time.monotonic() - started < 15
        assert 'Traceback' not in procs[2].stderr.read()
    finally:
        watch.sample()
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                assert p.wait(30) == 0
        watch.stop()
    assert any(name.startswith('fastrtps_port') for name in watch.seen), watch.seen
    labels = {p.pid: label for p, label in zip(procs, ('ingest', 'grey_quant', 'planner',
                                                        'burst'), strict=True)}
    left = watch.left_by_owners()
    watch.remove_left()  # and ports a peer kept open after their owner had gone
    assert not left, {name: labels[watch.owner[name]] for name in left}


def test_diagnostics_keep_coming_while_the_planner_works(ros):
    """While the worker spends seconds on one plan (a 2001 x 1001 grid, K = 50, 34 members),
    the executor keeps publishing the node's periodic diagnostics."""
    from wind_ingest import synthetic_ensemble

    ens = synthetic_ensemble()
    ros.publisher('/wind/ensemble', LATCHED_QOS).publish(String(data=encode(
        ensemble_to_doc(ens))))
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=encode(
        intervals_to_doc(quantify(ens)))))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        Parameter('plan_default', value=False), Parameter('dlat_deg', value=0.02),
        Parameter('dlon_deg', value=0.1), Parameter('fanout', value=50)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    ros.spin_for(1.0)
    requests.publish(String(data=encode(request_to_doc(PlanRequest(
        'slow', (30.0, -90.0), (60.0, 10.0), standing=False)))))
    ros.diagnostics.clear()
    stamps = []
    start = time.monotonic()
    while not results and time.monotonic() - start < 120:
        ros.executor.spin_once(timeout_sec=0.05)
        stamps += [time.monotonic() for s in ros.diagnostics if s.name == 'interval_planner']
        ros.diagnostics.clear()
    busy = time.monotonic() - start
    assert json.loads(results[0].data)['status'] == 'ok'
    assert busy > 2.5, f'the plan took {busy:.1f} s: too short to show anything'
    gaps = np.diff([start, *stamps, time.monotonic()])
    assert gaps.max() < 1.6, f'longest silence of /diagnostics: {gaps.max():.1f} s'


def test_no_eval_exec_or_pickle_of_received_data():
    pattern = re.compile(r'\b(eval|exec)\s*\(|\bpickle\b|\bmarshal\b|yaml\.load\(')
    offenders = [f'{p}:{i}' for p in (REPO / 'src').rglob('*.py')
                 for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert offenders == []


def test_message_documents_carry_no_file_paths_that_nodes_open():
    """The only paths a node opens come from its parameters: no schema has a path field
    except EnsembleWindGrid.source, which is provenance text and never opened."""
    for name in ('EnsembleWindGrid', 'WindIntervalGrid', 'PlanRequest', 'TrajectoryInterval'):
        schema = json.loads((REPO / f'src/msgs_json/msgs_json/schemas/{name}.schema.json')
                            .read_text())
        fields = set(schema['properties'])
        assert not fields & {'file', 'path_file', 'filename', 'url', 'output'}, name
    node_sources = (REPO / 'src/grey_quant/grey_quant/node.py').read_text() + (
        REPO / 'src/interval_planner/interval_planner/node.py').read_text()
    assert 'open(' not in node_sources and 'load_forecast' not in node_sources
    assert WindEnsemble  # the ingest node reads only the 'file' parameter (see its tests)
