"""Nothing lost across a planner restart: PlanClient re-sends to a planner that came back
(the same text, so a journaled request stays one result), and a journal that does not fit
or cannot be read is reported and kept aside, never silently rewritten."""

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from std_msgs.msg import String

from interval_planner.client import PlanClient
from interval_planner.delivery import Journal
from interval_planner.desk import RequestDesk
from interval_planner.node import IntervalPlannerNode
from interval_planner.scheduler import Limits, Scheduler
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS, local_ros_env
from tests.ros_helpers import RosHarness, ShmWatch
from tests.test_delivery import PLANNER_ARGS, intervals_text, one_off
from tests.test_robustness import SMALL


def standing(k):
    return PlanRequest(f'standing-{k}', (41.0, -10.0), (43.5, -5.0))


class Planner:
    """A planner node as a subprocess that the test kills with SIGKILL and starts again; its
    Fast DDS files (left by SIGKILL) are removed, only those."""

    def __init__(self, domain_id, extra=()):
        self.env = local_ros_env(domain_id)
        self.cmd = [sys.executable, '-m', 'interval_planner.node', '--ros-args',
                    *PLANNER_ARGS, *extra]
        self.proc = None
        self.starts = 0
        self.watch = ShmWatch(lambda: [self.proc.pid] if self.proc is not None
                              and self.proc.poll() is None else [])

    def start(self):
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        self.starts += 1

    def kill(self):
        self.watch.sample()
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.watch.stop()
        self.watch.remove_left()


@pytest.mark.parametrize('stage, journal', [
    ('after-ack', False),   # the shipped default before: the request was lost
    ('after-ack', True),    # restored from the journal; the re-send is a duplicate
    ('before-send', False),  # killed before the client sent: the old planner's endpoint
                             # is still in the graph, the send reaches nobody
], ids=['after-ack-no-journal', 'after-ack-journal', 'before-send'])
def test_plan_client_gets_one_result_across_a_planner_killed_and_restarted(
        tmp_path, ros_domain, stage, journal):
    """PlanClient's request; the planner is SIGKILLed (at ``stage``) and started again: the
    client gets its one result well before its timeout, without any help from the test."""
    state = tmp_path / 'state.json'
    planner = Planner(ros_domain, ['-p', f'state_file:={state}'] if journal else [])
    ros = RosHarness(domain_id=ros_domain)
    try:
        acks = ros.listen('/plan/ack', REQUEST_QOS)
        results = ros.listen('/plan/result', RESULT_QOS)
        client = PlanClient(ros.probe, spin=lambda t: (ros.executor.spin_once(timeout_sec=t),
                                                       step()))
        restarted_at = []  # how many acks had come when the planner was killed

        def restart():
            planner.kill()
            restarted_at.append(len(acks))
            # Intervals now: the killed planner never had any, so it could not answer.
            ros.publisher('/wind/intervals', LATCHED_QOS).publish(
                String(data=intervals_text()))
            planner.start()

        def step():
            if stage == 'after-ack' and planner.starts == 1 and any(
                    json.loads(m.data)['request_id'] == 'lost-once' for m in acks) and (
                    not journal or (state.exists() and 'lost-once' in state.read_text())):
                restart()  # acknowledged (and journaled): killed before it could answer
            elif stage == 'before-send' and planner.proc.poll() is not None \
                    and planner.starts == 1:
                # The client has published once into the dead planner's endpoint.
                ros.publisher('/wind/intervals', LATCHED_QOS).publish(
                    String(data=intervals_text()))
                planner.start()

        planner.start()
        ros.spin_until(client.planner_ready, 60.0)
        assert client.planner_ready()
        if stage == 'before-send':
            planner.kill()
            restarted_at.append(0)
            assert client.planner_ready()  # the dead planner is still in the graph
        if journal:
            assert not state.exists()
        doc = client.plan(one_off('lost-once'), timeout_s=120.0)
        assert doc['request_id'] == 'lost-once' and doc['status'] == 'ok'
        assert planner.starts == 2 and restarted_at
        ros.spin_for(2.0)  # a second result would come by now
        assert [d['request_id'] for d in ros.docs('/plan/result')] == ['lost-once']
        assert len(results) == 1
        after = [json.loads(m.data)['status'] for m in acks[restarted_at[0]:]]
        if journal:
            # Restored with its stamp, the request is planned from the journal: its result may
            # come before the client re-sends (then no ack); a re-send is the same request.
            assert set(after) <= {'duplicate'}, after
        else:
            assert after and after[0] == 'accepted', 'the new planner acknowledged the re-send'
        if stage == 'after-ack':
            assert json.loads(acks[0].data)['status'] == 'accepted'
    finally:
        ros.close()
        planner.close()
    if journal:  # answered: the one-off left the journal
        assert json.loads(state.read_text()) == []


