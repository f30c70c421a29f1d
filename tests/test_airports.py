"""Airport codes (IATA and ICAO) through one resolver in ``plan``, the PlanRequest and the
fleet (issue item 4): the same paths as the airports' positions, the codes echoed."""

from __future__ import annotations

import json

import airportsdata
import pytest

from grey_quant import quantify
from interval_planner.airports import Endpoint, resolve_airport, resolve_endpoint
from interval_planner.cli import main
from interval_planner.errors import ParameterError
from interval_planner.jobs import plan_request
from interval_planner.planner import PlannerConfig
from interval_planner.wire import request_from_doc, request_to_doc
from msgs_json import MessageError, decode, encode
from wind_ingest import synthetic_series

GRID = ['--dlat-deg', '0.5', '--dlon-deg', '1', '--fanout', '4']
CONFIG = PlannerConfig(dlat_deg=0.5, dlon_deg=1.0, fanout=4)
PATHS = ('lower', 'upper', 'mean', 'no_wind')
#: Read here, independently of the resolver: the airportsdata tables themselves.
ICAO = airportsdata.load('ICAO')
IATA = airportsdata.load('IATA')


def _position_text(entry: dict) -> str:
    return f"{entry['lat']!r},{entry['lon']!r}"  # repr: the float read back exactly


def _plan(tmp_path, capsys, origin, destination, *extra):
    out = tmp_path / 'plan.json'
    code = main(['plan', '--synthetic', '--origin', origin, '--destination', destination,
                 '-o', str(out), *GRID, *extra])
    err = capsys.readouterr().err
    assert code == 0, err
    return json.loads(out.read_text())


def _settings_but_codes(doc: dict) -> dict:
    return {k: v for k, v in doc['settings'].items() if not k.endswith('_code')}


def test_the_resolver_reads_both_tables():
    assert resolve_endpoint('KJFK') == Endpoint((ICAO['KJFK']['lat'], ICAO['KJFK']['lon']),
                                                'KJFK')
    assert resolve_endpoint(' jfk ') == Endpoint((IATA['JFK']['lat'], IATA['JFK']['lon']),
                                                 'JFK')
    assert resolve_airport('LHR') == (IATA['LHR']['lat'], IATA['LHR']['lon'])
    assert resolve_endpoint('45.5,-60') == Endpoint((45.5, -60.0), None)


@pytest.mark.parametrize('text, match', [
    ('XQZ', r"unknown airport 'XQZ' \(a 3-character code is IATA; not in airportsdata "),
    ('kxqz', r"unknown airport 'KXQZ' \(a 4-character code is ICAO; not in airportsdata "),
    ('JF', r"'JF': expected an airport code \(IATA: 3 letters"),
    ('J1K', r"'J1K': expected an airport code"),  # IATA codes are letters
    ('KJFKX', r"'KJFKX': expected an airport code"),
    ('', 'is empty'),
], ids=['iata-unknown', 'icao-unknown', 'too-short', 'digit-in-iata', 'too-long', 'empty'])
def test_a_bad_code_is_named(text, match):
    with pytest.raises(ParameterError, match=match):
        resolve_endpoint(text)


@pytest.mark.parametrize('origin, destination, table', [
    ('KJFK', 'EGLL', ICAO), ('JFK', 'LHR', IATA), ('kjfk', 'lhr', None)],
    ids=['icao', 'iata', 'mixed-case'])
def test_plan_with_codes_gives_the_paths_of_their_positions(tmp_path, capsys, origin,
                                                            destination, table):
    ends = [(ICAO if table is None and len(c) == 4 else IATA if table is None else table)
            [c.upper()] for c in (origin, destination)]
    by_code = _plan(tmp_path, capsys, origin, destination)
    by_position = _plan(tmp_path, capsys, *(_position_text(e) for e in ends))
    for name in PATHS:
        assert by_code[name] == by_position[name]  # bit for bit: JSON floats round-trip
    assert _settings_but_codes(by_code) == by_position['settings']
    assert by_code['settings']['origin_code'] == origin.upper()
    assert by_code['settings']['destination_code'] == destination.upper()
    assert 'origin_code' not in by_position['settings']


