"""The planner's settings, declared once: name, type, default, range, unit and help.

Everything else is derived from :data:`SETTINGS`: the fields and checks of
:class:`~interval_planner.planner.PlannerConfig`, the planner node's ROS parameters, the
command line's options, the bounds in the PlanRequest schema (checked by a test, rewritten by
``python -m interval_planner.settings --write-schema``) and the table of docs/ground-station.md
(``python -m interval_planner.settings --markdown``).

A setting is stated in its *edge* unit, the one an operator types (``tas_kt``: knots); the
planner works in SI (``tas_mps``), ``si_per_unit`` converts.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from wind_ingest.units import MPS_PER_KT

__all__ = ['MPS_PER_KT', 'SETTINGS', 'Setting', 'add_cli_options', 'add_method_options',
           'config_kwargs', 'quantifier_values',
           'markdown_table', 'schema_bounds']


#: Ground-speed models (the kernels' codes are in ``planner.GROUND_SPEED_MODELS``).
GROUND_SPEED_NAMES = ('paper', 'triangle')


@dataclass(frozen=True)
class Setting:
    """One planner setting."""

    #: Name at the edges: ROS parameter, CLI option (``--`` + dashes), docs.
    name: str
    #: The :class:`PlannerConfig` field, in SI.
    field: str
    #: ``float``, ``int`` or ``str``.
    type: type
    #: Default, in the edge unit.
    default: float | int | str
    help: str
    #: Edge unit as written in help texts ('' for none).
    unit: str = ''
    #: Inclusive bounds in the edge unit, or None.
    range: tuple[float, float] | None = None
    #: Allowed values of a string setting.
    choices: tuple[str, ...] | None = None
    #: Edge unit -> SI multiplier.
    si_per_unit: float = 1.0
    #: Older command-line spellings still accepted (exactly: abbreviations are not).
    cli_aliases: tuple[str, ...] = ()

    @property
    def cli_option(self) -> str:
        return '--' + self.name.replace('_', '-')

    # A setting's value is of its ``type`` (float, int or str), known at run time only, so
    # the values below are Any: PlannerConfig's fields and the CLI state the static type.
    @property
    def default_si(self) -> Any:
        return self.to_si(self.default)

    @property
    def range_si(self) -> tuple[float, float] | None:
        if self.range is None:
            return None
        return (self.range[0] * self.si_per_unit, self.range[1] * self.si_per_unit)

    def to_si(self, value: Any) -> Any:
        return value * self.si_per_unit if self.si_per_unit != 1.0 else value

    def from_si(self, value: Any) -> Any:
        return value / self.si_per_unit if self.si_per_unit != 1.0 else value

    def check_si(self, value: Any) -> str | None:
        """Why ``value`` (SI) is not allowed, or None."""
        where = f'{self.field}={value!r}'
        if self.type is str:
            assert self.choices is not None
            if value not in self.choices:
                return f'{where}, expected one of {", ".join(self.choices)}'
            return None
        if self.type is int and (isinstance(value, bool) or not _is_int(value)):
            return f'{where}, expected an integer'
        if self.type is float and (isinstance(value, bool) or not _is_number(value)):
            return f'{where}, expected a number'
        if not math.isfinite(value):
            return f'{where}, expected a finite number'
        where = f'{self.field}={value:.6g}'
        edge = self.from_si(value)
        assert self.range is not None
        low, high = self.range
        slack = 1e-9 * max(abs(low), abs(high))  # the SI -> edge round trip's last bits
        if not low - slack <= edge <= high + slack:
            unit = f' {self.unit}' if self.unit else ''
            shown = f' ({edge:g}{unit})' if self.si_per_unit != 1.0 else ''
            return f'{where}{shown}, expected {low:g} .. {high:g}{unit}'
        return None


def _is_int(value) -> bool:
    try:
        return int(value) == value and not isinstance(value, float)
    except (TypeError, ValueError):
        return False


def _is_number(value) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, str)


SETTINGS: tuple[Setting, ...] = (
    Setting('tas_kt', 'tas_mps', float, 400.0, 'true airspeed', unit='kt',
            range=(50.0, 770.0), si_per_unit=MPS_PER_KT),
    Setting('fanout', 'fanout', int, 20,
            'fan-out K: rows reachable per column step, each side', range=(1, 400)),
    Setting('dlat_deg', 'dlat_deg', float, 0.05, 'planning grid row step', unit='deg',
            range=(0.001, 5.0), cli_aliases=('--dlat',)),
    Setting('dlon_deg', 'dlon_deg', float, 0.25, 'planning grid column step', unit='deg',
            range=(0.01, 10.0), cli_aliases=('--dlon',)),
    Setting('ground_speed', 'ground_speed', str, 'paper',
            "ground-speed model: 'paper' (TAS + tailwind, eq. 6) or 'triangle' (wind "
            'triangle, with crosswind)', choices=GROUND_SPEED_NAMES),
    Setting('stencil_span', 'stencil_span', int, 1,
            'longest link in columns (1: the paper stencil)', range=(1, 16)),
    Setting('route_margin_deg', 'route_margin_deg', float, 10.0,
            "margin around the great circle's bounding box where a larger grid is cut to the "
            'route', unit='deg', range=(0.0, 90.0)),
    Setting('stencil_slope', 'stencil_slope', int, 4,
            'steepest multi-column link [rows per column]', range=(1, 100)),
    Setting('earth', 'earth', str, 'sphere',
            "figure of the earth for link lengths and bearings: 'sphere' (the paper's, "
            "radius 6371 km) or 'wgs84' (ellipsoid geodesics)", choices=('sphere', 'wgs84')),
)

BY_NAME = {s.name: s for s in SETTINGS}
BY_FIELD = {s.field: s for s in SETTINGS}


def config_kwargs(values: dict) -> dict:
    """PlannerConfig keyword arguments (SI) from edge-unit values keyed by setting name;
    settings missing from ``values`` are left out (the config's defaults)."""
    return {s.field: s.to_si(values[s.name]) for s in SETTINGS if s.name in values}


def add_cli_options(parser: argparse.ArgumentParser) -> None:
    """One ``--name`` option per setting (edge units), defaulting to the setting's default."""
    for s in SETTINGS:
        unit = f' [{s.unit}]' if s.unit else ''
        bounds = (f'; {s.range[0]:g} .. {s.range[1]:g}' if s.range else '')
        kwargs = {'choices': s.choices} if s.choices else {'type': s.type}
        parser.add_argument(s.cli_option, *s.cli_aliases, dest=s.name, default=s.default,
                            help=f'{s.help}{unit} (default %(default)s{bounds})', **kwargs)


def add_method_options(parser: argparse.ArgumentParser) -> None:
    """The planner settings' options and the interval method's (``--quantifier`` and one
    option per parameter of the quantifier registry, e.g. ``--c``): what every command that
    quantifies and plans takes (:func:`quantifier_values` reads them back)."""
    from grey_quant.quantify import (
        DEFAULT_QUANTIFIER,
        QUANTIFIERS,
        quantifier_help,
        quantifier_parameters,
    )

    add_cli_options(parser)
    parser.add_argument('--quantifier', choices=QUANTIFIERS, default=DEFAULT_QUANTIFIER,
                        help=f'interval method: {quantifier_help()} (default %(default)s)')
    for q in quantifier_parameters():
        low, high = q.range
        parser.add_argument(f'--{q.name}', type=float, default=q.default,
                            help=f'{q.description} {low:g}..{high:g} (default %(default)s)')


def quantifier_values(args: argparse.Namespace) -> dict[str, float]:
    """The quantifier parameters given by :func:`add_method_options`' options."""
    from grey_quant.quantify import quantifier_parameters

    return {q.name: getattr(args, q.name) for q in quantifier_parameters()}


def schema_bounds() -> dict:
    """The PlanRequest schema properties that these settings define (SI)."""
    tas, gs = BY_NAME['tas_kt'], BY_NAME['ground_speed']
    assert tas.range is not None and tas.range_si is not None and gs.choices is not None
    low, high = tas.range_si
    return {
        'tas_mps': {'description': f'True airspeed [m/s] ({tas.range[0]:g} .. '
                                   f'{tas.range[1]:g} kt).',
                    'type': 'number', 'minimum': _round_out(low, -1),
                    'maximum': _round_out(high, +1)},
        'ground_speed': {'description': f"{gs.help[0].upper()}{gs.help[1:]}. Default: the "
                                        "planner's parameter.",
                         'enum': list(gs.choices)},
    }


def _round_out(value: float, direction: int) -> float:
    """``value`` to 6 decimals, rounded outwards so the schema never refuses an allowed one."""
    scaled = value * 1e6
    return (math.floor(scaled) if direction < 0 else math.ceil(scaled)) / 1e6


def _schema_path() -> Path:
    return Path(str(resources.files('msgs_json').joinpath('schemas',
                                                          'PlanRequest.schema.json')))


def schema_drift() -> list[str]:
    """Properties of the installed PlanRequest schema that differ from :func:`schema_bounds`."""
    props = json.loads(_schema_path().read_text(encoding='utf-8'))['properties']
    return [name for name, want in schema_bounds().items() if props.get(name) != want]


def markdown_table() -> str:
    """The table of settings in docs/ground-station.md."""
    lines = ['| setting (ROS parameter, CLI option) | type | default | range | unit | meaning |',
             '|---|---|---|---|---|---|']
    for s in SETTINGS:
        bounds = (f'{s.range[0]:g} .. {s.range[1]:g}' if s.range
                  else ', '.join(s.choices or ()))
        lines.append(f'| `{s.name}`, `{s.cli_option}` | {s.type.__name__} | '
                     f'{s.default} | {bounds} | {s.unit} | {s.help} |')
    return '\n'.join(lines)


def _schema_text(doc: dict) -> str:
    """The schema in the house layout: one line per top-level key and per property."""
    def one(value) -> str:
        return json.dumps(value, ensure_ascii=False)

    lines = []
    for key, value in doc.items():
        if key == 'properties':
            props = ',\n'.join(f'    {one(k)}: {one(v)}' for k, v in value.items())
            lines.append(f'  {one(key)}: {{\n{props}\n  }}')
        else:
            lines.append(f'  {one(key)}: {one(value)}')
    return '{\n' + ',\n'.join(lines) + '\n}\n'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m interval_planner.settings',
                                     description='The planner settings table and what '
                                     'derives from it.', allow_abbrev=False)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument('--markdown', action='store_true',
                       help='print the table of docs/ground-station.md')
    group.add_argument('--write-schema', action='store_true',
                       help='rewrite the PlanRequest schema bounds from the table')
    args = parser.parse_args(argv)
    if args.markdown:
        print(markdown_table())
        return 0
    path = _schema_path()
    doc = json.loads(path.read_text(encoding='utf-8'))
    doc['properties'].update(schema_bounds())
    text = _schema_text(doc)
    path.write_text(text, encoding='utf-8')
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
