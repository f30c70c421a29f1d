"""ROS 2 helpers shared by the pipeline's nodes: topic QoS, parameters, diagnostics, main().

Only node modules import this file; the algorithm packages never do.
"""

from __future__ import annotations

import difflib
import os
import signal
import sys
import threading
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

from ros_common.params import help_lines

__all__ = ['LATCHED_QOS', 'LATCHED_SUB_QOS', 'REQUEST_QOS', 'RESULT_QOS', 'Diagnostics',
           'local_ros_env', 'node_help', 'refuse_unknown_overrides', 'run_nodes']


def _reliable(depth: int, latched: bool) -> QoSProfile:
    return QoSProfile(depth=depth, history=QoSHistoryPolicy.KEEP_LAST,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=(QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else QoSDurabilityPolicy.VOLATILE))


#: Grids (/wind/ensemble, /wind/intervals) and the paths: the last one reaches late joiners.
LATCHED_QOS = _reliable(1, latched=True)
#: Subscriptions of the latched topics: latched too, and a queue that keeps a burst of new
#: forecasts while the node is busy (each forecast must be processed, in order).
LATCHED_SUB_QOS = _reliable(10, latched=True)
#: /plan/request: every request counts, none is replayed to a late planner.
REQUEST_QOS = _reliable(1000, latched=False)
#: /plan/result: reliable, and the last results reach a late subscriber.
RESULT_QOS = _reliable(100, latched=True)
#: /diagnostics, as diagnostic_updater publishes it.
DIAGNOSTICS_QOS = _reliable(10, latched=False)


def refuse_unknown_overrides(nodes: Sequence[Node]) -> None:
    """Raise ParameterException for an override that no node of the process declared.

    rclpy ignores such overrides silently; a misspelt ``-p fanot:=10`` would then run with
    the default. The check is per process, not per node: in the one-process pipeline a
    ``-p fanout:=10`` meant for the planner reaches every node.
    """
    declared = set().union(*(set(n._parameters) for n in nodes))
    overrides = set().union(*(set(n._parameter_overrides) for n in nodes))
    unknown = sorted(overrides - declared)
    if unknown:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, declared, n=1)
            hints.append(f"'{name}'" + (f" (did you mean '{close[0]}'?)" if close else ''))
        raise ParameterException(
            f"unknown parameter {', '.join(hints)}; known: {', '.join(sorted(declared))}",
            unknown)


