"""GL_sliding, eqs (21)-(22) with ERRATA 9: finite-time reach of the boundary layers (Theorem 2, ERRATA 11)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import SlidingModePolicy, sliding_mode_command
from baselines.policy import sat
from uavtrack_env.dynamics import CHI, PHI, VG, uav_rates
from uavtrack_env.geometry import bearing_model_rates, rho_model_rate
from uavtrack_env.params import EnvConfig, G

V_G = 15.0
GAINS = dict(rho_max=0.3, B_phi=0.1, B_gamma=0.1, delta_eta=0.1, delta_gamma=0.1)


def chi_dot_truth(phi):
    """Eq (6) from the env's UAV kinematics (phi = phi_c, no roll lag)."""
    x = np.zeros(np.shape(phi) + (7,))
    x[..., PHI], x[..., VG] = phi, V_G
    return uav_rates(x, phi, 0.0, 1.0, G)[..., CHI]


def closed_loop(z, eta_ref=0.0, xi_ref=0.0):
    """Design model eqs (13)-(15) + gamma, stationary target, phi = phi_c."""
    rho, eta, xi, gamma = z
    phi_c, gamma_dot = sliding_mode_command(eta, xi, gamma, V_G, G, **GAINS, eta_ref=eta_ref, xi_ref=xi_ref)
    eta_dot, xi_dot = bearing_model_rates(rho, eta, xi, gamma, chi_dot_truth(phi_c))
    return np.array([rho_model_rate(rho, eta, xi, gamma), eta_dot, xi_dot, gamma_dot])


def integrate(z0, T, dt=0.005, **ref):
    z, out = np.array(z0, dtype=float), [np.array(z0, dtype=float)]
    for _ in range(int(round(T / dt))):
        a = closed_loop(z, **ref)
        b = closed_loop(z + 0.5 * dt * a, **ref)
        c = closed_loop(z + 0.5 * dt * b, **ref)
        d = closed_loop(z + dt * c, **ref)
        z = z + dt / 6.0 * (a + 2 * b + 2 * c + d)
        out.append(z)
    return np.array(out)


CASES = np.array(
    [
        (15 / 500, 0.6, -0.2, 0.2),  # target right, UAV climbing: xi - gamma = -0.4
        (15 / 400, -0.5, -0.5, 0.0),
        (15 / 500, 0.3, 0.6, 0.4),  # gamma > 0 with xi - gamma > 0: ERRATA 9's sign case
        (15 / 600, -0.05, -0.1, -0.15),  # already inside both layers
    ]
).T  # (4 state components, 4 cases), integrated together


@pytest.mark.parametrize("eta_ref, xi_ref", [(0.0, 0.0), (0.35, 0.0), (-0.3, 0.1)])
def test_boundary_layers_reached_in_finite_time_and_kept(eta_ref, xi_ref):
    """Theorem 2 with the setpoints of the deviated pursuit (docs/errata.md, "Beyond the paper"): the
    surfaces eta - eta_ref and xi - gamma - xi_ref reach their layers at the rate B and stay."""
    dt, T = 0.01, 10.0
    z = integrate(CASES, T, dt, eta_ref=eta_ref, xi_ref=xi_ref)  # (steps, 4, cases)
    assert np.all(z[:, 0] <= GAINS["rho_max"]), "the theorem needs rho <= rho_max"
    t = np.arange(len(z)) * dt
    layers = (
        (z[:, 1] - eta_ref, GAINS["delta_eta"], GAINS["B_phi"]),
        (z[:, 2] - z[:, 3] - xi_ref, GAINS["delta_gamma"], GAINS["B_gamma"]),
    )
    for s_all, delta, B in layers:
        for s in s_all.T:
            a = np.abs(s)
            inside = a <= delta + 1e-9
            k = int(np.argmax(inside))
            assert inside[k], "boundary layer never reached"
            # reaching: d|s|/dt <= -B while outside, so the layer is reached by (|s0| - delta) / B
            assert t[k] <= max(a[0] - delta, 0.0) / B + dt
            assert np.all(np.diff(a)[: max(k - 1, 0)] <= -B * dt * (1 - 1e-6))
            assert np.all(inside[k:]), "left the boundary layer after reaching it"


