"""Forecast files that are corrupt, truncated or not files at all (issue 12, items 4 and 7).

Every case must end in one line naming the file (a ForecastFileError), or in a valid ensemble;
never a traceback, a hang, or a crash of the process that reads (the decoding runs in a child
process). The node reports bad files without their content and opens at run time only files
inside its ``data_dir``.
"""

import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from interval_planner import cli as planner_cli
from msgs_json import decode
from ros_common.ros import LATCHED_QOS
from tests.conftest import random_ensemble
from wind_ingest import ForecastFileError, WindEnsemble, load_forecast, read_netcdf, write_netcdf
from wind_ingest import cli as ingest_cli
from wind_ingest.backends.grib import read_grib, scan_grib
from wind_ingest.errors import NotAFileError, ReaderFailedError, TruncatedFileError
from wind_ingest.load import file_format

DATA = Path(__file__).parent / 'data'
GFS = DATA / 'gfs_250hPa_uv_gh.grib2'
ENS = DATA / 'ecmwf_ens51_z500_20120920T00_step96_metview.grib'
UV = DATA / 'ecmwf_oper_uv_pl_20111215T12_step12_metview.grib'
#: One flipped byte (position, XOR mask) that makes ecCodes crash the process (SIGSEGV).
GFS_CRASH = (199, 42)
SECRET = 'root:$6$s3cr3t-hash:19000:0:99999:7:::'


def flipped(src: Path, dst: Path, position: int, mask: int) -> Path:
    data = bytearray(src.read_bytes())
    data[position] ^= mask
    dst.write_bytes(bytes(data))
    return dst


def cut(src: Path, dst: Path, length: int) -> Path:
    dst.write_bytes(src.read_bytes()[:length])
    return dst


def small_netcdf(path: Path, fmt: str) -> Path:
    ens = random_ensemble(np.random.default_rng(3), n_members=3)
    write_netcdf(ens, path, format=fmt)
    return path


def one_line_error(exc: Exception, path) -> str:
    text = str(exc)
    assert isinstance(exc, ForecastFileError), repr(exc)
    assert '\n' not in text and str(path) in text, text
    return text


def within(seconds: float, func, *args):
    """``func(*args)`` in a thread: (returned, raised), or fail if it blocks."""
    out = {}

    def run():
        try:
            out['value'] = func(*args)
        except BaseException as exc:  # noqa: BLE001 - handed to the test
            out['error'] = exc

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f'{func.__name__}{args} still blocked after {seconds} s'
    return out.get('value'), out.get('error')


# ---------------------------------------------------------------- the child process


def test_isolated_read_equals_the_in_process_read(tmp_path):
    """Decoding in the child changes no value, key or coordinate, to the bit."""
    cases = [(read_grib, (GFS, 250.0)), (read_grib, (UV, 250.0)),
             (lambda p, **kw: read_grib(p, geostrophic=True, **kw), (ENS,)),
             (read_netcdf, (small_netcdf(tmp_path / 'e.nc', 'NETCDF4'),))]
    for read, args in cases:
        isolated, here = read(*args), read(*args, isolated=False)
        assert isolated.shape == here.shape and isolated.n_steps == 1 <= isolated.n_members
        for name in ('lat_deg', 'lon_deg', 'east_mps', 'north_mps'):
            a, b = getattr(isolated, name), getattr(here, name)
            assert a.dtype == b.dtype == np.float64 and np.array_equal(a, b), name
        for name in ('level_pa', 'valid_times', 'source', 'forecast_id', 'attributes',
                     'step_attributes'):
            assert getattr(isolated, name) == getattr(here, name), name
    ens = read_grib(ENS, geostrophic=True)
    assert ens.shape == (1, 51, 46, 71) and ens.level_pa == 50000.0
    assert 5.0 < np.abs(ens.east_mps).max() < 100.0  # real jet-stream winds, not zeros
    fields = scan_grib(GFS)
    assert [f['shortName'] for f in fields] == ['gh', 'u', 'v']
    assert all('values' not in f for f in fields)


def test_a_crashing_file_crashes_a_process_but_not_the_reader(tmp_path):
    path = flipped(GFS, tmp_path / 'crash.grib2', *GFS_CRASH)
    # Read in a process of its own, ecCodes takes the process down: the case is real.
    proc = subprocess.run(
        [sys.executable, '-c', 'import sys; from wind_ingest.backends.grib import read_grib; '
         'read_grib(sys.argv[1], 250, isolated=False)', str(path)],
        capture_output=True, timeout=60)
    assert proc.returncode < 0, (proc.returncode, proc.stderr[-300:])
    with pytest.raises(ReaderFailedError) as info:
        load_forecast(path, 250)
    text = one_line_error(info.value, path)
    assert 'the reader process died of SIG' in text
    assert load_forecast(GFS, 250).shape == (1, 1, 73, 144)  # the next read is served


