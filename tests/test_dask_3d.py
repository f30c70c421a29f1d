"""3-D jobs on a Dask cluster (issue 23 through the executors of issue 22): the planner
node's path (:class:`~interval_planner.executor.InFlight` on a
:class:`~interval_planner.executor.DaskExecutor`, the forecast a LevelStack decoded from its
documents as the node decodes it) and the fleet's (:class:`~interval_planner.fleet.
DaskPlanner`, and ``fleet --scheduler`` with flight options) give the documents the same job
gives planned locally: paths, flight levels, fuel and times to the bit. The cluster: a
scheduler and two worker processes on tls://127.0.0.1, mutual TLS with certificates of this
module's own."""

from __future__ import annotations

import json
import threading
import time
from datetime import timedelta

import numpy as np
import pytest

from grey_quant import quantify
from grey_quant import wire as interval_wire
from grey_quant.quantify import quantify_stack
from interval_planner.cli import main
from interval_planner.dask_certs import make_cluster_certificates
from interval_planner.dask_link import TlsFiles
from interval_planner.executor import DaskExecutor, InFlight, JobOutcome, run_job
from interval_planner.flight_cli import synthetic_stack
from interval_planner.plan3d import FlightDefaults, LevelStack, ensemble_of_doc, intervals_of_doc
from interval_planner.planner import PlannerConfig
from interval_planner.scheduler import Job, Limits
from interval_planner.wire import PlanRequest, forecast_info, result_to_doc
from msgs_json import decode, encode
from tests.tls_cluster import tls_cluster
from wind_ingest import SyntheticJet, synthetic_ensemble
from wind_ingest import wire as forecast_wire

#: A small area (13 x 31 nodes of 1 deg) and a coarse planning grid: seconds per case.
JET = SyntheticJet(n_members=3, lat_min_deg=40.0, lat_max_deg=52.0, lon_min_deg=-30.0,
                   lon_max_deg=0.0)
CONFIG = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
ROUTE = ((42.0, -28.0), (50.0, -2.0))
#: Planning levels between the synthetic levels' FL301, FL339 and FL386: every 2000 ft.
FL_MIN, FL_MAX, FL_STEP = 300, 380, 20
#: Generous deadlines: a loaded two-core machine, workers that load OpenAP on first use.
DEADLINE_S = 240.0


@pytest.fixture(scope='module')
def certs(tmp_path_factory):
    return make_cluster_certificates(tmp_path_factory.mktemp('tls') / 'cluster')


@pytest.fixture(scope='module')
def tls(certs) -> TlsFiles:
    return TlsFiles(str(certs['ca']), str(certs['client']), str(certs['client-key']))


@pytest.fixture(scope='module')
def cluster(certs):
    """A scheduler and two worker processes (one thread each) on tls://127.0.0.1: the
    workers unpickle what the client sends, as on a cluster of other hosts."""
    with tls_cluster(certs, n_workers=2, processes=True) as local:
        yield local


@pytest.fixture(scope='module')
def levels():
    """The node's inputs: the forecast of three levels and its intervals as the node gets
    them, each a LevelStack decoded from its JSON document (read-only arrays)."""
    stack = synthetic_stack(JET)
    forecasts = ensemble_of_doc(decode(encode(forecast_wire.stack_to_doc(stack))))
    intervals = intervals_of_doc(decode(encode(interval_wire.stack_to_doc(
        quantify_stack(forecasts)))))
    assert isinstance(forecasts, LevelStack) and isinstance(intervals, LevelStack)
    assert len(intervals) == 3 and forecasts.n_members == 3
    return intervals, forecasts


@pytest.fixture(scope='module')
def levels_in_time():
    """Three levels at two valid times (planned in 4-D), decoded as the node decodes them."""
    stack = synthetic_stack(JET, steps=2)
    return intervals_of_doc(decode(encode(interval_wire.stack_to_doc(quantify_stack(stack)))))


@pytest.fixture(scope='module')
def flat():
    """A 2-D forecast (one level) on the same area."""
    ensemble = synthetic_ensemble(SyntheticJet(n_members=3, seed=7, lat_min_deg=40.0,
                                               lat_max_deg=52.0, lon_min_deg=-30.0,
                                               lon_max_deg=0.0))
    return quantify(ensemble), ensemble


