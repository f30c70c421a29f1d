"""Node parameters as tables (ros_common.params): checked at import, declared with their
descriptors, listed by --help and the docs; the planner's start-only parameters are
read-only (issue item 6). Also the planner node's cluster bookkeeping (executor.InFlight)
without a cluster."""

import pytest
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from grey_quant.limits import MAX_MEMBERS, MAX_WIND_NODES
from grey_quant.node import GreyQuantNode
from interval_planner.executor import DaskUnavailable, InFlight, JobOutcome
from interval_planner.node import IntervalPlannerNode
from interval_planner.node_params import PARAMETERS as PLANNER
from interval_planner.scheduler import Job, Limits
from interval_planner.settings import SETTINGS
from interval_planner.wire import PlanRequest
from ros_common.params import Param, declare_all, help_lines, markdown_table
from ros_common.recorder import Recorder
from tests.test_robustness import SMALL
from wind_ingest.node import WindIngestNode

NODES = [WindIngestNode, GreyQuantNode, IntervalPlannerNode, Recorder]
START_ONLY = ['max_grid_nodes', 'max_job_mb', 'max_members', 'max_queued_jobs',
              'max_wind_nodes', 'max_standing_requests', 'members', 'members_wait_s',
              'plan_default', 'default_origin_deg', 'default_destination_deg']


@pytest.mark.parametrize('kwargs, match', [
    (dict(type='double', default=1), 'default 1 is no double'),
    (dict(type='integer', default=True), 'is no integer'),
    (dict(type='float', default=1.0), "type 'float'"),
    (dict(type='double', default=5.0, range=(0.0, 1.0)), 'outside 0.0..1.0'),
    (dict(type='integer', default=5, range=(0, 10.5)), 'integer bounds'),
    (dict(type='string', default='a', range=(0, 1)), 'needs an integer or a double'),
    (dict(type='string', default='c', choices=('a', 'b')), 'not one of a, b'),
    (dict(type='double[]', default=(1.0, 2)), r'is no double\[\]'),
    (dict(type='string', default='x', check=lambda v: 'never'), 'never'),
])
def test_a_bad_table_entry_fails_at_import(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Param('p', description='.', **kwargs)


@pytest.mark.parametrize('cls', NODES, ids=lambda c: c.__name__)
def test_every_node_has_one_table_of_unique_names(cls):
    names = [p.name for p in cls.PARAMETERS]
    assert len(names) == len(set(names)) and cls.NODE_NAME


def test_the_planner_table_derives_settings_and_limit_defaults_once():
    by_name = {p.name: p for p in PLANNER}
    for s in SETTINGS:
        assert (by_name[s.name].default, by_name[s.name].range) == (s.default, s.range)
    limits = Limits()
    assert by_name['max_members'].default == limits.max_members == MAX_MEMBERS
    assert by_name['max_wind_nodes'].default == limits.max_wind_nodes == MAX_WIND_NODES
    assert by_name['max_job_mb'].default * 2**20 == limits.max_job_bytes
    assert {p.name: p.default for p in GreyQuantNode.PARAMETERS
            if p.name in ('max_members', 'max_wind_nodes')} == {
        'max_members': MAX_MEMBERS, 'max_wind_nodes': MAX_WIND_NODES}
    assert all(by_name[name].read_only for name in START_ONLY)


def test_help_and_markdown_come_from_the_table():
    table = (Param('depth', 'integer', 1000, 'History [messages].', range=(1, 1_000_000)),
             Param('mode', 'string', 'a', 'Mode.', choices=('a', 'b'), read_only=True),
             Param('origin', 'double[]', [30.0, -90.0], 'Origin [lat, lon].'))
    assert help_lines(table) == [
        '  depth (integer, default 1000, range 1..1000000): History [messages].',
        "  mode (string, default 'a', one of a, b, read-only): Mode.",
        '  origin (double[], default [30.0, -90.0]): Origin [lat, lon].']
    assert markdown_table(table).splitlines()[2:] == [
        '| `depth` | integer | 1000 | 1 .. 1000000 |  | History [messages]. |',
        "| `mode` | string | `'a'` | `a`, `b` | yes | Mode. |",
        '| `origin` | double[] | [30.0, -90.0] |  |  | Origin [lat, lon]. |']


def test_declare_all_gives_descriptors_and_refuses_values_outside_the_table(ros):
    table = (Param('depth', 'integer', 10, 'History [messages].', range=(1, 100)),
             Param('mode', 'string', 'a', 'Mode.', choices=('a', 'b')),
             Param('when', 'string', '', 'Time.', check=lambda v: 'no' if v == 'x' else None),
             Param('fixed', 'double', 1.5, 'Fixed [s].', read_only=True))
    node = ros.add(Node('params_probe', context=ros.context))
    assert declare_all(node, table) == {'depth': 10, 'mode': 'a', 'when': '', 'fixed': 1.5}
    descriptor = node.describe_parameter('depth')
    assert (descriptor.description, descriptor.integer_range[0].to_value) == (
        'History [messages].', 100)
    assert node.describe_parameter('mode').additional_constraints == 'one of: a, b'
    results = node.set_parameters([Parameter('mode', value='c'), Parameter('when', value='x'),
                                   Parameter('fixed', value=2.0), Parameter('depth', value=0),
                                   Parameter('mode', value='b')])
    assert [r.successful for r in results] == [False, False, False, False, True]
    assert results[0].reason == "mode 'c', expected one of a, b"
    assert results[1].reason == 'no' and 'read-only' in results[2].reason
    for override, match in ((Parameter('mode', value='z'), "'mode' is 'z', expected one of"),
                            (Parameter('when', value='x'), 'no')):
        other = Node('params_probe2', context=ros.context, parameter_overrides=[override])
        try:
            with pytest.raises(ParameterException, match=match):
                declare_all(other, table)
        finally:
            other.destroy_node()


def test_the_planner_refuses_a_run_time_set_of_its_start_only_limits(ros):
    node = ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=SMALL))
    for name in ('max_grid_nodes', 'max_job_mb', 'max_members', 'max_queued_jobs'):
        before = node.get_parameter(name).value
        result, = node.set_parameters([Parameter(name, value=before + 1)])
        assert not result.successful and 'read-only' in result.reason, name
        assert node.get_parameter(name).value == before
    assert node.set_parameters([Parameter('fanout', value=7)])[0].successful  # a setting


