"""Signed documents against the running nodes: forgeries, altered documents, replays, wrong
roles and missing key ids are each dropped with their reason; the genuine pipeline's results
are unaffected; a recording stays evidence and replays with verification on."""

import json
import os
import subprocess
import sys

import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from grey_quant.node import GreyQuantNode
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from msgs_json.trust import Keyring, Signer, Verifier, generate_key
from ros_common.bag import BagWriter, TopicQos, read_bag
from ros_common.replay import replay
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS, local_ros_env
from tests.test_bags import BAGS, decode_string, planner_overrides, result_diff
from tests.test_robustness import SMALL, ensemble_doc


@pytest.fixture
def keys(tmp_path):
    for name, role in (('wind_ingest', 'ingest'), ('grey_quant', 'quantifier'),
                       ('interval_planner', 'planner'), ('dispatch', 'client')):
        generate_key(tmp_path, name, role)
    generate_key(tmp_path / 'rogue', 'mallory', 'ingest')  # not in the keyring
    return tmp_path


def trust_params(keys, name, max_age_s=300.0):
    return [Parameter('signing_key', value=str(keys / f'{name}.key')),
            Parameter('trusted_keys', value=str(keys / 'keyring.json')),
            Parameter('max_age_s', value=max_age_s)]


def signer(keys, name):
    return Signer.load(keys / f'{name}.key')


def test_quantifier_drops_every_forgery_and_serves_the_genuine_forecast(ros, keys):
    node = ros.add(GreyQuantNode(context=ros.context,
                                 parameter_overrides=trust_params(keys, 'grey_quant')))
    pub = ros.publisher('/wind/ensemble', LATCHED_QOS)
    out = ros.listen('/wind/intervals', LATCHED_QOS)
    ros.spin_for(0.3)
    ingest = signer(keys, 'wind_ingest')
    genuine = ingest.sign(encode(ensemble_doc(1, 'genuine')))
    attacks = [
        ('unsigned', encode(ensemble_doc(2, 'unsigned')), 'unsigned document'),
        ('unknown key', signer(keys / 'rogue', 'mallory').sign(encode(ensemble_doc(3, 'x'))),
         'signed by unknown key'),
        ('one number changed', ingest.sign(encode(ensemble_doc(4, 'y'))).replace(
            '"lat_deg":[40.0,', '"lat_deg":[40.5,'), 'does not match'),
        ('wrong role', signer(keys, 'dispatch').sign(encode(ensemble_doc(5, 'z'))),
         "role 'client', which may not sign"),
        ('key id missing', genuine.replace('"key_id":', '"kid":'), 'signer'),
    ]
    for case, text, reason in attacks:
        assert text != genuine, case
        before = len(ros.errors('grey_quant'))
        pub.publish(String(data=text))
        assert ros.spin_until(lambda before=before: len(ros.errors('grey_quant')) > before), case
        assert reason in ros.errors('grey_quant')[-1], (case, ros.errors('grey_quant')[-1])
    assert out == []  # nothing forged was quantified
    pub.publish(String(data=genuine))
    assert ros.spin_until(lambda: out)
    text = out[-1].data
    doc = decode(text, 'msgs_json/WindIntervalGrid')
    assert doc['forecast_id'] == 'genuine'
    assert doc['forecast_signer'] == {'key_id': ingest.key_id, 'name': 'wind_ingest'}
    key = Verifier(Keyring.load(keys / 'keyring.json')).verify(text, doc)
    assert (key.name, key.role) == ('grey_quant', 'quantifier')
    pub.publish(String(data=genuine))  # the same document again: taken already
    assert ros.spin_until(lambda: 'duplicate: seq' in ros.errors('grey_quant')[-1])
    assert len(out) == 1 and node.diagnostics.counts['rejected'] == len(attacks) + 1


def test_planner_refuses_a_request_signed_by_an_ingest_key(ros, keys):
    quant = signer(keys, 'grey_quant')
    ros.add(GreyQuantNode(context=ros.context,
                          parameter_overrides=trust_params(keys, 'grey_quant')))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False),
        *trust_params(keys, 'interval_planner')]))
    ros.publisher('/wind/ensemble', LATCHED_QOS).publish(String(
        data=signer(keys, 'wind_ingest').sign(encode(ensemble_doc(1, 'signed')))))
    results = ros.listen('/plan/result', RESULT_QOS)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    assert ros.spin_until(lambda: requests.get_subscription_count() > 0)
    ros.spin_for(0.5)
    request = encode(request_to_doc(PlanRequest('r', (41.0, -10.0), (43.5, -5.0),
                                                standing=False)))
    requests.publish(String(data=signer(keys, 'wind_ingest').sign(request)))
    # Refused, and not answered: the sender cannot prove it may ask for 'r'.
    assert ros.spin_until(lambda: any("role 'ingest'" in s.message and "'r'" in s.message
                                      for s in ros.diagnostics if s.level == b'\x01'))
    assert not any(d['request_id'] == 'r' for d in ros.docs('/plan/result'))
    requests.publish(String(data=signer(keys, 'dispatch').sign(request)))
    assert ros.spin_until(lambda: any(d['status'] == 'ok' for d in ros.docs('/plan/result')))
    text = next(m.data for m in results if json.loads(m.data)['status'] == 'ok')
    doc = decode(text, 'msgs_json/TrajectoryInterval')
    key = Verifier(Keyring.load(keys / 'keyring.json')).verify(text, doc)
    assert key.name == 'interval_planner'
    assert doc['forecast_signer']['name'] == 'wind_ingest'
    assert quant.key_id != doc['forecast_signer']['key_id']


