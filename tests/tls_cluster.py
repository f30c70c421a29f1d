"""A Dask cluster on tls://127.0.0.1 with mutual TLS on a test's certificates
(``interval_planner.dask_certs.make_cluster_certificates``): every role its own
certificate, encryption required; for the tests of the fleet and the node on Dask."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def tls_cluster(certs: dict, n_workers: int, processes: bool) -> Iterator:
    """A ``distributed.LocalCluster`` of ``n_workers`` one-thread workers (processes, which
    unpickle what the client sends as on other hosts, or threads of this process), its
    scheduler and dashboard on loopback ports of the system's choosing; closed on exit."""
    from distributed import LocalCluster
    from distributed.security import Security

    security = Security(
        tls_ca_file=str(certs['ca']), require_encryption=True,
        tls_scheduler_cert=str(certs['scheduler']),
        tls_scheduler_key=str(certs['scheduler-key']),
        tls_worker_cert=str(certs['worker']), tls_worker_key=str(certs['worker-key']),
        tls_client_cert=str(certs['client']), tls_client_key=str(certs['client-key']))
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=processes,
                      host='127.0.0.1', dashboard_address='127.0.0.1:0', protocol='tls://',
                      security=security, silence_logs=logging.ERROR) as cluster:
        yield cluster
