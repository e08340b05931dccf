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

Inputs held over a frame: the UAV's ``u = (phi_c, gamma_dot)``, the target's
``w = (omega, v_c)`` (turn rate, commanded speed), drawn by the target model from its
own random stream, so the target's path never depends on the UAV's actions, and the wind
``(w_n, w_e, w_d)`` (0 in still air; :mod:`uavtrack_env.wind`).

With wind, slots 3, 4 and 6 hold the air-relative heading psi, flight-path angle gamma_a
and airspeed V_a (ERRATA 15): in still air these are the course, the flight-path angle and
the ground speed of the table, and the equations below are the paper's exactly (the wind
terms add 0).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import numpy.typing as npt

from ._ops import Comps, Elem, clip, cos, sin, stack_last, tan, where

PN, PE, PD, CHI, GAMMA, PHI, VG, TN, TE, TD, TH, TV = range(12)
N_STATE = 12
UAV = slice(0, 7)
TARGET = slice(7, 12)


def uav_rates_e(
    x: Comps, phi_c: Elem, gamma_dot: Elem, alpha_phi: float, g: float, gamma_max: float, wn: Elem, we: Elem, wd: Elem
) -> tuple[Elem, ...]:
    """Eqs (3)-(9), elementwise: the UAV rates as a 7-tuple (see :func:`uav_rates`).

    ``x`` is component-first: ``x[CHI]``, ``x[GAMMA]`` ... are scalars (compiled path)
    or arrays of one shape (numpy path). ``(wn, we, wd)`` the wind [m/s] (ERRATA 15: the
    position rates are the wind triangle, the turn rate ``g / V_a tan(phi)``).
    """
    chi, gamma, phi, V = x[CHI], x[GAMMA], x[PHI], x[VG]
    cg = cos(gamma)
    at_limit = ((gamma >= gamma_max) & (gamma_dot > 0)) | ((gamma <= -gamma_max) & (gamma_dot < 0))
    return (
        V * cos(chi) * cg + wn,  # (3), ERRATA 15
        V * sin(chi) * cg + we,  # (4), ERRATA 15
        -V * sin(gamma) + wd,  # (5), ERRATA 15
        g / V * tan(phi),  # (6), ERRATA 3
        where(at_limit, 0.0, gamma_dot),  # ERRATA 5: gamma_dot applied directly
        alpha_phi * (phi_c - phi),  # (9)
        0.0,  # ERRATA 4
    )


def uav_rates(
    x: npt.ArrayLike,
    phi_c: npt.ArrayLike,
    gamma_dot: npt.ArrayLike,
    alpha_phi: float,
    g: float,
    gamma_max: float = np.inf,
    wind: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Time derivative of the UAV state (p_n, p_e, p_d, chi, gamma, phi, V_g).

    Eqs (3)-(5) position, eq (6) with ERRATA 3 ``chi_dot = g / V_g tan(phi)``, eq (9)
    ``phi_dot = alpha_phi (phi_c - phi)``, gamma integrates the commanded ``gamma_dot``
    (ERRATA 5; the rate is zeroed when ``|gamma|`` sits at ``gamma_max`` and the command
    pushes outward), ``V_g_dot = 0`` (ERRATA 4). The equations are in :func:`uav_rates_e`.
    ``wind`` (..., 3) NED [m/s] adds to the position rates (ERRATA 15).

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
    x = np.asarray(x, dtype=float)
    wn, we, wd = np.moveaxis(np.asarray(wind, dtype=float), -1, 0)
    out = uav_rates_e(
        np.moveaxis(x, -1, 0), np.asarray(phi_c), np.asarray(gamma_dot), alpha_phi, g, gamma_max, wn, we, wd
    )
    return stack_last(out)


def target_rates_e(h: Elem, v: Elem, omega: Elem, v_c: Elem, tau_speed: float) -> tuple[Elem, ...]:
    """Ground-target unicycle rates, elementwise: (t_n', t_e', t_d', h', v') (see :func:`target_rates`)."""
    return (v * cos(h), v * sin(h), 0.0, omega, (v_c - v) / tau_speed)


def target_rates(y: npt.ArrayLike, omega: npt.ArrayLike, v_c: npt.ArrayLike, tau_speed: float) -> np.ndarray:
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
    y = np.asarray(y, dtype=float)
    return stack_last(target_rates_e(y[..., 3], y[..., 4], np.asarray(omega), np.asarray(v_c), tau_speed))


def joint_rates_e(
    s: Comps,
    u0: Elem,
    u1: Elem,
    w0: Elem,
    w1: Elem,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wn: Elem,
    we: Elem,
    wd: Elem,
) -> tuple[Elem, ...]:
    """Rates of the component-first joint state ``s`` (12 components), as a 12-tuple."""
    a = uav_rates_e(s, u0, u1, alpha_phi, g, gamma_max, wn, we, wd)
    b = target_rates_e(s[TH], s[TV], w0, w1, tau_speed)
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], b[0], b[1], b[2], b[3], b[4])


