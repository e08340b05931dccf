"""Lemma 1 (ERRATA 12) and the numeric observability measures."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.ekf import model_rates
from baselines.observability import (
    lemma1_condition,
    lie_observability,
    lie_observability_matrix,
    range_crlb,
    windowed_gramian,
)
from uavtrack_env.params import G

V_G = 15.0
X_C = np.array([15 / 400, 0.0, -0.2])  # centred: eta = 0, xi = gamma = -0.2
U_C = np.array([0.0, -0.2])


def test_lemma1_condition():
    assert not lemma1_condition(0.0, -0.2, -0.2, 0.0)
    assert lemma1_condition(0.05, -0.2, -0.2, 0.0)
    assert lemma1_condition(0.0, -0.25, -0.2, 0.0)
    assert lemma1_condition(0.0, -0.2, -0.2, 0.1)
    np.testing.assert_array_equal(lemma1_condition(np.array([0.0, 0.1]), -0.2, -0.2, 0.0), [False, True])


def test_lie_measure_vanishes_only_on_the_unobservable_set():
    zero = np.zeros(2)
    assert lie_observability(X_C, U_C, zero, V_G, G) < 1e-7
    # each of Lemma 1's conditions, and gamma_dot != 0 (ERRATA 12), restores observability
    assert lie_observability(X_C + [0, 0.1, 0], U_C, zero, V_G, G) > 1e-3
    assert lie_observability(X_C + [0, 0, 0.1], U_C, zero, V_G, G) > 1e-3
    assert lie_observability(X_C, U_C + [0.2, 0], zero, V_G, G) > 1e-4
    assert lie_observability(X_C, U_C, [0.0, 0.1], V_G, G) > 1e-4


def test_lie_matrix_against_closed_form_at_the_centre():
    """At eta = 0, xi = gamma, phi = 0: d(xi_ddot)/d(ln rho) = -rho gamma_dot (xi_dot = rho sin(xi - gamma))."""
    gd = 0.1
    O = lie_observability_matrix(X_C, U_C, [0.0, gd], V_G, G)
    np.testing.assert_allclose(O[:, 0], [0, 0, 0, 0, 0, -X_C[0] * gd], atol=1e-7)
    np.testing.assert_allclose(O[:2, 1:], np.eye(2), atol=1e-7)


def simulate(x0, u, dt):
    """RK4 of the EKF model with the logged input u (N, 2) held per frame."""
    x = [np.asarray(x0, dtype=float)]
    for k in range(len(u) - 1):
        z, uk = x[-1], u[k]
        a = model_rates(z, uk, V_G, G)
        b = model_rates(z + 0.5 * dt * a, uk, V_G, G)
        c = model_rates(z + 0.5 * dt * b, uk, V_G, G)
        d = model_rates(z + dt * c, uk, V_G, G)
        x.append(z + dt / 6 * (a + 2 * b + 2 * c + d))
    return np.array(x)


@pytest.fixture
def weave():
    dt, N = 0.05, 201
    t = np.arange(N) * dt
    u = np.stack([0.3 * np.sin(0.8 * t), np.full(N, -0.2)], axis=-1)
    x = simulate([15 / 400, 0.1, -0.25], u, dt)
    return x, u, dt


def test_gramian_matches_an_empirical_gramian(weave):
    """The linearised window Gramian's rho entry equals the output energy of a small relative rho
    perturbation of the nonlinear model (empirical observability Gramian)."""
    x, u, dt = weave
    window = 100
    R = (1.0 / 554.0) ** 2 * np.eye(2)
    W = windowed_gramian(x, u, dt, window, R)[window]
    eps = 1e-4
    up = simulate(x[0] * [1 + eps, 1, 1], u[: window + 1], dt)[:, 1:]
    dn = simulate(x[0] * [1 - eps, 1, 1], u[: window + 1], dt)[:, 1:]
    dy = (up - dn) / (2 * eps)
    W00 = np.einsum("ki,ij,kj->", dy, np.linalg.inv(R), dy)
    assert W[0, 0] == pytest.approx(W00, rel=1e-2)


def test_crlb_separates_centred_straight_flight_from_weaving(weave):
    x, u, dt = weave
    R = (1.0 / 554.0) ** 2 * np.eye(2)
    window = 100
    weaving = range_crlb(windowed_gramian(x, u, dt, window, R))
    N = len(x)
    xs = simulate(X_C, np.tile(U_C, (N, 1)), dt)
    straight = range_crlb(windowed_gramian(xs, np.tile(U_C, (N, 1)), dt, window, R))
    assert np.all(np.isnan(weaving[:window]))
    assert np.nanmax(weaving) < 0.2
    assert np.nanmin(straight) > 1e3


def test_window_must_fit():
    with pytest.raises(ValueError, match="window"):
        windowed_gramian(np.zeros((10, 3)) + 0.1, np.zeros((10, 2)), 0.05, 10, np.eye(2))
