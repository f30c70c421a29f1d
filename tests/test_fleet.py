"""Fleet planning (issue 16): the flights file, shared sweeps equal to plan(), the command
line, the committed day, the Dask engine (local cluster on 127.0.0.1, a worker killed with
SIGKILL in the middle of a run, an unreachable scheduler, DaskPlanner for the node), and the
fleet in time on a forecast of several valid times (issue 13's time axis).

The multi-host test (network namespaces) is tests/test_fleet_multihost.py.
"""

import csv
import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grey_quant import quantify
from interval_planner import PlannerConfig, plan
from interval_planner.cli import main
from interval_planner.errors import ParameterError
from interval_planner.fleet import (
    DaskPlanner,
    FleetError,
    FleetPlanner,
    FleetSummary,
    Flight,
    Refused,
    TimedFleetPlanner,
    plan_fleet,
    read_flights,
    resolve_airport,
)
from interval_planner.fleet import fleet_planner as engine_of  # the name of a fixture here
from interval_planner.jobs import plan_request
from interval_planner.planner import MPS_PER_KT, warm_up
from interval_planner.timed import plan_in_time
from interval_planner.wire import PlanRequest, forecast_info, result_to_doc
from msgs_json import decode
from wind_ingest import SyntheticJet, synthetic_ensemble, synthetic_series

REPO = Path(__file__).resolve().parents[1]
DAY = REPO / 'data' / 'flights.csv'
#: A coarse planning grid, so that the tests plan fast (161 x 101 nodes).
SMALL = PlannerConfig(dlat_deg=0.25, dlon_deg=1.0, fanout=8)
SMALL_ARGS = ['--dlat-deg', '0.25', '--dlon-deg', '1', '--fanout', '8']
HEADER = 'flight_id,origin,destination,departure,tas_kt,members\n'
VALID = '2016-01-09T00:00:00Z'  # the synthetic forecast's valid time


@pytest.fixture(scope='module')
def forecast():
    ensemble = synthetic_ensemble()
    return ensemble, quantify(ensemble, 'grey', 2.5)


@pytest.fixture(scope='module')
def fleet_planner(forecast):
    ensemble, intervals = forecast
    warm_up()
    return FleetPlanner(intervals, SMALL, ensemble)


def _read(text: str, valid_time=datetime(2016, 1, 9, tzinfo=UTC)):
    return read_flights(text.encode(), valid_time)


def _strip(doc: dict) -> dict:
    doc = dict(doc)
    doc.pop('stamp_ns')
    doc.pop('compute_s', None)
    return doc


# ------------------------------------------------------------------ input ---------------


def test_airports_resolve_from_airportsdata_and_positions():
    lat, lon = resolve_airport('KJFK')
    assert abs(lat - 40.64) < 0.01 and abs(lon + 73.78) < 0.01
    assert resolve_airport('egll') == resolve_airport('EGLL')
    assert abs(resolve_airport('EGLL')[0] - 51.47) < 0.01
    assert resolve_airport(' 45.5,-60 ') == (45.5, -60.0)
    for text, match in [('KXQZ', "unknown airport 'KXQZ'"), ('JF', 'expected an airport code'),
                        ('45,', 'no lat,lon'), ('95,10', 'latitude -90..90'), ('', 'empty')]:
        with pytest.raises(ValueError, match=match):
            resolve_airport(text)


def test_a_good_file_reads_in_order():
    entries, notes = _read(HEADER + f'AA1,KJFK,EGLL,{VALID},480,\n'
                           'BA2,EGLL,"40.6,-73.8",,470,true\n\n'
                           'LH3,EDDF,KORD,,465,no\n')
    assert notes == []
    assert [type(e) for e in entries] == [Flight, Flight, Flight]
    a, b, c = entries
    assert (a.index, a.line, a.flight_id, a.members) == (0, 2, 'AA1', None)
    assert b.destination_deg == (40.6, -73.8) and b.members is True
    assert (c.index, c.line, c.members) == (2, 5, False)  # the blank line 4 is skipped
    assert a.tas_mps == pytest.approx(480 * MPS_PER_KT)


