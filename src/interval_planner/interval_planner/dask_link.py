"""The one way this project talks to a Dask cluster (no ROS): the planner node's executor
(:mod:`interval_planner.executor`) and the fleet's (:mod:`interval_planner.fleet.cluster`)
both connect, send forecasts and wait through it.

- **Every wait has a deadline.** :func:`open_client` first asks the scheduler who it is over a
  bare comm (``identity``), bounded by the timeout, before a :class:`distributed.Client` is
  made: a scheduler that accepts and never answers, one that sends garbage, one that closes at
  once each give one line (:class:`DaskUnavailable`) within the timeout, never a hang, a
  ``MemoryError`` or a ``Client.__del__`` traceback. Every other blocking call on the cluster
  (forecasts, questions, gathering) goes through :func:`with_deadline`; one that outlives its
  deadline is cleaned up when it ends (a late client closed, a late forecast removed).
  Starting and closing a local cluster are Dask's own.
- **Forecasts go to the workers one way**: a worker plugin per forecast
  (:func:`send_forecast`), so a worker that joins later, or replaces a dead one, gets it
  too; tasks name the forecast by its key and read it with :func:`worker_payload`.
- **Addresses are checked before connecting** (:func:`scheduler_address_problem`), and so is
  the transport (:func:`transport_problem`): Dask moves pickles, so whoever can talk to a
  scheduler runs code in its clients and workers. ``tls://`` with mutual authentication
  (:class:`TlsFiles`, certificates from :mod:`interval_planner.dask_certs`) is the way off
  this machine; plain ``tcp://`` is taken on loopback only, unless asked for in so many words
  (``--allow-plain-tcp``, ``dask_allow_plain_tcp``).

Dask (``distributed``) is imported only when a cluster is used.
"""

from __future__ import annotations

import asyncio
import ipaddress
import os
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from interval_planner.errors import DaskUnavailable

__all__ = ['MAX_TIMEOUT_S', 'MIN_TIMEOUT_S', 'DaskUnavailable', 'TlsFiles', 'cancel',
           'drop_forecast', 'first_line', 'open_client', 'scheduler_address_problem',
           'send_forecast', 'transport_problem', 'with_deadline', 'worker_payload']

#: How long one may wait on a Dask scheduler [s]: the fleet's --scheduler-timeout and the
#: node's dask_timeout_s.
MIN_TIMEOUT_S, MAX_TIMEOUT_S = 0.1, 600.0

T = TypeVar('T')