# -- executor.InFlight without a cluster ----------------------------------------------------


class FakeDask:
    """Records submissions; the test calls their ``done``."""

    def __init__(self):
        self.done, self.cancelled = [], []

    def submit(self, request, intervals, ensemble, config, departure, limits, done,
               flight_defaults=None):
        self.done.append(done)
        return len(self.done) - 1

    def cancel(self, task):
        self.cancelled.append(task)


def job(name):
    return Job(PlanRequest(name, (40.0, -10.0), (43.0, -5.0), standing=False), object())


def test_in_flight_answers_each_job_once_completed_or_overdue():
    dask, now, wakes = FakeDask(), [0.0], []
    flight = InFlight(dask, max_jobs=2, timeout_s=5.0, wake=lambda: wakes.append(1),
                      clock=lambda: now[0])
    a, b, c = job('a'), job('b'), job('c')
    assert flight.submit(a, None, None, None) is None
    assert flight.submit(b, None, None, None) is None
    assert 'refused: 2 jobs already wait' in flight.submit(c, None, None, None)
    ok = JobOutcome(None, 'x', 0.0)
    dask.done[1](ok)
    assert wakes == [1] and list(flight.answers()) == [(b, ok, False)] and len(flight) == 1
    now[0] = 6.0
    (late, error, overdue), = flight.answers()
    assert late is a and overdue and isinstance(error, DaskUnavailable)
    assert str(error) == 'the Dask cluster did not answer within 5 s (dask_job_timeout_s)'
    assert dask.cancelled == [0]
    dask.done[0](ok)  # the late answer: dropped
    assert list(flight.answers()) == [] and len(flight) == 0


# -- the planner's worker without ROS ---------------------------------------------------------


class Outlet:
    def __init__(self):
        self.reports, self.errors, self.results, self.paths = [], [], [], []

    def report(self, level, message, **values):
        self.reports.append((level, message))

    def publish_error(self, request_id, forecast_id, message):
        self.errors.append((request_id, message))

    def publish_result(self, job, outcome):
        self.results.append(job.request.request_id)

    def publish_paths(self, result):
        self.paths.append(result)

    def running(self):
        return True


