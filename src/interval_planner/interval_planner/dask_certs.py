"""Certificates for a small Dask cluster over TLS with mutual authentication.

``python -m interval_planner.dask_certs DIR`` makes, in a new directory ``DIR`` (mode 700):

- ``ca.pem`` (the cluster's certificate authority; give it to every member) and
  ``ca-key.pem`` (its key: keep it off the cluster; it only signs new members),
- ``scheduler.pem``/``scheduler-key.pem``, ``worker.pem``/``worker-key.pem`` and
  ``client.pem``/``client-key.pem``, each signed by the CA (keys mode 600).

Dask checks that each peer's certificate is signed by the cluster's CA (it does not check
host names or roles), so a peer without such a certificate cannot connect, and nobody without
the CA's key can make one; a stolen key of any role can stand for any other role, so every
key is kept as the scheduler's would be. The certificates are made with ``cryptography``
(no cryptography of ours); EC P-256 keys, valid ``--days`` days (from five minutes back).
How to start the scheduler and workers with them, and to point the fleet and the planner node
at them: docs/fleet.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
from pathlib import Path

__all__ = ['ROLES', 'make_cluster_certificates']

ROLES = ('scheduler', 'worker', 'client')


def _write(path: Path, data: bytes, mode: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(fd, 'wb') as f:
        f.write(data)


def make_cluster_certificates(folder: str | os.PathLike, days: int = 365) -> dict[str, Path]:
    """Make a CA and a certificate per role in the new directory ``folder``; the paths by
    name (``ca``, ``ca-key``, ``scheduler``, ``scheduler-key``, ...).

    Raises
    ------
    FileExistsError
        ``folder`` exists (nothing is overwritten).
    ValueError
        ``days`` outside 1..3650.
    """
    if not 1 <= days <= 3650:
        raise ValueError(f'--days {days}, expected 1 to 3650')
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    out = Path(folder)
    out.mkdir(mode=0o700, parents=False, exist_ok=False)
    # Valid from a few minutes back: a peer whose clock is a little behind takes them too.
    now = dt.datetime.now(dt.UTC) - dt.timedelta(minutes=5)
    until = now + dt.timedelta(days=days)

    def key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
        return key.private_bytes(serialization.Encoding.PEM,
                                 serialization.PrivateFormat.PKCS8,
                                 serialization.NoEncryption())

    def name(text: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, text)])

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (x509.CertificateBuilder().subject_name(name('interval_planner dask CA'))
          .issuer_name(name('interval_planner dask CA')).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(now)
          .not_valid_after(until)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, key_cert_sign=True, crl_sign=True,
                                       encipher_only=False, decipher_only=False),
                         critical=True)
          .sign(ca_key, hashes.SHA256()))
    paths = {'ca': out / 'ca.pem', 'ca-key': out / 'ca-key.pem'}
    _write(paths['ca'], ca.public_bytes(serialization.Encoding.PEM), 0o644)
    _write(paths['ca-key'], key_pem(ca_key), 0o600)
    for role in ROLES:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (x509.CertificateBuilder().subject_name(name(f'dask-{role}'))
                .issuer_name(ca.subject).public_key(key.public_key())
                .serial_number(x509.random_serial_number()).not_valid_before(now)
                .not_valid_after(until)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None),
                               critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]),
                               critical=False)
                .sign(ca_key, hashes.SHA256()))
        paths[role] = out / f'{role}.pem'
        paths[f'{role}-key'] = out / f'{role}-key.pem'
        _write(paths[role], cert.public_bytes(serialization.Encoding.PEM), 0o644)
        _write(paths[f'{role}-key'], key_pem(key), 0o600)
    return paths


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog='python -m interval_planner.dask_certs',
                                description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='Writes into DIR, which must not exist yet.')
    p.add_argument('folder', metavar='DIR', help='new directory for the certificates')
    p.add_argument('--days', type=int, default=365, help='validity (default %(default)s)')
    args = p.parse_args(argv)
    try:
        paths = make_cluster_certificates(args.folder, args.days)
    except (FileExistsError, ValueError, OSError) as exc:
        sys.stderr.write(f'dask_certs: error: {exc}\n')
        return 2
    for label, path in paths.items():
        print(f'{label:15s} {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
