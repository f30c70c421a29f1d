"""What operations read of a fleet run (issue item 5): the flat CSV beside the JSONL, the
Item 15 and waypoint tables of every flight (what `plan --report` gives for that flight), and
ETOs from the departures of a static forecast."""

from __future__ import annotations

import csv
import json
from datetime import UTC, datetime, timedelta, timezone

import pytest

from interval_planner.cli import main
from interval_planner.fleet.command import csv_output
from interval_planner.fleet.operations import _utc, folder_name

GRID = ['--dlat-deg', '1', '--dlon-deg', '2', '--fanout', '4']
DEPARTURE = '2016-01-09T20:00Z'  # far from the synthetic forecast's valid time (00:00Z)
HEADER = 'flight_id,origin,destination,departure,tas_kt,members,aircraft\n'
#: Two planned flights (codes and positions), one refused, one that cannot be planned.
FLIGHTS = (f'A1,KJFK,LHR,{DEPARTURE},480,,B77W\n'
           'A2,JFK,KXQZ,,480,,A333\n'
           'A3/x,"45,-60","50,-5",,400,,\n'
           'A4,"10,-150","50,-5",,400,,B763\n')
TIMES = (('t_lo_s', 'lower'), ('t_hi_s', 'upper'), ('mean_s', 'mean'), ('no_wind_s', 'no_wind'))


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp('fleet')
    (folder / 'f.csv').write_text(HEADER + FLIGHTS)
    code = main(['fleet', '--synthetic', '--flights', str(folder / 'f.csv'), '-o',
                 str(folder / 'day.jsonl'), '-q', '--flight-plans', str(folder / 'plans'),
                 *GRID])
    docs = {d['request_id']: d for d in map(json.loads,
                                            (folder / 'day.jsonl').read_text().splitlines())}
    with (folder / 'day.csv').open(newline='') as f:
        rows = list(csv.DictReader(f))
    return code, folder, docs, rows


def test_the_csv_has_one_row_per_flight_equal_to_the_jsonl(run):
    code, _, docs, rows = run
    assert code == 1  # one refused, one not planned
    assert [r['flight_id'] for r in rows] == ['A1', 'A2', 'A3/x', 'A4']
    assert [r['status'] for r in rows] == ['ok', 'refused', 'ok', 'error']
    assert [r['line'] for r in rows] == ['2', '3', '4', '5']
    for row in (rows[0], rows[2]):
        doc = docs[row['flight_id']]
        for column, path in TIMES:
            assert float(row[column]) == doc[path]['time_s']  # the same float
        assert float(row['width_s']) == doc['upper']['time_s'] - doc['lower']['time_s']
        assert row['reason'] == ''
    a1 = rows[0]
    assert (a1['origin'], a1['destination'], a1['aircraft']) == ('KJFK', 'LHR', 'B77W')
    assert a1['departure_utc'] == '2016-01-09T20:00:00Z'
    start = datetime(2016, 1, 9, 20, tzinfo=UTC)
    assert a1['arrival_lo_utc'] == (start + timedelta(seconds=round(
        docs['A1']['lower']['time_s']))).strftime('%Y-%m-%dT%H:%M:%SZ')
    assert rows[2]['departure_utc'] == rows[2]['arrival_hi_utc'] == ''  # no departure given
    assert rows[1]['reason'].startswith("line 3: destination unknown airport 'KXQZ' (a "
                                        '4-character code is ICAO; not in airportsdata ')
    assert rows[1]['reason'] == docs['A2']['error']
    assert rows[3]['reason'] == docs['A4']['error'] and rows[3]['t_lo_s'] == ''
    assert rows[3]['aircraft'] == 'B763'
    # a refused line shows its cells as written
    assert (rows[1]['origin'], rows[1]['destination'], rows[1]['aircraft']) == (
        'JFK', 'KXQZ', 'A333')


def test_item15_of_every_flight_is_what_plan_gives(run, tmp_path, capsys):
    _, folder, _, _ = run
    plans = folder / 'plans'
    with (plans / 'item15.csv').open(newline='') as f:
        index = list(csv.DictReader(f))
    assert [(r['flight_id'], r['folder']) for r in index] == [('A1', 'A1'),
                                                             ('A3/x', 'line4+A3_x')]
    for name, origin, destination, tas, extra in (
            ('A1', 'KJFK', 'LHR', '480', ['--departure', DEPARTURE]),
            ('line4+A3_x', '45,-60', '50,-5', '400', [])):
        report = tmp_path / name
        code = main(['plan', '--synthetic', '--origin', origin, '--destination', destination,
                     '--tas-kt', tas, '-o', str(tmp_path / f'{name}.json'), '--report',
                     str(report), '-q', *GRID, *extra])
        assert code == 0, capsys.readouterr().err
        mine = plans / name
        for file in ['item15.txt'] + [f'waypoints_{p}.csv' for _, p in TIMES]:
            assert (mine / file).read_bytes() == (report / file).read_bytes(), file
        row = next(r for r in index if r['folder'] == name)
        lines = dict(line.split(None, 1) for line in
                     (report / 'item15.txt').read_text().splitlines())
        assert row['item15_mean'] == lines['mean'].strip()
    assert not (plans / 'A4').exists() and not (plans / 'A2').exists()


