"""Compile the planner's numba kernels ahead of the first plan, into numba's cache.

Every kernel is ``@njit(cache=True)``: compiled on its first call for the argument types of
that call, and the machine code kept beside the module (``__pycache__/*.nbi``, ``*.nbc``;
``NUMBA_CACHE_DIR`` elsewhere) for the next process. With an empty cache the first plan in
time with members compiles for about 20 s (``sweep_time_batch`` alone is most of it); with
the cache filled the same kernels load in well under a second. Each kernel compiles one
specialisation per plan kind, so explicit signatures would not compile less; what helps is
compiling before the first request, where nobody waits for it:

- ``make`` runs ``python -m interval_planner.warm`` once after installing (and again when
  ``_kernels.py`` changes), with a progress line, so that the first ``make demo`` and the
  first node find the cache filled;
- the planner node calls :func:`warm_up_all` before it reports ready (``waiting for
  /wind/intervals``), so a request never waits for a compile.

:func:`warm_up_all` plans a tiny case through the node's own path: a forecast encoded to
its JSON document and decoded again, quantified, the intervals encoded and decoded, then
:func:`interval_planner.jobs.plan_request` with the members, in time (two valid times) and
frozen (one), in 2-D and in 3-D (two pressure levels, an aircraft: the time objective in time
with three members, whose sweeps are bounded (the backward sweep too), fuel frozen, so the
3-D and fuel-table kernels too): the kernels see the same argument
types (dtypes, layouts, read-only arrays from the wire) as the real plans, so these are the
specialisations the cache must hold (``tests/test_warm.py`` checks that a demo-like plan
compiles nothing afterwards).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from numba.core import event

__all__ = ['warm_up_all', 'main']

#: The case planned: a 5 x 6-node forecast of 2 members, fanout 1 on a 0.5 deg grid.
_AREA = (40.0, 44.0, -10.0, -5.0)  # lat_min, lat_max, lon_min, lon_max [deg]
_ROUTE = ((41.0, -9.0), (43.0, -6.0))
#: The 3-D plans' aircraft (any type: the kernels' argument types are the same).
_AIRCRAFT = 'A320'


class _CompileCounter(event.Listener):
    """Counts the kernels of this package that numba compiles (not those it loads)."""

    def __init__(self) -> None:
        self.compiled: list[str] = []

    def on_start(self, ev: event.Event) -> None:
        pass

    def on_end(self, ev: event.Event) -> None:
        func = getattr(ev.data.get('dispatcher'), 'py_func', None)
        if func is not None and getattr(func, '__module__', '').startswith('interval_planner'):
            self.compiled.append(func.__name__)


def warm_up_all(progress: Callable[[str], object] | None = None, three_d: bool = True
                ) -> list[str]:
    """Load every kernel of the node's plans from numba's cache, compiling what is missing.

    Returns the names of the kernels compiled now (empty: all came from the cache).
    ``progress`` is called with a line before each plan kind. Without ``three_d`` the 3-D
    plans are left out: they import OpenAP and tabulate an aircraft's fuel flow (some 3 s),
    which a node that plans in 3-D only on request pays on its first 3-D plan instead.
    """
    from grey_quant import quantify, quantify_stack
    from grey_quant import wire as interval_wire
    from interval_planner.jobs import plan_request
    from interval_planner.plan3d import LevelStack
    from interval_planner.planner import PlannerConfig, warm_up
    from interval_planner.wire import PlanRequest
    from msgs_json import decode, encode
    from wind_ingest import wire as forecast_wire
    from wind_ingest.synthetic import SyntheticJet, synthetic_series

    counter = _CompileCounter()
    with event.install_listener('numba:compile', counter):
        warm_up()  # the node's first sweep kernels, as before
        config = PlannerConfig(fanout=1, dlat_deg=0.5, dlon_deg=0.5)
        for n_steps, kind in ((2, 'in time (4-D)'), (1, 'frozen')):
            if progress is not None:
                progress(f'plans {kind} with members')
            lat_min, lat_max, lon_min, lon_max = _AREA
            series = synthetic_series(SyntheticJet(
                n_members=2, lat_min_deg=lat_min, lat_max_deg=lat_max, lon_min_deg=lon_min,
                lon_max_deg=lon_max), n_steps=n_steps)
            forecast = forecast_wire.doc_to_ensemble(decode(encode(
                forecast_wire.ensemble_to_doc(series))))
            intervals = interval_wire.doc_to_intervals(decode(encode(
                interval_wire.intervals_to_doc(quantify(forecast, 'grey', 2.5)))))
            plan_request(PlanRequest('warm-up', *_ROUTE, members=True), intervals, config,
                         forecast)
        for n_steps, kind, objective in ((2, 'in time (4-D)', 'time'), (1, 'frozen', 'fuel')
                                         ) if three_d else ():
            if progress is not None:
                progress(f'3-D plans {kind} for {objective}')
            lat_min, lat_max, lon_min, lon_max = _AREA
            stack = [synthetic_series(SyntheticJet(  # 3 members: their sweeps are bounded
                n_members=3, lat_min_deg=lat_min, lat_max_deg=lat_max, lon_min_deg=lon_min,
                lon_max_deg=lon_max, seed=seed), n_steps=n_steps).replace(level_pa=pa)
                for seed, pa in ((1, 30000.0), (2, 25000.0))]
            forecasts = forecast_wire.doc_to_stack(decode(encode(
                forecast_wire.stack_to_doc(stack))))
            levels = interval_wire.doc_to_stack(decode(encode(
                interval_wire.stack_to_doc(quantify_stack(forecasts, 'grey', 2.5)))))
            plan_request(PlanRequest('warm-up', *_ROUTE, members=True, aircraft=_AIRCRAFT,
                                     objective=objective), LevelStack(levels), config,
                         LevelStack(forecasts))
    return counter.compiled


def main(argv: list[str] | None = None) -> int:
    """``python -m interval_planner.warm``: fill numba's cache, one progress line per step."""
    args = sys.argv[1:] if argv is None else argv
    if args in (['-h'], ['--help']):
        print('usage: python -m interval_planner.warm\n\nFill numba\'s cache with every kernel '
              'the planner\'s plans use (in time and frozen, with members), so the first plan '
              'and the first node do not wait for a compile. make runs it after installing.')
        return 0
    if args:
        sys.stderr.write(f'usage: python -m interval_planner.warm (no arguments; got '
                         f'{" ".join(args)})\n')
        return 2
    start = time.perf_counter()

    def say(line: str) -> None:
        print(f'interval_planner.warm: loading or compiling the numba kernels of {line} '
              '(about 20 s when the cache is empty, once per install) ...', flush=True)

    compiled = warm_up_all(say)
    print(f'interval_planner.warm: kernels ready in {time.perf_counter() - start:.1f} s '
          f'({len(compiled)} compiled now, the others loaded from the cache)', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