BAD_LINES = [
    ('AA1,KJFK,EGLL,,480', 'AA1', 'line 2: 5 fields, expected 6'),
    ('AA1,KJFK,EGLL,,480,,x', 'AA1', 'line 2: 7 fields, expected 6'),
    ('AA1,"KJFK,EGLL,,480,', None, 'line 2: malformed CSV'),
    (',KJFK,EGLL,,480,', None, 'line 2: flight_id is empty'),
    ('AA1,KXQZ,EGLL,,480,', 'AA1', "line 2: origin unknown airport 'KXQZ'"),
    ('AA1,KJFK,ZZZZ,,480,', 'AA1', "line 2: destination unknown airport 'ZZZZ'"),
    ('AA1,KJFK,"91,0",,480,', 'AA1', 'line 2: destination'),
    ('AA1,KJFK,EGLL,9999-12-31T23:59-23:59,480,', 'AA1',
     r"line 2: departure '9999-12-31T23:59:00-23:59' is out of range, expected a time "
     r"between years 1 and 9999 in UTC"),
    ('AA1,KJFK,EGLL,2016-13-09T00:00:00,480,', 'AA1',
     r"line 2: departure '2016-13-09T00:00:00', expected ISO 8601 such as 2016-01-09T03:00Z"),
    ('AA1,KJFK,EGLL,yesterday,480,', 'AA1',
     r"line 2: departure 'yesterday', expected ISO 8601 such as 2016-01-09T03:00Z"),
    ('AA1,KJFK,EGLL,,2000,', 'AA1', 'line 2: tas_kt 2000: .*expected 50 .. 770 kt'),
    ('AA1,KJFK,EGLL,,20,', 'AA1', 'line 2: tas_kt 20: .*expected 50 .. 770 kt'),
    ('AA1,KJFK,EGLL,,fast,', 'AA1', "line 2: tas_kt 'fast' is not a number"),
    ('AA1,KJFK,EGLL,,480,maybe', 'AA1', "line 2: members 'maybe'"),
]


@pytest.mark.parametrize('line, flight_id, message', BAD_LINES,
                         ids=['short', 'long', 'quote', 'no-id', 'unknown-origin',
                              'unknown-destination', 'bad-position', 'departure-overflow',
                              'departure-month-13', 'departure-garbage', 'tas-high', 'tas-low',
                              'tas-text', 'members'])
def test_each_bad_line_is_refused_with_its_line_and_loses_no_other(line, flight_id, message):
    entries, _ = _read(HEADER + line + '\nOK1,KBOS,EIDW,,470,\n')
    refused, good = entries
    assert isinstance(refused, Refused) and isinstance(good, Flight)
    assert refused.flight_id == flight_id
    assert re.search(message, refused.message), refused.message
    assert '\n' not in refused.message
    assert (good.flight_id, good.line, good.index) == ('OK1', 3, 1)


def test_not_utf8_and_duplicates_are_refused_by_line():
    data = (HEADER + 'AA1,KJFK,EGLL,,480,\n').encode() + b'AA\xff2,KJFK,EGLL,,480,\n' + (
        b'AA1,KBOS,EGLL,,480,\nAA3,KBOS,EGLL,,480,\n')
    entries, _ = read_flights(data, None)
    assert [type(e).__name__ for e in entries] == ['Flight', 'Refused', 'Refused', 'Flight']
    assert entries[1].message == 'line 3: not UTF-8 (byte 2)'
    assert entries[2].message.startswith("line 4: duplicate flight_id 'AA1' (first on line 2)")


def test_one_valid_time_records_any_departure_naive_as_utc():
    """The rule of time (wind_ingest.times): a frozen forecast records a departure (it
    dates the waypoints) whether or not it is the valid time, or known; no zone is UTC."""
    text = (HEADER + f'AA1,KJFK,EGLL,{VALID},480,\nAA2,KJFK,EGLL,2016-01-09T06:00,480,\n'
            'AA3,KJFK,EGLL,,480,\n')
    for valid_time in (None, datetime(2016, 1, 9, tzinfo=UTC)):
        entries, _ = _read(text, valid_time=valid_time)
        assert [e.departure for e in entries] == [
            datetime(2016, 1, 9, tzinfo=UTC), datetime(2016, 1, 9, 6, tzinfo=UTC), None]


@pytest.mark.parametrize('text, match', [
    ('', 'empty, expected a header'),
    ('flight_id,origin,destination\nA,KJFK,EGLL\n', 'lacks column.*tas_kt'),
    ('flight_id,origin,destination,tas_kt,tas_kt\n', 'tas_kt appear more than once'),
], ids=['empty', 'missing-column', 'repeated-column'])
def test_files_that_cannot_be_used_at_all(text, match):
    with pytest.raises(FleetError, match=match):
        _read(text)


def test_unknown_columns_are_noted_and_info_columns_accepted():
    _, notes = _read('flight_id,origin,destination,tas_kt,aircraft,scheduled_utc,gate\n')
    assert notes == ['flights: ignored column(s): gate']


# ------------------------------------------------------------------ planning ------------


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2e6, 2e6, allow_nan=False), min_size=1, max_size=50),
       st.integers(0, 7))
def test_rounded_is_pythons_round(values, ndigits):
    """The documents' vectorised rounding gives Python's floats: halfway cases, negative
    values, and what Python rounds as it is (NaN, infinities, huge values) too."""
    from interval_planner.paths import rounded

    halves = [(int(v) + 0.5) / 10 ** ndigits for v in values]
    odd = [*values, float('inf'), -float('inf'), 1e300, -0.0]
    for xs in (values, halves, odd):
        assert rounded(np.array(xs), ndigits).tolist() == [round(float(v), ndigits)
                                                          for v in xs]
    got = rounded(np.array([float('nan'), 1.25]), 1)
    assert np.isnan(got[0]) and got[1] == round(1.25, 1)