def _doc(outcome: JobOutcome, request_id: str, forecast: dict) -> dict:
    assert outcome.result is not None, outcome.error
    doc = result_to_doc(outcome.result, request_id, forecast)
    doc.pop('stamp_ns')
    doc.pop('compute_s', None)
    return doc


def _on_dask(cluster, tls, jobs: list[tuple[Job, FlightDefaults | None]]
             ) -> dict[str, JobOutcome]:
    """Every job through the node's path: InFlight.submit on a DaskExecutor, answered as
    they complete (the node's worker thread takes ``answers()`` when woken)."""
    executor = DaskExecutor(cluster.scheduler_address, timeout_s=30.0, tls=tls)
    woken = threading.Event()
    in_flight = InFlight(executor, max_jobs=8, timeout_s=DEADLINE_S, wake=woken.set)
    answers: dict[str, JobOutcome] = {}
    try:
        for job, defaults in jobs:
            assert in_flight.submit(job, CONFIG, None, Limits(), defaults) is None
        deadline = time.monotonic() + DEADLINE_S + 30.0
        while len(answers) < len(jobs) and time.monotonic() < deadline:
            woken.wait(1.0)
            woken.clear()
            for job, outcome, _ in in_flight.answers():
                assert isinstance(outcome, JobOutcome), outcome
                answers[job.request.request_id] = outcome
    finally:
        in_flight.close()
    assert len(answers) == len(jobs), f'answered {sorted(answers)} of {len(jobs)} jobs'
    return answers


def _levels_of(doc: dict) -> set[int]:
    return {fl for name in ('lower', 'upper', 'mean', 'no_wind')
            for fl in doc[name]['flight_level']}


def test_3d_jobs_on_dask_equal_the_local_plans_and_a_2d_job_beside_them(
        cluster, tls, levels, levels_in_time, flat):
    intervals, forecasts = levels
    flat_intervals, flat_ensemble = flat
    own = PlanRequest('own', *ROUTE, standing=False, members=True, aircraft='A359',
                      objective='cost', cost_index_kg_per_min=40.0, fl_min=FL_MIN,
                      fl_max=FL_MAX, fl_step=FL_STEP, mass_kg=240000.0)
    # The node's 3-D defaults stand in for a request's missing fields: they travel too.
    defaults = FlightDefaults(aircraft='A359', objective='fuel', fl_min=FL_MIN,
                              fl_max=FL_MAX, fl_step=10, level_rule='semicircular')
    by_default = PlanRequest('defaults', *ROUTE, standing=False, members=False)
    plain = PlanRequest('plain', *ROUTE, standing=False, members=True)
    departure = levels_in_time.valid_times[0] + timedelta(hours=2)
    in_time = PlanRequest('in_time', *ROUTE, standing=False, members=False, aircraft='A359',
                          fl_min=FL_MIN, fl_max=FL_MAX, departure_time=departure)
    jobs = [(Job(own, intervals, forecasts), None),
            (Job(by_default, intervals, None), defaults),
            (Job(in_time, levels_in_time, None), None),
            (Job(plain, flat_intervals, flat_ensemble), None)]
    # Planned locally first (run_job, the node's local executor): numba's cache is filled
    # here, so the workers load the kernels, as after `make`.
    local = {job.request.request_id: run_job(job.request, job.intervals, job.ensemble, CONFIG,
                                             None, Limits(), flight_defaults=d)
             for job, d in jobs}
    remote = _on_dask(cluster, tls, jobs)
    assert all(o.where.startswith('tls://127.0.0.1:') for o in remote.values()), remote
    info3, info2 = forecast_info(forecasts), forecast_info(flat_ensemble)
    docs = {}
    info4 = forecast_info(levels_in_time)
    for rid, info in (('own', info3), ('defaults', info3), ('in_time', info4),
                      ('plain', info2)):
        docs[rid] = _doc(remote[rid], rid, info)
        assert docs[rid] == _doc(local[rid], rid, info), rid  # paths, FL, fuel, times
    own_doc, default_doc, plain_doc = docs['own'], docs['defaults'], docs['plain']
    # The request's own flight fields reached the worker: its aircraft, objective, cost
    # index and mass, levels every 2000 ft between its limits, member paths in 3-D.
    settings = own_doc['settings']
    assert (settings['aircraft'], settings['objective']) == ('A359', 'cost')
    assert settings['flight']['cost_index_kg_per_min'] == 40.0
    assert settings['flight']['mass_kg'] == 240000.0
    assert _levels_of(own_doc) <= set(range(FL_MIN, FL_MAX + 1, FL_STEP))
    assert len(own_doc['members']) == 3
    assert all(len(m['flight_level']) == len(m['path']) for m in own_doc['members'])
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        path = own_doc[name]
        assert len(path['flight_level']) == len(path['fuel_kg']) == len(path['path'])
        assert path['fuel_kg'][0] == 0.0 and np.all(np.diff(path['fuel_kg']) > 0.0)
        assert path['time_s'] == pytest.approx(path['time_over_s'][-1], abs=0.05)  # 0.1 s
    # The defaults' fields reached it: fuel, semicircular levels (eastbound: odd
    # thousands of feet, so FL310, 330, 350, 370 of the 1000 ft steps FL300 .. FL380).
    assert default_doc['settings']['objective'] == 'fuel'
    assert _levels_of(default_doc) <= {310, 330, 350, 370}
    assert 'members' not in default_doc or not default_doc['members']
    # The 4-D job was planned in time from its departure.
    timed = docs['in_time']['settings']
    assert timed['time_model'] == 'in_time'
    assert timed['departure_time'] == departure.isoformat()
    # Within the request's limits (no fl_step: the flight planner's own, 2000 ft).
    assert timed['flight']['flight_levels'] == list(range(FL_MIN, FL_MAX + 1, 20))
    assert _levels_of(docs['in_time']) <= set(range(FL_MIN, FL_MAX + 1, 20))
    # The 2-D job beside them is the 2-D plan: no levels, no fuel.
    assert plain_doc['version'] == 1 and 'fuel_kg' not in plain_doc['lower']
    assert 'aircraft' not in plain_doc['settings'] and len(plain_doc['members']) == 3


