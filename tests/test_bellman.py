"""The layered Bellman sweep against an independent shortest-path solver and link formula."""

import numpy as np
import pytest
import scipy.sparse
from scipy.sparse.csgraph import dijkstra

from interval_planner import (
    ParameterError,
    Planner,
    PlannerConfig,
    UnreachableError,
    _kernels,
    great_circle_distance_m,
    initial_bearing_rad,
)
from interval_planner.planner import GROUND_SPEED_MODELS, WindBound
from tests.conftest import random_ensemble


def deterministic(member_north, member_east):
    return WindBound.exact(member_east, member_north)


def table_for(planner, route, north, east):
    winds = planner.sweep_winds(route, [deterministic(north, east)])[0]
    g = planner.geometry
    table = np.empty((winds.shape[0] - 1, *g.dist_m.shape), dtype=np.float32)
    _kernels.link_time_table(g.dist_m, g.cos_b, g.sin_b, g.offset, winds,
                             planner.config.tas_mps,
                             GROUND_SPEED_MODELS[planner.config.ground_speed], True, table)
    return winds, table


def reference_link_times(planner, route, north, east):
    """Eqs. (4)-(6) in float64 numpy, link by link, from the geodesy functions; with the
    wind-triangle model, tailwind + sqrt(TAS^2 - crosswind^2) (unflyable at |cw| >= TAS)."""
    grid, cfg, k = planner.grid, planner.config, planner.config.fanout
    fine_n = planner.shepard.apply(north)
    fine_e = planner.shepard.apply(east)
    cols = route.cols
    times = np.full((cols.size - 1, 2 * k + 1, grid.lat.size), np.inf)
    for step, (c0, c1) in enumerate(zip(cols[:-1], cols[1:], strict=True)):
        for o in range(2 * k + 1):
            for j in range(grid.lat.size):
                i = j - (o - k)
                if not 0 <= i < grid.lat.size:
                    continue
                args = grid.lat[i], grid.lon[c0], grid.lat[j], grid.lon[c1]
                d = great_circle_distance_m(*args)
                theta = initial_bearing_rad(*args)
                wn = 0.5 * (fine_n[c0, i] + fine_n[c1, j])
                we = 0.5 * (fine_e[c0, i] + fine_e[c1, j])
                tw = wn * np.cos(theta) + we * np.sin(theta)
                if cfg.ground_speed == 'paper':
                    ground = cfg.tas_mps + tw
                else:
                    cw = we * np.cos(theta) - wn * np.sin(theta)
                    ground = tw + np.sqrt(cfg.tas_mps**2 - cw**2) if abs(cw) < cfg.tas_mps \
                        else -1.0
                if ground > 0:
                    times[step, o, j] = d / ground
    return times


def small_planner(fanout=3, tas_mps=60.0, ground_speed='paper'):
    return Planner(np.arange(40.0, 45.0), np.arange(-10.0, -4.0),
                   PlannerConfig(tas_mps=tas_mps, fanout=fanout, dlat_deg=0.25, dlon_deg=0.5,
                                 ground_speed=ground_speed))


@pytest.mark.parametrize('ground_speed', ['paper', 'triangle'])
@pytest.mark.parametrize('eastbound', [True, False], ids=['eastbound', 'westbound'])
def test_link_times_match_the_formulas(rng, eastbound, ground_speed):
    ens = random_ensemble(rng, n_members=1, scale_mps=30.0)
    planner = small_planner(ground_speed=ground_speed)
    route = planner.route((41, -10), (43, -5)) if eastbound else planner.route((43, -5), (41, -10))
    _, table = table_for(planner, route, ens.north_mps[0, 0], ens.east_mps[0, 0])
    ref = reference_link_times(planner, route, ens.north_mps[0, 0], ens.east_mps[0, 0])
    assert np.array_equal(np.isinf(table), np.isinf(ref))
    assert np.isinf(ref).any(), 'the case must contain unflyable links'
    finite = np.isfinite(ref)
    # float32 kernel: the ground speed carries a rounding error of a few ulps of
    # (TAS + |wind|), so the relative error of a time grows as its ground speed shrinks.
    ground_mps = planner.geometry.dist_m.max() / ref[finite]
    wind_mps = np.abs(ens.east_mps).max() + np.abs(ens.north_mps).max()
    rtol = 8 * 2.0**-24 * (planner.config.tas_mps + 2 * wind_mps) / ground_mps
    assert np.all(np.abs(table[finite] - ref[finite]) <= rtol * ref[finite])


