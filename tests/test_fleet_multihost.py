"""Fleet planning on more than one host (issue 16): a Dask scheduler, two workers, a fleet
client and the ROS pipeline, each "host" a network namespace of its own, joined by a private
bridge. The cluster runs over TLS with mutual authentication (issue 22), its certificates
made by interval_planner.dask_certs.

The test makes the namespaces itself (as root; skipped with the reason where it cannot). Each
host namespace has only its loopback and one veth end on a bridge that lives in a namespace
of its own, with addresses in 10.201.0.0/24, which exists only on that bridge; its only
routes are that subnet and multicast, both on the bridge: nothing can reach the machine's
real interface (checked). Every process listens on its namespace's private address or on
loopback (checked).

- A fleet submitted from the client's namespace is planned on the workers of the two other
  namespaces (their addresses are in the results).
- The ROS part (issue 16 item 5): the planner node runs in a namespace of its own with
  ``executor:=dask``; wind_ingest, grey_quant and a requester (tests/multihost_requester.py)
  run on another "host". ROS discovery between them goes over the bridge only: these
  processes, and no other, run with ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` and the test's
  own ``ROS_DOMAIN_ID`` (ROS-NOTES, "Several hosts on one machine"). Every request gets
  exactly one ok result on the requester's host, planned on the workers (the ``where`` of
  the planner's /diagnostics), not in the planner's namespace.

A failing test prints the tail of every process's output.
"""

import contextlib
import functools
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from interval_planner.dask_certs import make_cluster_certificates
from ros_common.ros import local_ros_env
from tests.ros_helpers import (
    Domain,
    fastdds_files_owned_by,
    process_group_pids,
    remove_fastdds_files,
)

REPO = Path(__file__).resolve().parents[1]
VENV_BIN = Path(sys.executable).parent
SUBNET = '10.201.0'
SCHEDULER, WORKER_A, WORKER_B, CLIENT, PLANNER, HOST = 1, 2, 3, 4, 5, 6
WORKERS = (WORKER_A, WORKER_B)
PORT = 8786
REQUESTER = REPO / 'tests' / 'multihost_requester.py'

CLIENT_SCRIPT = r'''
import json, sys
from grey_quant import quantify
from interval_planner import PlannerConfig
from interval_planner.dask_link import TlsFiles
from interval_planner.fleet import DaskPlanner, plan_fleet, read_flights
from wind_ingest import synthetic_ensemble

def main():
    ensemble = synthetic_ensemble()
    intervals = quantify(ensemble, 'grey', 2.5)
    header = 'flight_id,origin,destination,tas_kt\n'
    origins = ['KJFK', 'KBOS', 'CYYZ', 'KIAD', 'EGLL', 'LFPG', 'EHAM', 'EIDW']
    dest = {'KJFK': 'EGLL', 'KBOS': 'EDDF', 'CYYZ': 'LFPG', 'KIAD': 'EHAM',
            'EGLL': 'KJFK', 'LFPG': 'KORD', 'EHAM': 'CYUL', 'EIDW': 'KBOS'}
    rows = ''.join(f'M{i},{o},{dest[o]},{460 + i}\n' for i, o in enumerate(origins * 2))
    entries, _ = read_flights((header + rows).encode(), ensemble.valid_time)
    tls = TlsFiles(*sys.argv[2:5])
    with DaskPlanner(sys.argv[1], timeout_s=60, threads_per_worker=1, tls=tls) as dask:
        dask.client.wait_for_workers(2, timeout=120)
        dask.prepare(intervals,
                     PlannerConfig(dlat_deg=0.25, dlon_deg=1.0, fanout=8),
                     ensemble)
        out = [{'flight_id': o.flight_id, 'status': o.status, 'worker': o.worker,
                'error': o.error} for o in plan_fleet(entries, dask=dask, batch_size=1)]
    print(json.dumps(out))

if __name__ == '__main__':
    main()
'''

