"""The Planner methods a fleet shares sweeps through: cached fine-grid winds and the batched
backtrack give what the one-flight methods give, to the bit, on both stencils."""

from __future__ import annotations

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner.planner import Planner, PlannerConfig, Route, WindBound
from tests.conftest import random_ensemble


@pytest.mark.parametrize('config', [
    PlannerConfig(dlat_deg=0.5, dlon_deg=0.5, fanout=4),
    PlannerConfig(dlat_deg=0.5, dlon_deg=0.5, fanout=4, stencil_span=3),
], ids=['next-column', 'span-3'])
def test_fine_winds_and_backtrack_many_equal_the_one_route_methods(rng, config):
    ens = random_ensemble(rng, n_members=3, lat=(40.0, 46.0), lon=(-20.0, -5.0))
    iv = quantify(ens)
    planner = Planner(iv.lat_deg, iv.lon_deg, config)
    assert planner.next_column_links == (config.stencil_span == 1)
    bounds = [WindBound.of_intervals(iv, fast=True), WindBound.of_intervals(iv, fast=False),
              *(WindBound.exact(ens.east_mps[0, m], ens.north_mps[0, m]) for m in range(3))]
    fine = planner.fine_winds()
    for eastbound in (True, False):
        origin, far = ((41.0, -19.0), (45.0, -6.0)) if eastbound else ((45.0, -6.0),
                                                                       (41.0, -19.0))
        sweep_route = planner.route(origin, far)
        plain = planner.sweep_winds(sweep_route, bounds)
        cached = planner.sweep_winds(sweep_route, bounds, fine)
        np.testing.assert_array_equal(plain, cached)
        assert cached.dtype == np.float32
        # destinations at three columns, each also swept on its own
        step = 1 if eastbound else -1
        routes = [Route(sweep_route.origin_row, sweep_route.origin_col, row,
                        sweep_route.dest_col - step * back)
                  for row, back in ((2, 0), (9, 4), (5, 11))]
        tables = planner.sweep_tables(sweep_route, cached, [b.fast for b in bounds])
        many = planner.backtrack_many(routes, *tables)
        for route, paths in zip(routes, many, strict=True):
            assert not isinstance(paths, Exception)
            alone = planner.sweep_tables(route, planner.sweep_winds(route, bounds),
                                         [b.fast for b in bounds])
            for b, path in enumerate(paths):
                ref = planner.backtrack(route, *(t[b] for t in alone))
                assert path.time_s == ref.time_s and path.distance_m == ref.distance_m
                np.testing.assert_array_equal(path.rows, ref.rows)
                np.testing.assert_array_equal(path.lon_deg, ref.lon_deg)
    assert len(fine) == 4 + 2 * 3  # each coarse array interpolated once, both directions
