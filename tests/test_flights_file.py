"""The flights file as a file ("Trust that holds", item 5): CSV records on the whole stream
(a quoted field may hold line ends), a regular file only, and documented caps on its bytes,
its flights and one record's length, so that memory and time are bounded before any work;
every record whose flight id can be read, refused or not, gets its document.

The messages of the lines that are refused one by one are tests/test_fleet.py's BAD_LINES.
"""

import json
import os
import subprocess
import sys
import time

import pytest

from interval_planner.cli import main
from interval_planner.fleet import FleetError, flights, read_flights
from interval_planner.fleet.flights import MAX_LINE_CHARS, read_flights_file

HEADER = b'flight_id,origin,destination,departure,tas_kt,members\n'
GOOD = b'OK1,KBOS,EIDW,,470,\n'
#: A coarse planning grid (as tests/test_fleet.py's), so that the CLI tests plan fast.
SMALL_ARGS = ['--dlat-deg', '0.25', '--dlon-deg', '1', '--fanout', '8']


def _summary(entries):
    return [(type(e).__name__, e.line, e.flight_id) for e in entries]


# ---------------------------------------------------------------- records ---------------


def test_a_quoted_line_end_is_inside_one_record_and_lines_stay_numbered():
    """RFC 4180: a quoted field holds line ends. Its continuation line is no flight (it was
    planned as a flight named 'line2"' when the file was split into lines first), and the
    next record is numbered by the line it starts on."""
    entries, _ = read_flights(HEADER + b'"AA1\nline2",KJFK,EGLL,,480,\n' + GOOD, None)
    assert _summary(entries) == [('Refused', 2, None), ('Flight', 4, 'OK1')]
    assert entries[0].message == (
        "line 2: flight_id 'AA1\\nline2': expected 1..256 printable characters")
    entries, _ = read_flights(HEADER + b'AA2,"40.5,\n-73.5",EGLL,,480,"tr\nue"\n' + GOOD, None)
    assert _summary(entries) == [('Refused', 2, 'AA2'), ('Flight', 5, 'OK1')]  # lines 2..4
    assert entries[0].message.startswith("line 2: members 'tr\\nue': expected true or false")
    entries, _ = read_flights(HEADER + b'AA3,"40.5,\n-73.5",EGLL,,480,\n' + GOOD, None)
    assert _summary(entries) == [('Flight', 2, 'AA3'), ('Flight', 4, 'OK1')]
    assert entries[0].origin_deg == (40.5, -73.5)  # white space around a number is fine


def test_line_ends_lf_crlf_and_cr_and_a_byte_order_mark():
    for end in (b'\n', b'\r\n', b'\r'):
        data = b'\xef\xbb\xbf' + (HEADER + b'AA1,KJFK,EGLL,,480,\n\n  \n' + GOOD).replace(
            b'\n', end)
        entries, _ = read_flights(data, None)
        assert _summary(entries) == [('Flight', 2, 'AA1'), ('Flight', 5, 'OK1')], end


def test_a_quote_that_never_closes_loses_its_line_only():
    """A malformed record is refused by the line it starts on, and reading goes on at the
    next line: what the stray quote would have swallowed is read line by line."""
    for tail in (b'', b'OK2,"45,-60","50,-5",,400,\n'):
        entries, _ = read_flights(HEADER + b'AA1,"KJFK,EGLL,,480,\n' + GOOD + tail, None)
        assert _summary(entries)[1:] == [('Flight', 3, 'OK1')] + (
            [('Flight', 4, 'OK2')] if tail else [])
        assert entries[0].flight_id is None
        assert entries[0].message.startswith('line 2: malformed CSV (')
        assert 'in a quoted field from this line' in entries[0].message


def test_a_record_over_the_cap_is_refused_with_its_id():
    """MAX_LINE_CHARS counts a record's characters; one that is longer gets an error
    document where its id can be read, and the next line is read."""
    long = b'x' * (MAX_LINE_CHARS + 10)
    entries, _ = read_flights(HEADER + b'LONG1,KJFK,EGLL,,480,' + long + b'\n' + GOOD, None)
    assert _summary(entries) == [('Refused', 2, 'LONG1'), ('Flight', 3, 'OK1')]
    assert entries[0].message == (f'line 2: {MAX_LINE_CHARS + 31} characters, at most '
                                  f'{MAX_LINE_CHARS}')
    entries, _ = read_flights(HEADER + b'"LONG,2",KJFK,EGLL,,480,"' + long + b'"\n' + GOOD,
                              None)
    assert _summary(entries) == [('Refused', 2, 'LONG,2'), ('Flight', 3, 'OK1')]
    # An id that is itself cut by the cap cannot be read.
    entries, _ = read_flights(HEADER + long + b',KJFK,EGLL,,480,\n' + GOOD, None)
    assert _summary(entries) == [('Refused', 2, None), ('Flight', 3, 'OK1')]