def test_flipped_bytes_give_an_ensemble_or_an_error_never_a_crash(tmp_path):
    rng = random.Random(20120920)
    size, second = GFS.stat().st_size, GFS.read_bytes().index(b'GRIB', 4)
    positions = ([rng.randrange(0, 200) for _ in range(10)]  # headers, where crashes live
                 + [rng.randrange(second, second + 200) for _ in range(10)]
                 + [rng.randrange(0, size) for _ in range(10)])
    outcomes = {'ensemble': 0, 'error': 0, 'crash': 0}
    for i, position in enumerate(positions):
        path = flipped(GFS, tmp_path / f'flip{i}.grib2', position, rng.randrange(1, 256))
        try:
            ens = load_forecast(path, 250)
        except ReaderFailedError as exc:
            one_line_error(exc, path)
            outcomes['crash'] += 1
        except ForecastFileError as exc:
            one_line_error(exc, path)
            outcomes['error'] += 1
        else:
            assert isinstance(ens, WindEnsemble) and ens.validate() is ens
            outcomes['ensemble'] += 1
    assert sum(outcomes.values()) == 30
    assert outcomes['ensemble'] >= 5 and outcomes['error'] + outcomes['crash'] >= 5, outcomes


@pytest.mark.parametrize('length', [3, 100, 16817, 20000, 37000])
def test_truncated_grib(tmp_path, length):
    path = cut(GFS, tmp_path / 'cut.grib2', length)
    with pytest.raises(ForecastFileError) as info:
        load_forecast(path, 250)
    text = one_line_error(info.value, path)
    assert any(word in text for word in ('truncated', 'unreadable', 'no GRIB', 'neither')), text


def test_a_reader_past_its_time_limit_is_stopped(tmp_path):
    load_forecast(GFS, 250)  # the reader helper is up: time only the read
    started = time.monotonic()
    with pytest.raises(ReaderFailedError, match='reading took longer than 1e-06 s'):
        read_grib(ENS, geostrophic=True, timeout_s=1e-6)
    assert time.monotonic() - started < 5
    assert read_grib(UV, 250).shape == (1, 1, 67, 161)  # the next read is served


def test_a_dead_reader_helper_is_replaced():
    from wind_ingest.backends import isolate

    assert load_forecast(UV, 250).shape == (1, 1, 67, 161)
    old = isolate._helper.process
    os.killpg(old.pid, signal.SIGKILL)  # the helper and any child it has
    old.wait()
    assert load_forecast(UV, 250).shape == (1, 1, 67, 161)  # sent again to a new helper
    assert isolate._helper.process.pid != old.pid


# ---------------------------------------------------------------- not regular files


def not_files(tmp_path):
    fifo = tmp_path / 'pipe.grib'
    os.mkfifo(fifo)
    sock_path = tmp_path / 'sock.nc'
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(sock_path))
    return sock, [(fifo, 'is a FIFO (named pipe), expected a regular file'),
                  (tmp_path, 'is a directory, expected a regular file'),
                  (Path('/dev/zero'), 'is a character device, expected a regular file'),
                  (sock_path, 'is a socket, expected a regular file')]


def test_fifo_directory_device_socket_are_refused_at_once(tmp_path):
    sock, cases = not_files(tmp_path)
    load_forecast(GFS, 250)  # the reader helper is up: time only the refusals
    with sock:
        for path, message in cases:
            for read in (load_forecast, file_format, read_netcdf, read_grib, scan_grib):
                # A FIFO opened blocking never returns: the watchdog is the check (it
                # fails the test on a hang); no timing, which a loaded machine stretches.
                _, error = within(30.0, read, path)
                assert isinstance(error, NotAFileError), (read.__name__, path, error)
                assert one_line_error(error, path).endswith(message)


# ---------------------------------------------------------------- truncated NetCDF


@pytest.mark.parametrize('fmt', ['NETCDF3_CLASSIC', 'NETCDF3_64BIT_OFFSET',
                                 'NETCDF3_64BIT_DATA'])
def test_truncated_netcdf3_is_refused_by_its_header(tmp_path, fmt):
    whole = small_netcdf(tmp_path / 'whole.nc', fmt)
    size = whole.stat().st_size
    assert read_netcdf(whole).shape == (1, 3, 5, 6)
    path = cut(whole, tmp_path / 'cut.nc', size - 100)
    with netCDF4.Dataset(whole) as ds:
        assert np.all(ds['v'][:].ravel()[-25:] != 0.0)
    with netCDF4.Dataset(path) as ds:  # what the library alone does: zeros, no error
        assert np.all(ds['v'][:].ravel()[-25:] == 0.0)  # the 100 bytes cut off
    with pytest.raises(TruncatedFileError) as info:
        read_netcdf(path)
    assert one_line_error(info.value, path) == (
        f'{path}: truncated: header needs {size} bytes, file has {size - 100}')
    short = cut(whole, tmp_path / 'header.nc', 40)
    with pytest.raises(TruncatedFileError, match='header runs past the end of the file'):
        load_forecast(short)


