"""The delivery contract with signed requests, under attack: a re-sent signed request is a
duplicate whoever re-publishes it (one result), refusals a sender cannot prove are not
answered for the id it claims, and a captured request is refused after a planner restart."""


import json

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from interval_planner.client import PlanClient
from interval_planner.delivery import ack_doc
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import error_doc, request_to_doc
from msgs_json import encode
from msgs_json.trust import Keyring, Signer, generate_key
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
from tests.test_delivery import intervals_text, one_off
from tests.test_robustness import SMALL


@pytest.fixture
def keys(tmp_path):
    for name, role in (('grey_quant', 'quantifier'), ('interval_planner', 'planner'),
                       ('dispatch', 'client')):
        generate_key(tmp_path / 'keys', name, role)
    return tmp_path / 'keys'


def signer(keys, name):
    return Signer.load(keys / f'{name}.key')


def planner(ros, keys, *extra):
    return ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False),
        Parameter('signing_key', value=str(keys / 'interval_planner.key')),
        Parameter('trusted_keys', value=str(keys / 'keyring.json')), *extra]))


def signed_intervals(ros, keys):
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(
        data=signer(keys, 'grey_quant').sign(intervals_text())))


class RePublisher:
    """A peer holding no key that re-publishes every request it sees (once each)."""

    def __init__(self, ros):
        self.node = ros.add(Node('mallory', context=ros.context))
        self.pub = self.node.create_publisher(String, '/plan/request', REQUEST_QOS)
        self.seen: list[str] = []
        self.node.create_subscription(String, '/plan/request', self._on, REQUEST_QOS)

    def _on(self, msg):
        if msg.data not in self.seen:
            self.seen.append(msg.data)
            self.pub.publish(String(data=msg.data))


def acks_of(ros, request_id):
    return [d['status'] for d in ros.docs('/plan/ack') if d['request_id'] == request_id]


def results_of(ros, request_id):
    return [d for d in ros.docs('/plan/result') if d['request_id'] == request_id]


def test_a_signed_request_published_three_times_gets_one_result(ros, keys):
    """By the client, by a keyless peer that re-publishes what it sees, and once more: one
    result, acknowledged accepted then duplicate, and the client's call succeeds."""
    signed_intervals(ros, keys)
    planner(ros, keys)
    mallory = RePublisher(ros)
    ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    client = PlanClient(ros.probe, spin=lambda t: ros.executor.spin_once(timeout_sec=t),
                        signer=signer(keys, 'dispatch'))
    for k in range(3):
        doc = client.plan(one_off(f'thrice-{k}'), timeout_s=60.0)
        assert doc['status'] == 'ok', doc
    again = ros.publisher('/plan/request', REQUEST_QOS)
    for text in mallory.seen:
        again.publish(String(data=text))  # the third copy of each
    assert ros.spin_until(lambda: all(len(acks_of(ros, f'thrice-{k}')) >= 3
                                      for k in range(3)))
    ros.spin_for(1.0)
    for k in range(3):
        rid = f'thrice-{k}'
        acks = acks_of(ros, rid)
        assert acks[0] == 'accepted' and set(acks[1:]) == {'duplicate'}, acks
        assert [d['status'] for d in results_of(ros, rid)] == ['ok']
    assert len(mallory.seen) == 3


def warnings(ros, node_name='interval_planner'):
    return [s.message for s in ros.diagnostics if s.name == node_name and s.level == b'\x01']


