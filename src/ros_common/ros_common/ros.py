"""ROS 2 helpers shared by the pipeline's nodes: topic QoS, parameters, diagnostics, main().

Only node modules import this file; the algorithm packages never do.
"""

from __future__ import annotations

import difflib
import os
import sys
from collections.abc import Callable, Collection, Mapping, Sequence
from importlib import resources
from typing import TYPE_CHECKING, Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy

if TYPE_CHECKING:  # a typing-only alias of rclpy: bool, int, float, str or a list of one
    from rclpy.parameter import AllowableParameterValue

__all__ = ['LATCHED_QOS', 'LATCHED_SUB_QOS', 'REQUEST_QOS', 'RESULT_QOS', 'Diagnostics',
           'choices_guard', 'declare', 'local_ros_env', 'refuse_unknown_overrides',
           'run_nodes']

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


def declare(node: Node, name: str, default: AllowableParameterValue, description: str, *,
            range_: tuple[float, float] | None = None, step: float | None = None,
            read_only: bool = False,
            choices: Collection[str] | None = None) -> AllowableParameterValue:
    """Declare a parameter with a descriptor; return its value.

    ``range_`` is (low, high), inclusive; ``choices`` lists the allowed strings (checked here,
    since ROS descriptors cannot express them). A value out of range raises at start-up.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if choices is not None:
        descriptor.additional_constraints = f'one of: {", ".join(choices)}'
    if range_ is not None:
        low, high = range_
        if isinstance(default, float):
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=float(step or 0.0))]
        else:
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=int(step or 1))]
    value = node.declare_parameter(name, default, descriptor).value
    if choices is not None and value not in choices:
        raise ParameterException(f"parameter '{name}' is {value!r}, expected one of "
                                 f"{', '.join(choices)}", [name])
    return value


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


def choices_guard(choices: Mapping[str, Collection[str]]
                  ) -> Callable[[list[Parameter]], SetParametersResult]:
    """An on-set-parameters callback that refuses string values outside ``choices[name]``."""

    def check(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            allowed = choices.get(p.name)
            if allowed is not None and p.value not in allowed:
                return SetParametersResult(
                    successful=False,
                    reason=f'{p.name} {p.value!r}, expected one of {", ".join(allowed)}')
        return SetParametersResult(successful=True)

    return check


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
    rclpy.init(args=args)
    nodes = []
    executor = SingleThreadedExecutor()
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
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
    return 0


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

    Parameters are read from the source of each node class (its ``declare(...)`` and
    ``declare_parameter(...)`` calls), so nothing is started and nothing is imported that the
    executable has not imported already.
    """
    import textwrap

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
        name, params = _declared(factory)
        lines += ['', f'node {name or factory.__name__} ({factory.__module__}.'
                      f'{factory.__name__}) parameters:']
        if params is None:
            lines.append('  (not readable here: see docs/ground-station.md, "Node parameters")')
            continue
        for pname, kind, default, description, notes in params:
            head = f'  {pname} ({", ".join([*kind, f"default {default}", *notes])}): '
            lines += textwrap.wrap(head + description, width=99, subsequent_indent='      ',
                                   break_on_hyphens=False)
    return '\n'.join(lines) + '\n'


class _Unknown(Exception):
    """An expression of a node's source that the help text cannot evaluate."""


