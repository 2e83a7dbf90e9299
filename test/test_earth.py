"""WGS84 model against published values and closed forms."""

import numpy as np
import pytest

from sins_ukf_core import earth
from sins_ukf_core.constants import DEG, OMEGA_IE_RAD_S, WGS84_A_M, WGS84_B_M


@pytest.mark.parametrize(("lat_deg", "published"), [
    (0.0, 9.7803253359),     # WGS84 (NIMA TR8350.2) equatorial normal gravity
    (90.0, 9.8321849378),    # WGS84 polar normal gravity
    (-90.0, 9.8321849378),
])
def test_normal_gravity_at_equator_and_poles(lat_deg, published):
    assert earth.normal_gravity_magnitude(lat_deg * DEG, 0.0) == pytest.approx(published, abs=1e-9)


def test_normal_gravity_at_45_degrees_against_the_series():
    # TR8350.2's series form, 9.7803253359 (1 + 0.0053024 sin^2 - 0.0000058 sin^2 2phi), is
    # a truncation good to about 1e-6 m/s^2; the closed form gives 9.8061977 m/s^2 at 45 deg.
    lat = 45.0 * DEG
    series = 9.7803253359 * (1 + 0.0053024 * np.sin(lat) ** 2 - 0.0000058 * np.sin(2 * lat) ** 2)
    closed = earth.normal_gravity_magnitude(lat, 0.0)
    assert closed == pytest.approx(series, abs=2e-6)
    assert closed == pytest.approx(9.8061977, abs=1e-7)


def test_gravity_decreases_with_height_at_the_free_air_rate():
    # Free-air gradient about 3.086e-6 /s^2 near the surface.
    g0 = earth.normal_gravity_magnitude(45 * DEG, 0.0)
    g1 = earth.normal_gravity_magnitude(45 * DEG, 1000.0)
    assert (g0 - g1) / 1000.0 == pytest.approx(3.086e-6, rel=2e-3)


def test_geodetic_round_trip():
    rng = np.random.default_rng(0)
    lat = rng.uniform(-np.pi / 2, np.pi / 2, 200)
    lon = rng.uniform(-np.pi, np.pi, 200)
    h = rng.uniform(-500.0, 1e5, 200)
    back = earth.ecef_to_geodetic(earth.geodetic_to_ecef(lat, lon, h))
    np.testing.assert_allclose(back[:, 0], lat, atol=1e-11)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back[:, 1] - lon))), 0.0, atol=1e-12)
    np.testing.assert_allclose(back[:, 2], h, atol=1e-5)


def test_ecef_of_equator_and_pole():
    np.testing.assert_allclose(earth.geodetic_to_ecef(0.0, 0.0, 0.0), [WGS84_A_M, 0, 0], atol=1e-9)
    np.testing.assert_allclose(earth.geodetic_to_ecef(np.pi / 2, 0.0, 0.0), [0, 0, WGS84_B_M], atol=1e-6)


def test_enu_frame_columns():
    c_en = earth.dcm_ecef_from_enu(0.0, 0.0)
    # At (0, 0): East = +y, North = +z, Up = +x of ECEF.
    np.testing.assert_allclose(c_en, [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    c = earth.dcm_ecef_from_enu(0.7, -2.0)
    np.testing.assert_allclose(c.T @ c, np.eye(3), atol=1e-15)
    assert np.linalg.det(c) == pytest.approx(1.0)


def test_gravity_vector_points_down_the_normal():
    lat, lon = 30 * DEG, 60 * DEG
    r = earth.geodetic_to_ecef(lat, lon, 100.0)
    g_n = earth.dcm_ecef_from_enu(lat, lon).T @ earth.gravity_ecef(r)
    np.testing.assert_allclose(g_n[:2], 0.0, atol=1e-12)
    assert g_n[2] == pytest.approx(-earth.normal_gravity_magnitude(lat, 100.0))


def test_coriolis_is_minus_two_omega_cross_v():
    v = np.array([10.0, -3.0, 2.0])
    np.testing.assert_allclose(earth.coriolis_ecef(v), -2 * np.cross([0, 0, OMEGA_IE_RAD_S], v), atol=1e-18)


def test_linearised_gravity_matches_exact_model_near_reference():
    r0 = earth.geodetic_to_ecef(0.8, 0.3, 200.0)
    cloud = r0 + np.random.default_rng(1).uniform(-100.0, 100.0, (31, 3))
    gravity = earth.LinearisedGravity()
    # Second-order remainder: |d2g/dr2| ~ 3 GM / r^4 ~ 7e-13 /(m s^2), times (170 m)^2.
    np.testing.assert_allclose(gravity(cloud), earth.gravity_ecef(cloud), atol=3e-8)