def test_a_refusal_its_sender_cannot_prove_is_not_answered_for_the_claimed_id(ros, keys):
    """An unsigned request, a forged one and a replayed one, each with the victim's id: no
    /plan/result for that id, a WARN on /diagnostics naming the reason and the claimed id;
    the victim's own request is then planned. A genuine client's invalid request is still
    answered with its error."""
    signed_intervals(ros, keys)
    planner(ros, keys)
    ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    assert ros.spin_until(lambda: requests.get_subscription_count() > 0)
    ros.spin_for(0.5)
    dispatch = signer(keys, 'dispatch')
    captured = dispatch.sign(encode(request_to_doc(one_off('victim'))))  # an old one
    requests.publish(String(data=dispatch.sign(encode(request_to_doc(one_off('other'))))))
    assert ros.spin_until(lambda: acks_of(ros, 'other') == ['accepted'])
    victim = dispatch.sign(encode(request_to_doc(one_off('victim'))))
    attacks = [
        ('unsigned', encode(request_to_doc(one_off('victim'))), 'unsigned document'),
        ('forged', victim.replace('"destination_deg":[43.5', '"destination_deg":[44.5'),
         'does not match'),
        ('replayed', captured, 'replayed: seq'),
        ('not a request', '{"request_id": "victim"}', "expected 'msgs_json/PlanRequest'"),
    ]
    for case, text, reason in attacks:
        n = len(warnings(ros))
        requests.publish(String(data=text))
        assert ros.spin_until(lambda n=n: len(warnings(ros)) > n), case
        warning = warnings(ros)[-1]
        assert "claiming request_id 'victim', not answered" in warning, (case, warning)
        assert reason in warning, (case, warning)
    ros.spin_for(0.5)
    assert results_of(ros, 'victim') == [] and acks_of(ros, 'victim') == []
    requests.publish(String(data=victim))  # the victim's own: taken, planned
    assert ros.spin_until(lambda: results_of(ros, 'victim'))
    assert results_of(ros, 'victim')[0]['status'] == 'ok'
    assert acks_of(ros, 'victim') == ['accepted']
    doc = request_to_doc(one_off('bad'))
    doc['origin_deg'] = [95.0, -10.0]  # invalid, but its sender is proven: answered
    requests.publish(String(data=dispatch.sign(json.dumps(doc, separators=(',', ':')))))
    assert ros.spin_until(lambda: results_of(ros, 'bad'))
    assert results_of(ros, 'bad')[0]['status'] == 'error'


def test_a_captured_request_is_refused_after_a_planner_restart(ros, keys, tmp_path):
    """With state_file, the planner keeps each key's last seq beside its journal
    (STATE_FILE.replay.json): a signed request captured before a restart and published
    after it is refused (a WARN, no result, no ack); the latched intervals the earlier run
    took are taken again, and a new request is planned."""
    signed_intervals(ros, keys)
    state = tmp_path / 'state' / 'journal.json'
    first = planner(ros, keys, Parameter('state_file', value=str(state)))
    captured = ros.listen('/plan/request', REQUEST_QOS)
    ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    client = PlanClient(ros.probe, spin=lambda t: ros.executor.spin_once(timeout_sec=t),
                        signer=signer(keys, 'dispatch'))
    assert client.plan(one_off('before'), timeout_s=60.0)['status'] == 'ok'
    assert captured and (tmp_path / 'state' / 'journal.json.replay.json').is_file()
    ros.executor.remove_node(first)
    ros.nodes.remove(first)
    first.destroy_node()
    planner(ros, keys, Parameter('state_file', value=str(state)))
    client.wait_for_planner(30.0)
    ros.spin_for(1.0)
    n = len(warnings(ros))
    ros.publisher('/plan/request', REQUEST_QOS).publish(String(data=captured[0].data))
    assert ros.spin_until(lambda: len(warnings(ros)) > n)
    assert 'was taken by an earlier run of this planner' in warnings(ros)[-1]
    assert "claiming request_id 'before', not answered" in warnings(ros)[-1]
    ros.spin_for(1.0)
    assert len(results_of(ros, 'before')) == 1 and acks_of(ros, 'before') == ['accepted']
    assert client.plan(one_off('after'), timeout_s=60.0)['status'] == 'ok'