class Diagnostics:
    """Publishes a node's health on /diagnostics: on every event and once a second.

    ``report(level, message, **values)`` replaces the current status; the timer repeats it,
    as diagnostic_updater does, so a monitor that starts late still sees it.
    """

    OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

    def __init__(self, node: Node, period_s: float = 1.0):
        self._node = node
        self._pub = node.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self._status = DiagnosticStatus(level=self.OK, name=node.get_name(),
                                        message='starting', hardware_id=node.get_name())
        self.counts = {'received': 0, 'published': 0, 'rejected': 0}
        self._timer = node.create_timer(period_s, self._publish)

    def report(self, level: bytes, message: str, **values: object) -> None:
        """Set and publish the status; ERROR and WARN go to the log as well."""
        logger = self._node.get_logger()
        if level == self.ERROR:
            logger.error(message)
        elif level == self.WARN:
            logger.warning(message)
        else:
            logger.info(message)
        self._status = DiagnosticStatus(
            level=level, name=self._node.get_name(), message=message[:2000],
            hardware_id=self._node.get_name(),
            values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()])
        self._publish()

    def rejected(self, what: str, error: Exception, **values: object) -> None:
        """A malformed input: count it, log it, report it; the node goes on."""
        self.counts['rejected'] += 1
        self.report(self.ERROR, f'rejected {what}: {error}', **values)

    def republish(self) -> None:
        """Publish the current status again (for a monitor that matched late)."""
        self._publish()

    def _publish(self):
        status = DiagnosticStatus(level=self._status.level, name=self._status.name,
                                  message=self._status.message,
                                  hardware_id=self._status.hardware_id,
                                  values=list(self._status.values) + [
                                      KeyValue(key=k, value=str(v))
                                      for k, v in self.counts.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)


def run_nodes(factories: Sequence[Callable[[], Node]], args: list[str] | None = None) -> int:
    """The main() of one or several nodes in one process (one executor).

    ``-h`` or ``--help`` (outside ``--ros-args``) prints the usage and every node's parameters
    and returns 0 before anything starts; any other argument that is not a ROS argument is
    refused with the usage (2). Returns 0 on SIGINT or external shutdown, 2 when a parameter
    override is invalid (with a one-line message naming it, no traceback).
    """
    argv = list(sys.argv if args is None else args)
    extra = _non_ros_args(argv)
    if {'-h', '--help'} & set(extra):
        sys.stdout.write(node_help(factories, argv[0] if argv else ''))
        return 0
    if extra:
        sys.stderr.write(_usage(factories, argv[0] if argv else '')
                         + f'error: unrecognized arguments: {" ".join(extra)} (parameters are '
                         'set with --ros-args -p NAME:=VALUE; see --help)\n')
        return 2
    starting = threading.Event()
    restore = _stop_start_up_on_sigterm(starting)
    rclpy.init(args=args)
    nodes = []
    executor = SingleThreadedExecutor()
    try:
        starting.set()
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        starting.clear()
        refuse_unknown_overrides(nodes)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterException as exc:
        sys.stderr.write(f'error: invalid parameter: {exc}\n')
        return 2
    finally:
        try:
            for node in nodes:
                executor.remove_node(node)
                node.destroy_node()
        finally:  # a node that ends the process (SystemExit) still gets rclpy shut down
            executor.shutdown()
            rclpy.try_shutdown()
            restore()
    return 0


def _stop_start_up_on_sigterm(starting: threading.Event) -> Callable[[], None]:
    """Make SIGTERM stop a node while it is being built, as SIGINT does (a node waiting on a
    Dask scheduler, say): rclpy's own handler shuts the context down and then calls this
    Python one, which raises KeyboardInterrupt while ``starting`` is set. Returns what puts
    the previous handler back. In a thread other than the main one (tests), nothing."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGTERM)

    def on_sigterm(signum: int, frame: Any) -> None:
        if starting.is_set():
            raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_sigterm)

    def restore() -> None:
        if previous is not None:  # None: set outside Python, left to whoever set it
            signal.signal(signal.SIGTERM, previous)
    return restore


def _non_ros_args(argv: list[str]) -> list[str]:
    """The arguments after the program name that are not ROS arguments."""
    from rclpy.utilities import remove_ros_args

    try:
        return remove_ros_args(argv)[1:]
    except Exception:  # noqa: BLE001 - malformed ROS arguments: rclpy.init reports them
        return []


def _prog(factories, argv0: str) -> str:
    name = os.path.basename(argv0 or '')
    if not name or name.endswith('.py'):
        return f'python -m {factories[0].__module__}' if factories else 'python -m ...'
    return name


def _usage(factories, argv0: str) -> str:
    return f'usage: {_prog(factories, argv0)} [-h] [--ros-args -p NAME:=VALUE ...]\n'


def node_help(factories: Sequence[Callable[[], Node]], argv0: str = '') -> str:
    """The ``--help`` text of ``run_nodes(factories)``: usage and each node's parameters.

    The parameters are each node class's ``PARAMETERS`` table (:mod:`ros_common.params`),
    its name ``NODE_NAME``: nothing is started.
    """
    lines = [_usage(factories, argv0).rstrip('\n'), '']
    module = sys.modules.get(factories[0].__module__) if factories else None
    doc = (module.__doc__ or '').strip().split('\n')[0] if module else ''
    if doc:
        lines += [doc, '']
    lines += ['Parameters are set at start-up with --ros-args -p NAME:=VALUE (or --params-file',
              'FILE) and described in docs/ground-station.md ("Node parameters", "Recording',
              'and replay"); a running node lists them with `ros2 param describe NODE NAME`.']
    if len(factories) > 1:
        lines += ['All nodes run in this one process; a -p reaches every node that declares '
                  'the name.']
    for factory in factories:
        name = getattr(factory, 'NODE_NAME', None) or factory.__name__
        table = getattr(factory, 'PARAMETERS', None)
        lines += ['', f'node {name} ({factory.__module__}.{factory.__name__}) parameters:']
        lines += (help_lines(table) if table is not None
                  else ['  (not listed here: see docs/ground-station.md, "Node parameters")'])
    return '\n'.join(lines) + '\n'


def local_ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment for ROS processes that tests and demos start: loopback-only discovery,
    their own domain, and the fast-discovery Fast DDS profile (unless one is set already)."""
    env = dict(os.environ if base is None else base)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; it would override the range
    profile = resources.files('ros_common').joinpath('config', 'fastdds_fast_discovery.xml')
    env.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(profile))
    return env
