"""The pipeline in time (issue 13, item 6): ingest publishes several valid times, the
quantifier quantifies each, the planner node plans 4-D from the request's departure; and the
planner node's Dask executor (issue 16, item 3)."""

from __future__ import annotations

import os
import signal
import time
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter
from std_msgs.msg import String

from grey_quant.node import GreyQuantNode
from grey_quant.wire import doc_to_intervals
from interval_planner import PlannerConfig
from interval_planner.executor import DaskExecutor, DaskUnavailable, JobOutcome
from interval_planner.node import IntervalPlannerNode
from interval_planner.timed import plan_in_time
from interval_planner.wire import PlanRequest, request_to_doc
from msgs_json import decode, encode
from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
from wind_ingest.node import WindIngestNode

T0 = datetime(2016, 1, 9, tzinfo=UTC)
STEPS, STEP_H = 4, 3.0
#: A coarse planning grid on the synthetic area: fast, and the jet still matters.
GRID = [Parameter('dlat_deg', value=0.5), Parameter('dlon_deg', value=1.0),
        Parameter('fanout', value=4), Parameter('tas_kt', value=450.0)]
CONFIG = PlannerConfig(tas_mps=450.0 * 1852 / 3600, dlat_deg=0.5, dlon_deg=1.0, fanout=4)
ROUTE = ((40.0, -60.0), (55.0, -10.0))


def start_pipeline(ros, planner_params=(), members=3):
    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=members),
        Parameter('synthetic_steps', value=STEPS),
        Parameter('synthetic_step_h', value=STEP_H)]))
    ros.add(GreyQuantNode(context=ros.context))
    planner = ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        *GRID, Parameter('plan_default', value=False), Parameter('members', value=False),
        *planner_params]))
    ensembles = ros.listen('/wind/ensemble', LATCHED_QOS)
    intervals = ros.listen('/wind/intervals', LATCHED_QOS)
    results = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: ensembles and intervals, 60.0)
    return planner, ensembles, intervals, results


def ask(ros, request):
    ros.publisher('/plan/request', REQUEST_QOS).publish(
        String(data=encode(request_to_doc(request))))


def results_of(results, request_id):
    return [d for d in (decode(m.data) for m in results) if d['request_id'] == request_id]


def planned_where(ros, request_id) -> str | None:
    """Where the node's diagnostics say it planned ``request_id``: 'local' or a worker."""
    for status in ros.diagnostics:
        values = {kv.key: kv.value for kv in status.values}
        if values.get('request_id') == request_id and 'where' in values:
            return values['where']
    return None


def test_the_pipeline_plans_in_time_from_the_requested_departure(ros):
    _, ensembles, intervals, results = start_pipeline(ros)
    ens_doc = decode(ensembles[-1].data)
    iv_doc = decode(intervals[-1].data)
    assert ens_doc['version'] == 2 and len(ens_doc['valid_times']) == STEPS
    assert iv_doc['valid_times'] == ens_doc['valid_times']
    departure = T0 + timedelta(hours=2)
    ask(ros, PlanRequest('4d', *ROUTE, standing=False, departure_time=departure))
    assert ros.spin_until(lambda: results_of(results, '4d'), 60.0)
    doc, = results_of(results, '4d')
    assert doc['status'] == 'ok', doc.get('error')
    settings = doc['settings']
    assert settings['time_model'] == 'in_time'
    assert settings['departure_time'] == departure.isoformat()
    assert settings['valid_times'] == ens_doc['valid_times']
    assert doc['forecast']['valid_times'] == ens_doc['valid_times']
    # The library on the published intervals, from the same departure (a second path).
    series = doc_to_intervals(iv_doc)
    ref = plan_in_time(series, departure, *ROUTE, CONFIG)
    assert doc['lower']['time_s'] == pytest.approx(ref.lower.time_s, rel=1e-12)
    assert doc['upper']['time_s'] == pytest.approx(ref.upper.time_s, rel=1e-12)
    over = doc['lower']['time_over_s']
    assert over[0] == 0.0 and over[-1] == pytest.approx(doc['lower']['time_s'], abs=0.05)
    assert np.all(np.diff(over) > 0)
    # Leaving 3 h later meets other winds: another time, planned on the same intervals.
    ask(ros, PlanRequest('later', *ROUTE, standing=False,
                         departure_time=departure + timedelta(hours=3)))
    assert ros.spin_until(lambda: results_of(results, 'later'), 60.0)
    later, = results_of(results, 'later')
    assert later['status'] == 'ok'
    assert later['lower']['time_s'] != pytest.approx(doc['lower']['time_s'], rel=1e-6)