@pytest.mark.parametrize('length', [6, 30, 600, 9000, -1])
def test_truncated_netcdf4_gives_one_line(tmp_path, length):
    whole = small_netcdf(tmp_path / 'whole.nc', 'NETCDF4')
    size = whole.stat().st_size
    path = cut(whole, tmp_path / 'cut.nc', size + length if length < 0 else length)
    with pytest.raises(ForecastFileError) as info:
        load_forecast(path)
    text = one_line_error(info.value, path)
    if length >= 600 or length < 0:  # past the superblock: its end-of-file address
        assert text == f'{path}: truncated: header needs {size} bytes, file has ' \
                       f'{path.stat().st_size}'


def test_flipped_bytes_in_netcdf4_give_an_ensemble_or_one_line(tmp_path):
    whole = small_netcdf(tmp_path / 'whole.nc', 'NETCDF4')
    rng = random.Random(7)
    size, errors = whole.stat().st_size, 0
    for i in range(8):
        position = rng.randrange(0, 2048) if i < 4 else rng.randrange(0, size)
        path = flipped(whole, tmp_path / f'flip{i}.nc', position, rng.randrange(1, 256))
        try:
            assert load_forecast(path).validate().shape[:2] == (1, 3)  # 1 step, 3 members
        except ForecastFileError as exc:
            one_line_error(exc, path)
            errors += 1
    assert errors >= 1


# ---------------------------------------------------------------- the command lines


def hostile_cases(tmp_path):
    sock, not_regular = not_files(tmp_path)
    sock.close()
    whole3 = small_netcdf(tmp_path / 'whole3.nc', 'NETCDF3_CLASSIC')
    whole4 = small_netcdf(tmp_path / 'whole4.nc', 'NETCDF4')
    return [
        *[(p, m) for p, m in not_regular if p.name != 'sock.nc'],
        (cut(GFS, tmp_path / 'cut.grib2', 20000), 'unreadable or truncated'),
        (flipped(GFS, tmp_path / 'crash.grib2', *GFS_CRASH), 'reader process died of SIG'),
        (cut(whole3, tmp_path / 'cut3.nc', 1000), 'truncated: header needs'),
        (cut(whole4, tmp_path / 'cut4.nc', 9000), 'truncated: header needs'),
        (cut(whole4, tmp_path / 'stub4.nc', 6), 'truncated: the header runs past the end'),
    ]


