"""Node parameters as data: one table per node gives its declarations, ``--help`` and docs.

A node lists its parameters in a module-level tuple of :class:`Param` (name, ROS type,
default, description with the unit in brackets, range, read-only, allowed strings, a check)
and declares them with ``declare_all(node, TABLE)``; ``ros.run_nodes`` prints
:func:`help_lines` of the node class's ``PARAMETERS`` for ``--help`` without starting
anything, and :func:`markdown_table` writes the documentation's table
(``python -m ros_common.params MODULE:TABLE`` prints it, e.g.
``wind_ingest.node:PARAMETERS``). Nothing here imports rclpy until a node declares: a table
is plain data that pure modules may hold.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
import textwrap
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
    from rclpy.node import Node
    from rclpy.parameter import Parameter

__all__ = ['Param', 'declare_all', 'help_lines', 'markdown_table', 'ros_type']

#: ROS type name (as ``ros2 param describe`` and --help write it) -> Python element type.
_TYPES: dict[str, type] = {'bool': bool, 'integer': int, 'double': float, 'string': str}


@dataclass(frozen=True)
class Param:
    """One ROS parameter of a node."""

    #: The ROS name.
    name: str
    #: 'bool', 'integer', 'double', 'string', or one of them + '[]' (an array).
    type: str
    #: The default, of that type (an array as a tuple or list).
    default: Any
    #: What it does, with its unit in brackets (``[s]``); one sentence or more.
    description: str
    #: Inclusive (low, high) of an integer or double; rclpy refuses values outside it, at
    #: start (the node does not start) and at run time.
    range: tuple[float, float] | None = None
    #: Set at start only: rclpy refuses a run-time set, with the reason.
    read_only: bool = False
    #: The allowed values of a string (checked at start and at run time).
    choices: tuple[str, ...] | None = None
    #: Why a value is refused (None: accepted), at start and at run time.
    check: Callable[[Any], str | None] | None = None

    def __post_init__(self):
        problem = self._problem()
        if problem is not None:
            raise ValueError(f'parameter {self.name!r}: {problem}')
        if isinstance(self.default, list):
            object.__setattr__(self, 'default', tuple(self.default))

    def _problem(self) -> str | None:  # noqa: PLR0911 - one rule per line
        element = _TYPES.get(self.type.removesuffix('[]'))
        if element is None:
            return f'type {self.type!r}, expected one of {", ".join(_TYPES)} (or an array)'
        values = self.default if self.type.endswith('[]') else (self.default,)
        if not isinstance(values, (tuple, list)) or not values or not all(
                type(v) is element for v in values):
            return f'default {self.default!r} is no {self.type}'
        if self.range is not None:
            if self.type not in ('integer', 'double'):
                return 'a range needs an integer or a double'
            low, high = self.range
            if self.type == 'integer' and not all(type(v) is int for v in self.range):
                return f'range {self.range!r} of an integer needs integer bounds'
            if not low <= self.default <= high:
                return f'default {self.default!r} outside {low}..{high}'
        if self.type == 'double' and not math.isfinite(self.default):
            return f'default {self.default!r} is not finite'
        if self.choices is not None:
            if self.type != 'string':
                return 'choices need a string'
            if self.default not in self.choices:
                return f'default {self.default!r} is not one of {", ".join(self.choices)}'
        refused = self.check(self.default) if self.check is not None else None
        return f'default {self.default!r}: {refused}' if refused is not None else None

    @property
    def ros_default(self) -> Any:
        """The default as rclpy takes it (an array as a list)."""
        return list(self.default) if self.type.endswith('[]') else self.default

    def refusal(self, value: Any) -> str | None:
        """Why ``value`` is refused beyond what the descriptor says (choices, check)."""
        if self.choices is not None and value not in self.choices:
            return f'{self.name} {value!r}, expected one of {", ".join(self.choices)}'
        return self.check(value) if self.check is not None else None

    def descriptor(self) -> ParameterDescriptor:
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

        descriptor = ParameterDescriptor(description=self.description,
                                         read_only=self.read_only)
        if self.choices is not None:
            descriptor.additional_constraints = f'one of: {", ".join(self.choices)}'
        if self.range is not None:
            low, high = self.range
            if self.type == 'double':
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=0.0)]
            else:
                descriptor.integer_range = [IntegerRange(from_value=int(low),
                                                         to_value=int(high), step=1)]
        return descriptor

    def notes(self) -> list[str]:
        """The type, default and constraints, as --help shows them."""
        notes = [self.type, f'default {self.ros_default!r}']
        if self.range is not None:
            notes.append(f'range {self.range[0]}..{self.range[1]}')
        if self.choices is not None:
            notes.append(f'one of {", ".join(self.choices)}')
        if self.read_only:
            notes.append('read-only')
        return notes


def ros_type(python_type: type) -> str:
    """The ROS type name of a scalar Python type (``float`` -> 'double')."""
    return {v: k for k, v in _TYPES.items()}[python_type]


def declare_all(node: Node, table: Iterable[Param]) -> dict[str, Any]:
    """Declare every parameter of ``table`` on ``node``; return their start values by name.

    A start value outside a range, or refused by ``choices`` or ``check``, raises
    ParameterException (``ros.run_nodes`` ends the node with one line, exit 2); a run-time
    set that ``choices`` or ``check`` refuse is answered unsuccessful with the reason.
    """
    from rclpy.exceptions import ParameterException

    table = tuple(table)
    values = {}
    for param in table:
        value = node.declare_parameter(param.name, param.ros_default, param.descriptor()).value
        if param.choices is not None and value not in param.choices:
            raise ParameterException(f"parameter '{param.name}' is {value!r}, expected one of "
                                     f'{", ".join(param.choices)}', [param.name])
        problem = param.refusal(value)
        if problem is not None:
            raise ParameterException(problem, [param.name])
        values[param.name] = value
    guarded = {p.name: p for p in table if p.choices is not None or p.check is not None}
    if guarded:
        node.add_on_set_parameters_callback(_guard(guarded))
    return values


def _guard(guarded: dict[str, Param]) -> Callable[[list[Parameter]], SetParametersResult]:
    from rcl_interfaces.msg import SetParametersResult

    def check(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            problem = guarded[p.name].refusal(p.value) if p.name in guarded else None
            if problem is not None:
                return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    return check


def help_lines(table: Sequence[Param], width: int = 99) -> list[str]:
    """One entry per parameter, ``  name (type, default ..., range ..): description``."""
    lines = []
    for param in table:
        head = f'  {param.name} ({", ".join(param.notes())}): '
        lines += textwrap.wrap(head + param.description, width=width,
                               subsequent_indent='      ', break_on_hyphens=False)
    return lines


def markdown_table(table: Sequence[Param]) -> str:
    """The documentation's table of ``table``: one row per parameter."""
    lines = ['| parameter | type | default | range / values | read-only | meaning |',
             '|---|---|---|---|---|---|']
    for p in table:
        if p.range is not None:
            bounds = f'{_number(p.range[0])} .. {_number(p.range[1])}'
        else:
            bounds = ', '.join(f'`{c}`' for c in p.choices or ())
        default = (f'`{p.ros_default!r}`' if p.type.startswith('string')
                   else str(p.ros_default).lower() if p.type == 'bool' else p.ros_default)
        lines.append(f'| `{p.name}` | {p.type} | {default} | {bounds} | '
                     f'{"yes" if p.read_only else ""} | {p.description} |')
    return '\n'.join(lines)


def _number(value: float) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m ros_common.params', allow_abbrev=False,
                                     description='Print parameter tables as markdown.')
    parser.add_argument('tables', nargs='+', metavar='MODULE:TABLE',
                        help='e.g. interval_planner.node_params:OTHER_PARAMETERS')
    args = parser.parse_args(argv)
    for spec in args.tables:
        module, _, name = spec.partition(':')
        print(markdown_table(getattr(importlib.import_module(module), name or 'PARAMETERS')))
    return 0


if __name__ == '__main__':
    sys.exit(main())
