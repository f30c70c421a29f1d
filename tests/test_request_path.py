"""One request path: `plan`, `fleet` and the planner node's job (jobs.plan_request) give the
same result for the same request, static and in time, and the same refusal text for the same
departure outside the forecast (issue 21, item 1)."""

from __future__ import annotations

import json
from datetime import UTC, datetime

import pytest

from grey_quant import quantify
from interval_planner.cli import main
from interval_planner.errors import ParameterError
from interval_planner.jobs import plan_request
from interval_planner.planner import PlannerConfig
from interval_planner.wire import PlanRequest, forecast_info, result_to_doc
from msgs_json import encode
from wind_ingest import synthetic_series
from wind_ingest.times import departure_for, parse_time

GRID = ['--dlat-deg', '0.5', '--dlon-deg', '1', '--fanout', '4']
CONFIG = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
#: (id, origin, destination, departure): east- and westbound, between steps and at one.
FLIGHTS = [('F1', '40.6,-73.8', '51.5,-0.5', '2016-01-09T01:30Z'),
           ('F2', '51.5,-0.5', '42.4,-71.0', '2016-01-09T03:00Z'),
           ('F3', '45,-60', '50,-5', '2016-01-09T05:15Z')]
#: What differs between entry points by design: when and how long, and the request's name.
VOLATILE = ('stamp_ns', 'compute_s', 'request_id')


def _same(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in VOLATILE}


def _plan_cli(tmp_path, capsys, origin, destination, *extra):
    out = tmp_path / 'plan.json'
    code = main(['plan', '--synthetic', '--origin', origin, '--destination', destination,
                 '-o', str(out), *GRID, *extra])
    err = capsys.readouterr().err
    return code, (json.loads(out.read_text()) if code == 0 else None), err


def _fleet_cli(tmp_path, capsys, rows, *extra):
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,departure,tas_kt,members\n' + ''.join(
        f'{i},"{o}","{d}",{t},400,false\n' for i, o, d, t in rows))
    out = tmp_path / 'fleet.jsonl'
    code = main(['fleet', '--synthetic', '--flights', str(flights), '-o', str(out), '--quiet',
                 *GRID, *extra])
    err = capsys.readouterr().err
    return code, [json.loads(line) for line in out.read_text().splitlines()], err


@pytest.mark.parametrize('steps', [1, 4], ids=['static', 'in-time'])
def test_fleet_gives_to_the_bit_what_plan_gives_for_each_flight(tmp_path, capsys, steps):
    step_args = ['--steps', str(steps)] if steps > 1 else []
    code, fleet_docs, err = _fleet_cli(tmp_path, capsys, FLIGHTS, *step_args)
    assert code == 0, err
    assert [d['status'] for d in fleet_docs] == ['ok'] * len(FLIGHTS)
    for (_, origin, destination, departure), fleet_doc in zip(FLIGHTS, fleet_docs,
                                                              strict=True):
        code, plan_doc, err = _plan_cli(tmp_path, capsys, origin, destination, *step_args,
                                        '--departure', departure)
        assert code == 0, err
        assert _same(fleet_doc) == _same(plan_doc)
        assert plan_doc['settings']['time_model'] == ('in_time' if steps > 1 else 'frozen')
        assert plan_doc['settings']['departure_time'] == parse_time(departure).isoformat()


def test_the_node_job_gives_what_plan_gives(tmp_path, capsys):
    series = synthetic_series(n_steps=4)
    origin, destination, departure = (40.6, -73.8), (51.5, -0.5), '2016-01-09T01:30Z'
    request = PlanRequest('node', origin, destination, members=False,
                          departure_time=parse_time(departure))
    result = plan_request(request, quantify(series), CONFIG)
    code, doc, err = _plan_cli(tmp_path, capsys, '40.6,-73.8', '51.5,-0.5', '--steps', '4',
                               '--departure', departure)
    assert code == 0, err
    assert _same(json.loads(encode(result_to_doc(result, 'node', forecast_info(series))))) \
        == _same(doc)