def diagnostics_with(ros, level, text):
    return [s.message for s in ros.diagnostics
            if s.name == 'interval_planner' and s.level == level and text in s.message]


def planner_node(ros, state, *extra):
    return ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *SMALL, Parameter('members', value=False), Parameter('plan_default', value=False),
        Parameter('state_file', value=str(state)), *extra]))


def test_a_journal_over_the_limit_is_reported_and_kept_aside(ros, tmp_path):
    """300 standing requests and 2 one-offs journaled, 100 allowed: the newest 100 and the
    one-offs are restored, a WARN on /diagnostics says 200 were dropped and why, and the
    whole journal is kept aside before it is rewritten."""
    state = tmp_path / 'state.json'
    Journal(state).write([*map(standing, range(300)), one_off('a'), one_off('b')],
                         {'a': 11, 'b': 12})
    original = state.read_bytes()
    planner_node(ros, state)
    assert ros.spin_until(lambda: diagnostics_with(ros, DiagnosticStatus.WARN, 'dropped 200'),
                          30.0)
    message = diagnostics_with(ros, DiagnosticStatus.WARN, 'dropped 200')[0]
    assert 'max_standing_requests' in message and 'kept the newest 100' in message
    asides = list(tmp_path.glob('state.json.over-limit-*'))
    assert len(asides) == 1 and str(asides[0]) in message
    assert asides[0].read_bytes() == original
    # Rewritten with what was kept, each with its stamp.
    assert ros.spin_until(lambda: len(json.loads(state.read_text())) == 102, 10.0)
    kept = json.loads(state.read_text())
    assert [d['request_id'] for d in kept] == [
        *(f'standing-{k}' for k in range(200, 300)), 'a', 'b']
    assert [d['stamp_ns'] for d in kept[-2:]] == [11, 12]


def test_a_corrupt_journal_is_moved_aside_and_the_planner_still_serves(ros, tmp_path):
    state = tmp_path / 'state.json'
    state.write_bytes(b'[{"schema": "msgs_json/PlanRequest", "request_id": "x"')  # cut off
    acks = ros.listen('/plan/ack', REQUEST_QOS)
    ros.listen('/plan/result', RESULT_QOS)
    planner_node(ros, state)
    assert ros.spin_until(lambda: diagnostics_with(ros, DiagnosticStatus.ERROR,
                                                   'moved aside'), 30.0)
    message = diagnostics_with(ros, DiagnosticStatus.ERROR, 'moved aside')[0]
    asides = list(tmp_path.glob('state.json.unreadable-*'))
    assert len(asides) == 1 and str(asides[0]) in message and 'unreadable journal' in message
    assert asides[0].read_bytes().endswith(b'"request_id": "x"')  # not deleted, not changed
    # The node serves, and journals anew.
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    assert ros.spin_until(lambda: requests.get_subscription_count() > 0)
    requests.publish(String(data=encode(request_to_doc(one_off('after'), stamp_ns=5))))
    assert ros.spin_until(lambda: acks, 20.0)
    assert ros.spin_until(lambda: state.exists(), 10.0)
    assert [(d['request_id'], d['stamp_ns']) for d in json.loads(state.read_text())] == [
        ('after', 5)]
    ros.publisher('/wind/intervals', LATCHED_QOS).publish(String(data=intervals_text()))
    assert ros.spin_until(lambda: ros.docs('/plan/result'), 60.0)
    assert ros.spin_until(lambda: json.loads(state.read_text()) == [], 10.0)


