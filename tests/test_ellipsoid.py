"""Link geometry on the WGS-84 ellipsoid (issue 13, item 5): ``earth='wgs84'``."""

import numpy as np
import pytest
from pyproj import Geod

from grey_quant import quantify
from interval_planner import Planner, PlannerConfig, plan
from interval_planner.errors import ParameterError
from interval_planner.grid import EARTH_MODELS, LinkGeometry
from interval_planner.settings import BY_NAME
from wind_ingest import WindEnsemble

FLOAT32_REL = 1e-6  # the link lengths are stored in float32
GEOD = Geod(ellps='WGS84')


def test_the_setting_offers_the_models_of_the_grid():
    assert BY_NAME['earth'].choices == EARTH_MODELS
    assert PlannerConfig().earth == 'sphere'
    assert PlannerConfig(earth='wgs84').grid_key != PlannerConfig().grid_key
    with pytest.raises(ParameterError, match='earth=.*expected one of sphere, wgs84'):
        PlannerConfig(earth='clarke1866')
    with pytest.raises(ParameterError, match='expected one of sphere, wgs84'):
        LinkGeometry(np.arange(0.0, 2.0, 0.5), 0.5, 1, earth='ellipse')


@pytest.mark.parametrize(('span', 'offset', 'row'), [(1, 0, 5), (1, 3, 17), (1, -4, 40),
                                                     (3, 7, 22), (2, -5, 60)])
def test_wgs84_links_are_pyproj_geodesics(span, offset, row):
    """A few links, each against its own ``Geod.inv`` call from the two node positions."""
    lat = np.arange(30.0, 70.01, 0.5)
    dlon = 0.75
    g = LinkGeometry(lat, dlon, 5, span=4, slope=3, earth='wgs84')
    f = g.family[(span, offset)]
    lon0 = -42.0  # any meridian: the tables depend on the longitude difference only
    az, _, dist = GEOD.inv(lon0, lat[row - offset], lon0 + span * dlon, lat[row])
    assert g.dist_m[f, row] == pytest.approx(dist, rel=FLOAT32_REL)
    assert g.cos_b[f, row] == pytest.approx(np.cos(np.radians(az)), abs=1e-6)
    assert g.sin_b[f, row] == pytest.approx(np.sin(np.radians(az)), abs=1e-6)


def test_meridian_degree_against_the_sphere():
    """Hand-checkable: a degree of meridian is 110.574 km at the equator and 111.694 km at
    the pole on WGS-84, 111.195 km (6371 km x pi / 180) on the paper's sphere."""
    lat = np.array([0.0, 1.0, 89.0, 90.0])
    a_eq, _, eq = GEOD.inv(0.0, 0.0, 0.0, 1.0)
    a_po, _, po = GEOD.inv(0.0, 89.0, 0.0, 90.0)
    assert (a_eq, a_po) == (0.0, 0.0)
    assert eq == pytest.approx(110_574.4, abs=0.1)
    assert po == pytest.approx(111_693.9, abs=0.1)
    sphere_m = 6_371_000.0 * np.pi / 180
    assert sphere_m == pytest.approx(111_194.9, abs=0.1)
    # The link from row 0 to row 1 of the next column (1 deg north, 0.001 deg east): the
    # east step adds 0.5 (111.3 m)^2 / 110.6 km, well under a metre.
    for earth, want in (('wgs84', eq), ('sphere', sphere_m)):
        g = LinkGeometry(lat, 0.001, 1, earth=earth)
        got = float(g.dist_m[g.family[(1, 1)], 1])
        assert got == pytest.approx(want, abs=1.0), earth
    g = LinkGeometry(lat, 0.001, 1, earth='wgs84')
    assert float(g.dist_m[g.family[(1, 1)], 3]) == pytest.approx(po, abs=1.0)
    # The sphere is 0.56 % long at the equator and 0.45 % short at the pole.
    assert sphere_m / eq - 1 == pytest.approx(0.0056, abs=0.0001)
    assert sphere_m / po - 1 == pytest.approx(-0.0045, abs=0.0001)


def test_equator_east_step_against_the_sphere():
    """Along the equator a degree is a * pi / 180 = 111.319 km on WGS-84 (bearing east)."""
    g = LinkGeometry(np.array([-1.0, 0.0, 1.0]), 1.0, 1, earth='wgs84')
    f = g.family[(1, 0)]
    assert float(g.dist_m[f, 1]) == pytest.approx(6_378_137.0 * np.pi / 180, rel=FLOAT32_REL)
    assert (float(g.cos_b[f, 1]), float(g.sin_b[f, 1])) == pytest.approx((0.0, 1.0), abs=1e-7)


def calm(lat, lon):
    zeros = np.zeros((1, lat.size, lon.size))
    return WindEnsemble.one_step(lat, lon, zeros, zeros)


def test_zero_wind_lies_between_the_geodesic_and_the_snapped_geodesic():
    """No wind on the paper grid with earth='wgs84': the ellipsoidal geodesic <= the plan <=
    a feasible path of the graph, the geodesic's points snapped to each column's nearest row
    (as test_analytic does on the sphere)."""
    lat, lon = np.arange(30.0, 71.0), np.arange(-90.0, 11.0)
    config = PlannerConfig(earth='wgs84')
    planner = Planner(lat, lon, config)
    result = plan(quantify(calm(lat, lon), 'hull'), (30, -90), (60, 10), config, planner=planner)
    _, _, geodesic_m = GEOD.inv(-90.0, 30.0, 10.0, 60.0)
    grid = planner.grid
    # The geodesic's latitude at every column: intermediate points at those longitudes.
    line = GEOD.inv_intermediate(-90.0, 30.0, 10.0, 60.0, npts=4001, initial_idx=0,
                                 terminus_idx=0, return_back_azimuth=True)
    gc_lat = np.interp(grid.lon, np.asarray(line.lons), np.asarray(line.lats))
    rows = np.rint((gc_lat - 30.0) / config.dlat_deg).astype(int)
    assert (rows[0], rows[-1]) == (0, 600)
    assert np.abs(np.diff(rows)).max() <= config.fanout
    _, _, legs = GEOD.inv(grid.lon[:-1], grid.lat[rows[:-1]], grid.lon[1:], grid.lat[rows[1:]])
    snapped_m = float(np.sum(legs))
    for path in (result.no_wind, result.lower, result.upper, result.mean):
        assert geodesic_m * (1 - FLOAT32_REL) <= path.distance_m <= snapped_m * (1 + FLOAT32_REL)
        assert path.time_s == pytest.approx(path.distance_m / config.tas_mps, rel=FLOAT32_REL)
    assert snapped_m / geodesic_m - 1 < 0.01
    assert result.settings['earth'] == 'wgs84'
    # The route is 0.21 % longer on the ellipsoid than on the 6371 km sphere (the geodesics:
    # 7692.0 km against 7676.2 km), and so is the no-wind plan.
    sphere = plan(quantify(calm(lat, lon), 'hull'), (30, -90), (60, 10), PlannerConfig())
    assert result.no_wind.distance_m / sphere.no_wind.distance_m - 1 == pytest.approx(
        0.0021, abs=0.0002)


def test_for_config_refuses_another_earth():
    lat, lon = np.arange(40.0, 43.0), np.arange(-10.0, -7.0)
    planner = Planner(lat, lon, PlannerConfig(fanout=2, dlat_deg=0.5, dlon_deg=0.5))
    with pytest.raises(ParameterError, match='earth'):
        planner.for_config(PlannerConfig(fanout=2, dlat_deg=0.5, dlon_deg=0.5, earth='wgs84'))
