"""UAV kinematics (eqs 3-9), ground-target motion models and the RK4 truth integrator.

The truth is one joint state per environment, shape ``(..., 12)``:

====  =========  ==========================================================
idx   name       meaning
====  =========  ==========================================================
0-2   p_n,e,d    UAV position, inertial NED [m]
3     chi        UAV course [rad]
4     gamma      UAV flight-path angle [rad] (theta = gamma, ERRATA conventions)
5     phi        UAV roll [rad]
6     V_g        UAV ground speed [m/s]
7-9   t_n,e,d    target position, NED [m] (t_d = 0: on the ground)
10    h          target heading [rad]
11    v          target speed [m/s]
====  =========  ==========================================================

Inputs held over a frame: the UAV's ``u = (phi_c, gamma_dot)`` and the target's
``w = (omega, v_c)`` (turn rate, commanded speed), drawn by the target model from its
own random stream, so the target's path never depends on the UAV's actions.
"""

from __future__ import annotations

import numpy as np

PN, PE, PD, CHI, GAMMA, PHI, VG, TN, TE, TD, TH, TV = range(12)
N_STATE = 12
UAV = slice(0, 7)
TARGET = slice(7, 12)


def uav_rates(x, phi_c, gamma_dot, alpha_phi, g, gamma_max=np.inf):
    """Time derivative of the UAV state (p_n, p_e, p_d, chi, gamma, phi, V_g).

    Eqs (3)-(5) position, eq (6) with ERRATA 3 ``chi_dot = g / V_g tan(phi)``, eq (9)
    ``phi_dot = alpha_phi (phi_c - phi)``, gamma integrates the commanded ``gamma_dot``
    (ERRATA 5; the rate is zeroed when ``|gamma|`` sits at ``gamma_max`` and the command
    pushes outward), ``V_g_dot = 0`` (ERRATA 4).

    Parameters
    ----------
    x : array (..., >=7)
        UAV state in its first seven columns.
    phi_c, gamma_dot : array (...)
        Roll command [rad] and flight-path-angle rate [rad/s].

    Returns
    -------
    array (..., 7)
    """
    chi, gamma, phi, V = x[..., CHI], x[..., GAMMA], x[..., PHI], x[..., VG]
    cg = np.cos(gamma)
    out = np.empty(x.shape[:-1] + (7,))
    out[..., PN] = V * np.cos(chi) * cg  # (3)
    out[..., PE] = V * np.sin(chi) * cg  # (4)
    out[..., PD] = -V * np.sin(gamma)  # (5)
    out[..., CHI] = g / V * np.tan(phi)  # (6), ERRATA 3
    at_limit = ((gamma >= gamma_max) & (gamma_dot > 0)) | ((gamma <= -gamma_max) & (gamma_dot < 0))
    out[..., GAMMA] = np.where(at_limit, 0.0, gamma_dot)  # ERRATA 5: gamma_dot applied directly
    out[..., PHI] = alpha_phi * (phi_c - phi)  # (9)
    out[..., VG] = 0.0  # ERRATA 4
    return out


def target_rates(y, omega, v_c, tau_speed):
    """Time derivative of the ground target (t_n, t_e, t_d, h, v).

    Planar unicycle: ``t_n' = v cos h``, ``t_e' = v sin h``, ``t_d' = 0``,
    ``h' = omega`` and a first-order speed response ``v' = (v_c - v) / tau_speed``.
    The constant-velocity target of the paper is ``omega = 0, v_c = v``.

    Parameters
    ----------
    y : array (..., 5)
    omega, v_c : array (...)

    Returns
    -------
    array (..., 5)
    """
    h, v = y[..., 3], y[..., 4]
    out = np.empty(y.shape[:-1] + (5,))
    out[..., 0] = v * np.cos(h)
    out[..., 1] = v * np.sin(h)
    out[..., 2] = 0.0
    out[..., 3] = omega
    out[..., 4] = (v_c - v) / tau_speed
    return out


def joint_rates(s, u, w, alpha_phi, g, gamma_max, tau_speed):
    """Derivative of the joint state ``s`` (..., 12) under inputs ``u`` (..., 2), ``w`` (..., 2)."""
    out = np.empty_like(s)
    out[..., UAV] = uav_rates(s, u[..., 0], u[..., 1], alpha_phi, g, gamma_max)
    out[..., TARGET] = target_rates(s[..., TARGET], w[..., 0], w[..., 1], tau_speed)
    return out


def rk4_step(s, u, w, dt, alpha_phi, g, gamma_max, tau_speed):
    """One classical Runge-Kutta (RK4) step of :func:`joint_rates` with ``u, w`` held.

    After the step gamma is clipped to ``[-gamma_max, gamma_max]``.
    """
    args = (u, w, alpha_phi, g, gamma_max, tau_speed)
    k1 = joint_rates(s, *args)
    k2 = joint_rates(s + (0.5 * dt) * k1, *args)
    k3 = joint_rates(s + (0.5 * dt) * k2, *args)
    k4 = joint_rates(s + dt * k3, *args)
    s_new = s + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    np.clip(s_new[..., GAMMA], -gamma_max, gamma_max, out=s_new[..., GAMMA])
    return s_new


def integrate_frame(s, u, w, frame_dt, substeps, alpha_phi, g, gamma_max, tau_speed):
    """Advance the truth over one frame of length ``frame_dt`` in ``substeps`` RK4 steps."""
    h = frame_dt / substeps
    for _ in range(substeps):
        s = rk4_step(s, u, w, h, alpha_phi, g, gamma_max, tau_speed)
    return s


def wrap_angle(a):
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------------------
# Target motion models: they choose the target inputs w = (omega, v_c) per frame
# from the target's own random stream.
# ---------------------------------------------------------------------------


def maneuver_segment(rng, target_params, frame_rate, size=None):
    """Draw one manoeuvre segment: (frames it lasts, turn rate omega, commanded speed v_c).

    Segment length uniform in [segment_min_s, segment_max_s] (at least one frame),
    omega uniform in [-turn_rate_max, turn_rate_max], v_c uniform in
    [speed_min, speed_max]. Three draws in a fixed order, so the sequence depends on
    the stream alone.
    """
    tp = target_params
    T = rng.uniform(tp.segment_min_s, tp.segment_max_s, size=size)
    omega = rng.uniform(-tp.turn_rate_max, tp.turn_rate_max, size=size)
    v_c = rng.uniform(tp.speed_min, tp.speed_max, size=size)
    frames = np.maximum(1, np.round(np.asarray(T) * frame_rate)).astype(np.int64)
    return frames, omega, v_c