def test_both_command_lines_exit_2_with_one_line(tmp_path, capfd):
    for path, message in hostile_cases(tmp_path):
        for main, argv, prog in (
                (planner_cli.main, ['plan', '--input', str(path), '--dlat', '1', '--dlon', '1',
                                    '--settle', '0'], 'interval_planner'),
                (ingest_cli.main, ['inspect', str(path)], 'wind_ingest')):
            expected = message
            if path == tmp_path and prog == 'interval_planner':
                # A directory is watched (its newest complete run): this one holds only the
                # hostile files, a FIFO and a socket (never opened), so there is none.
                expected = 'no complete run to plan on (' + str(tmp_path / 'crash.grib2')
            code, error = within(20.0, main, argv)
            out, err = capfd.readouterr()
            assert error is None and code == 2, (argv, error, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and 'Traceback' not in err, err
            assert lines[0].startswith(f'{prog}: error: {path}') and expected in lines[0], err
            assert out == ''


@pytest.mark.parametrize('case', ['fifo', 'crash'])
def test_command_line_processes_exit_2_without_traceback(tmp_path, case):
    path = tmp_path / 'input.grib2'
    if case == 'fifo':
        os.mkfifo(path)
    else:
        flipped(GFS, path, *GFS_CRASH)
    for argv in (['-m', 'interval_planner', 'plan', '--input', str(path), '--level', '250'],
                 ['-m', 'wind_ingest', 'inspect', str(path)]):
        proc = subprocess.run([sys.executable, *argv], capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count('\n') == 1 and 'Traceback' not in proc.stderr, proc.stderr
        assert str(path) in proc.stderr
        assert ('is a FIFO' if case == 'fifo' else 'died of SIG') in proc.stderr


# ---------------------------------------------------------------- the node


def set_by_peer(ros, name: str, value):
    """Set a parameter of wind_ingest through its service, as any peer on the domain can."""
    client = ros.probe.create_client(SetParameters, '/wind_ingest/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(SetParameters.Request(
        parameters=[Parameter(name, value=value).to_parameter_msg()]))
    assert ros.spin_until(future.done, timeout_s=10.0)
    ros.probe.destroy_client(client)
    return future.result().results[0]


def ingest_node(ros, file, data_dir=None, **more):
    from wind_ingest.node import WindIngestNode

    overrides = [Parameter('source', value='file'), Parameter('file', value=str(file)),
                 Parameter('poll_period_s', value=0.0)]
    if data_dir is not None:
        overrides.append(Parameter('data_dir', value=str(data_dir)))
    overrides += [Parameter(k, value=v) for k, v in more.items()]
    return ros.add(WindIngestNode(context=ros.context, parameter_overrides=overrides))


def all_diagnostics_text(ros) -> str:
    return '\n'.join([s.message for s in ros.diagnostics]
                     + [kv.value for s in ros.diagnostics for kv in s.values])


def test_node_reports_bad_files_without_their_content_and_keeps_serving(ros, tmp_path):
    secret = tmp_path / 'shadow'
    secret.write_text(SECRET + '\n')
    crash = flipped(GFS, tmp_path / 'crash.grib2', *GFS_CRASH)
    os.mkfifo(tmp_path / 'pipe.nc')
    good = small_netcdf(tmp_path / 'good.nc', 'NETCDF4')
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    ingest_node(ros, secret, data_dir=tmp_path)
    assert ros.spin_until(lambda: ros.errors('wind_ingest'))
    assert f'{secret}: neither GRIB nor NetCDF (it starts with text)' in \
        ros.errors('wind_ingest')[-1]
    for path, message in ((crash, 'the reader process died of SIG'),
                          (tmp_path / 'pipe.nc', 'is a FIFO (named pipe)')):
        n = len(ros.errors('wind_ingest'))
        started = time.monotonic()
        assert set_by_peer(ros, 'file', str(path)).successful
        assert ros.spin_until(lambda n=n: len(ros.errors('wind_ingest')) > n)
        assert time.monotonic() - started < 10
        assert f'{path}: ' in ros.errors('wind_ingest')[-1]
        assert message in ros.errors('wind_ingest')[-1]
    assert not got
    assert set_by_peer(ros, 'file', str(good)).successful  # still serving
    assert ros.spin_until(lambda: got)
    assert decode(got[0].data)['east_mps']['shape'] == [1, 3, 5, 6]  # [times, members, ...]
    text = all_diagnostics_text(ros)
    for fragment in ('root:', '$6$', 's3cr3t', '19000', '99999'):  # not a byte of it
        assert fragment not in text


def test_node_opens_at_run_time_only_files_inside_data_dir(ros, tmp_path):
    data = tmp_path / 'data'
    data.mkdir()
    good = small_netcdf(data / 'good.nc', 'NETCDF4')
    small_netcdf(data / 'other.nc', 'NETCDF3_CLASSIC')
    outside = tmp_path / 'outside.nc'
    outside.write_text(SECRET)
    (data / 'link.nc').symlink_to(outside)
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    node = ingest_node(ros, good, data_dir=data)
    assert ros.spin_until(lambda: len(got) == 1)
    errors_before = len(ros.errors('wind_ingest'))
    for value in (str(outside), f'{data}/../outside.nc', str(data / 'link.nc'),
                  f'{good},{outside}'):
        result = set_by_peer(ros, 'file', value)
        assert not result.successful, value
        assert 'outside data_dir' in result.reason and str(data) in result.reason
        assert node.get_parameter('file').value == str(good)
    result = set_by_peer(ros, 'data_dir', str(tmp_path))
    assert not result.successful and 'read-only' in result.reason
    assert set_by_peer(ros, 'file', f'{data}/./other.nc').successful
    assert ros.spin_until(lambda: len(got) == 2)
    assert len(ros.errors('wind_ingest')) == errors_before  # nothing refused was opened
    assert SECRET not in all_diagnostics_text(ros)


def test_node_without_data_dir_keeps_the_files_it_was_started_with(ros, tmp_path):
    first = small_netcdf(tmp_path / 'first.nc', 'NETCDF4')
    second = small_netcdf(tmp_path / 'second.nc', 'NETCDF4')
    got = ros.listen('/wind/ensemble', LATCHED_QOS)
    ingest_node(ros, first)
    assert ros.spin_until(lambda: len(got) == 1)
    result = set_by_peer(ros, 'file', str(second))
    assert not result.successful and 'data_dir is not set' in result.reason
    assert set_by_peer(ros, 'level_hpa', 0.0).successful  # other parameters are free
    assert set_by_peer(ros, 'file', str(first)).successful
    assert ros.spin_until(lambda: len(got) >= 2)


def test_node_refuses_a_data_dir_that_is_not_a_directory(ros, tmp_path):
    from rclpy.exceptions import ParameterException

    with pytest.raises(ParameterException, match="'data_dir' is .*expected an existing"):
        ingest_node(ros, GFS, data_dir=tmp_path / 'absent')