def test_a_departure_outside_the_forecast_is_refused_with_its_range(ros):
    _, _, _, results = start_pipeline(ros)
    ask(ros, PlanRequest('early', *ROUTE, standing=False,
                         departure_time=T0 - timedelta(hours=1)))
    assert ros.spin_until(lambda: results_of(results, 'early'), 60.0)
    doc, = results_of(results, 'early')
    assert doc['status'] == 'error'
    assert ('departure 2016-01-08T23:00Z outside the forecast synthetic-jet-2016-3-4x3h, '
            'which covers 2016-01-09T00:00Z .. 2016-01-09T09:00Z') in doc['error']


def test_the_default_departure_parameter_is_used_and_checked(ros):
    planner, _, _, results = start_pipeline(ros, [
        Parameter('default_departure', value='2016-01-09T04:00Z')])
    ask(ros, PlanRequest('d', *ROUTE, standing=False))
    assert ros.spin_until(lambda: results_of(results, 'd'), 60.0)
    doc, = results_of(results, 'd')
    assert doc['settings']['departure_time'] == '2016-01-09T04:00:00+00:00'
    refused = planner.set_parameters([Parameter('default_departure', value='teatime')])[0]
    assert not refused.successful and "departure 'teatime', expected ISO 8601" in refused.reason
    with pytest.raises(ParameterException, match="departure 'soon'"):
        IntervalPlannerNode(context=ros.context, parameter_overrides=[
            Parameter('default_departure', value='soon')])


# -- Dask ---------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def cluster():
    """A local Dask cluster of two worker processes on loopback."""
    import logging

    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address='127.0.0.1:0', silence_logs=logging.ERROR) as local:
        with Client(local.scheduler_address, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=120)
            yield local


def test_the_node_plans_on_dask_once_per_request_as_locally(ros, cluster):
    address = str(cluster.scheduler_address)
    _, _, intervals, results = start_pipeline(ros, [
        Parameter('executor', value='dask'), Parameter('dask_scheduler', value=address)])
    departure = T0 + timedelta(hours=1)
    ids = [f'r{k}' for k in range(6)]
    for k, request_id in enumerate(ids):
        ask(ros, PlanRequest(request_id, (40.0 + k, -60.0), (55.0, -10.0), standing=False,
                             departure_time=departure))
    assert ros.spin_until(lambda: all(results_of(results, i) for i in ids), 120.0)
    ros.spin_for(1.0)  # nothing more comes
    series = doc_to_intervals(decode(intervals[-1].data))
    for k, request_id in enumerate(ids):
        doc, = results_of(results, request_id)  # exactly once
        assert doc['status'] == 'ok', doc.get('error')
        ref = plan_in_time(series, departure, (40.0 + k, -60.0), (55.0, -10.0), CONFIG)
        assert doc['upper']['time_s'] == pytest.approx(ref.upper.time_s, rel=1e-12)
    workers = {s.values[k].value for s in ros.diagnostics
               for k in range(len(s.values)) if s.values[k].key == 'where'}
    assert workers and all(w.startswith('tcp://127.0.0.1:') for w in workers), workers


