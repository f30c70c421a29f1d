"""The wind-triangle ground-speed model: link times, bounds, and closed-form cases."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grey_quant import quantify
from interval_planner import (
    Planner,
    PlannerConfig,
    UnreachableError,
    _kernels,
    great_circle_distance_m,
    initial_bearing_rad,
    plan,
)
from tests.conftest import random_ensemble
from tests.test_interval import LAT, LON, random_intervals
from wind_ingest import WindEnsemble


def test_triangle_link_times_match_the_formula(rng):
    ens = random_ensemble(rng, n_members=1, scale_mps=30.0)
    config = PlannerConfig(tas_mps=60.0, fanout=3, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed='triangle')
    planner = Planner(ens.lat_deg, ens.lon_deg, config)
    route = planner.route((41, -10), (43, -5))
    n, e = ens.north_mps[0], ens.east_mps[0]
    winds = planner.sweep_winds(route, [(n, n, e, e, True)])[0]
    g = planner.geometry
    table = np.empty((winds.shape[0] - 1, *g.dist_m.shape), np.float32)
    _kernels.link_time_table(g.dist_m, g.cos_b, g.sin_b, g.offset, winds, config.tas_mps,
                             _kernels.TRIANGLE, True, table)
    fine_n, fine_e = planner.shepard.apply(n), planner.shepard.apply(e)
    grid, k = planner.grid, config.fanout
    checked = unflyable = 0
    for step in range(route.cols.size - 1):
        c0, c1 = route.cols[step], route.cols[step + 1]
        for o in range(2 * k + 1):
            for j in range(grid.lat.size):
                i = j - (o - k)
                if not 0 <= i < grid.lat.size:
                    continue
                args = grid.lat[i], grid.lon[c0], grid.lat[j], grid.lon[c1]
                theta = initial_bearing_rad(*args)
                wn = 0.5 * (fine_n[c0, i] + fine_n[c1, j])
                we = 0.5 * (fine_e[c0, i] + fine_e[c1, j])
                tail = wn * np.cos(theta) + we * np.sin(theta)
                cross = we * np.cos(theta) - wn * np.sin(theta)
                if abs(cross) >= config.tas_mps or tail + np.sqrt(
                        config.tas_mps**2 - cross**2) <= 0:
                    assert np.isinf(table[step, o, j])
                    unflyable += 1
                    continue
                ref = great_circle_distance_m(*args) / (
                    tail + np.sqrt(config.tas_mps**2 - cross**2))
                assert table[step, o, j] == pytest.approx(ref, rel=2e-5)
                checked += 1
    assert checked > 1000 and unflyable > 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), fanout=st.integers(2, 5))
def test_triangle_interval_brackets_every_wind_inside_it(seed, fanout):
    rng = np.random.default_rng(seed)
    iv = random_intervals(rng)
    config = PlannerConfig(tas_mps=100.0, fanout=fanout, dlat_deg=0.25, dlon_deg=0.5,
                           ground_speed='triangle')
    planner = Planner(LAT, LON, config)
    origin, destination = (float(rng.uniform(40, 44)), -10.0), (float(rng.uniform(40, 44)), -5.0)
    result = plan(iv, origin, destination, config, planner=planner)
    assert result.settings['ground_speed'] == 'triangle'
    route = planner.route(origin, destination)
    t = rng.uniform(0, 1, (6, 2, LAT.size, LON.size))
    t[0], t[1] = 0.0, 1.0
    east = iv.east_lo_mps + t[:, 0] * (iv.east_hi_mps - iv.east_lo_mps)
    north = iv.north_lo_mps + t[:, 1] * (iv.north_hi_mps - iv.north_lo_mps)
    winds = planner.sweep_winds(route, [(n, n, e, e, True) for n, e in
                                        zip(north, east, strict=True)])
    for path in planner.solve(route, winds):
        assert result.lower.time_s <= path.time_s <= result.upper.time_s


@pytest.mark.parametrize('v_mps', [20.0, -35.0])
def test_uniform_crosswind_along_the_equator(v_mps):
    """A uniform north wind across an eastbound equator route: with the wind triangle the
    straight track takes d / sqrt(TAS^2 - v^2) (the ground velocities form a disc, so the
    straight track is optimal); the paper's model ignores the crosswind: d / TAS."""
    lat, lon = np.arange(-2.0, 3.0), np.arange(0.0, 11.0)
    ens = WindEnsemble(lat, lon, np.zeros((1, 5, 11)), np.full((1, 5, 11), v_mps))
    tas = 200.0
    d = great_circle_distance_m(0, 0, 0, 10)
    for model, expected in (('triangle', d / np.sqrt(tas**2 - v_mps**2)), ('paper', None)):
        config = PlannerConfig(tas_mps=tas, fanout=4, dlat_deg=0.1, dlon_deg=0.25,
                               ground_speed=model)
        result = plan(quantify(ens, 'hull'), (0, 0), (0, 10), config, ensemble=ens)
        if model == 'triangle':
            assert result.lower.time_s == pytest.approx(expected, rel=1e-6)
            np.testing.assert_array_equal(result.lower.lat_deg, 0.0)
        else:  # the paper's model even gains by crabbing north with the wind
            assert result.lower.time_s <= d / tas * (1 + 1e-6)


def test_crosswind_stronger_than_tas_is_unflyable():
    lat, lon = np.arange(-2.0, 3.0), np.arange(0.0, 11.0)
    ens = WindEnsemble(lat, lon, np.zeros((1, 5, 11)), np.full((1, 5, 11), 50.0))
    config = PlannerConfig(tas_mps=40.0, fanout=1, dlat_deg=0.1, dlon_deg=0.25,
                           ground_speed='triangle')
    with pytest.raises(UnreachableError, match='cannot be reached'):
        plan(quantify(ens, 'hull'), (0, 0), (0, 10), config)
    # The paper's model knows no crosswind and flies it.
    paper = PlannerConfig(tas_mps=40.0, fanout=1, dlat_deg=0.1, dlon_deg=0.25)
    assert plan(quantify(ens, 'hull'), (0, 0), (0, 10), paper).lower.time_s > 0