def test_plan_summary_and_report_echo_the_codes(tmp_path, capsys):
    out = tmp_path / 'plan.json'
    code = main(['plan', '--synthetic', '--origin', 'JFK', '--destination', 'EGLL', '-o',
                 str(out), '--summary', '--report', str(tmp_path / 'report'), '-q', *GRID])
    err = capsys.readouterr().err
    assert code == 0, err
    assert 'route JFK [' in err and '-> EGLL [' in err
    assert 'route JFK [' in (tmp_path / 'report' / 'report.md').read_text()


@pytest.mark.parametrize('option', ['--origin', '--destination'])
def test_plan_with_an_unknown_code_says_so_in_one_line(capsys, option):
    with pytest.raises(SystemExit) as stop:
        main(['plan', '--synthetic', option, 'KXQZ'])
    err = capsys.readouterr().err
    assert stop.value.code == 2
    assert err.count('\n') == 1 and "unknown airport 'KXQZ'" in err and option in err


def _request_doc(version: int, **ends) -> str:
    return json.dumps({'schema': 'msgs_json/PlanRequest', 'version': version,
                       'request_id': 'r', 'standing': False, 'members': False, **ends})


def test_a_request_with_codes_is_planned_as_one_with_positions():
    """The node's path: decode, request_from_doc, plan_request."""
    intervals = quantify(synthetic_series(n_steps=1))
    jfk, lhr = IATA['JFK'], ICAO['EGLL']
    by_code = request_from_doc(decode(_request_doc(2, origin='jfk', destination='EGLL'),
                                      'msgs_json/PlanRequest'))
    by_position = request_from_doc(decode(_request_doc(
        1, origin_deg=[jfk['lat'], jfk['lon']], destination_deg=[lhr['lat'], lhr['lon']]),
        'msgs_json/PlanRequest'))  # a version 1 document, still read
    assert (by_code.origin_code, by_code.destination_code) == ('JFK', 'EGLL')
    assert by_code.origin_deg == by_position.origin_deg == (jfk['lat'], jfk['lon'])
    a = plan_request(by_code, intervals, CONFIG)
    b = plan_request(by_position, intervals, CONFIG)
    for name in PATHS:
        assert getattr(a, name).to_dict(with_times=True) == \
            getattr(b, name).to_dict(with_times=True)
    assert {k: v for k, v in a.settings.items() if not k.endswith('_code')} == b.settings
    assert (a.settings['origin_code'], a.settings['destination_code']) == ('JFK', 'EGLL')
    # the document round-trips with its codes (the delivery journal keeps requests so)
    doc = request_to_doc(by_code)
    assert doc['version'] == 2 and doc['origin'] == 'JFK' and 'origin_deg' not in doc
    assert request_from_doc(decode(encode(doc))) == by_code


@pytest.mark.parametrize('doc, match', [
    (_request_doc(2, origin='KJFK', origin_deg=[40.0, -73.0], destination='EGLL'),
     r'at origin_deg: False schema does not allow \[40.0,-73.0\]'),
    (_request_doc(2, destination='EGLL'), '"origin_deg" is a required property'),
    (_request_doc(1, origin='KJFK', destination_deg=[51.0, 0.0]),
     '"origin_deg" is a required property'),
    (_request_doc(1, origin='KJFK', origin_deg=[40.0, -73.0], destination_deg=[51.0, 0.0]),
     'at origin: False schema does not allow "KJFK"'),
    (_request_doc(2, origin='KJFK,', destination='EGLL'), 'at origin: "KJFK," does not match'),
], ids=['code-and-position', 'no-origin', 'code-in-version-1', 'code-beside-version-1',
        'not-a-code'])
def test_the_schema_takes_one_form_of_each_end(doc, match):
    with pytest.raises(MessageError, match=match):
        decode(doc, 'msgs_json/PlanRequest')


