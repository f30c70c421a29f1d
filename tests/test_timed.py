"""Planning in time (interval_planner.timed): against the static plan, an independent
time-dependent Dijkstra, the exact rotating atmosphere with U(t), and the interval bracket."""

import heapq
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grey_quant import QuantError, WindIntervals, quantify
from interval_planner import (
    Planner,
    PlannerConfig,
    WindBound,
    _kernels,
    great_circle_distance_m,
    plan,
)
from interval_planner.errors import ParameterError
from interval_planner.exact import (
    rigid_rotation_time_s,
    rigid_rotation_time_varying_s,
    rigid_rotation_wind,
)
from interval_planner.planner import GROUND_SPEED_MODELS
from interval_planner.timed import (
    FifoError,
    WindSeries,
    plan_in_time,
    solve_in_time,
    sweep_in_time,
)
from tests.conftest import random_ensemble
from wind_ingest import WindEnsemble, synthetic_ensemble

LAT, LON = np.arange(40.0, 45.0), np.arange(-10.0, -4.0)
SMALL = PlannerConfig(tas_mps=100.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5)


def hull(east, north, lat=LAT, lon=LON) -> WindIntervals:
    return quantify(WindEnsemble.one_step(lat, lon, east[None], north[None]), 'hull')


#: The departure of the tests' plans in time; their steps are valid ``step_s`` after it.
T0 = datetime(2016, 1, 9, tzinfo=UTC)


def in_time(steps, step_s):
    """Frozen intervals (or ensembles) as the steps of one forecast, valid ``step_s`` [s]
    after T0."""
    return type(steps[0]).concat([
        step.replace(valid_times=(T0 + timedelta(seconds=float(t)),))
        for step, t in zip(steps, step_s, strict=True)])


def test_one_step_is_the_static_plan_to_the_bit():
    ens = synthetic_ensemble()
    iv = quantify(ens)
    static = plan(iv, (30, -90), (60, 10))
    timed = plan_in_time(in_time([iv], [0.0]), T0, (30, -90), (60, 10))
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        a, b = getattr(static, name), getattr(timed, name)
        assert a.time_s == b.time_s and np.array_equal(a.rows, b.rows), name
        assert b.node_time_s[0] == 0.0 and b.node_time_s[-1] == b.time_s
    assert timed.settings['held_last_step']['lower']  # one step: held from departure on


def dijkstra_in_time(planner, route, series):
    """An independent solver: earliest-arrival Dijkstra on the time-dependent graph, link by
    link, with the winds of every step interpolated here in numpy (same float32 formula).
    Returns the earliest arrival at every reached node, ``{(column, row): s}``."""
    g = planner.geometry
    fine = planner.sweep_winds(route, list(series.bounds))  # [n_steps, n_cols, 4, n_rows]
    n_steps, n_cols, _, n_rows = fine.shape
    step = series.step_s
    model = GROUND_SPEED_MODELS[planner.config.ground_speed]

    def wind(col, row, t):
        if t >= step[-1]:
            return fine[-1, col, :, row]
        j = max(0, min(int(np.searchsorted(step, t, side='right')) - 1, n_steps - 2))
        a = np.float32(min(max((t - step[j]) / (step[j + 1] - step[j]), 0.0), 1.0))
        return (np.float32(1) - a) * fine[j, col, :, row] + a * fine[j + 1, col, :, row]

    best = {(0, route.origin_row): 0.0}
    heap = [(0.0, 0, route.origin_row)]
    done = set()
    out = np.empty(n_rows, np.float32)
    while heap:
        t, k, i = heapq.heappop(heap)
        if (k, i) in done:
            continue
        done.add((k, i))
        for f in range(g.span.size):
            s, off = int(g.span[f]), int(g.offset[f])
            j = i + off
            if k + s >= n_cols or not 0 <= j < n_rows:
                continue
            w_o = np.zeros((4, n_rows), np.float32)
            w_d = np.zeros((4, n_rows), np.float32)
            w_o[:, i], w_d[:, j] = wind(k, i, t), wind(k + s, j, t)
            out[:] = np.inf
            _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], off, w_o, w_d,
                                  planner.config.tas_mps, model, series.fast, out)
            arrival = t + float(out[j])
            if arrival < best.get((k + s, j), np.inf):
                best[(k + s, j)] = arrival
                heapq.heappush(heap, (arrival, k + s, j))
    return best