def joint_rates(
    s: npt.ArrayLike,
    u: npt.ArrayLike,
    w: npt.ArrayLike,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wind: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Derivative of the joint state ``s`` (..., 12) under inputs ``u`` (..., 2), ``w`` (..., 2) and the
    wind (..., 3)."""
    s, u, w, wind = (np.asarray(v, dtype=float) for v in (s, u, w, wind))
    return stack_last(
        joint_rates_e(
            np.moveaxis(s, -1, 0), u[..., 0], u[..., 1], w[..., 0], w[..., 1], alpha_phi, g, gamma_max, tau_speed,
            wind[..., 0], wind[..., 1], wind[..., 2],
        )
    )  # fmt: skip


def _axpy(a, x, y):
    """``y + a x`` for 12-tuples (elementwise)."""
    return (
        y[0] + a * x[0], y[1] + a * x[1], y[2] + a * x[2], y[3] + a * x[3],
        y[4] + a * x[4], y[5] + a * x[5], y[6] + a * x[6], y[7] + a * x[7],
        y[8] + a * x[8], y[9] + a * x[9], y[10] + a * x[10], y[11] + a * x[11],
    )  # fmt: skip


def rk4_step_e(
    s: Comps,
    u0: Elem,
    u1: Elem,
    w0: Elem,
    w1: Elem,
    dt: float,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wn: Elem,
    we: Elem,
    wd: Elem,
) -> tuple[Elem, ...]:
    """One classical RK4 step of :func:`joint_rates_e` (12-tuples, elementwise); see :func:`rk4_step`.

    .. math::
        s_{k+1} = s_k + \\frac{h}{6}(k_1 + 2 k_2 + 2 k_3 + k_4),\\quad
        \\gamma_{k+1} \\leftarrow \\mathrm{clip}(\\gamma_{k+1}, -\\gamma_{max}, \\gamma_{max})
    """
    k1 = joint_rates_e(s, u0, u1, w0, w1, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    k2 = joint_rates_e(_axpy(0.5 * dt, k1, s), u0, u1, w0, w1, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    k3 = joint_rates_e(_axpy(0.5 * dt, k2, s), u0, u1, w0, w1, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    k4 = joint_rates_e(_axpy(dt, k3, s), u0, u1, w0, w1, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    h6 = dt / 6.0
    return (
        s[0] + h6 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + h6 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        s[2] + h6 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        s[3] + h6 * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        clip(s[4] + h6 * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]), -gamma_max, gamma_max),
        s[5] + h6 * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        s[6] + h6 * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
        s[7] + h6 * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
        s[8] + h6 * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
        s[9] + h6 * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
        s[10] + h6 * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
        s[11] + h6 * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
    )


def rk4_step(
    s: npt.ArrayLike,
    u: npt.ArrayLike,
    w: npt.ArrayLike,
    dt: float,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wind: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """One classical Runge-Kutta (RK4) step of :func:`joint_rates` with ``u, w`` and the wind held.

    After the step gamma is clipped to ``[-gamma_max, gamma_max]`` (:func:`rk4_step_e`).
    """
    s, u, w, wind = (np.asarray(v, dtype=float) for v in (s, u, w, wind))
    out = rk4_step_e(
        np.moveaxis(s, -1, 0), u[..., 0], u[..., 1], w[..., 0], w[..., 1], dt, alpha_phi, g, gamma_max, tau_speed,
        wind[..., 0], wind[..., 1], wind[..., 2],
    )  # fmt: skip
    return stack_last(out)


def integrate_frame_e(
    s: Comps,
    u0: Elem,
    u1: Elem,
    w0: Elem,
    w1: Elem,
    frame_dt: float,
    substeps: int,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wn: Elem,
    we: Elem,
    wd: Elem,
) -> tuple[Elem, ...]:
    """:func:`integrate_frame` on a component-first 12-tuple (elementwise)."""
    h = frame_dt / substeps
    s = rk4_step_e(s, u0, u1, w0, w1, h, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    if substeps > 1:  # (no loop at substeps = 1: the compiled driver runs that case as SIMD)
        for _ in range(1, substeps):
            s = rk4_step_e(s, u0, u1, w0, w1, h, alpha_phi, g, gamma_max, tau_speed, wn, we, wd)
    return s


def integrate_frame(
    s: npt.ArrayLike,
    u: npt.ArrayLike,
    w: npt.ArrayLike,
    frame_dt: float,
    substeps: int,
    alpha_phi: float,
    g: float,
    gamma_max: float,
    tau_speed: float,
    wind: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Advance the truth over one frame of length ``frame_dt`` in ``substeps`` RK4 steps (the wind
    (..., 3) NED held over the frame)."""
    s, u, w, wind = (np.asarray(v, dtype=float) for v in (s, u, w, wind))
    out = integrate_frame_e(
        tuple(np.moveaxis(s, -1, 0)), u[..., 0], u[..., 1], w[..., 0], w[..., 1],
        frame_dt, substeps, alpha_phi, g, gamma_max, tau_speed, wind[..., 0], wind[..., 1], wind[..., 2],
    )  # fmt: skip
    return stack_last(out)


def wrap_angle(a: npt.ArrayLike) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


# ---------------------------------------------------------------------------
# The manoeuvring target's segment draw (the models themselves, and how the core calls
# them, are the registry of uavtrack_env.targets).
# ---------------------------------------------------------------------------


class ManeuverLimits(Protocol):
    """What :func:`maneuver_segment` reads of a ``params.TargetParams`` (typed structurally: params imports this
    module through targets, so naming the class here would close an import cycle)."""

    segment_min_s: float
    segment_max_s: float
    turn_rate_max: float
    speed_min: float
    speed_max: float


def maneuver_segment(
    rng: np.random.Generator,
    target_params: ManeuverLimits,
    frame_rate: float,
    size: int | tuple[int, ...] | None = None,
) -> tuple[np.ndarray, float | np.ndarray, float | np.ndarray]:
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