def dijkstra_on_table(table, n_rows, origin_row):
    """scipy's Dijkstra on the same layered graph: node id = column * n_rows + row."""
    n_steps, n_off, _ = table.shape
    k = (n_off - 1) // 2
    src, dst, w = [], [], []
    for step in range(n_steps):
        for o in range(n_off):
            j = np.arange(n_rows)
            i = j - (o - k)
            ok = (i >= 0) & (i < n_rows) & np.isfinite(table[step, o])
            src.append(step * n_rows + i[ok])
            dst.append((step + 1) * n_rows + j[ok])
            w.append(table[step, o][ok].astype(np.float64))
    n = (n_steps + 1) * n_rows
    graph = scipy.sparse.csr_matrix(
        (np.concatenate(w), (np.concatenate(src), np.concatenate(dst))), shape=(n, n))
    return dijkstra(graph, directed=True, indices=origin_row, return_predecessors=True)


@pytest.mark.parametrize('seed', range(6))
def test_bellman_equals_dijkstra(seed):
    rng = np.random.default_rng(seed)
    ens = random_ensemble(rng, n_members=1, scale_mps=25.0)
    planner = small_planner(fanout=int(rng.integers(1, 5)))
    eastbound = seed % 2 == 0
    a, b = (float(rng.uniform(40, 44)), -10.0), (float(rng.uniform(40, 44)), -5.0)
    route = planner.route(a, b) if eastbound else planner.route(b, a)
    winds, table = table_for(planner, route, ens.north_mps[0, 0], ens.east_mps[0, 0])
    n_cols, n_rows = winds.shape[0], winds.shape[2]
    cost = np.empty((n_cols, n_rows))
    pred = np.empty((n_cols, n_rows), dtype=np.int32)
    _kernels.sweep_table(table, planner.geometry.offset, route.origin_row, cost, pred)
    dist, predecessors = dijkstra_on_table(table, n_rows, route.origin_row)
    dist = dist.reshape(n_cols, n_rows)
    np.testing.assert_allclose(cost, dist, rtol=1e-12)
    assert np.isfinite(cost[-1]).any()
    # Paths: backtrack both to every reachable node of the last column.
    for row in np.flatnonzero(np.isfinite(cost[-1])):
        node, path_dijkstra = (n_cols - 1) * n_rows + row, []
        while node >= 0:
            path_dijkstra.append(node % n_rows)
            node = predecessors[node]
        rows = [row]
        for k in range(n_cols - 1, 0, -1):
            rows.append(pred[k, rows[-1]])
        assert rows == path_dijkstra
    # The fused sweep (link times computed on the fly) gives the same bits.
    fused_cost = np.empty_like(cost)
    fused_pred, fused_span = np.empty_like(pred), np.empty_like(pred)
    g = planner.geometry
    _kernels.sweep(g.dist_m, g.cos_b, g.sin_b, g.span, g.offset, winds, planner.config.tas_mps,
                   _kernels.PAPER, True, route.origin_row, fused_cost, fused_pred, fused_span)
    np.testing.assert_array_equal(fused_cost, cost)
    np.testing.assert_array_equal(fused_pred, pred)


@pytest.mark.parametrize(('seed', 'span', 'model', 'earth'), [
    (0, 3, 'paper', 'sphere'), (1, 4, 'triangle', 'sphere'), (2, 2, 'paper', 'sphere'),
    (3, 3, 'triangle', 'wgs84')])
def test_multi_column_stencil_equals_dijkstra(seed, span, model, earth):
    """Links that skip columns: the sweep equals Dijkstra on the same graph (on the sphere
    and on the WGS-84 ellipsoid)."""
    rng = np.random.default_rng(seed)
    ens = random_ensemble(rng, n_members=1, scale_mps=25.0)
    config = PlannerConfig(tas_mps=60.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed=model, stencil_span=span, stencil_slope=2,
                           earth=earth)
    planner = Planner(np.arange(40.0, 45.0), np.arange(-10.0, -4.0), config)
    route = planner.route((41.0, -10.0), (43.0, -5.0))
    n, e = ens.north_mps[0, 0], ens.east_mps[0, 0]
    path, = planner.solve(route, [deterministic(n, e)])
    winds = planner.sweep_winds(route, [deterministic(n, e)])[0]
    g = planner.geometry
    n_cols, n_rows = winds.shape[0], winds.shape[2]
    src, dst, w = [], [], []
    times = np.empty(n_rows, np.float32)
    for k in range(1, n_cols):
        for f in range(g.span.size):
            s, off = int(g.span[f]), int(g.offset[f])
            if s > k:
                continue
            times[:] = np.inf
            _kernels.family_times(g.dist_m[f], g.cos_b[f], g.sin_b[f], off, winds[k - s],
                                  winds[k], config.tas_mps, GROUND_SPEED_MODELS[model], True,
                                  times)
            for j in range(n_rows):
                i = j - off
                if 0 <= i < n_rows and np.isfinite(times[j]):
                    src.append((k - s) * n_rows + i)
                    dst.append(k * n_rows + j)
                    w.append(float(times[j]))
    size = n_cols * n_rows
    graph = scipy.sparse.csr_matrix((w, (src, dst)), shape=(size, size))
    dist = dijkstra(graph, directed=True, indices=route.origin_row)
    assert path.time_s == pytest.approx(dist[(n_cols - 1) * n_rows + route.dest_row],
                                        rel=1e-12)
    assert (np.diff(planner.grid.lon[route.cols]) > 0).all()
    assert len(path.rows) < n_cols  # some links did skip columns


