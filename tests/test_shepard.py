import numpy as np
import pytest

from interval_planner import ParameterError, PlanningGrid, ShepardWeights, great_circle_distance_m


def eq1(lat, lon, corners, values):
    """Eq. (1) as printed: products of the other three distances."""
    d = [great_circle_distance_m(lat, lon, a, b) for a, b in corners]
    num = sum(values[i] * np.prod([d[j] for j in range(4) if j != i]) for i in range(4))
    den = sum(np.prod([d[j] for j in range(4) if j != i]) for i in range(4))
    return num / den


@pytest.fixture
def setup(rng):
    coarse_lat = np.arange(40.0, 45.0)
    coarse_lon = np.arange(-10.0, -4.0)
    field = rng.normal(0, 10, (coarse_lat.size, coarse_lon.size))
    grid = PlanningGrid(40, 44, -10, -5, 0.25, 0.5)
    sw = ShepardWeights(coarse_lat, coarse_lon, grid.lat, grid.lon)
    return coarse_lat, coarse_lon, field, grid, sw


def test_exact_at_coarse_nodes(setup):
    coarse_lat, coarse_lon, field, grid, sw = setup
    fine = sw.apply(field)
    for i, lat in enumerate(coarse_lat):
        for j, lon in enumerate(coarse_lon):
            r, c = grid.node(lat, lon, 'node')
            assert fine[c, r] == field[i, j]


def test_equals_printed_eq1_between_nodes(setup):
    coarse_lat, coarse_lon, field, grid, sw = setup
    fine = sw.apply(field)
    for r, c in [(1, 1), (5, 3), (13, 8), (15, 9), (2, 7)]:
        lat, lon = grid.lat[r], grid.lon[c]
        i, j = int(np.floor(lat - 40)), int(np.floor(lon + 10))
        corners = [(coarse_lat[i], coarse_lon[j]), (coarse_lat[i + 1], coarse_lon[j]),
                   (coarse_lat[i], coarse_lon[j + 1]), (coarse_lat[i + 1], coarse_lon[j + 1])]
        values = [field[i, j], field[i + 1, j], field[i, j + 1], field[i + 1, j + 1]]
        assert fine[c, r] == pytest.approx(eq1(lat, lon, corners, values), rel=1e-12)


def test_between_cell_bounds_and_weights_sum_to_one(setup):
    _, _, field, grid, sw = setup
    np.testing.assert_allclose(sw.weights.sum(axis=-1), 1.0, rtol=1e-14)
    assert np.all(sw.weights >= 0)
    fine = sw.apply(field)
    for c in range(grid.lon.size):
        for r in range(grid.lat.size):
            i, j = sw.row_cell[r], sw.col_cell[c]
            cell = field[i:i + 2, j:j + 2]
            assert cell.min() - 1e-12 <= fine[c, r] <= cell.max() + 1e-12


def test_constant_field_is_reproduced(setup):
    _, _, field, _, sw = setup
    np.testing.assert_allclose(sw.apply(np.full_like(field, 7.5)), 7.5, rtol=1e-14)


def test_planning_grid_outside_wind_grid_is_refused():
    with pytest.raises(ParameterError, match='reach outside the wind grid 40..44 deg'):
        ShepardWeights(np.arange(40.0, 45.0), np.arange(-10.0, -4.0),
                       np.arange(39.0, 44.0), np.arange(-10.0, -4.0))


def test_paper_grid_shape():
    assert PlanningGrid(30, 70, -90, 10, 0.05, 0.25).shape == (801, 401)