def _flights(text: str) -> list:
    entries, _ = _read(HEADER + text)
    assert all(isinstance(e, Flight) for e in entries)
    return entries


ROUTES = ('A1,KJFK,EGLL,,480,\nA2,KJFK,LFPG,,480,\nA3,KJFK,EHAM,,480,true\n'
          'A4,KJFK,EGLL,,470,\nA5,EGLL,KJFK,,480,\nA6,EGLL,KBOS,,480,\n'
          'A7,EGLL,CYYZ,,480,true\nA8,"45,-60","50,-5",,400,\n')


def test_shared_sweeps_equal_plan_request_to_the_bit(forecast, fleet_planner):
    """Eight flights in five groups (shared origin and TAS, east- and westbound, members
    for some): every path, time and setting equals plan_request()'s (the node's and the
    CLI's path), and so do the documents."""
    ensemble, intervals = forecast
    flights = _flights(ROUTES)
    results = fleet_planner.plan(flights, members=False)
    for flight, result in zip(flights, results, strict=True):
        # The one request path, on planners of its own: what the node and `plan` run.
        # the ends as written (codes or positions), through the resolver `plan` uses
        request = PlanRequest.from_ends(flight.flight_id, flight.origin, flight.destination,
                                        tas_mps=flight.tas_mps, members=bool(flight.members),
                                        standing=False)
        ref = plan_request(request, intervals, SMALL, ensemble if flight.members else None)
        bare = plan(intervals, flight.origin_deg, flight.destination_deg,
                    dataclasses.replace(SMALL, tas_mps=flight.tas_mps))
        assert result.lower.time_s == bare.lower.time_s  # the library's own plan, too
        assert result.upper.time_s == bare.upper.time_s
        for name in ('lower', 'upper', 'mean', 'no_wind'):
            a, b = getattr(result, name), getattr(ref, name)
            assert a.time_s == b.time_s and a.distance_m == b.distance_m, (flight, name)
            np.testing.assert_array_equal(a.rows, b.rows)
            np.testing.assert_array_equal(a.lat_deg, b.lat_deg)
            np.testing.assert_array_equal(a.lon_deg, b.lon_deg)
        assert (result.members is None) == (ref.members is None)
        if ref.members is not None:
            assert [m.time_s for m in result.members] == [m.time_s for m in ref.members]
            assert all(np.array_equal(a.rows, b.rows)
                       for a, b in zip(result.members, ref.members, strict=True))
        assert result.settings == ref.settings
        info = forecast_info(ensemble)
        assert _strip(result_to_doc(result, flight.flight_id, info)) == _strip(
            result_to_doc(ref, flight.flight_id, info))


def test_a_flight_that_cannot_be_planned_gets_an_error_and_the_rest_go_on(fleet_planner):
    flights = _flights('B1,KJFK,EGLL,,480,\nB2,"50,-30","60,-30",,480,\n'
                       'B3,KJFK,"10,0",,480,\nB4,EGLL,KJFK,,480,\n')
    outcomes = fleet_planner.outcomes(flights)
    assert [o.status for o in outcomes] == ['ok', 'error', 'error', 'ok']
    assert 'same grid column' in outcomes[1].error
    assert 'outside the planning grid' in outcomes[2].error
    for o in outcomes:
        doc = decode(o.text, 'msgs_json/TrajectoryInterval')
        assert doc['request_id'] == o.flight_id and doc['status'] == o.status


def test_plan_fleet_gives_one_outcome_per_entry_in_input_order(fleet_planner):
    entries, _ = _read(HEADER + 'C1,EGLL,KJFK,,480,\nC2,KXQZ,EGLL,,480,\nC3,KJFK,EGLL,,480,\n'
                       'C1,KJFK,EGLL,,480,\nC4,EGLL,KBOS,,480,\n,,,,,\n')
    seen = []
    outcomes = list(plan_fleet(entries, fleet_planner, batch_size=1, on_done=seen.append))
    assert [o.index for o in outcomes] == list(range(6))
    assert sorted(o.index for o in seen) == list(range(6))
    assert [o.status for o in outcomes] == ['ok', 'refused', 'ok', 'refused', 'ok', 'refused']
    # an error document where the line has an id of its own; none for the duplicate
    assert [o.text is not None for o in outcomes] == [True, True, True, False, True, False]
    assert json.loads(outcomes[1].text)['error'].startswith("line 3: origin unknown airport")
    spilled = list(plan_fleet(entries, fleet_planner, batch_size=1, spill_bytes=0))
    assert [(o.index, o.status, o.text is None) for o in spilled] == [
        (o.index, o.status, o.text is None) for o in outcomes]
    assert [_strip(json.loads(o.text)) for o in spilled if o.text] == [
        _strip(json.loads(o.text)) for o in outcomes if o.text]
    summary = FleetSummary('in-process', 'f')
    for o in outcomes:
        summary.add(o)
    table = summary.table()
    assert 'planned (ok)          3' in table and 'refused (bad input)   3' in table
    assert "C2: line 3: origin unknown airport 'KXQZ'" in table
    assert 'by reason: ' in table and 'duplicate flight_id 1' in table