def test_errata_9_sign_of_gamma_dot():
    """With gamma > 0 and the target above the velocity vector, gamma must increase."""
    phi_c, gamma_dot = sliding_mode_command(0.0, 0.9, 0.7, V_G, G, **GAINS)
    assert gamma_dot > 0.0
    # (rho_max |c_g c_e s_x - s_g c_x| + B_gamma) sat(...), ERRATA 9, at sat = 1
    phi_c, gamma_dot = sliding_mode_command(0.0, 0.9, 0.7 - 0.5, V_G, G, **GAINS)
    assert gamma_dot == pytest.approx(0.3 * abs(np.cos(0.2) * np.sin(0.9) - np.sin(0.2) * np.cos(0.9)) + 0.1)


def test_sat_is_the_papers_saturation():
    np.testing.assert_array_equal(sat([-3.0, -1.0, -0.25, 0.0, 0.5, 1.0, 2.0]), [-1.0, -1.0, -0.25, 0.0, 0.5, 1.0, 1.0])


@pytest.mark.parametrize("name", list(GAINS))
def test_bad_gains_raise(name):
    with pytest.raises(ValueError, match=name):
        SlidingModePolicy(EnvConfig(), **{name: 0.0})


def test_a_deviated_pursuit_closes_slower_on_a_stationary_target():
    """Held eta_ref off the course, the range closes at about V_g cos(eta_ref) (eq 13, rho' = rho^2 (...)):
    the time to halve the range grows by about 1 / cos(eta_ref) against pure pursuit."""
    z0 = np.array([[15 / 600], [0.0], [-0.3], [-0.3]])  # on the line of sight, in both layers
    dt = 0.01
    half = {}
    for eta_ref in (0.0, 0.4):
        z = integrate(z0, 30.0, dt, eta_ref=eta_ref)[:, 0, 0]  # rho = V_g / r
        half[eta_ref] = np.argmax(z >= 2 * z0[0, 0]) * dt
    assert half[0.0] > 0 and half[0.4] / half[0.0] == pytest.approx(1 / np.cos(0.4), rel=0.05)


def test_zero_setpoints_are_the_papers_law_bitwise():
    eta, xi, gamma = np.linspace(-1, 1, 7), np.linspace(-0.6, 0.4, 7), np.linspace(0.3, -0.3, 7)
    a = sliding_mode_command(eta, xi, gamma, V_G, G, **GAINS)
    b = sliding_mode_command(eta, xi, gamma, V_G, G, **GAINS, eta_ref=0.0, xi_ref=0.0)
    c = sliding_mode_command(eta, xi, gamma, V_G, G, **GAINS, eta_ref=0.2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0]) and np.array_equal(a[1], c[1])
    # and they are eqs (21)-(22) with ERRATA 9, written out from the docstring (not through the code's helpers)
    r, B, d = GAINS["rho_max"], GAINS["B_phi"], GAINS["delta_eta"]
    cg, ce, cx, se, sx, sg = np.cos(gamma), np.cos(eta), np.cos(xi), np.sin(eta), np.sin(xi), np.sin(gamma)
    phi = np.arctan(V_G / G * (r * np.abs(cg * se / cx) + B) * np.clip(eta / d, -1, 1))
    gdot = (r * np.abs(cg * ce * sx - sg * cx) + GAINS["B_gamma"]) * np.clip((xi - gamma) / GAINS["delta_gamma"], -1, 1)
    np.testing.assert_allclose(a, (phi, gdot), rtol=1e-12, atol=1e-15)
    # with setpoints: the same bounds at the measured angles, the surfaces shifted
    phi_ref = np.arctan(V_G / G * (r * np.abs(cg * se / cx) + B) * np.clip((eta - 0.2) / d, -1, 1))
    np.testing.assert_allclose(c[0], phi_ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["eta_ref", "xi_ref"])
def test_bad_setpoints_raise(name):
    with pytest.raises(ValueError, match=name):
        SlidingModePolicy(EnvConfig(), **{name: 2.0})
