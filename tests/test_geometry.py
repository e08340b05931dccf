"""Relative geometry (Sec III-B) and the model rates: eqs (10)-(15) and ERRATA 13.

The truth is simulated in the inertial frame with the RK4 integrator; central finite
differences of the geometry computed from it must match the model rates.
"""

from __future__ import annotations

import numpy as np
import pytest

from uavtrack_env import dynamics, geometry
from uavtrack_env.dynamics import CHI, GAMMA, PD, PHI, TD, TE, TH, TN, TV, VG
from uavtrack_env.params import G

ALPHA_PHI = 3.0
H = 1e-4  # finite-difference half step [s]: truncation O(H^2) ~ 1e-8, rounding ~ 1e-9
N = 300


def _random_states(rng, n, moving):
    s = np.zeros((n, dynamics.N_STATE))
    s[:, 0:2] = rng.uniform(-300, 300, (n, 2))
    s[:, PD] = -rng.uniform(30, 200, n)
    s[:, CHI] = rng.uniform(-np.pi, np.pi, n)
    s[:, GAMMA] = rng.uniform(-0.6, 0.6, n)
    s[:, PHI] = rng.uniform(-0.7, 0.7, n)
    s[:, VG] = rng.uniform(10, 30, n)
    s[:, TN : TE + 1] = rng.uniform(-600, 600, (n, 2))
    s[:, TD] = 0.0
    s[:, TH] = rng.uniform(-np.pi, np.pi, n)
    s[:, TV] = rng.uniform(3, 15, n) if moving else 0.0
    return s


def _finite_differences(s, u, w):
    """Central differences of (r, eta, xi, rho) along the RK4 truth from s (forward and backward in time)."""
    args = (ALPHA_PHI, G, np.inf, 2.0)
    sp = dynamics.rk4_step(s, u, w, H, *args)
    sm = dynamics.rk4_step(s, u, w, -H, *args)
    gp = geometry.relative_geometry(sp)
    gm = geometry.relative_geometry(sm)
    r_dot = (gp[0] - gm[0]) / (2 * H)
    eta_dot = np.angle(np.exp(1j * (gp[1] - gm[1]))) / (2 * H)
    xi_dot = (gp[2] - gm[2]) / (2 * H)
    rho_dot = (gp[3] - gm[3]) / (2 * H)
    return r_dot, eta_dot, xi_dot, rho_dot


def _inputs(rng, s, moving):
    n = len(s)
    u = np.stack([rng.uniform(-0.7, 0.7, n), rng.uniform(-0.3, 0.3, n)], -1)
    w = np.stack([rng.uniform(-0.2, 0.2, n) if moving else np.zeros(n), s[:, TV]], -1)
    return u, w


def test_relative_geometry_closed_form():
    # UAV at altitude h heading chi; target on the ground at horizontal distance d, bearing chi + eta0
    rng = np.random.default_rng(2)
    n = 100
    h, d = rng.uniform(10, 200, n), rng.uniform(50, 900, n)
    chi, eta0 = rng.uniform(-np.pi, np.pi, n), rng.uniform(-3, 3, n)
    s = np.zeros((n, dynamics.N_STATE))
    s[:, PD], s[:, CHI], s[:, VG] = -h, chi, 15.0
    s[:, TN], s[:, TE] = d * np.cos(chi + eta0), d * np.sin(chi + eta0)
    r, eta, xi, rho = geometry.relative_geometry(s)
    np.testing.assert_allclose(r, np.hypot(d, h), rtol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (eta - eta0))), 0.0, atol=1e-12)
    np.testing.assert_allclose(xi, -np.arctan(h / d), rtol=1e-12)  # below: xi < 0 (ERRATA)
    np.testing.assert_allclose(rho, 15.0 / np.hypot(d, h), rtol=1e-12)


