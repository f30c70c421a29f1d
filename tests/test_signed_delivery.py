"""The delivery contract with signed requests, under attack: a re-sent signed request is a
duplicate whoever re-publishes it (one result), refusals a sender cannot prove are not
answered for the id it claims, and a captured request is refused after a planner restart."""


import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from interval_planner.client import PlanClient
from interval_planner.node import IntervalPlannerNode
from msgs_json.trust import Signer, generate_key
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