def test_the_node_warms_every_worker_with_the_3d_kernels(cluster, tls):
    """DaskExecutor.warm (the node calls it once connected): a task on each worker loads
    the kernels of warm_up_all, 3-D included; a second round finds every one loaded."""
    from interval_planner.dask_link import with_deadline

    executor = DaskExecutor(cluster.scheduler_address, timeout_s=30.0, tls=tls)
    try:
        workers = set(cluster.scheduler_info['workers'])
        for round_ in range(2):
            futures = executor.warm(three_d=True)
            done = with_deadline(lambda f=futures: executor.client.gather(f), DEADLINE_S,
                                 'warming the workers')
            assert {address for address, _ in done} == workers
            if round_:
                assert [compiled for _, compiled in done] == [[], []]
    finally:
        executor.close()


# ------------------------------------------------------------------ the fleet ----------

#: A fleet file with an aircraft column, in the small area: a type at its cruise Mach, a
#: type at the line's TAS, members asked for, no aircraft (the run's: none, so its fuel
#: objective is refused), a type OpenAP does not know.
FLEET = ('flight_id,origin,destination,tas_kt,members,aircraft\n'
         'A1,"42,-28","50,-2",,,A359\n'
         'A2,"44,-26","48,-4",450,,B77W\n'
         'A3,"42,-28","50,-2",,true,A359\n'
         'A4,"46,-24","44,-6",,,\n'
         'A5,"42,-28","50,-2",,,XX99\n')


def _strip(text: str) -> dict:
    doc = json.loads(text)
    doc.pop('stamp_ns')
    doc.pop('compute_s', None)
    return doc