def test_a_code_beside_another_position_is_not_sent_as_the_code():
    """A request built with a code and a position that disagree (or positions from another
    airport table): its document would plan the code's position, so writing it is refused
    in one line naming both."""
    from interval_planner.wire import PlanRequest

    request = PlanRequest('r', (10.0, 20.0), (51.4706, -0.461941), origin_code='KJFK')
    with pytest.raises(ParameterError, match=r'origin_code KJFK is at \[40\.6\d*, -73\.7\d*\], '
                       r'not origin_deg \[10\.0, 20\.0\]'):
        request_to_doc(request)
    good = PlanRequest.from_ends('r', 'KJFK', 'EGLL')
    assert request_to_doc(good)['origin'] == 'KJFK'


def test_an_unknown_code_in_a_request_is_named():
    doc = decode(_request_doc(2, origin='KXQZ', destination='EGLL'), 'msgs_json/PlanRequest')
    with pytest.raises(MessageError, match="msgs_json/PlanRequest: origin unknown airport "
                                           "'KXQZ'"):
        request_from_doc(doc)


def test_fleet_with_codes_gives_what_plan_gives(tmp_path, capsys):
    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt\nA1,KJFK,lhr,400\n')
    out = tmp_path / 'fleet.jsonl'
    code = main(['fleet', '--synthetic', '--flights', str(flights), '-o', str(out), '-q',
                 *GRID])
    assert code == 0, capsys.readouterr().err
    fleet = json.loads(out.read_text())
    plan = _plan(tmp_path, capsys, 'KJFK', 'lhr', '--tas-kt', '400')
    volatile = ('stamp_ns', 'compute_s', 'request_id')
    assert {k: v for k, v in fleet.items() if k not in volatile} == \
        {k: v for k, v in plan.items() if k not in volatile}
    assert fleet['settings']['destination_code'] == 'LHR'


def test_the_planner_node_takes_a_request_with_codes(ros):
    """A version 2 request on /plan/request, through the node's intake: planned with the
    codes' positions and echoed; an unknown code is answered with one error naming it."""
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from grey_quant.node import GreyQuantNode
    from interval_planner.node import IntervalPlannerNode
    from ros_common.ros import LATCHED_QOS, REQUEST_QOS, RESULT_QOS
    from wind_ingest.node import WindIngestNode

    ros.add(WindIngestNode(context=ros.context, parameter_overrides=[
        Parameter('synthetic_members', value=3)]))
    ros.add(GreyQuantNode(context=ros.context))
    ros.add(IntervalPlannerNode(context=ros.context, parameter_overrides=[
        Parameter('dlat_deg', value=0.5), Parameter('dlon_deg', value=1.0),
        Parameter('fanout', value=4), Parameter('plan_default', value=False),
        Parameter('members', value=False)]))
    intervals = ros.listen('/wind/intervals', LATCHED_QOS)
    results = ros.listen('/plan/result', RESULT_QOS)
    assert ros.spin_until(lambda: intervals, 60.0)
    requests = ros.publisher('/plan/request', REQUEST_QOS)
    for request_id, origin in (('codes', 'JFK'), ('unknown', 'KXQZ')):
        requests.publish(String(data=json.dumps({
            'schema': 'msgs_json/PlanRequest', 'version': 2, 'request_id': request_id,
            'origin': origin, 'destination': 'EGLL', 'standing': False})))

    def answers():
        return {d['request_id']: d for d in (decode(m.data) for m in results)}

    assert ros.spin_until(lambda: {'codes', 'unknown'} <= set(answers()), 60.0)
    got = answers()
    assert got['codes']['status'] == 'ok', got['codes'].get('error')
    s = got['codes']['settings']
    assert (s['origin_code'], s['destination_code']) == ('JFK', 'EGLL')
    assert s['origin_requested_deg'] == [IATA['JFK']['lat'], IATA['JFK']['lon']]
    assert s['destination_requested_deg'] == [ICAO['EGLL']['lat'], ICAO['EGLL']['lon']]
    assert got['unknown']['status'] == 'error'
    assert "origin unknown airport 'KXQZ'" in got['unknown']['error']