def _declared(factory):
    """(node name, [(name, type, default, description, notes)]) from a node class's source.

    Its ``__init__`` is walked, not run: assignments, ``for`` loops and ``if`` tests over
    constants, module-level names and dataclass instances are followed, so that
    ``for s in SETTINGS: declare(self, s.name, ...)`` lists every setting. The parameters are
    None where the source cannot be read.
    """
    import ast
    import dataclasses
    import inspect
    import operator
    import textwrap

    try:
        source = textwrap.dedent(inspect.getsource(factory))
        tree = ast.parse(source)
    except (OSError, TypeError, SyntaxError):
        return None, None
    module = sys.modules.get(factory.__module__)
    scope = dict(vars(module)) if module else {}
    ops: dict[type, Callable[..., Any]] = {
           ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod,
           ast.Pow: operator.pow, ast.LShift: operator.lshift, ast.RShift: operator.rshift,
           ast.USub: operator.neg, ast.UAdd: operator.pos, ast.Not: operator.not_,
           ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt,
           ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
           ast.In: lambda a, b: a in b, ast.NotIn: lambda a, b: a not in b,
           ast.Is: operator.is_, ast.IsNot: operator.is_not}

    def ev(node, local):  # noqa: PLR0911 - one case per node type
        if isinstance(node, ast.Constant):
            return node.value
        if isinstance(node, ast.Name):
            if node.id in local:
                return local[node.id]
            if node.id in scope:
                return scope[node.id]
            raise _Unknown(node.id)
        if isinstance(node, ast.Attribute):
            obj = ev(node.value, local)
            if isinstance(obj, type(sys)) or dataclasses.is_dataclass(obj) or isinstance(
                    obj, type):
                return getattr(obj, node.attr)
            raise _Unknown(node.attr)
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            items = [ev(e, local) for e in node.elts]
            return {ast.Tuple: tuple, ast.List: list, ast.Set: set}[type(node)](items)
        if isinstance(node, ast.BinOp) and type(node.op) in ops:
            return ops[type(node.op)](ev(node.left, local), ev(node.right, local))
        if isinstance(node, ast.UnaryOp) and type(node.op) in ops:
            return ops[type(node.op)](ev(node.operand, local))
        if isinstance(node, ast.BoolOp):
            values = [ev(v, local) for v in node.values]
            return all(values) if isinstance(node.op, ast.And) else any(values)
        if isinstance(node, ast.Compare) and all(type(o) in ops for o in node.ops):
            left, result = ev(node.left, local), True
            for op, right_node in zip(node.ops, node.comparators, strict=True):
                right = ev(right_node, local)
                result, left = result and ops[type(op)](left, right), right
            return result
        if isinstance(node, ast.IfExp):
            return ev(node.body if ev(node.test, local) else node.orelse, local)
        if isinstance(node, ast.JoinedStr):
            return ''.join(str(ev(v, local)) for v in node.values)
        if isinstance(node, ast.FormattedValue):
            spec = ev(node.format_spec, local) if node.format_spec else ''
            value = ev(node.value, local)
            convert: dict[int, Callable[[Any], Any]] = {ord('r'): repr, ord('s'): str,
                                                          ord('a'): ascii}
            value = convert.get(node.conversion, lambda v: v)(value)
            return format(value, spec)
        if isinstance(node, ast.Call) and not node.args and not node.keywords:
            cls = ev(node.func, local)
            if isinstance(cls, type) and dataclasses.is_dataclass(cls):
                return cls()  # a dataclass of defaults: what the node reads them from
        raise _Unknown(ast.dump(node)[:40])

    def shown(node, local):
        try:
            return True, ev(node, local)
        except Exception:  # noqa: BLE001 - anything not evaluable is shown as source
            return False, ast.get_source_segment(source, node)

    node_name, params, seen = None, [], set()

    def declared(call, local):
        nonlocal node_name
        func = call.func
        called = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', '')
        keywords = {k.arg: k.value for k in call.keywords}
        if called == '__init__' and node_name is None and call.args:
            known, name = shown(call.args[0], local)
            node_name = name if known and isinstance(name, str) else None
            return
        if called == 'declare' and len(call.args) >= 4:
            name_node, default_node, description_node = call.args[1:4]
        elif called == 'declare_parameter' and call.args:
            name_node = call.args[0]
            default_node = call.args[1] if len(call.args) > 1 else ast.Constant(None)
            description_node = ast.Constant('')
        else:
            return
        known, pname = shown(name_node, local)
        if not known or not isinstance(pname, str) or pname in seen:
            return
        seen.add(pname)
        known, default = shown(default_node, local)
        kind = [_ros_type(default)] if known else []
        _, description = shown(description_node, local)
        notes = []
        for key, label in (('range_', 'range'), ('choices', 'one of')):
            if key in keywords:
                known, v = shown(keywords[key], local)
                if known and v is None:
                    continue
                if known and key == 'range_' and isinstance(v, (tuple, list)) and len(v) == 2:
                    v = f'{v[0]}..{v[1]}'
                elif known and isinstance(v, (tuple, list, set, frozenset)):
                    v = ', '.join(map(str, v))
                notes.append(f'{label} {v}')
        if 'read_only' in keywords and shown(keywords['read_only'], local) == (True, True):
            notes.append('read-only')
        params.append((pname, kind, repr(default) if known else default,
                       str(description), notes))

    def walk(statements, local):
        for st in statements:
            try:
                if isinstance(st, ast.For) and isinstance(st.target, ast.Name):
                    for item in ev(st.iter, local):
                        walk(st.body, {**local, st.target.id: item})
                    continue
                if isinstance(st, ast.If):
                    walk(st.body if ev(st.test, local) else st.orelse, local)
                    continue
            except Exception:  # noqa: BLE001 - not evaluable: the body is read as it stands
                pass
            if (isinstance(st, ast.Assign) and len(st.targets) == 1
                    and isinstance(st.targets[0], ast.Name)):
                known, v = shown(st.value, local)
                if known:
                    local[st.targets[0].id] = v
            for call in sorted((n for n in ast.walk(st) if isinstance(n, ast.Call)),
                               key=lambda n: (n.lineno, n.col_offset)):
                declared(call, local)

    classdef = tree.body[0] if tree.body and isinstance(tree.body[0], ast.ClassDef) else None
    methods = [m for m in (classdef.body if classdef else [])
               if isinstance(m, ast.FunctionDef)]
    for method in sorted(methods, key=lambda m: m.name != '__init__'):
        walk(method.body, {})
    return node_name, params


def _ros_type(value) -> str:
    names = {bool: 'bool', int: 'integer', float: 'double', str: 'string', bytes: 'byte[]'}
    if isinstance(value, (list, tuple)):
        inner = {names.get(type(v), '?') for v in value}
        return f'{inner.pop()}[]' if len(inner) == 1 else 'array'
    return names.get(type(value), type(value).__name__)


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