def test_the_client_signs_again_for_a_restarted_planner(ros, keys, tmp_path):
    """A planner with replay_state_file and no journal takes a request (no intervals yet)
    and restarts before answering: to the new process the text the earlier run took would
    be a replay, so the client signs the request again; the new planner takes it as new and
    answers it once."""
    replay_state = Parameter('replay_state_file', value=str(tmp_path / 'replay.json'))
    nodes = [planner(ros, keys, replay_state)]
    ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    sent = ros.listen('/plan/request', REQUEST_QOS)

    def spin(timeout_s):
        if acks_of(ros, 'resend') == ['accepted'] and len(nodes) == 1:  # restart it once
            ros.executor.remove_node(nodes[0])
            ros.nodes.remove(nodes[0])
            nodes[0].destroy_node()
            nodes.append(planner(ros, keys, replay_state))
            signed_intervals(ros, keys)
        ros.executor.spin_once(timeout_sec=timeout_s)

    client = PlanClient(ros.probe, spin=spin, signer=signer(keys, 'dispatch'))
    doc = client.plan(one_off('resend'), timeout_s=60.0)
    assert doc['status'] == 'ok' and len(nodes) == 2
    ros.spin_for(1.0)
    assert acks_of(ros, 'resend') == ['accepted', 'accepted']
    assert len(results_of(ros, 'resend')) == 1
    seqs = [json.loads(m.data)['signer']['seq'] for m in sent]
    assert len(set(seqs)) == 2  # signed once per planner process
    assert not any("not answered" in w for w in warnings(ros)), warnings(ros)


@pytest.mark.parametrize('with_keyring', [True, False])
def test_a_client_with_a_keyring_takes_only_the_planners_results_and_acks(ros, keys,
                                                                           with_keyring):
    """Before the planner answers, a peer publishes results and an ack for the client's id:
    unsigned, forged, signed by a client key, by another planner key than the one pinned,
    and a planner-signed result of another request re-labelled. The client ignores them all
    and returns the planner's result; without a keyring it would have taken a forgery."""
    generate_key(keys, 'other_planner', 'planner')
    ring = Keyring.load(keys / 'keyring.json')
    planner(ros, keys)
    ros.listen('/plan/result', RESULT_QOS)
    fake_results = ros.publisher('/plan/result', RESULT_QOS)
    fake_acks = ros.publisher('/plan/ack', REQUEST_QOS)
    state = {'forged': False}

    def forgeries(rid):
        error = encode(error_doc(rid, '', 'forged'))
        return [error, signer(keys, 'dispatch').sign(error),
                signer(keys, 'other_planner').sign(error),
                signer(keys, 'interval_planner').sign(encode(error_doc(
                    rid + 'x', '', 'forged'))).replace(rid + 'x', rid)]

    def spin(timeout_s):
        if acks_of(ros, 'pinned') == ['accepted'] and not state['forged']:
            state['forged'] = True
            for text in forgeries('pinned'):
                fake_results.publish(String(data=text))
            fake_acks.publish(String(data=signer(keys, 'other_planner').sign(encode(
                ack_doc('pinned', 0, 'accepted', 'x')))))
            for _ in range(20):
                ros.executor.spin_once(timeout_sec=0.05)
            signed_intervals(ros, keys)
        ros.executor.spin_once(timeout_sec=timeout_s)

    ros.listen('/plan/ack', REQUEST_QOS)
    client = PlanClient(ros.probe, spin=spin, signer=signer(keys, 'dispatch'),
                        keyring=ring if with_keyring else None, planner_key='interval_planner')
    doc = client.plan(one_off('pinned'), timeout_s=60.0)
    if not with_keyring:  # what the keyring is for: a forgery was taken
        assert doc['status'] == 'error' and doc['error'] == 'forged'
        return
    assert state['forged'] and doc['status'] == 'ok', doc
    reasons = ' | '.join(client.refused)
    for reason in ('unsigned document', "role 'client'", 'not interval_planner',
                   'does not match', "ack for 'pinned': signed by other_planner"):
        assert reason in reasons, reasons
    assert any(d['request_id'] == 'pinned' and d['status'] == 'error'
               for d in ros.docs('/plan/result'))  # the forgeries were there to take