def test_an_unreachable_scheduler_falls_back_or_refuses_as_configured(ros):
    dead = 'tcp://127.0.0.1:9'  # discard port: nothing listens
    _, _, _, results = start_pipeline(ros, [
        Parameter('executor', value='dask'), Parameter('dask_scheduler', value=dead),
        Parameter('dask_timeout_s', value=1.0)])
    assert ros.spin_until(lambda: ros.errors('interval_planner'))
    assert (f'cannot reach the Dask scheduler at {dead} within 1 s'
            in ros.errors('interval_planner')[0])
    assert 'planning locally (dask_fallback)' in ros.errors('interval_planner')[0]
    ask(ros, PlanRequest('fallback', *ROUTE, standing=False))
    assert ros.spin_until(lambda: results_of(results, 'fallback'), 60.0)
    assert results_of(results, 'fallback')[0]['status'] == 'ok'
    with pytest.raises(ParameterException, match='dask_fallback is false'):
        IntervalPlannerNode(context=ros.context, parameter_overrides=[
            Parameter('executor', value='dask'), Parameter('dask_scheduler', value=dead),
            Parameter('dask_timeout_s', value=1.0), Parameter('dask_fallback', value=False)])


@pytest.mark.parametrize(('hung_at', 'fallback'), [('job', True), ('job', False),
                                                  ('scatter', True)])
def test_a_job_the_cluster_never_answers_is_answered_once_after_the_timeout(ros, hung_at,
                                                                          fallback):
    """The cluster's only worker is stopped (SIGSTOP: a hung host). A job sent there never
    completes, and a forecast not yet on the workers cannot be sent (the scatter waits for
    Dask's 30 s): after dask_job_timeout_s the node plans the job locally (dask_fallback) or
    answers with the reason. When the worker resumes, its late answer is dropped."""
    import logging

    from distributed import Client, LocalCluster

    from grey_quant import quantify
    from interval_planner.executor import run_job
    from wind_ingest import SyntheticJet, synthetic_series

    timeout_s = 5.0
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host='127.0.0.1',
                      dashboard_address='127.0.0.1:0', silence_logs=logging.ERROR) as local:
        with Client(local.scheduler_address, set_as_default=False) as client:
            client.wait_for_workers(1, timeout=120)
            pid, = client.run(os.getpid).values()
            # The worker imports the planner and compiles its kernels now, on a forecast of
            # its own, not within the first job's dask_job_timeout_s: that takes seconds
            # on a loaded machine, and 'first' then timed out (an error, not fallback).
            warm = client.submit(run_job, PlanRequest('warm', *ROUTE, standing=False),
                                 quantify(synthetic_series(SyntheticJet(n_members=3),
                                                                  STEPS, STEP_H)),
                                 None, CONFIG, None, None, pure=False).result(timeout=300)
            assert warm.result is not None, warm.error
        _, _, _, results = start_pipeline(ros, [
            Parameter('executor', value='dask'),
            Parameter('dask_scheduler', value=str(local.scheduler_address)),
            Parameter('dask_job_timeout_s', value=timeout_s),
            Parameter('dask_fallback', value=fallback)])
        if hung_at == 'job':
            ask(ros, PlanRequest('first', *ROUTE, standing=False))  # the forecast is there
            assert ros.spin_until(lambda: results_of(results, 'first'), 120.0)
            assert results_of(results, 'first')[0]['status'] == 'ok'
            assert ros.spin_until(lambda: planned_where(ros, 'first'))
            assert planned_where(ros, 'first').startswith('tcp://127.0.0.1:')  # the worker
        os.kill(pid, signal.SIGSTOP)
        try:
            asked = time.monotonic()
            ask(ros, PlanRequest('hung', *ROUTE, standing=False))
            assert ros.spin_until(lambda: results_of(results, 'hung'), 120.0)
            waited = time.monotonic() - asked
        finally:
            os.kill(pid, signal.SIGCONT)
        ros.spin_for(2.0)  # the worker resumed: nothing more comes for the request
    doc, = results_of(results, 'hung')
    assert timeout_s <= waited < timeout_s + 15.0
    reason = 'the Dask cluster did not answer within 5 s (dask_job_timeout_s)'
    if fallback:
        assert doc['status'] == 'ok', doc.get('error')
        warnings = [s.message for s in ros.diagnostics if reason in s.message]
        assert warnings and warnings[0].endswith('; planning hung locally (dask_fallback)')
    else:
        assert doc['status'] == 'error'
        assert doc['error'] == f'not planned: {reason}'