# -- the desk and the journal, without ROS --------------------------------------------------

def test_restore_keeps_what_fits_and_says_what_it_dropped(tmp_path):
    state = tmp_path / 'j.json'
    Journal(state).write([*map(standing, range(5)), one_off('o')], {'o': 7, 'standing-4': 9})
    scheduler = Scheduler(limits=Limits(max_standing=3, max_pending=3))
    scheduler.on_request(PlanRequest('default', (1.0, 2.0), (3.0, 4.0)), 0.0)
    scheduler.take_notes()
    desk = RequestDesk(scheduler, Journal(state))
    restored, problems = desk.restore(0.0)
    # One place is the default request's: the two newest journaled ones fit.
    assert restored == 3 and list(scheduler.standing) == ['default', 'standing-3',
                                                          'standing-4']
    assert len(problems) == 1 and 'dropped 3' in problems[0] and 'kept the newest 2' in problems[0]
    [note] = scheduler.take_notes()
    assert note.level == 'warn' and 'dropped 3' in note.message
    # Seen with their stamps: the same requests sent again are duplicates.
    assert not desk.seen.add('o', 7) and not desk.seen.add('standing-4', 9)
    assert desk.save() is None
    assert [(d['request_id'], d['stamp_ns']) for d in json.loads(state.read_text())] == [
        ('standing-3', 0), ('standing-4', 9), ('o', 7)]
    assert len(list(tmp_path.glob('j.json.over-limit-*'))) == 1


@pytest.mark.parametrize('content', [b'{"not": "a list"}', b'\xff\xfe', b'[1, 2'],
                         ids=['not-a-list', 'not-utf8', 'cut-off'])
def test_an_unreadable_journal_is_moved_aside_never_overwritten(tmp_path, content):
    state = tmp_path / 'j.json'
    state.write_bytes(content)
    scheduler = Scheduler()
    desk = RequestDesk(scheduler, Journal(state))
    assert desk.restore(0.0)[0] == 0
    [note] = scheduler.take_notes()
    assert note.level == 'error' and 'unreadable journal' in note.message
    [aside] = tmp_path.glob('j.json.unreadable-*')
    assert aside.read_bytes() == content and not state.exists()
    again = RequestDesk(Scheduler(), Journal(state))  # a second start: nothing to move
    assert again.restore(0.0) == (0, [])


def test_a_journal_that_cannot_be_moved_aside_is_not_written(tmp_path, monkeypatch):
    (tmp_path / 'j.json').write_text('not json')

    def refuse(src, dst):
        raise PermissionError(13, 'Permission denied', src)

    monkeypatch.setattr(os, 'rename', refuse)  # as in a folder the node cannot write
    journal = Journal(tmp_path / 'j.json')
    requests, problems = journal.load()
    assert requests == [] and 'could not be moved aside' in problems[0]
    with pytest.raises(OSError, match='could not be moved aside'):
        journal.write([one_off('x')])
    assert (tmp_path / 'j.json').read_text() == 'not json'


def test_a_journal_path_expands_home_and_variables(tmp_path, monkeypatch):
    monkeypatch.setenv('HOME', str(tmp_path))
    monkeypatch.setenv('JOURNAL_DIR', 'state')
    journal = Journal('~/$JOURNAL_DIR/interval_planner/j.json')
    assert journal.path == str(tmp_path / 'state' / 'interval_planner' / 'j.json')
    journal.write([one_off('x')], {'x': 3})  # the folder is made
    assert Path(journal.path).exists() and journal.stamp('x') == 3
    again = Journal(journal.path)
    assert again.load()[0] == [one_off('x')] and again.stamp('x') == 3