def first_line(exc: BaseException) -> str:
    """The first line of an exception's text (``'no answer'`` for none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else 'no answer'


def scheduler_address_problem(address: str) -> str | None:
    """What is wrong with a Dask scheduler address (None: nothing seen before connecting)."""
    found = re.match(r'^(tcp|tls)://([^\s/]+):(\d{1,5})$', address)
    if found is None:
        return 'expected tcp://HOST:PORT (or tls://)'
    if not 1 <= int(found[3]) <= 65535:
        return f'port {int(found[3])}, expected 1 to 65535'
    return None


@dataclass(frozen=True)
class TlsFiles:
    """The PEM files of a client of a TLS cluster: the cluster's CA, this client's certificate
    and its private key (:mod:`interval_planner.dask_certs` makes them)."""

    ca_path: str
    cert_path: str
    key_path: str

    def problem(self) -> str | None:
        """What keeps these files from being used (None: nothing seen)."""
        for what, path in (('CA', self.ca_path), ('certificate', self.cert_path),
                           ('key', self.key_path)):
            if not path:
                return f'TLS needs the CA, the certificate and the key; the {what} is missing'
            if not os.path.isfile(path):
                return f'TLS {what} {path}: no such file'
            if not os.access(path, os.R_OK):
                return f'TLS {what} {path}: not readable'
        mode = os.stat(self.key_path).st_mode
        if mode & 0o077:
            return (f'TLS key {self.key_path}: readable by others (mode {mode & 0o777:o}), '
                    'expected 600')
        return None

    def security(self) -> Any:
        """The :class:`distributed.security.Security` of a client (encryption required)."""
        from distributed.security import Security

        return Security(tls_ca_file=self.ca_path, tls_client_cert=self.cert_path,
                        tls_client_key=self.key_path, require_encryption=True)

    @classmethod
    def given(cls, ca: str, cert: str, key: str) -> TlsFiles | None:
        """The files given (None when none of the three is)."""
        return None if not (ca or cert or key) else cls(ca, cert, key)


def _is_loopback(host: str) -> bool:
    host = host.strip('[]')
    if host == 'localhost':
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def transport_problem(address: str, tls: TlsFiles | None, allow_plain_tcp: bool = False,
                      names: tuple[str, str] = ('--tls-ca/--tls-cert/--tls-key',
                                                '--allow-plain-tcp')) -> str | None:
    """Why ``address`` may not be used with these TLS files (None: it may), ``names`` being
    the options or parameters that set TLS and plain TCP (for the message)."""
    scheme = address.split('://', 1)[0]
    found = re.match(r'^(tcp|tls)://(\[[^\]]*\]|[^:/\[\]]+):\d+$', address)
    if found is None:
        if address.startswith('tcp://[') and ']' not in address:
            return None  # a malformed IPv6 literal: Dask's own refusal names it
        if scheme in ('tcp', 'tls'):
            return f'{address}: cannot tell the host (expected {scheme}://HOST:PORT)'
        return None  # scheduler_address_problem says what is wrong with it
    host = found[2]
    if scheme == 'tls':
        if tls is None:
            return f'{address}: tls:// needs the CA, the certificate and the key ({names[0]})'
        return tls.problem()
    if tls is not None:
        return f'{address}: TLS files given for a tcp:// address (write tls://{address[6:]})'
    if not _is_loopback(host) and not allow_plain_tcp:
        return (f'{address}: plain TCP off this machine is refused: Dask moves pickles, so '
                'whoever reaches the scheduler runs code in this process; use tls:// with '
                f'certificates ({names[0]}), or allow plain TCP in so many words ({names[1]})')
    return None


def with_deadline(call: Callable[[], T], timeout_s: float, what: str,
                  on_late: Callable[[T], object] | None = None) -> T:
    """``call()`` on a thread of its own, waited for at most ``timeout_s``.

    A call that outlives its deadline goes on, on its daemon thread; should it still
    succeed, its result is handed to ``on_late`` (to close a client made late, to remove a
    forecast sent late), never to the caller.

    Raises
    ------
    DaskUnavailable
        It did not return in time, or it raised: one line saying ``what`` was asked.
    """
    box: dict[str, Any] = {}
    lock = threading.Lock()

    def run() -> None:
        try:
            value = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller as one line
            box['error'] = exc
            return
        with lock:
            late = box.get('abandoned', False)
            box['value'] = value
        if late and on_late is not None:
            try:
                on_late(value)
            except Exception:  # noqa: BLE001 - cleaning up after an abandoned call
                pass

    worker = threading.Thread(target=run, name='dask-deadline', daemon=True)
    worker.start()
    worker.join(timeout_s)
    with lock:
        if worker.is_alive() and 'value' not in box:
            box['abandoned'] = True
            raise DaskUnavailable(f'{what}: no answer within {timeout_s:g} s')
    worker.join()  # it has its value (or error) and is ending
    if 'error' in box:
        exc = box['error']
        raise DaskUnavailable(f'{what}: {type(exc).__name__}: {first_line(exc)}') from None
    return box['value']


async def _identity(address: str, timeout_s: float, security: Any = None) -> dict:
    from distributed.comm import connect

    args = {} if security is None else security.get_connection_args('client')
    comm = await connect(address, timeout=timeout_s, **args)
    try:
        await comm.write({'op': 'identity', 'reply': True})
        reply = await comm.read()
    finally:
        comm.abort()
    if not isinstance(reply, dict) or reply.get('type') != 'Scheduler':
        raise DaskUnavailable(f'it answered as no Dask scheduler does ({str(reply)[:60]!r})')
    return reply


def _probe(address: str, timeout_s: float, security: Any = None) -> None:
    """Ask the scheduler at ``address`` who it is, within ``timeout_s``; DaskUnavailable."""
    def ask() -> dict:
        return asyncio.run(asyncio.wait_for(_identity(address, timeout_s, security),
                                            timeout_s))

    with_deadline(ask, timeout_s + 1.0, f'the Dask scheduler at {address}')


def open_client(address: str, timeout_s: float, security: Any = None) -> Any:
    """A :class:`distributed.Client` of the scheduler at ``address``, reached within
    ``timeout_s`` (see the module's first point), over TLS with ``security`` (a
    :class:`distributed.security.Security`, e.g. :meth:`TlsFiles.security`).

    Raises
    ------
    DaskUnavailable
        A malformed address, a timeout outside ``MIN_TIMEOUT_S..MAX_TIMEOUT_S``, or a
        scheduler that cannot be reached or does not answer in time (one line each).
    """
    problem = scheduler_address_problem(address)
    if problem is not None:
        raise DaskUnavailable(f'{address!r}: {problem}')
    if not MIN_TIMEOUT_S <= timeout_s <= MAX_TIMEOUT_S:  # NaN too
        raise DaskUnavailable(f'timeout {timeout_s!r} s, expected {MIN_TIMEOUT_S:g} to '
                              f'{MAX_TIMEOUT_S:g} s')
    try:
        _probe(address, timeout_s, security)
    except DaskUnavailable as exc:
        raise DaskUnavailable(f'cannot reach the Dask scheduler at {address} within '
                              f'{timeout_s:g} s ({str(exc).split(": ", 1)[-1]})') from None
    from distributed import Client

    return with_deadline(lambda: Client(address, timeout=timeout_s, set_as_default=False,
                                        security=security),
                         timeout_s + 1.0, f'connecting to the Dask scheduler at {address}',
                         on_late=lambda client: client.close())


# ------------------------------------------------------------------ forecasts ----------

#: On a worker: the payloads it was given, by key (each a forecast and what goes with it).
_PAYLOADS: dict[str, Any] = {}
#: What each worker built from a payload once (the fleet's engine, ...), by key.
_BUILT: dict[str, Any] = {}
_LOCK = threading.Lock()
_plugin_class: type | None = None


def _plugin_name(key: str) -> str:
    return f'interval_planner-forecast-{key}'


def _forecast_plugin_class() -> type:
    """The worker plugin that hands a payload to each worker (made on first use, so that
    this module imports without Dask)."""
    global _plugin_class
    if _plugin_class is None:
        from distributed.diagnostics.plugin import WorkerPlugin

        class ForecastPlugin(WorkerPlugin):
            """Holds one payload; each worker, also one that joins later, keeps it under its
            key until the plugin is unregistered."""

            def __init__(self, key: str, payload: Any):
                self.key = key
                self.payload = payload
                self.name = _plugin_name(key)

            def setup(self, worker: Any) -> None:
                with _LOCK:
                    _PAYLOADS[self.key] = self.payload

            def teardown(self, worker: Any) -> None:
                with _LOCK:
                    _PAYLOADS.pop(self.key, None)
                    _BUILT.pop(self.key, None)

        ForecastPlugin.__module__ = __name__
        ForecastPlugin.__qualname__ = '_ForecastPlugin'
        _plugin_class = ForecastPlugin
    return _plugin_class


def __getattr__(name: str) -> Any:  # workers unpickle the plugin class by this name
    if name == '_ForecastPlugin':
        return _forecast_plugin_class()
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')


def cancel(future: Any) -> None:
    """Cancel a Dask future (a cluster that is gone has nothing to cancel: no error)."""
    try:
        future.cancel()
    except Exception:  # noqa: BLE001 - a cluster that is gone has nothing to cancel
        pass


def send_forecast(client: Any, key: str, payload: Any, timeout_s: float) -> None:
    """Give ``payload`` to every worker of ``client``'s cluster under ``key``, now and to
    each worker that joins later; DaskUnavailable if the cluster does not take it in time."""
    plugin = _forecast_plugin_class()(key, payload)
    with_deadline(lambda: client.register_plugin(plugin, name=plugin.name), timeout_s,
                  f'sending forecast {key} to the Dask workers',
                  on_late=lambda _: client.unregister_worker_plugin(plugin.name))


def drop_forecast(client: Any, key: str, timeout_s: float) -> None:
    """Remove forecast ``key`` from the workers (a cluster that is gone: nothing to do)."""
    try:
        with_deadline(lambda: client.unregister_worker_plugin(_plugin_name(key)), timeout_s,
                      f'removing forecast {key} from the Dask workers')
    except DaskUnavailable:
        pass


def worker_payload(key: str, build: Callable[[Any], T] | None = None) -> Any:
    """On a worker: the payload sent under ``key``, or, with ``build``, what ``build(payload)``
    made of it (once per worker and key).

    Raises
    ------
    DaskUnavailable
        No such forecast on this worker.
    """
    with _LOCK:
        payload = _PAYLOADS.get(key)
        if payload is None:
            raise DaskUnavailable(f'forecast {key} was not sent to this worker')
        if build is None:
            return payload
        built = _BUILT.get(key)
        if built is None:
            built = _BUILT[key] = build(payload)
        return built