def test_a_quoted_field_past_the_cap_is_read_no_further():
    """A quote that opens a record longer than MAX_LINE_CHARS stops there: the record is
    refused (with its id), and the lines it would have swallowed are read one by one."""
    data = HEADER + b'AA1,"' + b'z,KJFK,EGLL,,480,\n' * 300 + GOOD
    entries, _ = read_flights(data, None)
    assert entries[0].flight_id == 'AA1' and entries[0].line == 2
    assert f'a record of over {MAX_LINE_CHARS} characters' in entries[0].message
    assert _summary(entries[1:3]) == [('Flight', 3, 'z'), ('Refused', 4, None)]  # duplicate
    assert _summary(entries[-1:]) == [('Flight', 302, 'OK1')]


def test_a_byte_that_is_not_utf8_refuses_its_record_only():
    """The file is decoded with surrogateescape: a bad byte (never a quote, comma or line
    end) refuses its record, named by its offset in the record, with the id where that is
    clean; every other record is read as it is."""
    data = HEADER + (b'AA1,KJFK,EG\xffLL,,480,\n'        # the id is readable
                     b'A\xc3,KJFK,EGLL,,480,\n'          # a cut sequence in the id
                     b'AA3,"40,\n-7\xe2\x823",EGLL,,480,\n'  # in a quoted field, line 4..5
                     b'OK\xc3\xa91,KBOS,EIDW,,470,\n')   # UTF-8: OKe1 with an acute
    entries, _ = read_flights(data, None)
    assert _summary(entries) == [('Refused', 2, 'AA1'), ('Refused', 3, None),
                                 ('Refused', 4, 'AA3'), ('Flight', 6, 'OK\u00e91')]
    assert [e.message for e in entries[:3]] == [
        'line 2: not UTF-8 (byte 11)', 'line 3: not UTF-8 (byte 1)',
        'line 4: not UTF-8 (byte 11)']


def test_a_wrong_number_of_fields_owns_its_id():
    """A record refused with an id gets that id's document; a later record of the same id
    is a duplicate (one document per id)."""
    entries, _ = read_flights(HEADER + b'AA1,KJFK,EGLL,,480\nAA1,KBOS,EIDW,,470,\n'
                              b'AA1,KBOS,EIDW,470\n', None)
    assert _summary(entries) == [('Refused', 2, 'AA1'), ('Refused', 3, None),
                                 ('Refused', 4, None)]
    assert entries[1].message.startswith("line 3: duplicate flight_id 'AA1' (first on line 2)")
    assert entries[2].message.endswith("flight_id 'AA1' is on line 2 already")


@pytest.mark.parametrize('data, match', [
    (b'flight_id,or\xffigin\n', r'^flights: line 1: unreadable header \(not UTF-8 \(byte 12'),
    (b'\n\nflight_id,"origin\n', r'^flights: line 3: unreadable header \(malformed CSV'),
    (b'flight_id,' + b'x' * MAX_LINE_CHARS + b'\n',
     rf'^flights: line 1: unreadable header \({MAX_LINE_CHARS + 10} characters, at most'),
], ids=['not-utf8', 'quote', 'too-long'])
def test_an_unreadable_header_stops_the_file(data, match):
    with pytest.raises(FleetError, match=match):
        read_flights(data, None)


# ---------------------------------------------------------------- caps ------------------


def test_more_than_max_flights_is_refused_before_work(monkeypatch):
    monkeypatch.setattr(flights, 'MAX_FLIGHTS', 3)
    data = HEADER + b''.join(b'F%d,KJFK,EGLL,,480,\n\n' % i for i in range(3))
    assert len(read_flights(data, None)[0]) == 3  # blank lines are no flights
    with pytest.raises(FleetError, match=r'^flights: line 8: more than 3 flights, at most 3 '
                                         r'in one file$'):
        read_flights(data + b'F9,KJFK,EGLL,,480,\n', None)


def test_a_file_over_the_byte_cap_is_refused_with_its_size(monkeypatch, tmp_path):
    monkeypatch.setattr(flights, 'MAX_FILE_BYTES', 100)
    path = tmp_path / 'big.csv'
    path.write_bytes(HEADER + GOOD * 4)
    message = f'{path}: 134 bytes, at most 100 bytes in a flights file'
    with pytest.raises(FleetError) as raised:
        read_flights(path)
    assert str(raised.value) == message
    with pytest.raises(FleetError, match='^flights: 134 bytes, at most 100 bytes'):
        read_flights(path.read_bytes())
    path.write_bytes(HEADER + GOOD)  # 74 bytes
    assert len(read_flights_file(path)) == 74