#: Step times [s]: spanning the flight; a flight that outlasts the last step (held); steps
#: so close that one column's rows lie in many step intervals (the kernel's runs of rows).
STEP_SETS = {'spanning': [-1800.0, 1800.0, 5400.0, 9000.0], 'held': [-1800.0, 600.0, 1500.0],
             'dense': [-300.0, 0.0, 900.0, 1800.0, 2700.0, 3600.0, 4500.0, 5400.0]}


@pytest.mark.parametrize('model', ['paper', 'triangle'])
@pytest.mark.parametrize('span', [1, 2])
@pytest.mark.parametrize('westbound', [False, True])
@pytest.mark.parametrize('steps', list(STEP_SETS), ids=list(STEP_SETS))
def test_time_sweep_equals_a_time_dependent_dijkstra(rng, model, span, westbound, steps):
    config = PlannerConfig(tas_mps=100.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed=model, stencil_span=span, stencil_slope=2)
    planner = Planner(LAT, LON, config)
    a, b = (41.0, -10.0), (43.0, -5.0)
    route = planner.route(*((b, a) if westbound else (a, b)))
    step_s = np.array(STEP_SETS[steps])
    scale = 1.0 if steps == 'dense' else 4.0  # keeps the FIFO bound below 1
    bounds = tuple(WindBound.exact(e, n) for e, n in zip(
        10 + scale * rng.standard_normal((step_s.size, LAT.size, LON.size)),
        scale * rng.standard_normal((step_s.size, LAT.size, LON.size)), strict=True))
    series = WindSeries(step_s, bounds)
    path, = solve_in_time(planner, route, [series])
    best = dijkstra_in_time(planner, route, series)
    assert path.time_s == pytest.approx(best[(route.cols.size - 1, route.dest_row)], rel=1e-12)
    assert np.all(np.diff(path.node_time_s) > 0)
    # Every node, not only the destination: the same earliest arrivals, the same reach.
    cost = sweep_in_time(planner, route, [series])[0][0]
    expected = np.full_like(cost, np.inf)
    for (k, j), t in best.items():
        expected[k, j] = t
    np.testing.assert_allclose(cost, expected, rtol=1e-12, atol=0)
    if steps == 'held':
        assert path.time_s > step_s[-1]
    if steps == 'dense':  # some column's reached rows span three or more step intervals
        index = np.searchsorted(step_s, np.where(np.isfinite(cost), cost, 0.0), 'right')
        spread = [np.ptp(index[k][np.isfinite(cost[k])]) for k in range(cost.shape[0])]
        assert max(spread) >= 2


@pytest.mark.parametrize('westbound', [False, True])
def test_steps_the_sweep_does_not_reach_are_never_read(rng, westbound):
    """The kernel interpolates only the steps that arrival times fall in: a step before the
    departure's interval, and steps after the latest arrival, may hold anything."""
    planner = Planner(LAT, LON, SMALL)
    a, b = (41.0, -10.0), (43.0, -5.0)
    route = planner.route(*((b, a) if westbound else (a, b)))
    step_s = np.array([-3600.0, 0.0, 1800.0, 3600.0, 5400.0, 9000.0, 20000.0, 30000.0])
    winds = [(10 + 4 * rng.standard_normal((LAT.size, LON.size)),
              4 * rng.standard_normal((LAT.size, LON.size))) for _ in step_s]
    nan = np.full((LAT.size, LON.size), np.nan)
    unused = {0, 6, 7}
    finite = WindSeries(step_s, tuple(WindBound.exact(e, n) for e, n in winds))
    poisoned = WindSeries(step_s, tuple(WindBound.exact(nan, nan) if k in unused
                                        else WindBound.exact(e, n)
                                        for k, (e, n) in enumerate(winds)))
    ref = sweep_in_time(planner, route, [finite, finite])
    got = sweep_in_time(planner, route, [poisoned, finite])
    reached = np.isfinite(ref[0][0])
    assert 0.0 < ref[0][0][reached].max() < step_s[5]  # so steps 6, 7 are never needed
    for r, g in zip(ref, got, strict=True):
        assert np.array_equal(r[0], g[0]) and np.array_equal(r[0], g[1])
    # And the same as the whole forecast interpolated first (the Dijkstra's winds).
    best = dijkstra_in_time(planner, route, finite)
    assert ref[0][0][-1, route.dest_row] == pytest.approx(
        best[(route.cols.size - 1, route.dest_row)], rel=1e-12)