def test_the_worker_plans_and_answers_without_ros():
    import subprocess
    import sys
    import time

    from grey_quant import quantify
    from interval_planner.desk import RequestDesk
    from interval_planner.scheduler import Scheduler
    from interval_planner.worker import PlannerWorker
    from tests.test_node_in_time import CONFIG, ROUTE
    from wind_ingest import SyntheticJet, synthetic_series

    pure = ('interval_planner.worker', 'interval_planner.desk', 'interval_planner.node_params',
            'ros_common.params')
    code = f'import sys; import {", ".join(pure)}; print(any(m.startswith("rclpy") ' \
           'for m in sys.modules))'
    assert subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          check=True).stdout.strip() == 'False'
    outlet = Outlet()
    desk = RequestDesk(Scheduler(members_default=False))
    worker = PlannerWorker(desk, outlet, lambda request: (CONFIG, None), max_queued=2)
    assert worker.put('request', PlanRequest('r', *ROUTE, standing=False))
    assert worker.put('intervals', quantify(synthetic_series(SyntheticJet(n_members=3))))
    assert not worker.put('request', PlanRequest('full', *ROUTE, standing=False))
    worker.start()
    try:
        deadline = time.monotonic() + 60
        while not outlet.results and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        worker.close()
    assert outlet.results == ['r'] and len(outlet.paths) == 1 and not outlet.errors
    assert desk.unanswered == {} and outlet.reports[-1][0] == 'ok'
    assert outlet.reports[-1][1].startswith('planned r on ')


@pytest.mark.parametrize('module, table', [
    ('wind_ingest.node', 'PARAMETERS'), ('grey_quant.node', 'PARAMETERS'),
    ('interval_planner.node_params', 'OTHER_PARAMETERS'),
    ('interval_planner.node_params', 'FLIGHT_PARAMETERS'), ('ros_common.recorder', 'PARAMETERS'),
    ('ros_common.trust', 'TRUST_PARAMETERS')])
def test_the_docs_parameter_tables_are_the_tables(module, table):
    """docs/ground-station.md holds every row markdown_table makes of each node's table, as
    it makes it (the planner settings are settings.markdown_table, test_settings)."""
    import importlib
    from pathlib import Path

    from ros_common.params import markdown_table

    docs = (Path(__file__).resolve().parents[1] / 'docs' / 'ground-station.md').read_text()
    rows = markdown_table(getattr(importlib.import_module(module), table)).splitlines()[2:]
    missing = [row for row in rows if row not in docs]
    assert not missing, f'regenerate with python -m ros_common.params {module}:{table}'


@pytest.mark.parametrize('module, name', [
    ('wind_ingest.node', 'synthetic_members'), ('wind_ingest.node', 'synthetic_steps'),
    ('wind_ingest.node', 'max_message_bytes'), ('grey_quant.node', 'max_members'),
    ('grey_quant.node', 'max_wind_nodes'), ('grey_quant.node', 'max_message_bytes'),
    ('interval_planner.node_params', 'max_message_bytes')])
def test_what_bounds_an_input_cannot_be_raised_at_run_time(module, name):
    """Any peer can call set_parameters: every limit and the synthetic source's size are
    start-only (rclpy refuses a run-time set of a read-only parameter with the reason)."""
    import importlib

    table = importlib.import_module(module).PARAMETERS
    param, = [p for p in table if p.name == name]
    assert param.read_only, f'{module}: {name} can be raised by any peer at run time'
    assert all(p.read_only for p in table if p.name.startswith('max_')), module


def test_answers_of_the_cluster_never_fill_the_input_queue():
    """However many answers of the cluster come while the worker is busy, at most one tick
    waits in the queue: requests and intervals still find room."""
    from interval_planner.desk import RequestDesk
    from interval_planner.scheduler import Scheduler
    from interval_planner.wire import PlanRequest
    from interval_planner.worker import PlannerWorker
    from tests.test_node_in_time import ROUTE

    class Quiet:
        def report(self, *args, **kwargs):
            pass

        def running(self):
            return True

    worker = PlannerWorker(RequestDesk(Scheduler(members_default=False)), Quiet(),
                           lambda request: (None, None), max_queued=3)
    for _ in range(50):  # the worker thread is not started: nothing takes them
        worker._wake()
    assert worker._inputs.qsize() == 1
    assert worker.put('request', PlanRequest('r1', *ROUTE, standing=False))
    assert worker.put('request', PlanRequest('r2', *ROUTE, standing=False))
