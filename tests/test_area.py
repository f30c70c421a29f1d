"""Routes on any grid (interval_planner.area): longitudes modulo 360, the shorter way round,
global grids cut to the route, and refusals instead of the long way round."""

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import PlannerConfig, great_circle_distance_m, plan
from interval_planner.area import fit_to_route, route_window, shorter_way
from interval_planner.errors import ParameterError
from interval_planner.exact import rigid_rotation_time_s, rigid_rotation_wind
from wind_ingest import WindEnsemble

GLOBAL_LAT, GLOBAL_LON = np.arange(-90.0, 90.1, 2.5), np.arange(0.0, 357.6, 2.5)
CONFIG = PlannerConfig(dlat_deg=0.25, dlon_deg=0.5, fanout=8)
U_MPS = 40.0


def rotation(lat, lon):
    east, north = rigid_rotation_wind(lat, lon, U_MPS)
    return quantify(WindEnsemble.one_step(lat, lon, east[None], north[None]), 'hull')


@pytest.mark.parametrize(('origin', 'destination', 'expected'), [
    ((30, 270), (60, 10), ((30, -90), (60, 10))),
    ((35, 140), (37, -122), ((35, 140), (37, 238))),
    ((37, -122), (35, 140), ((37, -122), (35, -220))),
    ((10, 179), (10, -179), ((10, 179), (10, 181))),
])
def test_the_shorter_way_round(origin, destination, expected):
    assert shorter_way(origin, destination) == expected


def test_window_holds_the_great_circle_with_its_margin():
    w = route_window((30, -90), (60, 10), margin_deg=5.0)
    assert (w.lon_min, w.lon_max) == (-95.0, 15.0)
    assert w.lat_min == pytest.approx(25.0) and 60.0 + 5.0 < w.lat_max < 75.0  # bulges north


@pytest.mark.parametrize(('origin', 'destination'), [
    ((30, 270), (60, 10)),      # the case: 270 E is 90 W; eastbound, 10 h
    ((30, -90), (60, 10)),
    ((35, 140), (37, -122)),    # Tokyo -> San Francisco, across the antimeridian
])
def test_global_grids_plan_the_shorter_way_on_a_cut_grid(origin, destination):
    iv = rotation(GLOBAL_LAT, GLOBAL_LON)
    result = plan(iv, origin, destination, CONFIG)
    exact = rigid_rotation_time_s(*shorter_way(origin, destination), CONFIG.tas_mps, U_MPS)
    # The coarse 0.5 deg, K = 8 grid of this test is ~1.5 % slow on its own (grid bias); the
    # long way round would take more than half as long again.
    assert abs(result.lower.time_s / exact - 1) < 0.02
    assert result.settings['direction'] == 'eastbound'
    rows, cols = result.settings['grid_shape']
    assert rows * cols < 0.25 * (180 / 0.25) * (360 / 0.5)  # far from planet-sized
    far = great_circle_distance_m(*origin, *destination)
    assert result.no_wind.distance_m < 1.03 * far  # the shorter way (the long: > 2x)


def test_a_regional_grid_that_misses_the_shorter_way_is_refused():
    # Both ends lie on this grid (170 W .. 170 E), but the shorter way between them crosses
    # the antimeridian, which it does not hold: refused, not planned the long way round.
    lat, lon = np.arange(20.0, 61.0), np.arange(-170.0, 171.0)
    iv = rotation(lat, lon)
    with pytest.raises(ParameterError, match='not planned the long way round'):
        plan(iv, (35, 160), (37, -160), CONFIG)
    with pytest.raises(ParameterError, match=r'destination \(37, 175\) lies outside the '
                                             r'planning grid: its longitudes are -170..170'):
        plan(iv, (35, 160), (37, 175), CONFIG)
    fit = fit_to_route(iv, (35, 100), (37, 160 - 360), None, 10.0)  # 160 E as -200
    assert fit.destination[1] == pytest.approx(160.0)


def test_a_regional_grid_smaller_than_the_window_is_used_whole():
    lat, lon = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
    iv = rotation(lat, lon)
    fit = fit_to_route(iv, (30, 270), (60, 370), None, 10.0)
    assert fit.window is None and fit.intervals is iv
    assert fit.origin == (30.0, -90.0) and fit.destination == (60.0, 10.0)


def test_a_global_grid_cut_to_the_route_cuts_its_temperature_too():
    # Temperature (K) that names its node: 200 + lat/10 + lon/1000, checkable after the cut.
    east, north = rigid_rotation_wind(GLOBAL_LAT, GLOBAL_LON, U_MPS)
    t = 200.0 + GLOBAL_LAT[:, None] / 10.0 + GLOBAL_LON[None, :] / 1000.0
    ens = WindEnsemble.one_step(GLOBAL_LAT, GLOBAL_LON, east[None], north[None],
                                temperature_k=t[None])
    fit = fit_to_route(quantify(ens, 'hull'), (30, -90), (60, 10), ensemble=ens)
    lat, lon = fit.intervals.lat_deg, fit.intervals.lon_deg
    assert lat.size < GLOBAL_LAT.size
    want = 200.0 + lat[:, None] / 10.0 + np.mod(lon, 360.0)[None, :] / 1000.0
    np.testing.assert_allclose(fit.intervals.temperature_k[0], want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.ensemble.temperature_k[0, 0], want, rtol=0, atol=1e-9)
    assert fit.ensemble.east_mps.shape[-2:] == want.shape
