"""Against exact answers: the grid bias of each stencil, the models, the probability method."""

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, great_circle_distance_m, plan
from interval_planner.exact import rigid_rotation_time_s, rigid_rotation_wind
from interval_planner.probability import cluster_paths, probability_method
from wind_ingest import SyntheticJet, WindEnsemble, synthetic_ensemble

LAT, LON = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
ROUTE = (30.0, -90.0), (60.0, 10.0)
FINE = {'stencil_span': 4, 'stencil_slope': 4}


def winds(east, north):
    return quantify(WindEnsemble.one_step(LAT, LON, east[None], north[None]), 'hull')


def test_exact_rotation_time_reduces_to_the_great_circle():
    tas = 200.0
    assert rigid_rotation_time_s(*ROUTE, tas, 0.0) == pytest.approx(
        great_circle_distance_m(*ROUTE[0], *ROUTE[1]) / tas, rel=1e-12)
    # Along the equator the rotation is a uniform tailwind: t = d / (TAS + U).
    assert rigid_rotation_time_s((0, 0), (0, 30), tas, 40.0) == pytest.approx(
        great_circle_distance_m(0, 0, 0, 30) / (tas + 40.0), rel=1e-9)


@pytest.mark.parametrize(('stencil', 'bound'), [({}, 0.004), (FINE, 0.001)],
                         ids=['paper-stencil', 'fine-stencil'])
def test_no_wind_bias_against_the_great_circle(stencil, bound):
    zero = np.zeros((LAT.size, LON.size))
    config = PlannerConfig(**stencil)
    result = plan(winds(zero, zero), *ROUTE, config)
    error = result.no_wind.distance_m / great_circle_distance_m(*ROUTE[0], *ROUTE[1]) - 1
    assert 0 <= error < bound


def test_fine_stencil_and_wind_triangle_within_0_1_percent_of_the_exact_time():
    east, north = rigid_rotation_wind(LAT, LON, 60.0)
    config = PlannerConfig(ground_speed='triangle', **FINE)
    result = plan(winds(east, north), *ROUTE, config)
    exact = rigid_rotation_time_s(*ROUTE, config.tas_mps, 60.0)
    assert abs(result.lower.time_s / exact - 1) < 0.001
    # The paper's model ignores the crosswind and comes out too fast by more than that.
    paper = plan(winds(east, north), *ROUTE, PlannerConfig(**FINE))
    assert paper.lower.time_s < exact * (1 - 0.002)


def test_clustering_groups_identical_paths():
    ens = synthetic_ensemble(SyntheticJet(n_members=6))
    twins = ens.replace(east_mps=np.concatenate([ens.east_mps[:, :2]] * 3, axis=1),
                        north_mps=np.concatenate([ens.north_mps[:, :2]] * 3, axis=1))
    planner = Planner(twins.lat_deg, twins.lon_deg, PlannerConfig(dlat_deg=0.25, dlon_deg=1.0,
                                                                  fanout=5))
    route = planner.route(*ROUTE)
    result = probability_method(planner, route, twins, n_clusters=2)
    groups = sorted(sorted(c.members) for c in result.clusters)
    assert groups == [[0, 2, 4], [1, 3, 5]]
    for c in result.clusters:
        assert c.time_min_s == c.time_max_s == c.time_s
    assert cluster_paths(result.paths, planner.grid.lon[route.cols], 10)[0].members  # k > n
