"""Camera (Sec III-C): projection, in-view test, inverse map, sensor model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavtrack_env import camera
from uavtrack_env.params import CameraParams

RNG = np.random.default_rng(1)
N = 500
F = CameraParams().f
M = CameraParams().M


def test_focal_length_matches_the_errata_default():
    # M = 640 px, nu = 60 deg -> f = 320 / tan(30 deg) = 554.3 px (ERRATA table)
    assert F == pytest.approx(554.256, abs=1e-3)
    assert camera.focal_length(640, math.radians(60)) == pytest.approx(F, rel=1e-12)
    assert camera.focal_length(640, math.radians(90)) == pytest.approx(320.0, rel=1e-12)


def _random_attitude_and_mount(n):
    phi = RNG.uniform(-np.pi / 3, np.pi / 3, n)
    gamma = RNG.uniform(-np.pi / 4, np.pi / 4, n)
    az = RNG.uniform(-np.pi, np.pi, n)
    el = RNG.uniform(-np.pi / 3, np.pi / 3, n)
    return phi, gamma, az, el


@pytest.mark.parametrize("mount", [False, True])
def test_pixel_to_angles_to_pixel_round_trip(mount):
    phi, gamma, az, el = _random_attitude_and_mount(N)
    if not mount:
        az, el = 0.0, 0.0
    ex = RNG.uniform(-M / 2, M / 2, N)
    ey = RNG.uniform(-M / 2, M / 2, N)
    eta, xi = camera.pixels_to_angles(ex, ey, phi, gamma, F, az, el)
    ex2, ey2, z = camera.angles_to_pixels(eta, xi, phi, gamma, F, az, el)
    assert np.all(z > 0)
    np.testing.assert_allclose(ex2, ex, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ey2, ey, rtol=0, atol=1e-9)


def test_angles_to_pixels_to_angles_round_trip():
    phi, gamma, az, el = _random_attitude_and_mount(N)
    # directions within 25 deg of the optical axis are always in view (half fov 30 deg)
    ex0 = RNG.uniform(-0.4, 0.4, N) * M
    ey0 = RNG.uniform(-0.4, 0.4, N) * M
    eta, xi = camera.pixels_to_angles(ex0, ey0, phi, gamma, F, az, el)
    ex, ey, z = camera.angles_to_pixels(eta, xi, phi, gamma, F, az, el)
    eta2, xi2 = camera.pixels_to_angles(ex, ey, phi, gamma, F, az, el)
    np.testing.assert_allclose(np.angle(np.exp(1j * (eta2 - eta))), 0.0, atol=1e-12)
    np.testing.assert_allclose(xi2, xi, atol=1e-12)


def test_project_level_flight_closed_form():
    # gamma = phi = 0: a target d ahead, y to the right, h below -> f (y/d, h/d)
    d, y, h = RNG.uniform(50, 500, N), RNG.uniform(-100, 100, N), RNG.uniform(-100, 100, N)
    ex, ey, z = camera.project(np.stack([d, y, h], -1), 0.0, 0.0, F)
    np.testing.assert_allclose(ex, F * y / d, rtol=1e-12)
    np.testing.assert_allclose(ey, F * h / d, rtol=1e-12)
    np.testing.assert_allclose(z, d, rtol=1e-12)


def test_pitch_moves_the_horizon_down_by_f_tan_gamma():
    # nose up by gamma: a point far ahead on the horizon appears f tan(gamma) below the centre
    gamma = RNG.uniform(-0.7, 0.7, N)
    ex, ey, z = camera.project(np.tile([1000.0, 0, 0], (N, 1)), gamma, 0.0, F)
    np.testing.assert_allclose(ex, 0.0, atol=1e-9)
    np.testing.assert_allclose(ey, F * np.tan(gamma), rtol=1e-12)


def test_roll_rotates_the_image_about_its_centre():
    # with gamma = 0, rolling by phi turns the level-flight pixel (a, b) into
    # (cos phi a + sin phi b, -sin phi a + cos phi b): camera coordinates are (c y + s h, -s y + c h, d)
    d = np.stack([RNG.uniform(50, 500, N), RNG.uniform(-100, 100, N), RNG.uniform(-100, 100, N)], -1)
    phi = RNG.uniform(-1.2, 1.2, N)
    a, b, _ = camera.project(d, 0.0, 0.0, F)
    ex, ey, _ = camera.project(d, 0.0, phi, F)
    np.testing.assert_allclose(ex, np.cos(phi) * a + np.sin(phi) * b, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(ey, -np.sin(phi) * a + np.cos(phi) * b, rtol=1e-10, atol=1e-9)
    # roll right: a target below-ahead appears on the right of the image
    ex, ey, _ = camera.project(np.array([200.0, 0.0, 50.0]), 0.0, 0.3, F)
    assert ex > 0 and ey > 0


def test_target_on_the_optical_axis_is_at_the_centre_at_any_roll():
    # forward camera: the optical axis is the velocity vector (cos gamma, 0, -sin gamma) in v1
    gamma = RNG.uniform(-0.78, 0.78, N)
    phi = RNG.uniform(-np.pi, np.pi, N)
    dist = RNG.uniform(10, 2000, N)
    d = dist[:, None] * np.stack([np.cos(gamma), np.zeros(N), -np.sin(gamma)], -1)
    ex, ey, z = camera.project(d, gamma, phi, F)
    np.testing.assert_allclose(ex, 0.0, atol=1e-9)
    np.testing.assert_allclose(ey, 0.0, atol=1e-9)
    np.testing.assert_allclose(z, dist, rtol=1e-12)
    # and the centre pixel maps back to eta = 0, xi = gamma (flying the velocity vector at the target)
    eta, xi = camera.pixels_to_angles(np.zeros(N), np.zeros(N), phi, gamma, F)
    np.testing.assert_allclose(eta, 0.0, atol=1e-12)
    np.testing.assert_allclose(xi, gamma, atol=1e-12)


def test_mounted_camera_centres_its_own_axis():
    # level flight: the optical axis of a camera mounted at (az, el) points at eta = az, xi = el
    az = RNG.uniform(-np.pi, np.pi, N)
    el = RNG.uniform(-1.2, 1.2, N)
    ex, ey, z = camera.angles_to_pixels(az, el, 0.0, 0.0, F, az, el)
    np.testing.assert_allclose(ex, 0.0, atol=1e-9)
    np.testing.assert_allclose(ey, 0.0, atol=1e-9)
    assert np.all(z > 0)


def test_in_view():
    ex = np.array([0.0, 320.0, 320.1, -320.0, 0.0, 0.0, 100.0])
    ey = np.array([0.0, -320.0, 0.0, 0.0, -320.1, 0.0, 100.0])
    z = np.array([1.0, 1.0, 1.0, 1.0, 1.0, -1.0, 0.0])
    np.testing.assert_array_equal(camera.in_view(ex, ey, z, 640), [True, True, False, True, False, False, False])
    # a target behind the UAV is never in view, even if its "pixel" is central
    ex, ey, z = camera.project(np.array([-100.0, 0.0, 0.0]), 0.0, 0.0, F)
    assert z < 0 and not camera.in_view(ex, ey, z, M)


def test_measure_noise_and_missed_detections():
    n = 200_000
    rng = np.random.default_rng(7)
    ex, ey = rng.uniform(-300, 300, (2, n))
    normal = rng.standard_normal((n, 2))
    u = rng.random(n)
    vis = rng.random(n) < 0.8
    zx, zy, det = camera.measure(ex, ey, vis, normal, u, 2.0, 0.25)
    np.testing.assert_allclose(zx - ex, 2.0 * normal[:, 0])
    np.testing.assert_allclose(zy - ey, 2.0 * normal[:, 1])
    assert not det[~vis].any()  # never a detection out of view
    assert np.mean(det[vis]) == pytest.approx(0.75, abs=0.01)
    assert np.std(zx - ex) == pytest.approx(2.0, rel=0.01)