def test_a_3d_fleet_on_dask_equals_the_fleet_in_process(cluster, tls, levels):
    """DaskPlanner on the levels and the run's flight options: each worker builds the 3-D
    engine from its payload once (the options travel with the forecast), and every flight's
    document, its aircraft cell flown, equals the in-process fleet's."""
    from interval_planner.fleet import DaskPlanner, fleet_planner, plan_fleet, read_flights

    intervals, forecasts = levels
    fields = {'objective': 'fuel', 'fl_min': FL_MIN, 'fl_max': FL_MAX, 'fl_step': FL_STEP}
    entries, _ = read_flights(FLEET.encode(), forecasts.valid_time)
    local = list(plan_fleet(entries, fleet_planner(intervals, CONFIG, forecasts,
                                                   flight_fields=fields)))
    with DaskPlanner(scheduler=cluster.scheduler_address, tls=tls, threads_per_worker=1,
                     timeout_s=30.0, task_timeout_s=DEADLINE_S) as dask:
        key = dask.prepare(intervals, CONFIG, forecasts, flight_fields=fields)
        remote = list(plan_fleet(entries, dask=dask))
        builds = dask.worker_builds()
    assert [o.status for o in local] == ['ok', 'ok', 'ok', 'error', 'error']
    assert [(o.index, o.status) for o in remote] == [(o.index, o.status) for o in local]
    assert [_strip(o.text) for o in remote] == [_strip(o.text) for o in local]
    assert {o.worker for o in remote} <= set(builds) and len(builds) == 2
    assert all(per_key[key] == 1 for per_key in builds.values())  # built once per worker
    docs = {o.flight_id: json.loads(o.text) for o in remote}
    assert docs['A1']['settings']['aircraft'] == 'A359'
    assert docs['A1']['settings']['objective'] == 'fuel'  # the run's option, on the worker
    assert docs['A2']['settings']['aircraft'] == 'B77W' and 'mach' not in docs['A2']['lower']
    assert len(docs['A3']['members']) == 3 and 'fuel_kg' in docs['A3']['members'][0]
    assert docs['A4']['error'].startswith("objective='fuel' without an aircraft")
    assert "'XX99' unknown" in docs['A5']['error']
    for flight in ('A1', 'A2', 'A3'):
        assert _levels_of(docs[flight]) <= set(range(FL_MIN, FL_MAX + 1, FL_STEP))


def test_fleet_command_with_flight_options_on_dask_equals_in_process(cluster, certs,
                                                                     tmp_path, capsys):
    """``fleet --synthetic --objective time --scheduler tls://...`` (three levels, the
    aircraft column): the documents and the CSV of the in-process run."""
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt,aircraft\n'
                       'F1,"30,-90","60,10",,A359\n'
                       'F2,"35,-80","55,0",450,B77W\n'
                       'F3,"55,0","35,-80",,\n')
    quick = ['--objective', 'time', '--dlat', '0.5', '--dlon', '1', '--fanout', '4', '--quiet']
    runs = {}
    for where, extra in (('local', []), ('dask', [
            '--scheduler', cluster.scheduler_address, '--tls-ca', str(certs['ca']),
            '--tls-cert', str(certs['client']), '--tls-key', str(certs['client-key'])])):
        out = tmp_path / f'{where}.jsonl'
        assert main(['fleet', '--synthetic', '--flights', str(flights), *quick, *extra,
                     '-o', str(out)]) == 0, capsys.readouterr().err
        err = capsys.readouterr().err
        runs[where] = ([_strip(line) for line in out.read_text().splitlines()],
                       tmp_path.joinpath(f'{where}.csv').read_text(), err)
    (local, local_csv, _), (remote, remote_csv, err) = runs['local'], runs['dask']
    assert f'Dask at {cluster.scheduler_address}, 2 workers' in err
    assert [d['request_id'] for d in remote] == ['F1', 'F2', 'F3']
    assert remote == local
    assert remote[0]['settings']['aircraft'] == 'A359' and remote[0]['lower']['mach'][0] == 0.85
    # No aircraft: the 3-D time plan at the line's TAS, no fuel.
    assert remote[2]['settings']['plan_3d'] and remote[2]['settings'].get('aircraft') is None
    assert 'fuel_kg' not in remote[2]['lower']
    assert remote_csv == local_csv  # times, block fuel, status: no timings in it
