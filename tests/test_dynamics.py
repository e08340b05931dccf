"""UAV kinematics eqs (3)-(9), target models and the RK4 integrator, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from uavtrack_env import dynamics
from uavtrack_env.dynamics import CHI, GAMMA, PD, PE, PHI, PN, TE, TH, TN, TV, VG
from uavtrack_env.params import G, TargetParams

ALPHA = 3.0
GMAX = np.radians(45.0)
DT = 0.05  # the default frame (20 Hz), one RK4 step


def _fly(s, u, w, T, dt=DT, substeps=1, gamma_max=np.inf, tau=2.0):
    frames = int(round(T / dt))
    out = [s]
    for _ in range(frames):
        s = dynamics.integrate_frame(s, u, w, dt, substeps, ALPHA, G, gamma_max, tau)
        out.append(s)
    return np.array(out)


def _state(n=1, V=15.0, chi=0.0, gamma=0.0, phi=0.0, alt=100.0):
    s = np.zeros((n, dynamics.N_STATE))
    s[:, PD], s[:, CHI], s[:, GAMMA], s[:, PHI], s[:, VG] = -alt, chi, gamma, phi, V
    return s


@pytest.mark.parametrize("phi", [0.2, -0.5, 0.7])
def test_constant_roll_flies_a_circle_of_radius_v2_over_g_tan_phi(phi):
    # phi = phi_c held, gamma = 0: chi_dot = g tan(phi) / V (eq 6, ERRATA 3), a horizontal circle of
    # radius R = V^2 / (g tan phi) centred R to the side of the heading
    V, chi0 = 17.0, 0.4
    s0 = _state(V=V, chi=chi0, phi=phi)
    w_turn = G * np.tan(phi) / V
    T = 2 * np.pi / abs(w_turn)  # one full turn
    traj = _fly(s0, np.array([[phi, 0.0]]), np.zeros((1, 2)), T)[:, 0]
    t = np.arange(len(traj)) * DT
    R = V / w_turn  # signed: > 0 for a right turn
    pn = R * (np.sin(chi0 + w_turn * t) - np.sin(chi0))
    pe = -R * (np.cos(chi0 + w_turn * t) - np.cos(chi0))
    np.testing.assert_allclose(traj[:, PN], pn, atol=1e-5)
    np.testing.assert_allclose(traj[:, PE], pe, atol=1e-5)
    np.testing.assert_allclose(traj[:, PD], -100.0, atol=0)
    np.testing.assert_allclose(traj[:, CHI], chi0 + w_turn * t, atol=1e-12)
    centre = np.array([-R * np.sin(chi0), R * np.cos(chi0)])
    np.testing.assert_allclose(np.hypot(traj[:, PN] - centre[0], traj[:, PE] - centre[1]), abs(R), rtol=1e-7)
    assert abs(R) == pytest.approx(V**2 / (G * np.tan(abs(phi))), rel=1e-12)


def test_roll_follows_its_command_at_rate_alpha_phi():
    # eq (9): phi(t) = phi_c + (phi0 - phi_c) exp(-alpha t)
    s0 = _state(phi=-0.3)
    traj = _fly(s0, np.array([[0.6, 0.0]]), np.zeros((1, 2)), 2.0)[:, 0]
    t = np.arange(len(traj)) * DT
    np.testing.assert_allclose(traj[:, PHI], 0.6 + (-0.3 - 0.6) * np.exp(-ALPHA * t), atol=2e-6)


def test_gamma_ramp_closed_form_and_limit():
    # ERRATA 5: gamma integrates gamma_dot; straight (phi = 0): p_n, p_d follow the arc of a vertical turn
    V, gd = 15.0, 0.2
    s0 = _state(V=V)
    traj = _fly(s0, np.array([[0.0, gd]]), np.zeros((1, 2)), 2.0, gamma_max=GMAX)[:, 0]
    t = np.arange(len(traj)) * DT
    np.testing.assert_allclose(traj[:, GAMMA], gd * t, atol=1e-12)
    np.testing.assert_allclose(traj[:, PN], V / gd * np.sin(gd * t), atol=1e-6)
    np.testing.assert_allclose(traj[:, PD], -100.0 - V / gd * (1 - np.cos(gd * t)), atol=1e-6)  # climbing
    np.testing.assert_allclose(traj[:, PE], 0.0, atol=1e-12)
    # the flight-path angle stops at +-gamma_max and stays there while the command pushes outward
    for sign in (1, -1):
        traj = _fly(s0, np.array([[0.0, sign * 0.5]]), np.zeros((1, 2)), 4.0, gamma_max=GMAX)[:, 0]
        assert np.all(np.abs(traj[:, GAMMA]) <= GMAX)
        np.testing.assert_allclose(traj[-20:, GAMMA], sign * GMAX, atol=1e-12)
        # and then it is a straight line at that angle
        dpd = np.diff(traj[-20:, PD]) / DT
        np.testing.assert_allclose(dpd, -15.0 * np.sin(sign * GMAX), rtol=1e-9)
        # coming back from the limit works at once
        back = _fly(traj[-1:], np.array([[0.0, -sign * 0.5]]), np.zeros((1, 2)), 0.5, gamma_max=GMAX)[:, 0]
        np.testing.assert_allclose(back[-1, GAMMA], sign * (GMAX - 0.25), atol=1e-9)


def test_speed_is_constant_and_rates_match_the_equations_at_random_states():
    rng = np.random.default_rng(6)
    n = 100
    s = _state(n)
    s[:, CHI], s[:, GAMMA], s[:, PHI] = rng.uniform(-3, 3, n), rng.uniform(-0.7, 0.7, n), rng.uniform(-0.7, 0.7, n)
    s[:, VG] = rng.uniform(10, 30, n)
    phi_c, gd = rng.uniform(-0.7, 0.7, n), rng.uniform(-0.5, 0.5, n)
    d = dynamics.uav_rates(s, phi_c, gd, ALPHA, G, GMAX)
    V = s[:, VG]
    # the velocity vector has magnitude V and the direction (chi, gamma); climbing (gamma > 0) is up
    np.testing.assert_allclose(np.linalg.norm(d[:, 0:3], axis=1), V, rtol=1e-12)
    np.testing.assert_allclose(np.arctan2(d[:, PE], d[:, PN]), np.angle(np.exp(1j * s[:, CHI])), atol=1e-12)
    np.testing.assert_allclose(-d[:, PD] / V, np.sin(s[:, GAMMA]), rtol=1e-12)
    np.testing.assert_allclose(d[:, VG], 0.0)  # ERRATA 4
    # RK4 trajectory vs the rates: central differences of a finely integrated path
    h = 1e-4
    u, w = np.stack([phi_c, gd], -1), np.zeros((n, 2))
    sp = dynamics.rk4_step(s, u, w, h, ALPHA, G, np.inf, 2.0)
    sm = dynamics.rk4_step(s, u, w, -h, ALPHA, G, np.inf, 2.0)
    np.testing.assert_allclose((sp - sm)[:, :7] / (2 * h), d, rtol=1e-6, atol=1e-7)


def test_rk4_is_fourth_order():
    s0 = _state(phi=0.0, gamma=0.1)
    u, w = np.array([[0.6, -0.1]]), np.zeros((1, 2))
    ref = _fly(s0, u, w, 4.0, dt=0.0025)[-1, 0]  # its own error is ~(0.1)^4 of the dt = 0.025 one
    errs = [np.abs(_fly(s0, u, w, 4.0, dt=dt)[-1, 0] - ref)[:3].max() for dt in (0.05, 0.025)]
    assert 13 < errs[0] / errs[1] < 20  # 2^4 = 16 asymptotically (18.5 measured here)


def test_constant_velocity_target_moves_straight():
    s0 = _state()
    s0[:, TN], s0[:, TE], s0[:, TH], s0[:, TV] = 100.0, -50.0, 1.1, 9.0
    traj = _fly(s0, np.array([[0.3, 0.1]]), np.array([[0.0, 9.0]]), 10.0)[:, 0]
    t = np.arange(len(traj)) * DT
    np.testing.assert_allclose(traj[:, TN], 100 + 9 * np.cos(1.1) * t, atol=1e-9)
    np.testing.assert_allclose(traj[:, TE], -50 + 9 * np.sin(1.1) * t, atol=1e-9)
    np.testing.assert_allclose(traj[:, TV], 9.0)


def test_turning_target_circle_and_speed_response():
    # omega held: a circle of radius v / omega; speed follows v_c with time constant tau (first order)
    s0 = _state()
    s0[:, TH], s0[:, TV] = 0.0, 8.0
    traj = _fly(s0, np.zeros((1, 2)), np.array([[0.2, 8.0]]), 2 * np.pi / 0.2)[:, 0]
    R = 8.0 / 0.2
    np.testing.assert_allclose(np.hypot(traj[:, TN], traj[:, TE] - R), R, rtol=1e-7)
    traj = _fly(s0, np.zeros((1, 2)), np.array([[0.0, 2.0]]), 3.0, tau=1.5)[:, 0]
    t = np.arange(len(traj)) * DT
    np.testing.assert_allclose(traj[:, TV], 2.0 + 6.0 * np.exp(-t / 1.5), atol=1e-6)


def test_maneuver_segment_draws_within_bounds():
    tp = TargetParams(model="maneuvering", speed_min=2.0, speed_max=9.0, turn_rate_max=0.3)
    frames, omega, v_c = dynamics.maneuver_segment(np.random.default_rng(0), tp, 20.0, size=5000)
    assert frames.min() >= round(3.0 * 20) and frames.max() <= round(10.0 * 20)
    assert np.abs(omega).max() <= 0.3 and np.abs(omega).max() > 0.29
    assert v_c.min() >= 2.0 and v_c.max() <= 9.0


def test_wrap_angle():
    a = np.array([-np.pi, np.pi, 3 * np.pi + 0.1, -0.2])
    np.testing.assert_allclose(dynamics.wrap_angle(a), [-np.pi, -np.pi, -np.pi + 0.1, -0.2], atol=1e-12)