def test_stationary_target_rates_match_eqs_10_to_15():
    rng = np.random.default_rng(3)
    s = _random_states(rng, N, moving=False)
    u, w = _inputs(rng, s, moving=False)
    r_dot, eta_dot, xi_dot, rho_dot = _finite_differences(s, u, w)
    r, eta, xi, rho = geometry.relative_geometry(s)
    gamma, V = s[:, GAMMA], s[:, VG]
    chi_dot = G / V * np.tan(s[:, PHI])  # eq (6), ERRATA 3
    mr, me, mx = geometry.range_model_rates(r, eta, xi, gamma, chi_dot, V)
    be, bx = geometry.bearing_model_rates(rho, eta, xi, gamma, chi_dot)
    mrho = geometry.rho_model_rate(rho, eta, xi, gamma)
    tol = dict(rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(r_dot, mr, **tol)  # (10)
    np.testing.assert_allclose(eta_dot, me, **tol)  # (11)
    np.testing.assert_allclose(xi_dot, mx, **tol)  # (12)
    np.testing.assert_allclose(rho_dot, mrho, **tol)  # (13)
    np.testing.assert_allclose(eta_dot, be, **tol)  # (14)
    np.testing.assert_allclose(xi_dot, bx, **tol)  # (15)


def test_moving_target_rates_match_errata_13():
    rng = np.random.default_rng(4)
    s = _random_states(rng, N, moving=True)
    u, w = _inputs(rng, s, moving=True)  # turning target too: the rates depend on its velocity only
    r_dot, eta_dot, xi_dot, _ = _finite_differences(s, u, w)
    r, eta, xi, _ = geometry.relative_geometry(s)
    gamma, V = s[:, GAMMA], s[:, VG]
    chi_dot = G / V * np.tan(s[:, PHI])
    v1, v2 = geometry.target_velocity_v1(s)
    # target_velocity_v1 against its definition: the NED velocity turned by chi into the vehicle-1 frame
    vn, ve = s[:, TV] * np.cos(s[:, TH]), s[:, TV] * np.sin(s[:, TH])
    np.testing.assert_allclose(np.hypot(v1, v2), np.hypot(vn, ve), rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(v2, v1), np.angle(np.exp(1j * (np.arctan2(ve, vn) - s[:, CHI]))), atol=1e-9)
    mr, me, mx = geometry.moving_target_rates(r, eta, xi, gamma, chi_dot, V, v1, v2)
    tol = dict(rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(r_dot, mr, **tol)
    np.testing.assert_allclose(eta_dot, me, **tol)
    np.testing.assert_allclose(xi_dot, mx, **tol)
    # the stationary-target model is wrong here (the ERRATA 13 mismatch): the test can tell them apart
    sr, se, sx = geometry.range_model_rates(r, eta, xi, gamma, chi_dot, V)
    assert np.max(np.abs(r_dot - sr)) > 1.0
    assert np.max(np.abs(eta_dot - se)) > 1e-3


def test_moving_target_rates_reduce_to_stationary():
    rng = np.random.default_rng(5)
    r, eta, xi, gamma, chi_dot = rng.uniform(50, 500, 50), *rng.uniform(-1, 1, (4, 50))
    a = geometry.moving_target_rates(r, eta, xi, gamma, chi_dot, 15.0, 0.0, 0.0)
    b = geometry.range_model_rates(r, eta, xi, gamma, chi_dot, 15.0)
    np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-14)


@pytest.mark.parametrize("shape", [(), (7,), (2, 3)])
def test_geometry_is_batched(shape):
    s = np.zeros(shape + (dynamics.N_STATE,))
    s[..., PD], s[..., TN], s[..., VG] = -100.0, 100.0, 15.0
    r, eta, xi, rho = geometry.relative_geometry(s)
    assert np.shape(r) == shape and np.shape(rho) == shape
    np.testing.assert_allclose(r, np.sqrt(2) * 100)
    np.testing.assert_allclose(xi, -np.pi / 4)
