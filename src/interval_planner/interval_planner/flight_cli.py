"""The command line's 3-D plan (``python -m interval_planner plan --aircraft A359 ...``): its
options, the request fields they give, and the forecast of several levels it reads.

A 3-D plan is asked for by any of the options here; without them ``plan`` is the 2-D plan
as before. Every value goes to the request as given and is checked by
:class:`interval_planner.flight.FlightSpec` before the forecast is read (one line naming
the value and what is expected, exit 2).

The forecast: the pressure levels of ``--levels`` (default: every level the files have u
and v at; ``--level`` alone: that one level), each quantified as the 2-D plan quantifies
its one; with ``--synthetic`` the synthetic jet at :data:`SYNTHETIC_LEVELS_HPA` (or
``--levels``), its speed falling off above and below 250 hPa, at ISA temperatures.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable, Sequence
from datetime import datetime
from typing import Any

import numpy as np

from wind_ingest import Area, SyntheticJet, WindEnsemble, synthetic_ensemble, synthetic_series

__all__ = ['FLIGHT_OPTIONS', 'SYNTHETIC_LEVELS_HPA', 'add_flight_options', 'load_stack',
           'request_fields', 'synthetic_stack', 'wants_3d']

#: The synthetic forecast's levels [hPa] (about FL300, FL340, FL390).
SYNTHETIC_LEVELS_HPA = (300.0, 250.0, 200.0)
#: The jet's level [Pa] and how fast it weakens away from it (e-folding in ln p).
_JET_LEVEL_PA = 25_000.0
_JET_DEPTH_LN_P = 0.45
#: The options of a 3-D plan, by request field (``--levels`` reads levels, it is no field).
FLIGHT_OPTIONS = {'aircraft': '--aircraft', 'mach': '--mach', 'mass_kg': '--mass-kg',
                  'objective': '--objective', 'cost_index_kg_per_min': '--cost-index',
                  'fl_min': '--fl-min', 'fl_max': '--fl-max', 'fl_step': '--fl-step',
                  'level_rule': '--level-rule'}


def _levels_type(text: str) -> list[float] | str:
    """``--levels``: the levels as :func:`wind_ingest.levels.parse_levels_hpa` reads them
    (the ingest node's and ``inspect``'s rule), descending, or ``'all'``."""
    from wind_ingest.errors import EnsembleError
    from wind_ingest.levels import ALL_LEVELS, parse_levels_hpa

    try:
        levels = parse_levels_hpa(text)
    except EnsembleError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if levels == ():
        raise argparse.ArgumentTypeError(f'levels {text!r}, expected pressure levels in hPa '
                                         f'separated by commas (e.g. 200,250,300) or '
                                         f'{ALL_LEVELS}')
    return ALL_LEVELS if levels is None else list(levels)


def _wanted_levels(args: argparse.Namespace) -> list[float] | None:
    """The levels ``--levels`` names, None for every level (``all`` or no option)."""
    return None if args.levels in (None, 'all') else list(args.levels)


def add_flight_options(p: argparse.ArgumentParser) -> None:
    """The 3-D plan's options (docs/command-line.md#3-d-plans)."""
    g = p.add_argument_group('a 3-D plan: levels, aircraft, fuel (any of these asks for it; '
                             'docs/command-line.md#3-d-plans)')
    g.add_argument('--aircraft', metavar='TYPE',
                   help='aircraft type, an ICAO designator OpenAP knows (A359, B77W, ...): '
                        'fuel from OpenAP; an unknown type is refused with the list')
    g.add_argument('--mach', type=float, metavar='M',
                   help="Mach number flown (default with --aircraft: the type's cruise "
                        'Mach; --tas-kt given instead: that TAS; not both)')
    g.add_argument('--mass-kg', type=float, metavar='KG',
                   help='initial mass [kg] (default: 0.85 of the type\'s MTOW)')
    g.add_argument('--objective', choices=('time', 'fuel', 'cost'),
                   help='minimise flight time, fuel, or fuel + cost index x time '
                        '(default time)')
    g.add_argument('--cost-index', type=float, metavar='KG_PER_MIN',
                   dest='cost_index_kg_per_min',
                   help='cost index of --objective cost [kg of fuel per minute] (default 0)')
    g.add_argument('--fl-min', type=int, metavar='FL',
                   help="lowest flight level (default: the lowest multiple of 10 at or "
                        "above the forecast's lowest level and, with --aircraft, the fuel "
                        "table's floor FL197: FL200 at least)")
    g.add_argument('--fl-max', type=int, metavar='FL',
                   help="highest flight level (default: the forecast's highest, below the "
                        "type's ceiling)")
    g.add_argument('--fl-step', type=int, metavar='FL',
                   help='spacing of the flight levels [FL] (default 20)')
    g.add_argument('--level-rule', choices=('any', 'semicircular'),
                   help='levels that may be flown: any, or the semicircular rule (eastbound '
                        'odd thousands of feet, westbound even) (default any)')
    g.add_argument('--levels', type=_levels_type, metavar='HPA,HPA,...',
                   help='pressure levels to read [hPa], or all (default: every level the '
                        'files have winds at; with --synthetic 300,250,200)')