def test_the_exact_rotation_in_time_reduces_to_the_constant_one():
    route = (30.0, -90.0), (60.0, 10.0)
    steps, tas = [0.0, 20000.0, 40000.0], 200.0
    assert rigid_rotation_time_varying_s(*route, tas, steps, [60.0] * 3) == pytest.approx(
        rigid_rotation_time_s(*route, tas, 60.0), rel=1e-12)
    # Along the equator: a tailwind growing linearly, U(t) = 20 + 40 t / 40000 m/s; the
    # distance flown is TAS T + integral U = TAS T + 20 T + T^2 / 2000.
    d = 2 * np.pi * 6371000.0 * 30 / 360
    t = rigid_rotation_time_varying_s((0, 0), (0, 30), tas, [0.0, 40000.0], [20.0, 60.0])
    assert tas * t + 20 * t + t * t / 2000.0 == pytest.approx(d, rel=1e-9)


@pytest.mark.slow
def test_triangle_span4_plan_in_time_within_0_1_percent_of_the_exact_time():
    lat, lon = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
    route = (30.0, -90.0), (60.0, 10.0)
    steps, speeds = [0.0, 10800.0, 21600.0, 32400.0, 43200.0], [30.0, 45.0, 60.0, 70.0, 75.0]
    ivs = [hull(*rigid_rotation_wind(lat, lon, u), lat, lon) for u in speeds]
    config = PlannerConfig(ground_speed='triangle', stencil_span=4, stencil_slope=4)
    result = plan_in_time(in_time(ivs, steps), T0, *route, config)
    exact = rigid_rotation_time_varying_s(*route, config.tas_mps, steps, speeds)
    assert abs(result.lower.time_s / exact - 1) < 0.001
    assert result.lower.time_s == result.upper.time_s  # a hull of one member: a point
    frozen = plan(ivs[0], *route, config).lower.time_s  # the wind frozen at departure
    assert abs(frozen / exact - 1) > 0.003  # what freezing the wind costs here


def test_departure_outside_the_forecast_and_bad_steps_are_refused(rng):
    iv = quantify(random_ensemble(rng))
    with pytest.raises(ParameterError, match='departure outside the forecast'):
        plan_in_time(in_time([iv, iv], [600.0, 4200.0]), T0, (41, -10), (43, -5), SMALL)
    with pytest.raises(QuantError, match='appears twice'):
        in_time([iv, iv], [0.0, 0.0])
    with pytest.raises(ParameterError, match="departure 'soon', expected ISO 8601"):
        plan_in_time(in_time([iv, iv], [0.0, 1.0]), 'soon', (41, -10), (43, -5), SMALL)
    with pytest.raises(ParameterError, match='no valid time to measure a departure from'):
        plan_in_time(iv, T0, (41, -10), (43, -5), SMALL)


def test_a_flight_past_the_last_step_holds_it_and_says_so(rng):
    iv = quantify(random_ensemble(rng))
    short = plan_in_time(in_time([iv, iv], [-60.0, 60.0]), T0, (41, -10), (43, -5), SMALL)
    assert all(short.settings['held_last_step'].values())
    long = plan_in_time(in_time([iv, iv], [0.0, 1e6]), T0, (41, -10), (43, -5), SMALL)
    assert not any(long.settings['held_last_step'].values())


def test_winds_too_fast_in_time_for_fifo_are_refused():
    zero = np.zeros((LAT.size, LON.size))
    calm, storm = hull(zero, zero), hull(zero + 60.0, zero)
    with pytest.raises(FifoError, match='expected < 1'):
        plan_in_time(in_time([calm, storm], [0.0, 1.0]), T0, (41, -10), (43, -5), SMALL)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32 - 1), westbound=st.booleans(),
       model=st.sampled_from(['paper', 'triangle']))