def test_one_departure_outside_the_forecast_one_refusal_text_everywhere(tmp_path, capsys):
    series = synthetic_series(n_steps=4)
    late = '2016-01-10T00:00Z'
    expected = ('departure 2016-01-10T00:00Z outside the forecast synthetic-jet-2016-34-4x3h, '
                'which covers 2016-01-09T00:00Z .. 2016-01-09T09:00Z')
    # the planner node's job
    request = PlanRequest('node', (40.6, -73.8), (51.5, -0.5), departure_time=parse_time(late))
    with pytest.raises(ParameterError) as node:
        plan_request(request, quantify(series), CONFIG)
    assert str(node.value) == expected
    # plan
    code, _, err = _plan_cli(tmp_path, capsys, '40.6,-73.8', '51.5,-0.5', '--steps', '4',
                             '--departure', late)
    assert code == 2 and err.strip() == f'interval_planner: error: {expected}'
    # fleet: the line is refused with the same text, after its line number
    code, docs, err = _fleet_cli(tmp_path, capsys, [('L1', '40.6,-73.8', '51.5,-0.5', late)],
                                 '--steps', '4')
    assert docs[0]['status'] == 'error' and docs[0]['error'] == f'line 2: {expected}'
    assert f'line 2: {expected}' in err


@pytest.mark.parametrize('text, expected', [
    ('2016-01-09T03:00', datetime(2016, 1, 9, 3, tzinfo=UTC)),
    ('2016-01-09T04:00+01:00', datetime(2016, 1, 9, 3, tzinfo=UTC)),
    (' 2016-01-09 03:00Z ', datetime(2016, 1, 9, 3, tzinfo=UTC)),
], ids=['naive-is-utc', 'offset', 'space-and-padding'])
def test_the_one_parser(text, expected):
    when = parse_time(text, 'departure')
    assert when == expected and when.tzinfo is UTC


def test_the_rule_of_time_by_hand():
    t0, t1 = datetime(2016, 1, 9, tzinfo=UTC), datetime(2016, 1, 9, 6, tzinfo=UTC)
    late = datetime(2016, 1, 10, tzinfo=UTC)
    assert departure_for([t0], late) == late  # frozen: recorded, not checked
    assert departure_for([t0], None) is None
    assert departure_for([t0, t1], None) == t0  # in time: the first valid time by default
    assert departure_for([t0, t1], t1) == t1  # the last one included
    with pytest.raises(ValueError, match='outside the forecast X, which covers '
                                         '2016-01-09T00:00Z .. 2016-01-09T06:00Z'):
        departure_for([t0, t1], late, 'X')


def test_the_node_default_departure_stands_in_only_in_time():
    """default_departure is for a missing departure in time; on a frozen forecast a request
    without one records none, as plan and fleet do."""
    from interval_planner.jobs import departure_of

    default = datetime(2016, 1, 9, 2, tzinfo=UTC)
    request = PlanRequest('d', (40.6, -73.8), (51.5, -0.5))
    frozen = quantify(synthetic_series(n_steps=1))
    in_time = quantify(synthetic_series(n_steps=4))
    assert departure_of(request, frozen, default) is None
    assert departure_of(request, in_time, default) == default
    given = PlanRequest('g', (40.6, -73.8), (51.5, -0.5), departure_time=default)
    assert departure_of(given, frozen, None) == default  # recorded


def test_valid_times_without_a_zone_are_utc_and_compare_with_departures():

    series = synthetic_series(n_steps=4)
    naive = series.replace(valid_times=tuple(t.replace(tzinfo=None) for t in series.valid_times))
    assert all(t.tzinfo is UTC for t in naive.valid_times)
    request = PlanRequest('n', (40.6, -73.8), (51.5, -0.5),
                          departure_time=datetime(2016, 1, 9, 1, tzinfo=UTC))
    result = plan_request(request, quantify(naive), CONFIG)
    assert result.settings['time_model'] == 'in_time'


def test_plan_valid_time_with_a_departure_records_it(tmp_path, capsys):
    code, doc, err = _plan_cli(tmp_path, capsys, '40.6,-73.8', '51.5,-0.5', '--steps', '4',
                               '--valid-time', '2016-01-09T03:00Z',
                               '--departure', '2016-01-09T03:30Z')
    assert code == 0, err
    assert doc['settings']['time_model'] == 'frozen'
    assert doc['settings']['departure_time'] == '2016-01-09T03:30:00+00:00'
