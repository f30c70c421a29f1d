"""A cluster only we can drive (issue 22, item 1): Dask over TLS with mutual authentication.
Certificates from interval_planner.dask_certs; a client without them, or with another CA's,
cannot connect; plain TCP off loopback is refused unless asked for; the fleet's local cluster
is TLS by default."""

from __future__ import annotations

import json
import stat

import pytest

from interval_planner.dask_certs import ROLES, main, make_cluster_certificates
from interval_planner.dask_link import TlsFiles, open_client, transport_problem, with_deadline
from interval_planner.errors import DaskUnavailable, FleetError, ParameterError
from tests.tls_cluster import tls_cluster as local_tls_cluster


@pytest.fixture(scope='module')
def certs(tmp_path_factory):
    return make_cluster_certificates(tmp_path_factory.mktemp('tls') / 'cluster')


@pytest.fixture(scope='module')
def tls_cluster(certs):
    """A scheduler and one worker (threads of this process) on tls://127.0.0.1, mutual TLS
    with the cluster's certificates."""
    with local_tls_cluster(certs, n_workers=1, processes=False) as cluster:
        yield cluster


def _client_files(certs) -> TlsFiles:
    return TlsFiles(str(certs['ca']), str(certs['client']), str(certs['client-key']))


def test_the_certificates_are_signed_by_the_ca_and_the_keys_private(certs):
    from cryptography import x509

    ca = x509.load_pem_x509_certificate(certs['ca'].read_bytes())
    for role in ROLES:
        cert = x509.load_pem_x509_certificate(certs[role].read_bytes())
        cert.verify_directly_issued_by(ca)  # raises if not
        assert stat.S_IMODE(certs[f'{role}-key'].stat().st_mode) == 0o600
    assert stat.S_IMODE(certs['ca-key'].stat().st_mode) == 0o600
    assert stat.S_IMODE(certs['ca'].parent.stat().st_mode) == 0o700


def test_the_helper_never_overwrites(certs, capsys):
    assert main([str(certs['ca'].parent)]) == 2
    assert 'exists' in capsys.readouterr().err


def test_a_client_with_the_certificates_connects(tls_cluster, certs):
    client = open_client(tls_cluster.scheduler_address, 10.0, _client_files(certs).security())
    try:
        assert tls_cluster.scheduler_address.startswith('tls://127.0.0.1:')
        assert with_deadline(lambda: client.submit(sum, [1, 2]).result(timeout=30), 40,
                             'a task') == 3
    finally:
        client.close()


def test_a_client_without_certificates_cannot_connect(tls_cluster):
    with pytest.raises(DaskUnavailable, match='cannot reach the Dask scheduler'):
        open_client(tls_cluster.scheduler_address, 3.0)
    plain = tls_cluster.scheduler_address.replace('tls://', 'tcp://')
    with pytest.raises(DaskUnavailable, match='cannot reach the Dask scheduler'):
        open_client(plain, 3.0)


def test_a_client_of_another_ca_cannot_connect(tls_cluster, tmp_path):
    other = make_cluster_certificates(tmp_path / 'other')
    with pytest.raises(DaskUnavailable, match='cannot reach the Dask scheduler'):
        open_client(tls_cluster.scheduler_address, 3.0, TlsFiles(
            str(other['ca']), str(other['client']), str(other['client-key'])).security())


def test_the_fleet_plans_on_the_tls_cluster(tls_cluster, certs, tmp_path, capsys):
    from interval_planner.cli import main as cli

    flights = tmp_path / 'flights.csv'
    flights.write_text('flight_id,origin,destination,tas_kt\nT1,KJFK,EGLL,480\n')
    out = tmp_path / 'out.jsonl'
    code = cli(['fleet', '--synthetic', '--flights', str(flights), '-o', str(out),
                '--dlat-deg', '0.5', '--dlon-deg', '1', '--fanout', '4', '--quiet',
                '--scheduler', tls_cluster.scheduler_address,
                '--tls-ca', str(certs['ca']), '--tls-cert', str(certs['client']),
                '--tls-key', str(certs['client-key'])])
    err = capsys.readouterr().err
    assert code == 0, err
    doc, = [json.loads(line) for line in out.read_text().splitlines()]
    assert doc['status'] == 'ok' and doc['request_id'] == 'T1'
    # the same without the files: one line, exit 2
    code = cli(['fleet', '--synthetic', '--flights', str(flights), '-o', str(out), '--quiet',
                '--scheduler', tls_cluster.scheduler_address])
    err = capsys.readouterr().err
    assert code == 2 and 'tls:// needs the CA, the certificate and the key' in err
    assert len(err.strip().splitlines()) == 1


def test_the_local_cluster_is_tls_and_refuses_plain_clients():
    from interval_planner.fleet import DaskPlanner

    with DaskPlanner(workers=1, threads_per_worker=1) as dask:
        assert dask.address.startswith('tls://127.0.0.1:')
        with pytest.raises(DaskUnavailable, match='cannot reach the Dask scheduler'):
            open_client(dask.address, 3.0)
    with pytest.raises(ParameterError, match='TLS files are for a scheduler'):
        DaskPlanner(workers=1, tls=TlsFiles('a', 'b', 'c'))


@pytest.mark.parametrize('address, tls, allow, expected', [
    ('tcp://127.0.0.1:8786', None, False, None),
    ('tcp://localhost:8786', None, False, None),
    ('tcp://[::1]:8786', None, False, None),
    ('tcp://10.0.0.5:8786', None, False, 'plain TCP off this machine is refused'),
    ('tcp://scheduler.example:8786', None, False, 'plain TCP off this machine is refused'),
    ('tcp://10.0.0.5:8786', None, True, None),
    ('tls://10.0.0.5:8786', None, False, 'tls:// needs the CA, the certificate and the key'),
    ('tcp://10.0.0.5:8786', 'files', False, 'TLS files given for a tcp:// address'),
], ids=['loopback', 'localhost', 'ipv6-loopback', 'plain-off-host', 'plain-name',
        'plain-allowed', 'tls-no-files', 'tcp-with-files'])
def test_the_transport_rule(address, tls, allow, expected, certs):
    files = _client_files(certs) if tls else None
    problem = transport_problem(address, files, allow)
    assert (problem is None) if expected is None else (expected in problem), problem


def test_tls_files_that_cannot_be_used_are_named(certs, tmp_path):
    loose = tmp_path / 'loose-key.pem'
    loose.write_bytes(certs['client-key'].read_bytes())
    loose.chmod(0o644)
    problem = TlsFiles(str(certs['ca']), str(certs['client']), str(loose)).problem()
    assert problem == f'TLS key {loose}: readable by others (mode 644), expected 600'
    assert TlsFiles(str(tmp_path / 'nope.pem'), str(certs['client']),
                    str(certs['client-key'])).problem() == (
        f'TLS CA {tmp_path / "nope.pem"}: no such file')


def test_the_node_executor_refuses_plain_tcp_off_this_machine():
    from interval_planner.executor import DaskExecutor

    with pytest.raises(DaskUnavailable, match=r'dask_allow_plain_tcp\)'):
        DaskExecutor('tcp://10.0.0.5:8786', timeout_s=1.0)


def test_a_fleet_refuses_plain_tcp_off_this_machine():
    from interval_planner.fleet import DaskPlanner

    with pytest.raises(FleetError, match=r'--allow-plain-tcp\)'):
        DaskPlanner(scheduler='tcp://10.0.0.5:8786', timeout_s=1.0)