def test_every_wind_inside_the_intervals_in_time_flies_inside_the_bracket(seed, westbound,
                                                                          model):
    """Intervals per step; winds drawn inside them per step (and so, interpolated, at every
    time); each one's optimal time, in time, lies in [T_lo, T_hi] exactly."""
    rng = np.random.default_rng(seed)
    steps = np.array([-900.0, 2700.0, 6300.0])
    ivs = [quantify(random_ensemble(rng, n_members=4, scale_mps=6.0)) for _ in steps]
    config = PlannerConfig(tas_mps=100.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed=model)
    planner = Planner(LAT, LON, config)
    a, b = (float(rng.uniform(40, 44)), -10.0), (float(rng.uniform(40, 44)), -5.0)
    origin, destination = (b, a) if westbound else (a, b)
    result = plan_in_time(in_time(ivs, steps), T0, origin, destination, config,
                          planner=planner)
    route = planner.route(origin, destination)
    series = []
    for corner in (None, 0.0, 1.0):
        bounds = []
        for iv in ivs:
            t = rng.uniform(0, 1, (2, LAT.size, LON.size)) if corner is None else \
                np.full((2, LAT.size, LON.size), corner)
            e_lo, e_hi, n_lo, n_hi = (iv.east_lo_mps[0], iv.east_hi_mps[0],
                                      iv.north_lo_mps[0], iv.north_hi_mps[0])
            east = e_lo + t[0] * (e_hi - e_lo)
            north = n_lo + t[1] * (n_hi - n_lo)
            bounds.append(WindBound.exact(np.clip(east, e_lo, e_hi),
                                          np.clip(north, n_lo, n_hi)))
        series.append(WindSeries(steps, tuple(bounds)))
    for path in solve_in_time(planner, route, series):
        assert result.lower.time_s <= path.time_s <= result.upper.time_s


# -- through the command line -----------------------------------------------------------

CLI_GRID = ['--dlat', '1', '--dlon', '1', '--fanout', '3']


def run_cli(*args):
    import json
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, '-m', 'interval_planner', 'plan', '--synthetic',
                           *CLI_GRID, *args], capture_output=True, text=True, timeout=300)
    return proc, (json.loads(proc.stdout) if proc.returncode == 0 else None)


def test_the_command_line_plans_in_time_as_the_library_does():
    from wind_ingest import synthetic_series
    proc, doc = run_cli('--steps', '4', '--departure', '2016-01-09T02:00Z')
    assert proc.returncode == 0, proc.stderr
    series = synthetic_series(n_steps=4)
    config = PlannerConfig(fanout=3, dlat_deg=1.0, dlon_deg=1.0)
    lib = plan_in_time(quantify(series), datetime(2016, 1, 9, 2, tzinfo=UTC), (30, -90),
                       (60, 10), config)
    assert doc['lower']['time_s'] == lib.lower.time_s
    assert doc['upper']['time_s'] == lib.upper.time_s
    assert doc['settings']['departure_time'] == '2016-01-09T02:00:00+00:00'
    assert len(doc['settings']['valid_times']) == 4
    times = doc['mean']['time_over_s']
    assert times[0] == 0.0 and times[-1] == pytest.approx(doc['mean']['time_s'], abs=0.05)
    assert len(times) == len(doc['mean']['path'])


def test_the_command_line_refuses_a_departure_outside_the_forecast():
    proc, _ = run_cli('--steps', '3', '--departure', '2016-01-10T00:00Z')
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert ('departure 2016-01-10T00:00Z outside the forecast synthetic-jet-2016-34-3x3h, '
            'which covers '
            '2016-01-09T00:00Z .. 2016-01-09T06:00Z') in proc.stderr


def test_valid_time_picks_one_step_for_a_static_plan():
    from wind_ingest import synthetic_series
    proc, doc = run_cli('--steps', '3', '--valid-time', '2016-01-09T03:00Z')
    assert proc.returncode == 0, proc.stderr
    step = synthetic_series(n_steps=3).steps[1]
    lib = plan(quantify(step), (30, -90), (60, 10),
               PlannerConfig(fanout=3, dlat_deg=1.0, dlon_deg=1.0))
    assert doc['lower']['time_s'] == lib.lower.time_s
    assert 'departure_time' not in doc['settings']
    proc, _ = run_cli('--steps', '3', '--valid-time', '2016-01-09T04:00Z')
    assert proc.returncode == 2 and 'no step valid at 2016-01-09T04:00:00+00:00' in proc.stderr


# -- global and large grids: cut to the route, the shorter way round ----------------------

GLOBAL_LAT, GLOBAL_LON = np.arange(-90.0, 90.1, 2.5), np.arange(0.0, 357.6, 2.5)
ROUTE_CONFIG = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=8)
ROUTE_STEPS = [0.0, 10800.0, 21600.0]


def global_series(n_members=3):
    """Members on the global grid at each step: a jet that drifts east, with waves in
    longitude (so a wrong column shows) and member spread."""
    rng = np.random.default_rng(7)
    lat, lon = np.radians(GLOBAL_LAT)[:, None], np.radians(GLOBAL_LON)[None, :]
    steps = []
    for k in range(len(ROUTE_STEPS)):
        east = 25 + 20 * np.cos(lat) * np.sin(2 * lon + 0.1 * k)
        north = 6 * np.cos(lat) * np.cos(3 * lon - 0.1 * k)
        spread = rng.standard_normal((2, n_members, *east.shape))
        steps.append(WindEnsemble.one_step(GLOBAL_LAT, GLOBAL_LON, east + 3 * spread[0],
                                  north + 3 * spread[1]))
    return in_time(steps, ROUTE_STEPS)


