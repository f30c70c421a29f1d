import numpy as np
import pytest

from interval_planner import EARTH_RADIUS_M, great_circle_distance_m, initial_bearing_rad


def haversine_m(lat1, lon1, lat2, lon2, r=EARTH_RADIUS_M):
    """Independent formula (haversine) for the same great-circle distance."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    dp, dl = p2 - p1, np.radians(lon2 - lon1)
    a = np.sin(dp / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(dl / 2) ** 2
    return 2 * r * np.arcsin(np.sqrt(a))


def eq2_with_eq3_vectors(lat1, lon1, lat2, lon2, r=EARTH_RADIUS_M):
    """Eqs. (2)-(3) as the paper builds them: unit vectors, their cross and dot products."""
    def vec(lat, lon):
        lat, lon = np.radians(lat), np.radians(lon)
        return np.stack(np.broadcast_arrays(np.cos(lat) * np.cos(lon),
                                            np.cos(lat) * np.sin(lon), np.sin(lat)), axis=-1)
    p1, p2 = vec(lat1, lon1), vec(lat2, lon2)
    return r * np.arctan2(np.linalg.norm(np.cross(p1, p2), axis=-1), np.sum(p1 * p2, axis=-1))


def test_distance_equals_the_vector_form_of_eqs_2_3(rng):
    lat1, lat2 = rng.uniform(-89, 89, (2, 500))
    lon1, lon2 = rng.uniform(-180, 360, (2, 500))
    np.testing.assert_allclose(great_circle_distance_m(lat1, lon1, lat2, lon2),
                               eq2_with_eq3_vectors(lat1, lon1, lat2, lon2), rtol=1e-9,
                               atol=1e-4)


def test_one_degree_on_equator_and_meridian():
    one_deg_m = EARTH_RADIUS_M * np.pi / 180
    assert great_circle_distance_m(0, 0, 0, 1) == pytest.approx(one_deg_m, rel=1e-14)
    assert great_circle_distance_m(10, 20, 11, 20) == pytest.approx(one_deg_m, rel=1e-12)


def test_past_ninety_degrees_and_antipodes():
    # eq. (2) with arcsin would give the wrong answer past 90 deg of arc.
    assert great_circle_distance_m(0, 0, 0, 120) == pytest.approx(
        EARTH_RADIUS_M * np.radians(120), rel=1e-13)
    assert great_circle_distance_m(30, -90, -30, 90) == pytest.approx(
        np.pi * EARTH_RADIUS_M, rel=1e-12)


def test_distance_matches_haversine(rng):
    lat1, lat2 = rng.uniform(-80, 80, (2, 200))
    lon1, lon2 = rng.uniform(-180, 180, (2, 200))
    np.testing.assert_allclose(great_circle_distance_m(lat1, lon1, lat2, lon2),
                               haversine_m(lat1, lon1, lat2, lon2), rtol=1e-9, atol=1e-3)


@pytest.mark.parametrize(('lat2', 'lon2', 'expected_deg'), [
    (10, 0, 0.0), (0, 10, 90.0), (-10, 0, 180.0), (0, -10, -90.0),
    # south-west from the equator: y = -sin5 cos5, x = -sin5, so the bearing is
    # atan2(-cos5, -1) = -180 + atan(cos 5 deg); arctan(y/x) would give +44.9 instead.
    (-5, -5, -180.0 + np.degrees(np.arctan(np.cos(np.radians(5.0))))),
], ids=['north', 'east', 'south', 'west', 'south-west'])
def test_bearing_quadrants(lat2, lon2, expected_deg):
    got = np.degrees(initial_bearing_rad(0, 0, lat2, lon2))
    assert got == pytest.approx(expected_deg, abs=1e-3)


def test_bearing_known_route():
    # Heading east along 45 N the great circle starts north of east by asin(...) with
    # tan(beta) = 1 / (sin(45) * tan(dlon / 2)) (Napier, isosceles spherical triangle).
    dlon = np.radians(10.0)
    expected = np.degrees(np.arctan(1.0 / (np.sin(np.radians(45)) * np.tan(dlon / 2))))
    assert np.degrees(initial_bearing_rad(45, 0, 45, 10)) == pytest.approx(expected, rel=1e-12)