#: Waits until both workers have registered with the scheduler at argv[1]; prints their
#: addresses.
WAIT_FOR_WORKERS = r'''
import json, sys
from distributed import Client
from interval_planner.dask_link import TlsFiles
security = TlsFiles(*sys.argv[2:5]).security()
with Client(sys.argv[1], timeout=60, set_as_default=False, security=security) as client:
    client.wait_for_workers(2, timeout=90)
    print(json.dumps(sorted(client.scheduler_info()['workers'])))
'''


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check,
                          timeout=30)


def _tail(path: Path, chars: int = 3000) -> str:
    try:
        text = path.read_text(errors='replace')
    except OSError as exc:
        return f'({exc})'
    return text[-chars:] if text else '(no output)'


class Namespaces:
    """Host namespaces on a bridge in a namespace of its own; removed by :meth:`close`.

    Processes started here write their output to ``logs`` (no pipe can fill and stall
    them); :meth:`tails` gives the end of each.
    """

    def __init__(self, logs: Path, hosts=(SCHEDULER, WORKER_A, WORKER_B, CLIENT, PLANNER,
                                          HOST)) -> None:
        tag = uuid.uuid4().hex[:6]
        self.lan = f'fl{tag}lan'
        self.hosts = {i: f'fl{tag}h{i}' for i in hosts}
        self.made: list[str] = []
        #: (label, process, log file) of every process started, in order.
        self.processes: list[tuple[str, subprocess.Popen, Path]] = []
        self.stop_signals: dict[str, int] = {}
        self.tag = tag
        self.logs = logs
        #: The test's own ROS domain: the namespaces keep DDS off the machine's network, but
        #: not off /dev/shm, which every namespace shares.
        self.domain = Domain()

    def make(self) -> None:
        for ns in (self.lan, *self.hosts.values()):
            _ip('netns', 'add', ns)
            self.made.append(ns)
        _ip('-n', self.lan, 'link', 'add', 'br0', 'type', 'bridge')
        _ip('-n', self.lan, 'link', 'set', 'br0', 'up')
        for i, ns in self.hosts.items():
            veth = f'v{self.tag}{i}'
            _ip('link', 'add', veth, 'type', 'veth', 'peer', 'name', 'e0', 'netns', ns)
            _ip('link', 'set', veth, 'netns', self.lan)
            _ip('-n', self.lan, 'link', 'set', veth, 'master', 'br0')
            _ip('-n', self.lan, 'link', 'set', veth, 'up')
            _ip('-n', ns, 'addr', 'add', f'{SUBNET}.{i}/24', 'dev', 'e0')
            _ip('-n', ns, 'link', 'set', 'e0', 'up')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
            # DDS discovery multicasts: on the bridge, the namespace's only way out.
            _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', 'e0')

    def start(self, host: int, label: str, *command: str, env: dict[str, str] | None = None,
              stop_signal: int = signal.SIGTERM) -> subprocess.Popen:
        """Start ``command`` on ``host``; :meth:`close` ends it with ``stop_signal``."""
        env = {**(os.environ if env is None else env), 'NUMBA_NUM_THREADS': '1',
               'PYTHONUNBUFFERED': '1'}
        log = self.logs / f'{label}.log'
        with open(log, 'w') as out:
            proc = subprocess.Popen(['ip', 'netns', 'exec', self.hosts[host], *command],
                                    stdin=subprocess.DEVNULL, stdout=out,
                                    stderr=subprocess.STDOUT, text=True, env=env, cwd=REPO,
                                    start_new_session=True)
        self.processes.append((label, proc, log))
        self.stop_signals[label] = stop_signal
        return proc

    def run(self, host: int, *command: str, timeout: float,
            env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
        return subprocess.run(['ip', 'netns', 'exec', self.hosts[host], *command],
                              capture_output=True, text=True, timeout=timeout, cwd=REPO,
                              env=env, stdin=subprocess.DEVNULL)

    def tails(self) -> str:
        return '\n'.join(f'--- {label} (exit {proc.poll()}) ---\n{_tail(log)}'
                         for label, proc, log in self.processes)

    @contextlib.contextmanager
    def explained(self):
        """On any failure inside, print the tail of every process's output (pytest shows
        it with the failure)."""
        try:
            yield
        except BaseException:
            print(self.tails())
            raise

    def wait(self, proc: subprocess.Popen, timeout: float) -> int:
        """Wait for ``proc`` to exit; fail at once if another process has ended first."""
        deadline = time.monotonic() + timeout
        while proc.poll() is None:
            ended = [f'{name} (exit {p.returncode})' for name, p, _ in self.processes
                     if p is not proc and p.poll() is not None]
            assert not ended, f'ended early: {", ".join(ended)}'
            if time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(proc.args, timeout)
            time.sleep(0.5)
        return proc.returncode

    def stop(self, labels, timeout: float = 30) -> dict[str, int]:
        """Stop these processes, all at once; their exit statuses."""
        procs = {name: p for name, p, _ in self.processes if name in labels}
        for name, proc in procs.items():
            if proc.poll() is None:
                os.killpg(proc.pid, self.stop_signals[name])
        deadline = time.monotonic() + timeout
        return {name: proc.wait(max(0.1, deadline - time.monotonic()))
                for name, proc in procs.items()}

    def close(self) -> None:
        for label, proc, _ in self.processes:  # each in a session (process group) of its own
            if proc.poll() is None:
                os.killpg(proc.pid, self.stop_signals[label])
        deadline = time.monotonic() + 20
        left: dict[str, int] = {}
        for _, proc, _ in self.processes:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                # A DDS participant killed leaves its shared-memory files (ROS-NOTES).
                left.update(fastdds_files_owned_by(process_group_pids(proc.pid)))
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(10)
        remove_fastdds_files(left)
        for ns in reversed(self.made):
            _ip('netns', 'del', ns, check=False)
        self.domain.release()


@pytest.fixture
def namespaces(tmp_path):
    if os.geteuid() != 0:
        pytest.skip('network namespaces need root')
    probe = f'flprobe{uuid.uuid4().hex[:6]}'
    made = _ip('netns', 'add', probe, check=False)
    if made.returncode != 0:
        pytest.skip(f'ip netns add fails here: {made.stderr.strip()}')
    _ip('netns', 'del', probe, check=False)
    ns = Namespaces(tmp_path)
    try:
        ns.make()
        yield ns
    finally:
        ns.close()


def _certificates(ns: Namespaces) -> dict[str, Path]:
    """The cluster's CA and certificates (interval_planner.dask_certs), made once per test."""
    folder = ns.logs / 'tls'
    if not folder.exists():
        make_cluster_certificates(folder)
    return {p.stem: p for p in folder.glob('*.pem')}


def _client_tls(ns: Namespaces) -> list[str]:
    """The CA, certificate and key of a client, as arguments."""
    pem = _certificates(ns)
    return [str(pem['ca']), str(pem['client']), str(pem['client-key'])]


def _start_cluster(ns: Namespaces) -> str:
    """A Dask scheduler and two workers, each in its namespace, over TLS with mutual
    authentication; the scheduler's address."""
    pem = _certificates(ns)
    address = f'tls://{SUBNET}.{SCHEDULER}:{PORT}'

    def tls(role: str) -> list[str]:
        return ['--tls-ca-file', str(pem['ca']), '--tls-cert', str(pem[role]),
                '--tls-key', str(pem[f'{role}-key'])]

    ns.start(SCHEDULER, 'dask-scheduler', str(VENV_BIN / 'dask'), 'scheduler', '--host',
             f'{SUBNET}.{SCHEDULER}', '--port', str(PORT), '--protocol', 'tls',
             '--no-dashboard', '--dashboard-address', f'{SUBNET}.{SCHEDULER}:0',
             *tls('scheduler'))
    for h in WORKERS:
        ns.start(h, f'dask-worker-{h}', str(VENV_BIN / 'dask'), 'worker', address, '--host',
                 f'{SUBNET}.{h}', '--nthreads', '1', '--no-dashboard', '--dashboard-address',
                 f'{SUBNET}.{h}:0', '--name', f'host{h}', '--local-directory',
                 str(ns.logs / f'dask-worker-{h}'), *tls('worker'))
    return address


def _ros_env(ns: Namespaces) -> dict[str, str]:
    """The environment of ROS processes inside the namespaces: the tests' loopback
    environment (own domain, fast-discovery profile), widened to the subnet. Allowed only
    there: the bridge is their only interface."""
    env = local_ros_env(ns.domain.id)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
    env.pop('ROS_STATIC_PEERS', None)
    env['ROS_LOG_DIR'] = str(ns.logs / 'ros')
    return env


def _listeners(ns: Namespaces, host: int) -> list[str]:
    out = ns.run(host, 'ss', '-Hltn', timeout=30).stdout.split('\n')
    return [line.split()[3] for line in out if line.strip()]


def _check_isolated(ns: Namespaces) -> None:
    """Each host: loopback and its end of the bridge, routes only onto the bridge; the bridge
    joins only the hosts' veths (no way to the machine's interfaces)."""
    for host, name in ns.hosts.items():
        links = _ip('-n', name, '-o', 'link').stdout
        assert sorted(line.split(':')[1].strip().split('@')[0]
                      for line in links.splitlines()) == ['e0', 'lo']
        routes = _ip('-n', name, 'route', 'show').stdout.splitlines()
        assert routes and all(r.split()[0] in (f'{SUBNET}.0/24', '224.0.0.0/4')
                              and ' dev e0' in r for r in routes), (host, routes)
    ports = _ip('-n', ns.lan, '-o', 'link', 'show', 'master', 'br0').stdout
    assert sorted(line.split(':')[1].strip().split('@')[0] for line in ports.splitlines()) \
        == sorted(f'v{ns.tag}{i}' for i in ns.hosts)


def _check_listeners(ns: Namespaces, hosts) -> None:
    for host in hosts:  # nothing listens on 0.0.0.0 or *
        for local in _listeners(ns, host):
            assert local.rsplit(':', 1)[0] in (f'{SUBNET}.{host}', '127.0.0.1'), (host, local)


def _host_of(address: str) -> str:
    """'tls://10.201.0.2:40123' -> '10.201.0.2'."""
    return address.split('://')[1].rsplit(':', 1)[0]


@pytest.mark.slow
def test_a_fleet_from_one_host_is_planned_on_the_workers_of_two_others(namespaces):
    ns = namespaces
    with ns.explained():
        _check_isolated(ns)
        address = _start_cluster(ns)
        client = ns.run(CLIENT, sys.executable, '-c', CLIENT_SCRIPT, address, *_client_tls(ns),
                        timeout=400)
        assert client.returncode == 0, client.stdout[-2000:] + client.stderr[-4000:]
        results = json.loads(client.stdout.strip().splitlines()[-1])
        assert [r['flight_id'] for r in results] == [f'M{i}' for i in range(16)]
        assert all(r['status'] == 'ok' for r in results), results
        hosts = {_host_of(r['worker']) for r in results}
        assert hosts == {f'{SUBNET}.{WORKER_A}', f'{SUBNET}.{WORKER_B}'}
        assert f'{SUBNET}.{SCHEDULER}:{PORT}' in _listeners(ns, SCHEDULER)
        _check_listeners(ns, (SCHEDULER, WORKER_A, WORKER_B))
        assert all(proc.poll() is None for _, proc, _ in ns.processes)


#: One-off requests from the requester's host, each from another origin.
REQUESTS = [{'id': f'mh{k}', 'origin': [38.0 + 3 * k, -70.0 + 4 * k],
             'destination': [52.0, -8.0]} for k in range(4)]
PLANNER_PARAMS = ('executor:=dask', f'dask_scheduler:=tls://{SUBNET}.{SCHEDULER}:{PORT}',
                  'dask_timeout_s:=30.0', 'dask_fallback:=false', 'dlat_deg:=0.5',
                  'dlon_deg:=1.0', 'fanout:=4', 'members:=false', 'plan_default:=false')


def _ros_args(params) -> list[str]:
    return ['--ros-args', *[arg for p in params for arg in ('-p', p)]]


@pytest.mark.slow
def test_the_planner_node_on_one_host_plans_on_the_workers_for_another(namespaces):
    ns = namespaces
    python = sys.executable
    # SIGINT ends a ROS program cleanly; rclpy's SIGTERM handler ends it at once (exit 143,
    # its DDS shared memory left behind). A Dask worker's nanny wants SIGTERM.
    ros = functools.partial(ns.start, env=_ros_env(ns), stop_signal=signal.SIGINT)
    with ns.explained():
        _check_isolated(ns)
        address = _start_cluster(ns)
        # The "host": wind, intervals and the requester; the planner on its own host; all
        # while the workers start. The requester sends once both workers have registered, so
        # that the planner's jobs may use both.
        go = ns.logs / 'cluster-ready'
        ros(HOST, 'wind_ingest', python, '-m', 'wind_ingest.node',
            *_ros_args(['synthetic_members:=8', 'synthetic_steps:=1']))
        ros(HOST, 'grey_quant', python, '-m', 'grey_quant.node')
        requester = ros(HOST, 'requester', python, str(REQUESTER), json.dumps(REQUESTS), '100',
                        str(go))
        ca, cert, key = _client_tls(ns)
        ros(PLANNER, 'interval_planner', python, '-m', 'interval_planner.node',
            *_ros_args([*PLANNER_PARAMS, f'dask_tls_ca:={ca}', f'dask_tls_cert:={cert}',
                        f'dask_tls_key:={key}']))
        waited = ns.run(CLIENT, python, '-c', WAIT_FOR_WORKERS, address, *_client_tls(ns),
                        timeout=120)
        assert waited.returncode == 0, waited.stdout[-2000:] + waited.stderr[-4000:]
        workers = json.loads(waited.stdout.strip().splitlines()[-1])
        assert sorted(_host_of(w) for w in workers) == [f'{SUBNET}.{h}' for h in WORKERS]
        go.touch()
        assert ns.wait(requester, 150) == 0, 'the requester had no answer to every request'
        report = json.loads((ns.logs / 'requester.log').read_text().strip().splitlines()[-1])
        ids = [r['id'] for r in REQUESTS]
        answers = {rid: [r for r in report['results'] if r['request_id'] == rid]
                   for rid in ids}
        assert all(len(a) == 1 and a[0]['status'] == 'ok' for a in answers.values()), answers
        assert sorted(r['request_id'] for r in report['results']) == ids  # nothing else
        # Each plan's status (repeated by the planner's 1 s timer: a set) says where it ran:
        # on a worker of the cluster in another namespace, not 'local' in the planner's.
        # (Which worker takes which job is the scheduler's choice: not asserted.)
        planned = {(s['values']['request_id'], s['values']['where'])
                   for s in report['diagnostics'] if 'where' in s['values']}
        assert sorted(rid for rid, _ in planned) == ids, report['diagnostics']
        assert all(w in workers for _, w in planned), (planned, workers)
        assert {_host_of(w) for _, w in planned} <= {f'{SUBNET}.{h}' for h in WORKERS}, planned
        _check_listeners(ns, ns.hosts)
        # The nodes end cleanly on SIGINT, the planner's Dask client closed.
        nodes = ('interval_planner', 'grey_quant', 'wind_ingest')
        assert ns.stop(nodes) == dict.fromkeys(nodes, 0)
        for label, _, log in ns.processes:
            assert 'Traceback' not in log.read_text(errors='replace'), label