def test_members_and_coverage_in_the_summary(fleet_planner):
    entries, _ = _read(HEADER + 'M1,KJFK,EGLL,,480,true\nM2,KJFK,EDDF,,480,\n')
    summary = FleetSummary('in-process', 'f')
    for o in plan_fleet(entries, fleet_planner, members=True):
        summary.add(o)
        assert o.coverage is not None and o.coverage[1] == 34
    assert 'flights with every member inside [T_lo, T_hi]' in summary.table()
    assert summary.members_total == 68
    more, _ = _read(HEADER + 'M3,EGLL,KJFK,,480,true\nM4,KBOS,EIDW,,470,true\n')
    list(plan_fleet(more, fleet_planner))
    # the fine-grid winds are interpolated once per forecast, not once per group
    assert len(fleet_planner.fine) <= 7 + 2 * 34


# ------------------------------------------------------------------ command line --------


def _fleet(tmp_path, csv_text, *extra, capsys=None):
    flights = tmp_path / 'flights.csv'
    flights.write_text(csv_text)
    out = tmp_path / 'results.jsonl'
    code = main(['fleet', '--synthetic', '--flights', str(flights), '-o', str(out),
                 *SMALL_ARGS, *extra])
    lines = out.read_text().splitlines() if out.exists() else []
    return code, [json.loads(line) for line in lines]


def test_cli_writes_one_document_per_flight_in_order(tmp_path, capsys):
    code, docs = _fleet(tmp_path, HEADER + ROUTES)
    err = capsys.readouterr().err
    assert code == 0
    assert [d['request_id'] for d in docs] == [f'A{i}' for i in range(1, 9)]
    assert all(d['status'] == 'ok' for d in docs)
    assert [('members' in d) for d in docs] == [False, False, True, False, False, False,
                                                True, False]
    assert 'planned (ok)          8' in err and 'total time' in err and 'plans/s' in err
    assert '\r' not in err  # no progress bar where stderr is no terminal


def test_cli_bad_lines_one_line_each_and_exit_1(tmp_path, capsys):
    code, docs = _fleet(tmp_path, HEADER + 'D1,KJFK,EGLL,,480,\nD2,KJFK,EGLL,,9999,\n'
                        'D3,EGLL,"50,-0.4",,480,\nD4,EGLL,KJFK,,480,\n', '--members')
    err = capsys.readouterr().err.splitlines()
    assert code == 1
    assert [(d['request_id'], d['status']) for d in docs] == [
        ('D1', 'ok'), ('D2', 'error'), ('D3', 'error'), ('D4', 'ok')]
    assert docs[0]['coverage']['members'] == 34
    refused = [line for line in err if line.startswith('interval_planner: ')]
    assert len(refused) == 1 and 'flights.csv: line 3: tas_kt 9999' in refused[0]
    assert any('D3: line 4: ' in line and 'same grid column' in line for line in err)


@pytest.mark.parametrize('csv_text, extra, message', [
    ('flight_id,origin\n', [], 'lacks column'),
    (HEADER, ['--workers', '0'], '--workers 0: expected >= 1'),
    (HEADER, ['--scheduler', 'localhost'], "--scheduler 'localhost': expected tcp://HOST:PORT"),
    (HEADER, ['--scheduler', 'tcp://127.0.0.1:70000'], 'port 70000, expected 1 to 65535'),
    (HEADER, ['--scheduler', 'tcp://[::1:5', '--scheduler-timeout', '1'],
     "ValueError: invalid address '[::1:5'"),
    (HEADER, ['--scheduler-timeout', 'nan'], '--scheduler-timeout nan: expected 0.1 to 600 s'),
    (HEADER, ['--scheduler-timeout', '-1'], '--scheduler-timeout -1: expected 0.1 to 600 s'),
    (HEADER, ['--scheduler-timeout', '1e9'], '--scheduler-timeout 1e+09: expected 0.1 to 600'),
], ids=['missing-column', 'no-workers', 'bad-address', 'bad-port', 'address-dask-refuses',
        'timeout-nan', 'timeout-negative', 'timeout-huge'])
def test_cli_fatal_errors_are_one_line_exit_2(tmp_path, capsys, csv_text, extra, message):
    code, docs = _fleet(tmp_path, csv_text, *extra)
    err = capsys.readouterr().err
    assert code == 2 and docs == []
    assert err.count('\n') == 1 and err.startswith('interval_planner: error: ') and message in err


def test_cli_missing_flights_file(tmp_path, capsys):
    code = main(['fleet', '--synthetic', '--flights', str(tmp_path / 'none.csv'), '-o',
                 str(tmp_path / 'r.jsonl')])
    err = capsys.readouterr().err
    assert code == 2 and 'none.csv: cannot read the flights file (No such file' in err


