"""The wind-triangle model in closed-form cases (its link times and its bracket are tested
with the paper model's, in test_bellman and test_interval)."""

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import (
    PlannerConfig,
    UnreachableError,
    great_circle_distance_m,
    plan,
)
from wind_ingest import WindEnsemble


@pytest.mark.parametrize('v_mps', [20.0, -35.0])
def test_uniform_crosswind_along_the_equator(v_mps):
    """A uniform north wind across an eastbound equator route: with the wind triangle the
    straight track takes d / sqrt(TAS^2 - v^2) (the ground velocities form a disc, so the
    straight track is optimal); the paper's model ignores the crosswind: d / TAS."""
    lat, lon = np.arange(-2.0, 3.0), np.arange(0.0, 11.0)
    ens = WindEnsemble.one_step(lat, lon, np.zeros((1, 5, 11)), np.full((1, 5, 11), v_mps))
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
    ens = WindEnsemble.one_step(lat, lon, np.zeros((1, 5, 11)), np.full((1, 5, 11), 50.0))
    config = PlannerConfig(tas_mps=40.0, fanout=1, dlat_deg=0.1, dlon_deg=0.25,
                           ground_speed='triangle')
    with pytest.raises(UnreachableError, match='cannot be reached'):
        plan(quantify(ens, 'hull'), (0, 0), (0, 10), config)
    # The paper's model knows no crosswind and flies it.
    paper = PlannerConfig(tas_mps=40.0, fanout=1, dlat_deg=0.1, dlon_deg=0.25)
    assert plan(quantify(ens, 'hull'), (0, 0), (0, 10), paper).lower.time_s > 0
