"""Shared fixtures, and the kind of every test. ROS processes that tests start stay on
loopback, each test in a ROS domain of its own."""

import inspect
import io
import os
import re
import textwrap
import tokenize
import types

import numpy as np
import pytest

# Forced, not defaulted: tests never talk beyond loopback, whatever the shell has set.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)
os.environ.setdefault('ROS_DOMAIN_ID', '77')

from wind_ingest import WindEnsemble  # noqa: E402

# -- kinds: unit, ros, system -------------------------------------------------------------
#
# unit    the library in this process: no rclpy context, no child process (`make quick`).
# ros     rclpy nodes in this process (an rclpy context, the `ros` fixture).
# system  whole pipelines and other processes: subprocesses (node executables, CLIs,
#         colcon), Dask clusters, network namespaces.
#
# Each test gets the highest kind of: its module's floor below, what its own code, the
# helpers of the tests package it calls and its fixtures do (read from their source), and
# an explicit @pytest.mark.unit/ros/system on the test, which wins over both.

KINDS = ('unit', 'ros', 'system')

#: Modules whose every test is of this kind at least (all others start at unit).
MODULE_FLOORS = {
    'test_e2e.py': 'system',             # colcon build, `ros2 run` paths, three processes
    'test_demo.py': 'system',            # the whole demo as a process
    'test_fleet_multihost.py': 'system',  # network namespaces, Dask across them
}

# Read in the code without its strings and comments, one space between tokens.
_SYSTEM = re.compile(r'\bsubprocess \.|\bPopen \(|\bsys \. executable\b|\bLocalCluster \(|'
                     r'\bClient \(|\bDaskPlanner \(')
_ROS = re.compile(r'\brclpy \. init \(|\bRosHarness \(')


def _source(obj) -> str:
    """The code of ``obj`` without its strings and comments."""
    try:
        text = textwrap.dedent(inspect.getsource(obj))
        tokens = tokenize.generate_tokens(io.StringIO(text).readline)
        return ' '.join(t.string for t in tokens
                        if t.type not in (tokenize.STRING, tokenize.COMMENT))
    except (OSError, TypeError, SyntaxError, tokenize.TokenError):
        return ''


def _names(code: types.CodeType):
    yield from code.co_names
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            yield from _names(const)


def _code_kind(func, seen: set) -> int:
    """The kind (index in KINDS) of what ``func`` and the tests package's functions and
    classes it uses do."""
    func = getattr(getattr(func, 'hypothesis', None), 'inner_test', func)
    func = inspect.unwrap(func)
    if func in seen:
        return 0
    seen.add(func)
    text = _source(func)
    kind = 2 if _SYSTEM.search(text) else 1 if _ROS.search(text) else 0
    if kind == 2:
        return kind
    code = getattr(func, '__code__', None)
    names = set(_names(code)) if code is not None else set(re.findall(r'\b\w+\b', text))
    scope = getattr(func, '__globals__', None) or vars(inspect.getmodule(func) or types)
    for name in names:
        obj = scope.get(name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and \
                str(getattr(obj, '__module__', '')).startswith('tests.'):
            kind = max(kind, _code_kind(obj, seen))
    return kind


def kind_of(item) -> str:
    explicit = [k for k in KINDS if item.get_closest_marker(k)]
    if explicit:
        return explicit[-1]
    kind = KINDS.index(MODULE_FLOORS.get(item.path.name, 'unit'))
    seen: set = set()
    if isinstance(item, pytest.Function):
        kind = max(kind, _code_kind(item.obj, seen))
        for defs in item._fixtureinfo.name2fixturedefs.values():
            for fixturedef in defs:
                if str(getattr(fixturedef.func, '__module__', '')).startswith('tests.'):
                    kind = max(kind, _code_kind(fixturedef.func, seen))
    return KINDS[kind]


def pytest_collection_modifyitems(config, items):
    for item in items:
        kind = kind_of(item)
        if not item.get_closest_marker(kind):
            item.add_marker(getattr(pytest.mark, kind))


# -- fixtures -------------------------------------------------------------------------------

@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_ensemble(rng, n_members=5, lat=(40.0, 44.0), lon=(-10.0, -5.0), step=1.0,
                    scale_mps=15.0, mean_mps=(10.0, 0.0)) -> WindEnsemble:
    """A small random ensemble on an integer-degree grid."""
    lat_deg = np.arange(lat[0], lat[1] + step / 2, step)
    lon_deg = np.arange(lon[0], lon[1] + step / 2, step)
    shape = (n_members, lat_deg.size, lon_deg.size)
    east = mean_mps[0] + scale_mps * rng.standard_normal(shape)
    north = mean_mps[1] + scale_mps * rng.standard_normal(shape)
    return WindEnsemble.one_step(lat_deg, lon_deg, east, north, forecast_id='random')


@pytest.fixture
def ros_domain():
    """A ROS domain id of the test's own: no participant on the machine uses it, and no
    other test run takes it while the test runs (see ros_helpers.Domain)."""
    from tests.ros_helpers import Domain

    domain = Domain()
    yield domain.id
    domain.release()


@pytest.fixture
def ros():
    """An rclpy context, executor and probe node of the test's own (see ros_helpers), in a
    domain of its own."""
    from tests.ros_helpers import RosHarness

    harness = RosHarness()
    yield harness
    harness.close()
