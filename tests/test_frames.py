"""Rotation matrices of Sec II (uavtrack_env.frames) against hand-derived truth."""

from __future__ import annotations

import numpy as np
import pytest

from uavtrack_env import frames

RNG = np.random.default_rng(0)
N = 200
ANGLES = RNG.uniform(-np.pi, np.pi, N)


def _check_rotation(R):
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


@pytest.mark.parametrize("fn", [frames.R_v_v1, frames.R_v1_v2, frames.R_v2_b])
def test_single_axis_rotations_are_orthonormal(fn):
    R = fn(ANGLES)
    assert R.shape == (N, 3, 3)
    _check_rotation(R)


def test_mount_and_composite_rotations_are_orthonormal():
    az = RNG.uniform(-np.pi, np.pi, N)
    el = RNG.uniform(-np.pi / 2, np.pi / 2, N)
    _check_rotation(frames.R_b_g(az, el))
    _check_rotation(frames.R_g_c()[None])
    psi, theta, phi = RNG.uniform(-np.pi, np.pi, (3, N))
    _check_rotation(frames.R_v1_c(theta, phi, az, el))
    _check_rotation(frames.R_v_c(psi, theta, phi, az, el))


def test_batch_shape_follows_angles():
    a = RNG.uniform(-1, 1, (4, 5))
    assert frames.R_v1_c(a, a, a, a).shape == (4, 5, 3, 3)
    assert frames.R_v_v1(0.3).shape == (3, 3)


def test_yaw_maps_the_heading_to_the_first_axis():
    # a vehicle heading psi points along (cos psi, sin psi, 0) in NED: that is i^v1
    v = np.stack([np.cos(ANGLES), np.sin(ANGLES), np.zeros(N)], -1)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", frames.R_v_v1(ANGLES), v), np.tile([1, 0, 0], (N, 1)), atol=1e-12
    )
    # and East maps to the right (j^v1) when heading North
    np.testing.assert_allclose(frames.R_v_v1(0.0) @ [0, 1, 0], [0, 1, 0], atol=1e-15)


def test_pitch_maps_the_flight_path_to_the_first_axis():
    # climbing at theta > 0 means the nose points up: (cos, 0, -sin) in the (north, east, DOWN) v1 axes
    th = RNG.uniform(-1.4, 1.4, N)
    v = np.stack([np.cos(th), np.zeros(N), -np.sin(th)], -1)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", frames.R_v1_v2(th), v), np.tile([1, 0, 0], (N, 1)), atol=1e-12)


def test_roll_right_puts_the_right_wing_down():
    # after a roll phi > 0 the body y axis (right wing) points (0, cos phi, sin phi) in v2: down is +
    phi = RNG.uniform(-1.4, 1.4, N)
    v = np.stack([np.zeros(N), np.cos(phi), np.sin(phi)], -1)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", frames.R_v2_b(phi), v), np.tile([0, 1, 0], (N, 1)), atol=1e-12)


def test_mount_angles_point_the_optical_axis():
    # eq (1), ERRATA 2: the gimbal x axis (optical axis) is at azimuth az and elevation el in the body
    # frame: (cos el cos az, cos el sin az, -sin el) (el > 0 looks up, like a pitch)
    az = RNG.uniform(-np.pi, np.pi, N)
    el = RNG.uniform(-1.4, 1.4, N)
    axis = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)], -1)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", frames.R_b_g(az, el), axis), np.tile([1, 0, 0], (N, 1)), atol=1e-12
    )
    np.testing.assert_allclose(frames.R_b_g(0.0, 0.0), np.eye(3), atol=0)


def test_gimbal_to_camera_axes():
    # eq (2): camera x = image right = gimbal y, camera y = image down = gimbal z, camera z = optical axis
    R = frames.R_g_c()
    np.testing.assert_array_equal(R @ [1, 0, 0], [0, 0, 1])
    np.testing.assert_array_equal(R @ [0, 1, 0], [1, 0, 0])
    np.testing.assert_array_equal(R @ [0, 0, 1], [0, 1, 0])


def test_transpose_is_the_inverse():
    R = frames.R_v_c(*RNG.uniform(-1, 1, (5, N)))
    np.testing.assert_allclose(frames.transpose(R) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