def _seconds(hms: str) -> int:
    h, m, s = (int(v) for v in hms.split(':'))
    return 3600 * h + 60 * m + s


def test_etos_on_a_static_forecast_are_departure_plus_eet(run):
    _, folder, docs, _ = run
    settings = docs['A1']['settings']
    assert settings['time_model'] == 'frozen'
    assert settings['departure_time'] == '2016-01-09T20:00:00+00:00'
    start = datetime(2016, 1, 9, 20, tzinfo=UTC)
    for _, path in TIMES:
        with (folder / 'plans' / 'A1' / f'waypoints_{path}.csv').open(newline='') as f:
            rows = list(csv.DictReader(f))
        assert rows[0]['eto_utc'] == '2016-01-09T20:00:00Z' and rows[0]['eet'] == '0:00:00'
        assert _seconds(rows[-1]['eet']) > 3600
        for row in rows:
            assert row['eto_utc'] == (start + timedelta(seconds=_seconds(row['eet']))
                                      ).strftime('%Y-%m-%dT%H:%M:%SZ')


@pytest.mark.parametrize('output, given, expected', [
    ('day.jsonl', None, 'day.csv'), ('out/day.json', None, 'out/day.json.csv'),
    ('-', None, None), ('day.jsonl', 'x.csv', 'x.csv'), ('day.jsonl', '-', None)],
    ids=['beside', 'other-suffix', 'stdout', 'given', 'none'])
def test_where_the_csv_goes(output, given, expected):
    assert csv_output(output, given) == expected


@pytest.mark.parametrize('flight_id, line, expected', [
    ('AA123', 7, 'AA123'), ('../etc', 3, 'line3+.._etc'), ('.hidden', 2, 'line2+.hidden'),
    ('a b', 9, 'line9+a_b'), ('item15.csv', 4, 'line4+item15.csv'),
    ('ITEM15.CSV', 5, 'line5+ITEM15.CSV')], ids=['plain', 'traversal', 'dot', 'space', 'index',
                                                 'index-upper'])
def test_folder_names_stay_in_the_folder(flight_id, line, expected):
    assert folder_name(flight_id, line) == expected


def test_in_time_the_plans_are_what_plan_gives_too(tmp_path, capsys):
    """On a forecast of several valid times each path is re-flown in time from the flight's
    departure, as plan --report re-flies it."""
    departure = '2016-01-09T07:00Z'  # nearest the third step (06:00Z)
    (tmp_path / 'f.csv').write_text(f'{HEADER}T1,EGLL,KBOS,{departure},470,,\n')
    code = main(['fleet', '--synthetic', '--steps', '4', '--flights', str(tmp_path / 'f.csv'),
                 '-o', str(tmp_path / 'day.jsonl'), '-q', '--flight-plans',
                 str(tmp_path / 'plans'), *GRID])
    assert code == 0, capsys.readouterr().err
    code = main(['plan', '--synthetic', '--steps', '4', '--origin', 'EGLL', '--destination',
                 'KBOS', '--tas-kt', '470', '--departure', departure, '-o',
                 str(tmp_path / 'plan.json'), '--report', str(tmp_path / 'report'), '-q',
                 *GRID])
    assert code == 0, capsys.readouterr().err
    for file in ['item15.txt'] + [f'waypoints_{p}.csv' for _, p in TIMES]:
        assert (tmp_path / 'plans' / 'T1' / file).read_bytes() == \
            (tmp_path / 'report' / file).read_bytes(), file
    with (tmp_path / 'plans' / 'T1' / 'waypoints_mean.csv').open(newline='') as f:
        assert next(csv.DictReader(f))['eto_utc'] == '2016-01-09T07:00:00Z'


def test_times_are_written_in_utc_whatever_their_offset():
    when = datetime(2016, 1, 9, 7, 30, tzinfo=UTC).astimezone(timezone(timedelta(hours=-5)))
    assert _utc(when) == '2016-01-09T07:30:00Z'


def test_a_csv_that_cannot_be_written_leaves_no_results_file(tmp_path, capsys):
    (tmp_path / 'f.csv').write_text(f'{HEADER}T1,EGLL,KBOS,,470,,\n')
    code = main(['fleet', '--synthetic', '--flights', str(tmp_path / 'f.csv'), '-o',
                 str(tmp_path / 'day.jsonl'), '--csv', str(tmp_path / 'no' / 'x.csv'), '-q',
                 *GRID])
    err = capsys.readouterr().err
    assert code != 0 and len(err.strip().splitlines()) == 1 and 'x.csv' in err
    assert not (tmp_path / 'day.jsonl').exists()
