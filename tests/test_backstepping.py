"""GL_range, eqs (16)-(17): Lyapunov decrease of Theorem 1 (ERRATA 6) on the design model."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import BacksteppingPolicy, backstepping_command
from uavtrack_env.dynamics import CHI, PHI, VG, uav_rates
from uavtrack_env.geometry import bearing_model_rates, rho_model_rate
from uavtrack_env.params import EnvConfig, G

V_G = 15.0


def chi_dot_truth(phi):
    """Eq (6) from the env's UAV kinematics (phi = phi_c, no roll lag)."""
    x = np.zeros(np.shape(phi) + (7,))
    x[..., PHI], x[..., VG] = phi, V_G
    return uav_rates(x, phi, 0.0, 1.0, G)[..., CHI]


def closed_loop(z, k1, k2):
    """Design model eqs (13)-(15) + gamma, stationary target, phi = phi_c, rho known."""
    rho, eta, xi, gamma = z
    phi_c, gamma_dot = backstepping_command(eta, xi, gamma, rho, V_G, G, k1, k2)
    eta_dot, xi_dot = bearing_model_rates(rho, eta, xi, gamma, chi_dot_truth(phi_c))
    return np.array([rho_model_rate(rho, eta, xi, gamma), eta_dot, xi_dot, gamma_dot])


def integrate(z0, k1, k2, T=8.0, dt=0.01):
    z, out = np.array(z0, dtype=float), [np.array(z0, dtype=float)]
    for _ in range(int(round(T / dt))):
        a = closed_loop(z, k1, k2)
        b = closed_loop(z + 0.5 * dt * a, k1, k2)
        c = closed_loop(z + 0.5 * dt * b, k1, k2)
        d = closed_loop(z + dt * c, k1, k2)
        z = z + dt / 6.0 * (a + 2 * b + 2 * c + d)
        out.append(z)
    return np.array(out)


@pytest.mark.parametrize("k1, k2", [(1.0, 1.0), (0.5, 2.0)])
def test_lyapunov_decreases_at_the_theorem_1_rate(k1, k2):
    rng = np.random.default_rng(3)
    dt = 0.01
    for _ in range(4):
        # range 150-600 m, target off-centre, below (xi < 0), UAV climbing or diving
        z0 = [V_G / rng.uniform(150, 600), rng.uniform(-0.5, 0.5), rng.uniform(-0.6, -0.1), rng.uniform(-0.3, 0.3)]
        z = integrate(z0, k1, k2, dt=dt)
        eta, e2 = z[:, 1], z[:, 2] - z[:, 3]
        V = 0.5 * eta**2 + 0.5 * e2**2
        assert np.all(np.diff(V) < 0.0), "V must decrease monotonically"
        V_dot = (V[2:] - V[:-2]) / (2 * dt)  # numerical dV/dt along the closed loop
        expected = -k1 * eta[1:-1] ** 2 - k2 * e2[1:-1] ** 2  # ERRATA 6 (the paper prints +k2)
        np.testing.assert_allclose(V_dot, expected, rtol=1e-3, atol=1e-12)  # O(dt^2) difference error
        # closed forms: eta = eta0 exp(-k1 t), xi - gamma = e0 exp(-k2 t)
        t = np.arange(len(z)) * dt
        np.testing.assert_allclose(eta, z0[1] * np.exp(-k1 * t), rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(e2, (z0[2] - z0[3]) * np.exp(-k2 * t), rtol=1e-6, atol=1e-12)


def test_law_without_range_term_is_proportional():
    """ERRATA 14: as rho -> 0 the law is purely proportional."""
    eta, xi, gamma = 0.2, -0.3, -0.1
    phi_c, gamma_dot = backstepping_command(eta, xi, gamma, 0.0, V_G, G, 1.5, 0.7)
    assert phi_c == pytest.approx(np.arctan(V_G / G * 1.5 * eta))
    assert gamma_dot == pytest.approx(0.7 * (xi - gamma))


@pytest.mark.parametrize("bad", [{"k1": 0.0}, {"k2": -1.0}, {"k1": float("nan")}, {"range_guess": -5.0}])
def test_bad_gains_raise(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        BacksteppingPolicy(EnvConfig(), **bad)