def test_key_files_readable_by_others_stop_the_node_at_start(ros, keys, tmp_path):
    os.chmod(keys / 'grey_quant.key', 0o640)
    with pytest.raises(ParameterException, match='mode 0640, expected 0600'):
        GreyQuantNode(context=ros.context, parameter_overrides=trust_params(keys, 'grey_quant'))
    proc = subprocess.run([sys.executable, '-m', 'grey_quant.node', '--ros-args', '-p',
                           f'signing_key:={keys / "grey_quant.key"}'],
                          env=local_ros_env(ros.domain_id),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'mode 0640, expected 0600' in proc.stderr and 'Traceback' not in proc.stderr


def test_a_signed_recording_replays_with_verification_on(ros, keys, tmp_path):
    """The golden bag's inputs, signed as the ingest and client nodes would have signed them
    when it was recorded (old stamps), replay into fresh verifying nodes (max_age_s 0) and
    reproduce the recorded results; a live node that has seen newer documents refuses them."""
    bag = BAGS[0]
    recorded, ensemble, requests = {}, None, []
    for m in read_bag(bag, ['/plan/result', '/wind/ensemble', '/plan/request']):
        text = decode_string(m.data)
        if m.topic == '/plan/result':
            recorded[json.loads(text)['request_id']] = json.loads(text)
        elif m.topic == '/wind/ensemble':
            ensemble = (m.log_time_ns, text)
        else:
            requests.append((m.log_time_ns, text))
    signed = tmp_path / 'signed.mcap'
    writer = BagWriter(signed)
    writer.add_topic('/wind/ensemble', 'std_msgs/msg/String',
                     TopicQos(durability='transient_local', depth=1))
    writer.add_topic('/plan/request', 'std_msgs/msg/String', TopicQos(depth=1000))
    ingest, client = signer(keys, 'wind_ingest'), signer(keys, 'dispatch')
    writer.write('/wind/ensemble', serialize_message(String(data=ingest.sign(ensemble[1]))),
                 ensemble[0])
    for log_time, text in requests:
        writer.write('/plan/request', serialize_message(String(data=client.sign(text))),
                     log_time)
    writer.close()
    ros.add(GreyQuantNode(context=ros.context,
                          parameter_overrides=trust_params(keys, 'grey_quant', max_age_s=0.0)))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *planner_overrides(recorded['default']),
        *trust_params(keys, 'interval_planner', max_age_s=0.0)]))
    results = ros.listen('/plan/result', RESULT_QOS)
    replay(ros.probe, signed, rate=0.0, wait_s=5.0,
           spin=lambda t: ros.executor.spin_once(timeout_sec=t))
    assert ros.spin_until(lambda: len(results) >= len(recorded), timeout_s=60)
    new = {d['request_id']: d for d in ros.docs('/plan/result')}
    diffs = [f'{rid}: {line}' for rid, doc in recorded.items()
             for line in result_diff(doc, new.get(rid, {}))]
    assert not diffs, '\n'.join(diffs)
    assert all(d['forecast_signer']['key_id'] == ingest.key_id for d in new.values())
    assert not ros.errors('grey_quant') and not ros.errors('interval_planner')
    # The same recording once more, into the nodes that have now seen it: every document
    # is one already taken. The ensemble is refused as a duplicate; each request is
    # acknowledged 'duplicate' and not planned again.
    n = len(results)
    acks = ros.listen('/plan/ack', REQUEST_QOS)
    replay(ros.probe, signed, rate=0.0, wait_s=1.0,
           spin=lambda t: ros.executor.spin_once(timeout_sec=t))
    assert ros.spin_until(lambda: any('duplicate' in e for e in ros.errors('grey_quant')))
    assert ros.spin_until(lambda: len(acks) >= len(requests))
    ros.spin_for(1.0)
    assert {json.loads(a.data)['status'] for a in acks} == {'duplicate'}
    assert len(ros.docs('/plan/result')) == n  # nothing planned twice