def test_a_file_over_the_real_cap_is_refused_by_its_size_unread(tmp_path, monkeypatch):
    """MAX_FILE_BYTES itself (64 MiB), on a sparse file: refused by fstat's size before any
    byte is read."""
    path = tmp_path / 'sparse.csv'
    with open(path, 'wb') as f:
        f.truncate(flights.MAX_FILE_BYTES + 1)
    reads = []
    real_open = flights.open_regular

    class Spy:  # the opened file, its reads counted
        def __init__(self, path, action):
            self.file = real_open(path, action)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()

        def fileno(self):
            return self.file.fileno()

        def read(self, size):
            reads.append(size)
            return self.file.read(size)

    monkeypatch.setattr(flights, 'open_regular', Spy)
    with pytest.raises(FleetError) as raised:
        read_flights_file(path)
    assert str(raised.value) == (f'{path}: {64 * 2**20 + 1} bytes, at most {64 * 2**20} '
                                 'bytes in a flights file')
    assert reads == []


def test_a_file_that_grows_while_read_is_read_no_further(monkeypatch, tmp_path):
    """One read of the cap + 1 bytes: a file whose size was small when opened and that has
    more by the read is refused, not read to its end."""
    monkeypatch.setattr(flights, 'MAX_FILE_BYTES', 100)
    path = tmp_path / 'growing.csv'
    path.write_bytes(HEADER)
    real_fstat, seen = os.fstat, []

    def fstat_then_grow(fd):  # the size as first seen; the file grows after each look
        seen.append(real_fstat(fd))
        with open(path, 'ab') as f:
            f.write(GOOD * 10)
        return seen[0]

    monkeypatch.setattr(flights.os, 'fstat', fstat_then_grow)
    with pytest.raises(FleetError, match=r'growing.csv: over 100 bytes, at most 100 bytes'):
        read_flights_file(path)


@pytest.mark.parametrize('make, what', [
    (lambda p: os.mkfifo(p), 'is a FIFO (named pipe)'),
    (lambda p: p.mkdir(), 'is a directory'),
], ids=['fifo', 'directory'])
def test_only_a_regular_file_is_read(tmp_path, make, what):
    path = tmp_path / 'flights.csv'
    make(path)
    with pytest.raises(FleetError) as raised:
        read_flights(path)
    assert str(raised.value) == f'{path}: {what}, expected a regular file'


def test_the_cli_refuses_a_file_over_the_cap_in_one_line(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(flights, 'MAX_FILE_BYTES', 100)
    path = tmp_path / 'big.csv'
    path.write_bytes(HEADER + GOOD * 4)
    out = tmp_path / 'out.jsonl'
    assert main(['fleet', '--synthetic', '--flights', str(path), '-o', str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f'interval_planner: error: {path}: 134 bytes, at most 100 bytes in a ' \
                  'flights file\n'
    assert not out.exists()


@pytest.mark.parametrize('special', ['fifo', '/dev/zero'])
def test_the_cli_refuses_a_fifo_and_dev_zero_in_one_line(tmp_path, special):
    """A FIFO with no writer used to hang the run; /dev/zero was read until a MemoryError
    traceback. Both are one line, exit 2, within the subprocess' start-up time."""
    if special == 'fifo':
        path = tmp_path / 'flights.csv'
        os.mkfifo(path)
        what = 'is a FIFO (named pipe)'
    else:
        path, what = special, 'is a character device'
    out = tmp_path / 'out.jsonl'
    started = time.monotonic()
    run = subprocess.run([sys.executable, '-m', 'interval_planner', 'fleet', '--synthetic',
                          '--flights', str(path), '-o', str(out)], capture_output=True,
                         text=True, timeout=120,
                         env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
    assert run.returncode == 2, run.stderr
    assert run.stderr == f'interval_planner: error: {path}: {what}, expected a regular file\n'
    assert time.monotonic() - started < 60  # start-up only, on a loaded machine
    assert not out.exists()


def test_the_cli_writes_an_error_document_for_a_record_too_long(tmp_path, capsys):
    """Each refused record with an id is an error document at its place, and a line on
    stderr; the records around it are planned."""
    path = tmp_path / 'flights.csv'
    path.write_bytes(HEADER + b'LONG1,KJFK,EGLL,,480,' + b'x' * MAX_LINE_CHARS + b'\n'
                     b'"NL\n1",KJFK,EGLL,,480,\n' + GOOD + b'SHORT1,KJFK,EGLL\n')
    out = tmp_path / 'out.jsonl'
    code = main(['fleet', '--synthetic', '--flights', str(path), '-o', str(out), '-q',
                 *SMALL_ARGS])
    err = capsys.readouterr().err.splitlines()
    docs = [json.loads(line) for line in out.read_text().splitlines()]
    assert code == 1
    assert [(d['request_id'], d['status']) for d in docs] == [
        ('LONG1', 'error'), ('OK1', 'ok'), ('SHORT1', 'error')]
    assert f'{MAX_LINE_CHARS + 21} characters, at most {MAX_LINE_CHARS}' in docs[0]['error']
    refused = [line for line in err if line.startswith(f'interval_planner: {path}: line ')]
    assert [line.split(': ')[2] for line in refused] == ['line 2', 'line 3', 'line 6']
