"""The first run (issue item 8): the warm-up compiles, or loads, every kernel specialisation
that the node's plans use, so that nothing compiles once the planner node says it is ready.

"Nothing compiles" is read from numba's own compile events (``numba:compile``), which fire
for a compilation and not for a load from the cache: not a timing."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from numba.core import event

from interval_planner import _kernels
from interval_planner.warm import main as warm_main
from interval_planner.warm import warm_up_all
from ros_common.ros import local_ros_env

ROOT = Path(__file__).resolve().parents[1]


class Compiles(event.Listener):
    """The names of the planner kernels numba compiles while installed."""

    def __init__(self):
        self.names = []

    def on_start(self, ev):
        pass

    def on_end(self, ev):
        func = getattr(ev.data.get('dispatcher'), 'py_func', None)
        if func is not None and func.__module__ == _kernels.__name__:
            self.names.append(func.__name__)


#: The modules that call kernels for 3-D plans only: a node warms them up when it plans in
#: 3-D by default (its aircraft parameter set), `python -m interval_planner.warm` always.
THREE_D_MODULES = ('fuel_costs.py', 'vertical.py', 'link_costs.py', 'flight.py', 'plan3d.py')


def kernels_called(exclude: tuple[str, ...] = ()) -> set[str]:
    """The kernels of the node's plans that the package calls from Python (``_kernels.NAME(``
    in its sources, but those of ``exclude``; the others are called from these, compiled with
    them). The 3-D and fuel kernels (``_kernels_3d``, ``_fuel_kernels``) warm up through the
    3-D plans."""
    package = ROOT / 'src' / 'interval_planner' / 'interval_planner'
    return {name for path in package.rglob('*.py')
            if path.name != '_kernels.py' and path.name not in exclude
            for name in re.findall(r'(?<!\w)_kernels\.(\w+)\(', path.read_text())}


def test_warm_up_covers_the_plans_of_the_node_in_time_and_frozen(capsys):
    assert warm_main([]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith('interval_planner.warm: kernels ready in ')
    assert len(out) == 5  # one progress line per plan kind (2-D and 3-D), then the result
    assert warm_up_all() == []  # all in memory now: nothing compiles a second time
    called = kernels_called()
    assert {'sweep_batch', 'sweep_time_batch'} <= called
    assert [name for name in sorted(called) if not getattr(_kernels, name).signatures] == []


def test_help_starts_nothing(capsys):
    assert warm_main(['--help']) == 0
    assert capsys.readouterr().out.startswith('usage: python -m interval_planner.warm\n')


def test_usage_error_is_one_line(capsys):
    assert warm_main(['--now']) == 2
    assert capsys.readouterr().err == ('usage: python -m interval_planner.warm (no arguments; '
                                      'got --now)\n')


NODE_THEN_PLAN = """
import json, sys
import rclpy
from numba.core import event
from rclpy.parameter import Parameter
from grey_quant import wire as interval_wire
from grey_quant import quantify
from interval_planner.jobs import plan_request
from interval_planner.node import IntervalPlannerNode
from interval_planner.wire import PlanRequest
from msgs_json import decode, encode
from tests.test_node_in_time import CONFIG, ROUTE, T0
from tests.test_warm import Compiles
from wind_ingest import wire as forecast_wire
from wind_ingest.synthetic import SyntheticJet, synthetic_series

from interval_planner import _kernels
def specialisations():
    return {name: sorted(map(str, getattr(_kernels, name).signatures)) for name in sys.argv[1:]}
before = specialisations()
rclpy.init()
node = IntervalPlannerNode(parameter_overrides=[Parameter('plan_default', value=False)])
ready = specialisations()  # the node has said it is ready
compiles = Compiles()
with event.install_listener('numba:compile', compiles):
    for n_steps in (4, 1):  # in time, then frozen; each through the wire, as the node gets it
        series = synthetic_series(SyntheticJet(n_members=3), n_steps=n_steps, step_h=3.0)
        forecast = forecast_wire.doc_to_ensemble(decode(encode(
            forecast_wire.ensemble_to_doc(series))))
        intervals = interval_wire.doc_to_intervals(decode(encode(
            interval_wire.intervals_to_doc(quantify(forecast, 'grey', 2.5)))))
        result = plan_request(PlanRequest('r', *ROUTE, departure_time=T0, members=True),
                              intervals, CONFIG, forecast)
        assert len(result.members) == 3
print(json.dumps([before, ready, specialisations(), compiles.names]))
"""


def test_the_planner_node_compiles_nothing_after_it_says_ready(ros_domain):
    """In a fresh process (nothing loaded yet): the planner node is built (it says ready at
    the end of its constructor) and has every kernel the package calls in memory; then a
    forecast of 4 valid times and one of 1, on a grid and members unlike the warm-up's, go
    the node's request path (``plan_request``, from decoded documents): not one kernel gets
    a specialisation it did not have at ready, and none compiles. (With the warm-up of the
    static sweep alone, ``sweep_time_batch`` had none at ready.) The node has no aircraft
    parameter: its default plans are 2-D, the 3-D kernels load on its first 3-D plan."""
    called = sorted(kernels_called(exclude=THREE_D_MODULES))
    proc = subprocess.run([sys.executable, '-c', NODE_THEN_PLAN, *called],
                          env=local_ros_env(ros_domain), cwd=ROOT, capture_output=True,
                          text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    before, ready, after, compiled = json.loads(proc.stdout.splitlines()[-1])
    assert before == {name: [] for name in called}
    assert [name for name in called if not ready[name]] == []
    assert after == ready and compiled == []