def test_cli_unreachable_scheduler_fails_at_start_with_one_line(tmp_path):
    """A port with nothing behind it: exit 2 and one line within the timeout, before the
    forecast is read."""
    flights = tmp_path / 'f.csv'
    flights.write_text(HEADER + 'E1,KJFK,EGLL,,480,\n')
    started = time.monotonic()
    run = subprocess.run([sys.executable, '-m', 'interval_planner', 'fleet', '--synthetic',
                          '--flights', str(flights), '-o', str(tmp_path / 'r.jsonl'),
                          '--scheduler', 'tcp://127.0.0.1:9', '--scheduler-timeout', '2'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert run.stderr.count('\n') == 1, run.stderr
    assert run.stderr.startswith('interval_planner: error: cannot reach the Dask scheduler at '
                                 'tcp://127.0.0.1:9 within 2 s')
    assert time.monotonic() - started < 60
    assert not (tmp_path / 'r.jsonl').exists()


# ------------------------------------------------------------------ the committed day ---


def test_the_committed_day_is_what_the_script_writes_and_plannable():
    run = subprocess.run([sys.executable, str(REPO / 'data' / 'make_flights.py'), '--check'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = list(csv.DictReader(DAY.open()))
    assert 1400 <= len(rows) <= 1600
    assert len({r['flight_id'] for r in rows}) == len(rows)
    entries, notes = read_flights(DAY, datetime(2016, 1, 9, tzinfo=UTC))
    assert notes == [] and all(isinstance(e, Flight) for e in entries)
    for e in entries:  # the area rule: both ends inside the synthetic forecast
        for lat, lon in (e.origin_deg, e.destination_deg):
            assert 30 <= lat <= 70 and -90 <= lon <= 10
    east = [r for r in rows if r['origin'][0] in 'KC']
    assert 0.45 < len(east) / len(rows) < 0.55
    for r in rows:  # eastbound in the evening (UTC 20:30..05:30), westbound in the morning
        hour = datetime.fromisoformat(r['scheduled_utc']).hour
        eastbound = r['origin'][0] in 'KC'
        assert (hour >= 20 or hour <= 5) if eastbound else 7 <= hour <= 13, r
        assert 440 <= float(r['tas_kt']) <= 500 and r['departure'] == ''


# ------------------------------------------------------------------ Dask ----------------


@pytest.fixture(scope='module')
def cluster(forecast):
    ensemble, intervals = forecast
    warm_up()  # numba's cache filled before the workers load it
    dask = DaskPlanner(workers=2, threads_per_worker=1)
    dask.fixture_key = dask.prepare(intervals, SMALL,
                                    ensemble)
    yield dask
    dask.close()


def test_dask_results_equal_in_process_and_use_both_workers(cluster, fleet_planner):
    entries, _ = _read(HEADER + ROUTES + 'X1,KXQZ,EGLL,,480,\n')
    local = list(plan_fleet(entries, fleet_planner, batch_size=1))
    remote = list(plan_fleet(entries, dask=cluster, batch_size=1))
    assert [o.index for o in remote] == list(range(9))
    assert [_strip(json.loads(o.text)) for o in remote] == [
        _strip(json.loads(o.text)) for o in local]
    workers = {o.worker for o in remote if o.status == 'ok'}
    assert len(workers) == 2 and all(w.startswith('tls://127.0.0.1:') for w in workers)


def test_dask_builds_the_planner_once_per_worker_and_forecast(cluster):
    entries, _ = _read(HEADER + ROUTES)
    for _ in range(2):
        list(plan_fleet(entries, dask=cluster, batch_size=1))
    builds = cluster.worker_builds()
    assert len(builds) == 2
    for per_key in builds.values():  # one forecast, built once, 16 flights later
        assert per_key[cluster.fixture_key] == 1
    threads = {w: n for w, _, n in cluster.warm()}
    assert set(threads.values()) == {1}  # --threads-per-worker 1: numba threads


def test_a_new_forecast_is_prepared_and_the_old_one_released(forecast):
    ensemble, intervals = forecast
    with DaskPlanner(workers=1, threads_per_worker=1, keep_forecasts=1) as dask:
        first = dask.prepare(intervals, SMALL, ensemble)
        second = dask.prepare(intervals,
                              dataclasses.replace(SMALL, ground_speed='triangle'),
                              ensemble)
        keys = next(iter(dask.client.run(lambda: sorted(
            __import__('interval_planner.dask_link').dask_link._PAYLOADS)).values()))
        assert keys == [second] and first != second
        flight = Flight(0, 0, 't', (40.6, -73.8), (51.5, -0.5), SMALL.tas_mps)
        outcome, = [o for batch in dask.outcomes([flight]) for o in batch]
        assert json.loads(outcome.text)['settings']['ground_speed'] == 'triangle'


def test_a_worker_killed_in_the_middle_still_gives_every_flight_one_result(forecast):
    """SIGKILL of a worker that is planning: its tasks are re-run elsewhere (its nanny also
    starts a new worker, which gets the forecast from the plugin); one result per flight."""
    ensemble, intervals = forecast
    config = PlannerConfig()  # the paper grid: a task takes long enough to be killed in
    rows = []
    origins = ['KJFK', 'KBOS', 'KIAD', 'CYYZ', 'KORD', 'KATL']
    for i in range(24):
        o = origins[i % len(origins)]
        rows.append(f'K{i},{o},EGLL,,{450 + i},\n')
    entries, _ = _read(HEADER + ''.join(rows))
    killed = []
    with DaskPlanner(workers=2, threads_per_worker=1) as dask:
        dask.prepare(intervals, config, ensemble)
        pids = dask.worker_pids()

        def kill_one(_outcome):
            if killed:
                return
            busy = [w for w, tasks in dask.client.processing().items() if tasks]
            victim = busy[0] if busy else next(iter(pids))
            os.kill(pids[victim], signal.SIGKILL)
            killed.append((victim, bool(busy)))

        outcomes = list(plan_fleet(entries, dask=dask, batch_size=1, on_done=kill_one))
    assert killed and killed[0][1], 'the worker killed was planning a flight'
    assert [o.index for o in outcomes] == list(range(24))
    assert [o.flight_id for o in outcomes] == [f'K{i}' for i in range(24)]
    assert all(o.status == 'ok' for o in outcomes), [o.error for o in outcomes]


def test_unreachable_scheduler_is_one_clear_error(forecast):
    started = time.monotonic()
    with pytest.raises(FleetError, match=r'cannot reach the Dask scheduler at '
                                         r'tcp://127\.0\.0\.1:9 within 1 s') as info:
        DaskPlanner('tcp://127.0.0.1:9', timeout_s=1)
    assert '\n' not in str(info.value)
    assert time.monotonic() - started < timedelta(seconds=30).total_seconds()


def test_a_local_cluster_that_cannot_start_is_one_clear_error(monkeypatch):
    """distributed raises RuntimeError when a worker process fails to start (an unusable
    environment, e.g. a module that shadows the standard library's): one line, no
    traceback."""
    import distributed

    def failing(*args, **kwargs):
        raise RuntimeError("Cluster failed to start: module 'glob' has no attribute 'glob'\n"
                           "Traceback ...")

    monkeypatch.setattr(distributed, 'LocalCluster', failing)
    with pytest.raises(FleetError, match=r"cannot start a local Dask cluster of 2 workers: "
                                         r"RuntimeError: Cluster failed to start: module "
                                         r"'glob' has no attribute 'glob'$"):
        DaskPlanner(workers=2)


# ------------------------------------------------------------------ in time (4-D) -------

#: The in-time tests' grid (81 x 101 nodes) and its options.
TIMED = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
TIMED_ARGS = ['--dlat-deg', '0.5', '--dlon-deg', '1', '--fanout', '4']
#: Departures between the steps (00, 03, 06, 09 UTC), one at a step, one past the last step's
#: start (its flight holds the last step), east- and westbound, one with members.
TIMED_ROUTES = ('T1,KJFK,EGLL,2016-01-09T01:30Z,480,\n'
                'T2,KJFK,EGLL,2016-01-09T04:10+00:00,480,\n'
                'T3,EGLL,KBOS,2016-01-09T03:00Z,470,\n'
                'T4,"45,-60","50,-5",2016-01-09T07:45Z,400,true\n'
                'T5,KBOS,EIDW,2016-01-09T00:00Z,455,\n')
TIMED_IDS = [f'T{i}' for i in range(1, 6)]


@pytest.fixture(scope='module')
def series_forecast():
    series = synthetic_series(SyntheticJet(), n_steps=4)
    return series, quantify(series, 'grey', 2.5)


def _timed_flights(series, text: str) -> list:
    entries, _ = read_flights((HEADER + text).encode(), series.valid_times)
    assert all(isinstance(e, Flight) for e in entries), entries
    return entries


def test_in_time_each_flight_equals_plan_request_and_plan_in_time(series_forecast):
    """Every flight of a four-step fleet, in time from its own departure: the times, paths
    and settings of plan_request, and the times of plan_in_time run on their own."""
    series, intervals = series_forecast
    flights = _timed_flights(series, TIMED_ROUTES)
    engine = engine_of(intervals, TIMED, series)
    assert isinstance(engine, TimedFleetPlanner)
    results = engine.plan(flights)
    for flight, result in zip(flights, results, strict=True):
        config = dataclasses.replace(TIMED, tas_mps=flight.tas_mps)
        want = bool(flight.members)
        request = PlanRequest.from_ends(flight.flight_id, flight.origin, flight.destination,
                                        tas_mps=flight.tas_mps, members=want, standing=False,
                                        departure_time=flight.departure)
        ref = plan_request(request, intervals, config, series if want else None)
        alone = plan_in_time(intervals, flight.departure, flight.origin_deg,
                             flight.destination_deg, config,
                             ensemble=series if want else None)
        for name in ('lower', 'upper', 'mean', 'no_wind'):
            a, b, c = getattr(result, name), getattr(ref, name), getattr(alone, name)
            assert a.time_s == b.time_s == c.time_s, (flight.flight_id, name)
            np.testing.assert_array_equal(a.rows, b.rows)
            np.testing.assert_array_equal(a.node_time_s, c.node_time_s)
        assert (result.members is None) == (not want)
        if want:
            assert [m.time_s for m in result.members] == [m.time_s for m in ref.members]
        assert result.settings == ref.settings
        assert result.settings['time_model'] == 'in_time'
        assert result.settings['departure_time'] == flight.departure.isoformat()
        assert len(result.settings['valid_times']) == 4
    assert results[0].lower.time_s < results[0].upper.time_s
    # the plan depends on the departure: same route, 2 h 40 min apart, other winds
    assert results[0].mean.time_s != results[1].mean.time_s


def test_in_time_outcomes_carry_departure_valid_times_and_eto(series_forecast):
    series, intervals = series_forecast
    entries, _ = read_flights((HEADER + TIMED_ROUTES + 'T6,KJFK,EGLL,,480,\n').encode(),
                              series.valid_times)
    outcomes = list(plan_fleet(entries, engine_of(intervals, TIMED, series),
                               batch_size=2))
    assert [o.flight_id for o in outcomes] == [*TIMED_IDS, 'T6']
    assert [o.status for o in outcomes] == ['ok'] * 6  # T6: no departure, the first time
    assert json.loads(outcomes[5].text)['settings']['departure_time'] == (
        '2016-01-09T00:00:00+00:00')
    for o, departure in zip(outcomes, ['2016-01-09T01:30:00+00:00',
                                       '2016-01-09T04:10:00+00:00'], strict=False):
        doc = decode(o.text, 'msgs_json/TrajectoryInterval')
        assert doc['settings']['time_model'] == 'in_time'
        assert doc['settings']['departure_time'] == departure
        assert len(doc['forecast']['valid_times']) == 4
        for name in ('lower', 'upper', 'mean', 'no_wind'):
            eto = doc[name]['time_over_s']
            assert len(eto) == len(doc[name]['path']) and eto[0] == 0.0
            assert eto[-1] == pytest.approx(doc[name]['time_s'], abs=0.1)
    held = decode(outcomes[3].text, 'msgs_json/TrajectoryInterval')['settings']
    assert held['departure_time'] == '2016-01-09T07:45:00+00:00' and 'held_last_step' in held
    assert outcomes[3].coverage is not None and outcomes[3].coverage[1] == 34


TIMES = [datetime(2016, 1, 9, h, tzinfo=UTC) for h in (0, 3, 6, 9, 12, 15)]


@pytest.mark.parametrize('cell, message', [
    ('2016-01-10T00:00Z', 'line 2: departure 2016-01-10T00:00Z outside the forecast F6, which '
                          'covers 2016-01-09T00:00Z .. 2016-01-09T15:00Z'),
    ('2016-01-08T23:59+00:00', 'line 2: departure 2016-01-08T23:59Z outside the forecast'),
    ('2016-01-09T18:00+02:00', 'line 2: departure 2016-01-09T16:00Z outside the forecast'),
    ('2016-01-09T16:00', 'line 2: departure 2016-01-09T16:00Z outside the forecast'),
], ids=['after', 'before', 'offset-after', 'naive-is-utc'])
def test_in_time_an_outside_departure_is_refused_by_line(cell, message):
    entries, _ = read_flights((HEADER + f'R1,KJFK,EGLL,{cell},480,\n'
                               'R2,KJFK,EGLL,2016-01-09T15:00Z,480,\n').encode(), TIMES,
                              forecast_id='F6')
    refused, good = entries
    assert isinstance(refused, Refused) and refused.flight_id == 'R1'
    assert re.match(message, refused.message), refused.message
    assert '\n' not in refused.message
    assert isinstance(good, Flight) and good.departure == TIMES[-1]  # the last step: inside


def test_one_valid_time_is_todays_fleet_and_a_library_flight_leaves_at_the_first_time(
        forecast, series_forecast):
    ensemble, intervals = forecast
    assert isinstance(engine_of(intervals, SMALL,
                                ensemble),
                      FleetPlanner)
    series, iseries = series_forecast
    engine = engine_of(iseries, TIMED, series)
    flight = Flight(0, 0, 'L1', (40.6, -73.8), (51.5, -0.5), TIMED.tas_mps)
    result, = engine.plan([flight])  # the rule of time: the first valid time
    assert result.settings['departure_time'] == '2016-01-09T00:00:00+00:00'
    late = dataclasses.replace(flight, departure=datetime(2016, 1, 9, 10, tzinfo=UTC))
    result, = engine.plan([late])
    assert isinstance(result, ParameterError) and 'outside the forecast' in str(result)
    no_members, = TimedFleetPlanner(iseries, TIMED).plan(
        [dataclasses.replace(flight, departure=TIMES[0], members=True)])
    assert 'without its ensemble' in str(no_members)


def test_in_time_on_dask_equals_in_process(cluster, series_forecast):
    """The series travels in the worker plugin; two workers plan the flights in time, and
    every document equals the in-process one."""
    series, intervals = series_forecast
    entries, _ = read_flights((HEADER + TIMED_ROUTES + 'T6,KJFK,EGLL,,480,\n').encode(),
                              series.valid_times)
    local = list(plan_fleet(entries, engine_of(intervals, TIMED, series)))
    key = cluster.prepare(intervals, TIMED, series)
    try:
        remote = list(plan_fleet(entries, dask=cluster))  # in time: a task per flight
    finally:
        cluster.release(key)
    assert [o.index for o in remote] == list(range(6))
    assert [o.status for o in remote] == [o.status for o in local]
    assert [_strip(json.loads(o.text)) for o in remote] == [
        _strip(json.loads(o.text)) for o in local]
    workers = {o.worker for o in remote if o.status == 'ok'}
    assert len(workers) == 2 and all(w.startswith('tls://127.0.0.1:') for w in workers)


def _timed_fleet(tmp_path, csv_text, *extra):
    flights = tmp_path / 'flights.csv'
    flights.write_text(csv_text)
    out = tmp_path / 'results.jsonl'
    code = main(['fleet', '--synthetic', '--steps', '4', '--flights', str(flights), '-o',
                 str(out), *TIMED_ARGS, *extra])
    lines = out.read_text().splitlines() if out.exists() else []
    return code, [json.loads(line) for line in lines]


def test_cli_in_time_end_to_end(tmp_path, capsys, series_forecast):
    series, intervals = series_forecast
    text = HEADER + TIMED_ROUTES + 'T6,KJFK,EGLL,2016-01-10T00:00Z,480,\nT7,EGLL,KJFK,,480,\n'
    code, docs = _timed_fleet(tmp_path, text)
    err = capsys.readouterr().err
    assert code == 1
    assert [d['request_id'] for d in docs] == [*TIMED_IDS, 'T6', 'T7']
    assert [d['status'] for d in docs] == ['ok'] * 5 + ['error', 'ok']
    assert ('interval_planner: flights.csv: line 7: departure 2016-01-10T00:00Z outside the '
            'forecast synthetic-jet-2016-34-4x3h, which covers 2016-01-09T00:00Z .. '
            '2016-01-09T09:00Z') in err.replace(str(tmp_path) + '/', '')
    assert docs[6]['settings']['departure_time'] == '2016-01-09T00:00:00+00:00'  # T7: none
    assert 'in time on 4 valid times 2016-01-09T00:00Z .. 2016-01-09T09:00Z' in err
    assert 'planned (ok)          6' in err and 'refused (bad input)   1' in err
    flights = _timed_flights(series, TIMED_ROUTES)
    engine = engine_of(intervals, TIMED, series)
    for doc, result in zip(docs, engine.plan(flights), strict=False):
        assert doc['settings']['time_model'] == 'in_time'
        assert doc['lower']['time_s'] == result.lower.time_s
        assert doc['upper']['time_s'] == result.upper.time_s


def test_cli_valid_time_picks_one_step_planned_as_today(tmp_path, capsys):
    code, docs = _timed_fleet(tmp_path, HEADER + 'V1,KJFK,EGLL,,480,\n'
                              'V2,KJFK,EGLL,2016-01-09T03:00Z,480,\n'
                              'V3,KJFK,EGLL,2016-01-09T06:00Z,480,\n',
                              '--valid-time', '2016-01-09T03:00Z')
    err = capsys.readouterr().err
    # One step, frozen: every departure is recorded (the rule of time), none planned in time.
    assert code == 0 and [d['status'] for d in docs] == ['ok', 'ok', 'ok']
    assert [d['settings']['time_model'] for d in docs] == ['frozen'] * 3
    assert 'departure_time' not in docs[0]['settings']
    assert docs[2]['settings']['departure_time'] == '2016-01-09T06:00:00+00:00'
    assert docs[0]['lower'] == docs[1]['lower'] == docs[2]['lower']
    assert 'in time on' not in err


def test_on_a_global_grid_no_whole_grid_planner_is_built(rng):
    """Every flight on a global grid is cut to its own window (the node's rule), so the
    fleet never builds the planet-sized planner; each result is plan_request's."""
    from tests.conftest import random_ensemble

    ens = random_ensemble(rng, n_members=3, lat=(-80.0, 80.0), lon=(0.0, 356.0), step=4.0,
                          scale_mps=5.0)
    config = PlannerConfig(dlat_deg=1.0, dlon_deg=2.0, fanout=4)
    iv = quantify(ens)
    engine = FleetPlanner(iv, config, ens)
    flight = Flight(0, 2, 'G1', (40.0, -70.0), (50.0, 0.0), config.tas_mps)
    result, = engine.plan([flight])
    assert engine._planner is None  # never built
    ref = plan_request(PlanRequest('G1', (40.0, -70.0), (50.0, 0.0), tas_mps=config.tas_mps,
                                   members=False, standing=False), iv, config)
    assert result.settings['window_deg'] is not None
    assert result.upper.time_s == ref.upper.time_s and result.settings == ref.settings