def regional(ens, lat, lon):
    """The same winds on a regional grid with axes (lat, lon): columns found modulo 360."""
    rows = np.searchsorted(GLOBAL_LAT, lat)
    cols = np.rint((lon % 360.0) / 2.5).astype(int) % GLOBAL_LON.size
    assert np.allclose(GLOBAL_LAT[rows], lat) and np.allclose(GLOBAL_LON[cols], lon % 360.0)
    return ens.replace(lat_deg=lat, lon_deg=lon,
                       east_mps=ens.east_mps[:, :, rows][..., cols],
                       north_mps=ens.north_mps[:, :, rows][..., cols])


def same_result(a, b):
    for name in ('lower', 'upper', 'mean', 'no_wind'):
        p, q = getattr(a, name), getattr(b, name)
        assert p.time_s == q.time_s and np.array_equal(p.rows, q.rows), name
        assert np.array_equal(p.lat_deg, q.lat_deg) and np.array_equal(p.node_time_s,
                                                                        q.node_time_s)
    assert [m.time_s for m in a.members] == [m.time_s for m in b.members]


@pytest.mark.parametrize(('origin', 'destination'), [
    ((30, -90), (60, 10)),
    ((35, 140), (37, -122)),    # Tokyo -> San Francisco, across the antimeridian
])
def test_a_global_forecast_plans_in_time_on_the_route_window(origin, destination):
    steps = global_series()
    result = plan_in_time(quantify(steps, 'hull'), T0, origin, destination, ROUTE_CONFIG,
                          ensemble=steps)
    lat_min, lat_max, lon_min, lon_max = result.settings['window_deg']
    rows, cols = result.settings['grid_shape']
    assert rows * cols < 0.25 * (180 / 0.25) * (360 / 0.5)  # far from planet-sized
    assert result.settings['direction'] == 'eastbound'
    assert result.no_wind.distance_m < 1.03 * great_circle_distance_m(*origin, *destination)
    # The same winds on a regional grid of the window's nodes: the same plan, to the bit.
    lat, lon = (np.arange(np.floor(lo / 2.5 + 1e-9), np.ceil(hi / 2.5 - 1e-9) + 1) * 2.5
                for lo, hi in ((lat_min, lat_max), (lon_min, lon_max)))  # enclosing nodes
    local = regional(steps, lat, lon)
    on_region = plan_in_time(quantify(local, 'hull'), T0, origin, destination, ROUTE_CONFIG,
                             ensemble=local)
    assert on_region.settings['window_deg'] is None  # a grid that small is used whole
    assert on_region.settings['grid_shape'] == result.settings['grid_shape']
    same_result(result, on_region)


def test_a_global_forecast_takes_the_origin_as_270_or_minus_90_alike():
    steps = global_series(n_members=2)
    ivs = quantify(steps, 'hull')
    west = plan_in_time(ivs, T0, (30, -90), (60, 10), ROUTE_CONFIG, ensemble=steps)
    east = plan_in_time(ivs, T0, (30, 270), (60, 370), ROUTE_CONFIG, ensemble=steps)
    same_result(west, east)
    assert west.settings['origin_deg'] == east.settings['origin_deg']
    assert east.settings['origin_requested_deg'] == [30.0, 270.0]


def test_a_regional_forecast_that_misses_the_shorter_way_is_refused():
    lat, lon = np.arange(20.0, 61.0), np.arange(-170.0, 171.0)
    zero = np.zeros((lat.size, lon.size))
    ivs = in_time([hull(zero + 20.0, zero, lat, lon), hull(zero + 30.0, zero, lat, lon)],
                  [0.0, 10800.0])
    with pytest.raises(ParameterError, match='not planned the long way round'):
        plan_in_time(ivs, T0, (35, 160), (37, -160), ROUTE_CONFIG)
    planner = Planner(lat, lon, ROUTE_CONFIG)
    with pytest.raises(ParameterError, match='not planned the long way round'):
        plan_in_time(ivs, T0, (35, 160), (37, -160), ROUTE_CONFIG, planner=planner)