def test_path_time_and_distance_are_consistent(rng):
    ens = random_ensemble(rng, n_members=1)
    planner = small_planner()
    route = planner.route((40.5, -10), (43.5, -5))
    path, = planner.solve(route, [deterministic(ens.north_mps[0, 0], ens.east_mps[0, 0])])
    ref = reference_link_times(planner, route, ens.north_mps[0, 0], ens.east_mps[0, 0])
    k = planner.config.fanout
    offsets = np.diff(path.rows)
    assert np.all(np.abs(offsets) <= k)
    times = ref[np.arange(offsets.size), offsets + k, path.rows[1:]]
    assert path.time_s == pytest.approx(times.sum(), rel=1e-6)
    lengths = great_circle_distance_m(path.lat_deg[:-1], path.lon_deg[:-1], path.lat_deg[1:],
                                      path.lon_deg[1:])
    assert path.distance_m == pytest.approx(lengths.sum(), rel=1e-6)
    assert (path.lat_deg[0], path.lon_deg[0]) == (40.5, -10.0)
    assert (path.lat_deg[-1], path.lon_deg[-1]) == (43.5, -5.0)


def test_unreachable_destination_is_a_clear_error():
    planner = small_planner(fanout=1)
    route = planner.route((40, -10), (44, -9))  # 16 rows north in 2 columns, K = 1
    zero = np.zeros((5, 6))
    with pytest.raises(UnreachableError, match=r'destination \(44, -9\) cannot be reached'):
        planner.solve(route, [deterministic(zero, zero)])


def test_headwind_stronger_than_tas_blocks_the_route():
    # K = 1: every link heads at least 56 deg off north, so a 45 m/s headwind has a
    # component above 37 m/s on each, more than the 30 m/s TAS (steeper links would fly).
    planner = small_planner(fanout=1, tas_mps=30.0)
    route = planner.route((42, -10), (42, -5))
    east = np.full((5, 6), -45.0)
    with pytest.raises(UnreachableError, match='ground speed <= 0'):
        planner.solve(route, [deterministic(np.zeros((5, 6)), east)])


@pytest.mark.parametrize(('origin', 'destination', 'match'), [
    ((42, -8), (43, -8), 'same grid column'),
    ((42, -8), (42, -8), 'same grid column'),
    ((39, -8), (42, -6), r'origin \(39, -8\) lies outside the planning grid'),
    ((42, -8), (42, 3), r'destination \(42, 3\) lies outside'),
    ((float('nan'), -8), (42, -6), 'expected a finite latitude'),
    ('x', (42, -6), 'expected \\(lat, lon\\) in degrees'),
], ids=['same-column', 'equal', 'origin-outside', 'destination-outside', 'nan', 'not-a-pair'])
def test_bad_routes(origin, destination, match):
    with pytest.raises(ParameterError, match=match):
        small_planner().route(origin, destination)


@pytest.mark.parametrize(('kwargs', 'match'), [
    ({'tas_mps': -1.0}, r'tas_mps=-1 \(-1.94384 kt\), expected 50 .. 770 kt'),
    ({'tas_mps': 400.0}, r'tas_mps=400 \(777.538 kt\), expected 50 .. 770 kt'),
    ({'fanout': 0}, r'fanout=0, expected 1 .. 400'),
    ({'fanout': 2.5}, 'fanout=2.5, expected an integer'),
    ({'fanout': True}, 'fanout=True, expected an integer'),
    ({'dlat_deg': 0.0}, r'dlat_deg=0, expected 0.001 .. 5'),
    ({'dlon_deg': -0.25}, r'dlon_deg=-0.25, expected 0.01 .. 10'),
    ({'ground_speed': 'fast'}, "ground_speed='fast', expected one of paper, triangle"),
    ({'stencil_span': 17}, r'stencil_span=17, expected 1 .. 16'),
], ids=['negative-tas', 'tas-above-770kt', 'zero-fanout', 'float-fanout', 'bool-fanout',
        'zero-dlat', 'negative-dlon', 'unknown-model', 'long-span'])
def test_bad_config(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        PlannerConfig(**kwargs)


def test_fanout_larger_than_grid_is_refused():
    with pytest.raises(ParameterError, match='fan-out K=40, expected 1 <= K < n_rows=17'):
        Planner(np.arange(40.0, 45.0), np.arange(-10.0, -4.0),
                PlannerConfig(fanout=40, dlat_deg=0.25, dlon_deg=0.5))
