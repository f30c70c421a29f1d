"""Cases with answers known in closed form."""

import numpy as np
import pytest

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, great_circle_distance_m, plan
from wind_ingest import WindEnsemble

FLOAT32_REL = 1e-6  # the link lengths are stored in float32


def great_circle_lat(lat1, lon1, lat2, lon2, lon):
    """Latitude of the great circle through two points at longitude ``lon`` [deg]."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    l1, l2, lam = np.radians(lon1), np.radians(lon2), np.radians(lon)
    return np.degrees(np.arctan((np.tan(p1) * np.sin(l2 - lam) + np.tan(p2) * np.sin(lam - l1))
                                / np.sin(l2 - l1)))


def calm(lat, lon, n_members=1):
    zeros = np.zeros((n_members, lat.size, lon.size))
    return WindEnsemble.one_step(lat, lon, zeros, zeros)


def test_zero_wind_is_the_grids_best_great_circle():
    """No wind on the paper grid: gc <= optimum <= the great circle snapped to the grid."""
    lat, lon = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
    config = PlannerConfig()
    planner = Planner(lat, lon, config)
    result = plan(quantify(calm(lat, lon), 'hull'), (30, -90), (60, 10), config, planner=planner)
    gc_m = great_circle_distance_m(30, -90, 60, 10)
    # A feasible path of the graph: at each column the grid row nearest the great circle.
    grid = planner.grid
    rows = np.rint((great_circle_lat(30, -90, 60, 10, grid.lon) - 30.0) / 0.05).astype(int)
    assert np.abs(np.diff(rows)).max() <= config.fanout
    snapped_m = great_circle_distance_m(grid.lat[rows[:-1]], grid.lon[:-1], grid.lat[rows[1:]],
                                        grid.lon[1:]).sum()
    for path in (result.no_wind, result.lower, result.upper, result.mean):
        assert gc_m * (1 - FLOAT32_REL) <= path.distance_m <= snapped_m * (1 + FLOAT32_REL)
        assert path.time_s == pytest.approx(path.distance_m / config.tas_mps, rel=FLOAT32_REL)
    # The discretisation costs well under 1 % on this grid.
    assert snapped_m / gc_m - 1 < 0.01


@pytest.mark.parametrize(('origin', 'destination', 'sign'), [
    ((0, 0), (0, 10), +1), ((0, 10), (0, 0), -1)], ids=['tailwind-east', 'headwind-west'])
def test_uniform_east_wind_along_the_equator(origin, destination, sign):
    """A uniform eastward wind u along the equator: t = d / (TAS +- u) on the straight path.

    With a tailwind every link time is d_i / (TAS + u sin(theta_i)) >= d_i / (TAS + u), so
    the equator is optimal; with a headwind of less than TAS / 2 a detour loses too.
    """
    lat, lon = np.arange(-2.0, 3.0), np.arange(0.0, 11.0)
    u_mps, tas_mps = 20.0, 200.0
    ens = WindEnsemble.one_step(lat, lon, np.full((1, 5, 11), u_mps), np.zeros((1, 5, 11)))
    config = PlannerConfig(tas_mps=tas_mps, fanout=4, dlat_deg=0.1, dlon_deg=0.25)
    result = plan(quantify(ens, 'hull'), origin, destination, config, ensemble=ens)
    d_m = great_circle_distance_m(0, 0, 0, 10)
    expected_s = d_m / (tas_mps + sign * u_mps)
    for path in (result.lower, result.upper, result.mean, result.members[0]):
        assert path.time_s == pytest.approx(expected_s, rel=FLOAT32_REL)
        np.testing.assert_array_equal(path.lat_deg, 0.0)
    assert result.no_wind.time_s == pytest.approx(d_m / tas_mps, rel=FLOAT32_REL)
    lon_expected = np.arange(0.0, 10.001, 0.25)
    np.testing.assert_allclose(result.lower.lon_deg, lon_expected if sign > 0
                               else lon_expected[::-1])
