"""Every wait on a Dask cluster has a deadline (interval_planner.dask_link): a scheduler that
accepts and never answers, one that sends garbage and one that closes at once give one line
within the timeout, to the library, the node's executor, the fleet command and the node
process, which also stops on SIGINT and SIGTERM while it waits (issues 21 item 3, 22 item 2).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from interval_planner.dask_link import open_client, with_deadline
from interval_planner.errors import DaskUnavailable, FleetError
from interval_planner.executor import DaskExecutor

ROOT = Path(__file__).resolve().parents[1]
MODES = ['silent', 'garbage', 'close']


class FakeScheduler:
    """A TCP server on loopback that accepts and then says nothing, sends garbage, or closes
    at once; it stops (and closes what it holds) with the test."""

    def __init__(self, mode: str):
        self.mode = mode
        self.sock = socket.create_server(('127.0.0.1', 0))
        self.address = f'tcp://127.0.0.1:{self.sock.getsockname()[1]}'
        self.held: list[socket.socket] = []
        self.stopped = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        self.sock.settimeout(0.2)
        while not self.stopped.is_set():
            try:
                conn, _ = self.sock.accept()
            except (TimeoutError, OSError):
                continue
            if self.mode == 'close':
                conn.close()
                continue
            if self.mode == 'garbage':
                try:
                    conn.sendall(b'HTTP/1.1 200 OK\r\n\r\n' + b'\xff' * 4096)
                except OSError:
                    pass
            self.held.append(conn)

    def close(self) -> None:
        self.stopped.set()
        for conn in self.held:
            conn.close()
        self.sock.close()


@pytest.fixture(params=MODES)
def fake(request):
    server = FakeScheduler(request.param)
    yield server
    server.close()


def _env() -> dict[str, str]:
    return {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'PYTHONUNBUFFERED': '1'}


def test_open_client_answers_within_the_timeout_in_one_line(fake):
    started = time.monotonic()
    with pytest.raises(DaskUnavailable) as info:
        open_client(fake.address, 2.0)
    elapsed = time.monotonic() - started
    assert elapsed < 2.0 + 3.0, elapsed  # the timeout and the probe's thread's grace
    text = str(info.value)
    assert '\n' not in text
    assert text.startswith(f'cannot reach the Dask scheduler at {fake.address} within 2 s (')


def test_the_node_executor_refuses_such_a_scheduler_within_the_timeout(fake):
    started = time.monotonic()
    with pytest.raises(DaskUnavailable, match='cannot reach the Dask scheduler'):
        DaskExecutor(fake.address, timeout_s=1.5)
    assert time.monotonic() - started < 1.5 + 3.0


def test_with_deadline_bounds_a_call_that_never_returns():
    never = threading.Event()
    started = time.monotonic()
    with pytest.raises(DaskUnavailable, match='hung call: no answer within 0.5 s'):
        with_deadline(never.wait, 0.5, 'hung call')
    assert time.monotonic() - started < 3.0
    with pytest.raises(DaskUnavailable, match=r'broken call: ZeroDivisionError: division'):
        with_deadline(lambda: 1 / 0, 5.0, 'broken call')
    assert with_deadline(lambda: 42, 5.0, 'good call') == 42


def test_the_fleet_command_exits_2_with_one_line(fake, tmp_path):
    from interval_planner.fleet import DaskPlanner

    with pytest.raises(FleetError, match='cannot reach the Dask scheduler'):
        DaskPlanner(scheduler=fake.address, timeout_s=1.0)
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt\nA1,KJFK,EGLL,480\n')
    started = time.monotonic()
    run = subprocess.run(
        [sys.executable, '-m', 'interval_planner', 'fleet', '--synthetic', '--flights',
         str(flights), '-o', str(tmp_path / 'out.jsonl'), '--scheduler', fake.address,
         '--scheduler-timeout', '2'], capture_output=True, text=True, timeout=120, env=_env(),
        cwd=tmp_path)
    assert run.returncode == 2, run.stderr
    assert run.stderr.startswith('interval_planner: error: cannot reach the Dask scheduler at '
                                 f'{fake.address} within 2 s ('), run.stderr
    assert len(run.stderr.strip().splitlines()) == 1, run.stderr  # no Client.__del__ trace
    assert time.monotonic() - started < 60


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM], ids=['sigint', 'sigterm'])
def test_the_node_process_stops_on_a_signal_while_it_waits(stop, tmp_path, ros_domain):
    """A silent scheduler and a long timeout: the node is still waiting for it when the
    signal comes, and it stops at once (no traceback)."""
    server = FakeScheduler('silent')
    try:
        env = {**_env(), 'ROS_DOMAIN_ID': str(ros_domain)}
        proc = subprocess.Popen(
            [sys.executable, '-m', 'interval_planner.node', '--ros-args', '-p',
             'executor:=dask', '-p', f'dask_scheduler:={server.address}', '-p',
             'dask_timeout_s:=120.0', '-p', 'dask_fallback:=false'],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
            cwd=tmp_path, start_new_session=True)
        try:
            deadline = time.monotonic() + 90
            while not server.held and time.monotonic() < deadline:  # it is connecting
                time.sleep(0.05)
            assert server.held, 'the node never connected to the scheduler'
            started = time.monotonic()
            proc.send_signal(stop)
            out, _ = proc.communicate(timeout=30)
            assert time.monotonic() - started < 30
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
        assert 'Traceback' not in out, out
    finally:
        server.close()


def test_a_fleet_on_a_cluster_that_stops_answering_ends_with_errors_not_a_hang():
    """Every worker hung (SIGSTOP) after the forecast was sent: the wait for batches has its
    deadline (--task-timeout), each flight gets an error outcome naming it, nothing hangs."""
    from grey_quant import quantify
    from interval_planner.fleet import DaskPlanner, Flight, plan_fleet
    from interval_planner.planner import PlannerConfig
    from wind_ingest import synthetic_ensemble

    ensemble = synthetic_ensemble()
    config = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
    flights = [Flight(k, k + 2, f'S{k}', (40.6, -73.8), (51.5, -0.5), config.tas_mps)
               for k in range(3)]
    with DaskPlanner(workers=1, threads_per_worker=1, task_timeout_s=3.0) as dask:
        dask.prepare(quantify(ensemble), config, ensemble)
        pids = list(dask.worker_pids().values())
        for pid in pids:
            os.kill(pid, signal.SIGSTOP)
        try:
            started = time.monotonic()
            outcomes = list(plan_fleet(flights, dask=dask, batch_size=1))
            elapsed = time.monotonic() - started
        finally:
            for pid in pids:
                os.kill(pid, signal.SIGCONT)
    assert [o.flight_id for o in outcomes] == ['S0', 'S1', 'S2']
    assert all(o.status == 'error' for o in outcomes)
    assert all('completed no batch within 3 s (--task-timeout)' in o.error for o in outcomes)
    assert elapsed < 3.0 + 20.0, elapsed


def test_a_call_that_outlives_its_deadline_is_cleaned_up_when_it_ends():
    release, cleaned = threading.Event(), []

    def slow():
        release.wait(10)
        return 'made late'

    with pytest.raises(DaskUnavailable, match='slow call: no answer within 0.2 s'):
        with_deadline(slow, 0.2, 'slow call', on_late=cleaned.append)
    release.set()
    deadline = time.monotonic() + 10
    while not cleaned and time.monotonic() < deadline:
        time.sleep(0.01)
    assert cleaned == ['made late']
    assert with_deadline(lambda: 1, 5, 'quick', on_late=cleaned.append) == 1
    assert cleaned == ['made late']  # a call in time is the caller's


@pytest.mark.parametrize('address', ['tcp://::ffff:10.0.0.5:8786', 'tcp://::8786'])
def test_a_host_that_cannot_be_told_is_refused(address):
    from interval_planner.dask_link import transport_problem

    assert 'cannot tell the host' in transport_problem(address, None)


def test_closing_removes_the_forecasts_from_a_cluster_it_did_not_start():
    """A cluster outlives its clients: the node's executor and the fleet remove what they
    sent when they close."""
    import logging

    from distributed import LocalCluster

    from grey_quant import quantify
    from interval_planner.fleet import DaskPlanner
    from interval_planner.planner import PlannerConfig
    from interval_planner.wire import PlanRequest
    from wind_ingest import synthetic_ensemble

    ensemble = synthetic_ensemble()
    intervals = quantify(ensemble)
    config = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)

    def ours(cluster):
        return [name for name in cluster.scheduler.worker_plugins
                if name.startswith('interval_planner-forecast-')]

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, host='127.0.0.1',
                      protocol='tcp://', dashboard_address='127.0.0.1:0',
                      silence_logs=logging.ERROR) as cluster:
        executor = DaskExecutor(cluster.scheduler_address, timeout_s=10.0)
        answered = threading.Event()
        executor.submit(PlanRequest('c1', (40.6, -73.8), (51.5, -0.5), standing=False),
                        intervals, None, config, None, None, lambda _: answered.set())
        assert answered.wait(120)
        assert len(ours(cluster)) == 1
        executor.close()
        assert ours(cluster) == []
        with DaskPlanner(scheduler=cluster.scheduler_address, timeout_s=10.0) as dask:
            dask.prepare(intervals, config, ensemble, warm=False)
            assert len(ours(cluster)) == 1
        assert ours(cluster) == []