def wants_3d(args: argparse.Namespace) -> bool:
    """Whether the options ask for a 3-D plan."""
    return (any(getattr(args, name, None) is not None for name in FLIGHT_OPTIONS)
            or getattr(args, 'levels', None) is not None)


def request_fields(args: argparse.Namespace) -> dict[str, Any]:
    """The PlanRequest fields the options give (FlightSpec checks them)."""
    return {name: getattr(args, name) for name in FLIGHT_OPTIONS
            if getattr(args, name, None) is not None}


def _level_factor(level_pa: float) -> float:
    """The synthetic jet's strength at a level, 1 at 250 hPa."""
    return math.exp(-(math.log(level_pa / _JET_LEVEL_PA) / _JET_DEPTH_LN_P) ** 2)


def synthetic_stack(jet: SyntheticJet, steps: int = 1,
                    levels_hpa: Sequence[float] = SYNTHETIC_LEVELS_HPA
                    ) -> tuple[WindEnsemble, ...]:
    """The synthetic jet at several levels (ordered by pressure, descending): the same
    members, its peak and background speeds times ``exp(-(ln(p / 250 hPa) / 0.45)^2)``,
    the ISA temperature of each level's pressure altitude."""
    from interval_planner.outputs.isa import pressure_altitude_m, temperature_at_altitude_k

    out = []
    for hpa in sorted(levels_hpa, reverse=True):
        pa = 100.0 * hpa
        f = _level_factor(pa)
        params = dataclasses.replace(jet, jet_mps=jet.jet_mps * f,
                                     background_mps=jet.background_mps * f)
        ens = synthetic_series(params, n_steps=steps) if steps > 1 else synthetic_ensemble(params)
        out.append(ens.replace(level_pa=pa, temperature_k=np.full(
            ens.east_mps.shape, temperature_at_altitude_k(pressure_altitude_m(pa)))))
    return tuple(out)


def load_stack(args: argparse.Namespace, paths: list[str],
               valid_time: datetime | None, steps: int = 1,
               load_one: Callable[..., WindEnsemble] | None = None
               ) -> tuple[WindEnsemble, ...]:
    """The forecast of a 3-D plan: the synthetic stack, the one ``--level``, or the
    ``--levels`` of the files (every level they have without it)."""
    if args.synthetic:
        stack = synthetic_stack(SyntheticJet(seed=args.seed), steps,
                                _wanted_levels(args) or SYNTHETIC_LEVELS_HPA)
        return stack if valid_time is None else tuple(e.at(valid_time) for e in stack)
    area = Area.parse(args.area) if args.area else None
    if args.level is not None and args.levels is not None:
        given = (args.levels if isinstance(args.levels, str)
                 else ",".join(f"{v:g}" for v in args.levels))
        raise ValueError(f'--level {args.level:g} and --levels {given}: give one of them')
    if args.level is not None:
        assert load_one is not None
        return (load_one(paths, args.level, area, args.resample, args.geostrophic,
                         valid_time, runs=args.runs, temperature=True),)
    from wind_ingest.load import load_levels

    return tuple(load_levels(paths, levels_hpa=_wanted_levels(args), area=area,
                             resample_deg=args.resample, geostrophic=args.geostrophic,
                             valid_time=valid_time, runs=args.runs))