def test_forecasts_beyond_keep_forecasts_are_released_and_jobs_still_run(cluster):
    """Three forecasts through an executor that keeps one: each scattered, the older ones
    released, every job answered with its plan."""
    from grey_quant import quantify
    from wind_ingest import SyntheticJet, synthetic_series

    executor = DaskExecutor(str(cluster.scheduler_address), keep_forecasts=1)
    outcomes: list = []
    try:
        for seed in (1, 2, 3):
            intervals = quantify(synthetic_series(SyntheticJet(n_members=3, seed=seed),
                                                         2, STEP_H))
            executor.submit(PlanRequest(f's{seed}', *ROUTE), intervals, None, CONFIG, None,
                            None, outcomes.append)
            deadline = time.monotonic() + 120
            while len(outcomes) < seed and time.monotonic() < deadline:
                time.sleep(0.05)
        assert len(executor._forecasts) == 1
    finally:
        executor.close()
    assert [type(o) for o in outcomes] == [JobOutcome] * 3
    assert all(o.result is not None for o in outcomes), outcomes


def test_a_killed_worker_loses_no_job(cluster):
    """Kill one worker process while jobs run: every job still completes exactly once (the
    scheduler re-runs the lost tasks on the other worker)."""
    from grey_quant import quantify
    from wind_ingest import SyntheticJet, synthetic_series

    series = synthetic_series(SyntheticJet(n_members=3), STEPS, STEP_H)
    intervals = quantify(series)
    executor = DaskExecutor(str(cluster.scheduler_address))
    outcomes: dict[str, list] = {}
    try:
        fine = PlannerConfig(dlat_deg=0.1, dlon_deg=0.25, fanout=8)  # long enough to kill
        for k in range(8):
            request = PlanRequest(f'k{k}', (40.0 + k, -60.0), (55.0, -10.0))
            executor.submit(request, intervals, None, fine, None, None,
                            lambda o, i=request.request_id: outcomes.setdefault(i, []).append(o))
        pids = executor.client.run(os.getpid)
        busy: list = []  # both workers have jobs (no fixed wait: a loaded machine is slower)
        deadline = time.monotonic() + 120
        while len(busy) < len(pids) and time.monotonic() < deadline:
            busy = [w for w, tasks in executor.client.processing().items() if tasks]
            time.sleep(0.05)
        assert busy, 'no job reached a worker'
        os.kill(pids[busy[0]], signal.SIGKILL)
        deadline = time.monotonic() + 240
        while len(outcomes) < 8 and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)
    finally:
        executor.close()
    assert sorted(outcomes) == [f'k{k}' for k in range(8)]
    for got in outcomes.values():
        assert len(got) == 1
        assert isinstance(got[0], JobOutcome) and got[0].result is not None, got[0]


@pytest.mark.parametrize('address, message', [
    ('localhost', "dask_scheduler 'localhost': expected tcp://HOST:PORT"),
    ('tcp://127.0.0.1:99999', 'port 99999, expected 1 to 65535'),
    ('tcp://127.0.0.1:0', 'port 0, expected 1 to 65535'),
    ('tcp://[::1:5', r"invalid address '\[::1:5'"),  # Dask's own refusal, one line
], ids=['no-scheme', 'port-too-big', 'port-0', 'unbalanced-bracket'])
def test_a_malformed_scheduler_address_is_named(address, message):
    with pytest.raises(DaskUnavailable, match=message) as info:
        DaskExecutor(address, timeout_s=1)
    assert '\n' not in str(info.value)
