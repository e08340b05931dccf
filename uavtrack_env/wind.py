"""Wind: a steady part drawn at each reset plus Dryden turbulence, as the step uses them (ERRATA 15-17).

With wind the aircraft's state slots hold its air-relative quantities (ERRATA 15): heading
``psi`` (slot ``CHI``), air-relative flight-path angle ``gamma_a`` (slot ``GAMMA``) and
airspeed ``V_a`` (slot ``VG``), and the ground velocity is the wind triangle

.. math::
    \\dot p = V_a (\\cos\\psi \\cos\\gamma_a, \\sin\\psi \\cos\\gamma_a, -\\sin\\gamma_a) + w

(Beard & McLain 2012, *Small Unmanned Aircraft*, Sec 2.3 and 9.3). The wind ``w`` is held
over each frame: ``w = w_s + R(delta) (u_g, v_g, w_g)`` with ``w_s`` the steady wind,
``delta`` the direction it blows towards, and the gusts ``u_g`` along it, ``v_g`` across it
(to the right) and ``w_g`` down (ERRATA 16). The gusts are unit white noise through the
Dryden filters (MIL-F-8785C; Beard & McLain Sec 4.4), with ``a = V_a / L``:

.. math::
    H_u(s) = \\sigma_u \\sqrt{2 a_u} \\frac{1}{s + a_u},\\qquad
    H_{v,w}(s) = \\sigma \\sqrt{3 a} \\frac{s + a / \\sqrt 3}{(s + a)^2}

discretised exactly at the frame period ``dt`` (ERRATA 17: a linear system driven by white
noise has an exact Gaussian transition), and started from their stationary distribution, so
the gusts are stationary from the first frame: variance ``sigma^2``, autocorrelation
``exp(-a tau)`` (u) and ``exp(-a tau) (1 - a tau / 2)`` (v, w).

**What is policy-independent**: the steady wind and every frame's gust come from the env's
own *wind* stream (:mod:`uavtrack_env.seeding`) and depend on the episode seed and the frame
index alone. The gust is a function of time, not of where the aircraft flies (Taylor's frozen
turbulence with the airspeed ``V_a`` converting the scale lengths ``L`` to time constants
``L / V_a``; ``V_a`` is constant), so every policy meets the same wind on the same seed.

The per-frame kernels here are elementwise, like the others (:mod:`uavtrack_env._ops`); their
coefficients sit in the parameter vector from slot ``base`` on, in the order of
:data:`COEFFICIENTS` (:func:`coefficients` computes them from the config).
"""

from __future__ import annotations

import math

import numpy as np

from ._ops import Comps, Elem, Vec3, cos, sin
from .params import WindParams

COEFFICIENTS = (
    "gu_phi", "gu_q", "gu_k",
    "gv_e", "gv_ed", "gv_q11", "gv_q21", "gv_q22", "gv_k", "gv_kc",
    "gw_e", "gw_ed", "gw_q11", "gw_q21", "gw_q22", "gw_k", "gw_kc",
)  # fmt: skip
"""The gust filters' coefficients in the parameter vector, in order (:func:`coefficients`):
u: transition, noise gain, output gain; v and w: ``e^{-a dt}``, ``dt e^{-a dt}``, the lower
Cholesky factor of the frame's noise covariance (q11, q21, q22), the output gains on the two
states (``K``, ``K c``)."""
GUST_STATES = 5
"""Gust filter states per env: u (1), v (2), w (2)."""


def _moment(k: int, c: float, T: float) -> float:
    """``int_0^T t^k e^{-c t} dt`` for k = 0, 1, 2, without cancellation: the closed form, or for ``c T < 1e-2``
    (long scale lengths: ``L / V_a`` much longer than a frame) its series ``T^(k+1) sum_j (-cT)^j / (j! (k+j+1))``."""
    y = c * T
    if y < 1e-2:
        return T ** (k + 1) * sum((-y) ** j / (math.factorial(j) * (k + j + 1)) for j in range(8))
    e = math.exp(-y)
    if k == 0:
        return -math.expm1(-y) / c
    if k == 1:
        return (1.0 - e * (1.0 + y)) / (c * c)
    return (2.0 - e * (2.0 + 2.0 * y + y * y)) / c**3


def _second_order(a: float, dt: float, sigma: float):
    """Exact discretisation of ``sigma sqrt(3a) (s + a/sqrt3) / (s + a)^2`` driven by unit white noise.

    Realisation: ``z2' = -a z2 + n``, ``z1' = -a z1 + z2``, ``y = K (c z1 + z2)`` with
    ``K = sigma sqrt(3a)``, ``c = a / sqrt3 - a``. Transition ``e^{-a dt} [[1, dt], [0, 1]]``;
    noise covariance ``int_0^dt e^{-2a t} [[t^2, t], [t, 1]] dt`` (closed forms below).
    Returns (e, e dt, q11, q21, q22, K, K c).
    """
    e = math.exp(-a * dt)
    i0, i1, i2 = (_moment(k, 2.0 * a, dt) for k in range(3))  # int t^k e^{-2at} over the frame
    q11 = math.sqrt(i2)
    q21 = i1 / q11
    q22 = math.sqrt(max(i0 - q21 * q21, 0.0))
    k = sigma * math.sqrt(3.0 * a)
    return e, e * dt, q11, q21, q22, k, k * (a / math.sqrt(3.0) - a)


def coefficients(wind: WindParams, V_a: float, dt: float) -> tuple[float, ...]:
    """The :data:`COEFFICIENTS` of ``wind`` (a :class:`~uavtrack_env.params.WindParams`) for an
    airspeed ``V_a`` [m/s] and frame period ``dt`` [s] (ERRATA 17)."""
    a_u = V_a / wind.L_u
    u = (
        math.exp(-a_u * dt),
        math.sqrt(_moment(0, 2.0 * a_u, dt)),
        wind.sigma_u * math.sqrt(2.0 * a_u),
    )
    v = _second_order(V_a / wind.L_v, dt, wind.sigma_v)
    w = _second_order(V_a / wind.L_w, dt, wind.sigma_w)
    return u + v + w


def stationary_states(rng: np.random.Generator, wind: WindParams, V_a: float) -> np.ndarray:
    """Five gust states drawn from the filters' stationary distribution (five normals from ``rng``).

    u: variance ``1 / (2a)``; v, w: covariance ``[[1/(4a^3), 1/(4a^2)], [1/(4a^2), 1/(2a)]]``,
    whose Cholesky factor is ``[[(4a^3)^-1/2, 0], [a (4a^3)^-1/2, (4a)^-1/2]]``.
    """
    n = rng.standard_normal(GUST_STATES)
    out = np.empty(GUST_STATES)
    a = V_a / wind.L_u
    out[0] = n[0] / math.sqrt(2.0 * a)
    for j, L in ((1, wind.L_v), (3, wind.L_w)):
        a = V_a / L
        l11 = 1.0 / math.sqrt(4.0 * a**3)
        out[j] = l11 * n[j]
        out[j + 1] = a * l11 * n[j] + n[j + 1] / math.sqrt(4.0 * a)
    return out


def steady_draw(rng: np.random.Generator, wind: WindParams) -> tuple[float, float, float, float]:
    """The steady wind of one episode: (w_n, w_e, cos delta, sin delta), ``delta`` the direction it
    blows towards. Speed uniform in ``[steady_min, steady_max]``; the direction it blows from is
    ``from_deg`` or, when None, uniform on the circle (in that order: one or two draws)."""
    speed = rng.uniform(wind.steady_min, wind.steady_max)
    frm = rng.uniform(0.0, 2.0 * math.pi) if wind.from_deg is None else math.radians(wind.from_deg)
    c, s = -math.cos(frm), -math.sin(frm)  # blows towards from + pi
    return speed * c, speed * s, c, s


def gust_step_e(g: Comps, n: Comps, prm: np.ndarray, base: int) -> tuple[Elem, Elem, Elem, Elem, Elem]:
    """One frame of the three Dryden filters (ERRATA 17), elementwise: the new 5-tuple of states.

    ``g`` the states ``(u, v_z1, v_z2, w_z1, w_z2)``, ``n`` five standard normals (the frame's
    row of the wind draws), ``prm[base:]`` the :data:`COEFFICIENTS`. For v and w
    (``z' = Phi z + chol(Q) n``, ``Phi = e^{-a dt} [[1, dt], [0, 1]]``)::

        z1 <- e z1 + e dt z2 + q11 n1
        z2 <- e z2 + q21 n1 + q22 n2
    """
    b = base
    u = prm[b] * g[0] + prm[b + 1] * n[0]
    v1 = prm[b + 3] * g[1] + prm[b + 4] * g[2] + prm[b + 5] * n[1]
    v2 = prm[b + 3] * g[2] + prm[b + 6] * n[1] + prm[b + 7] * n[2]
    w1 = prm[b + 10] * g[3] + prm[b + 11] * g[4] + prm[b + 12] * n[3]
    w2 = prm[b + 10] * g[4] + prm[b + 13] * n[3] + prm[b + 14] * n[4]
    return u, v1, v2, w1, w2


def gusts_e(g: Comps, prm: np.ndarray, base: int) -> Vec3:
    """The gust velocities (u_g, v_g, w_g) [m/s] of the filter states ``g``, elementwise:
    ``u_g = K_u z``, ``v_g = K c z1 + K z2`` (and w alike)."""
    b = base
    return prm[b + 2] * g[0], prm[b + 9] * g[1] + prm[b + 8] * g[2], prm[b + 16] * g[3] + prm[b + 15] * g[4]


def total_e(ws_n: Elem, ws_e: Elem, c: Elem, s: Elem, u_g: Elem, v_g: Elem, w_g: Elem) -> Vec3:
    """The wind ``w = w_s + R(delta) (u_g, v_g, w_g)`` in NED [m/s], elementwise (ERRATA 16):
    ``u_g`` along the steady direction ``(c, s) = (cos delta, sin delta)``, ``v_g`` to its right,
    ``w_g`` down."""
    return ws_n + c * u_g - s * v_g, ws_e + s * u_g + c * v_g, w_g


def ground_velocity_e(psi: Elem, gamma_a: Elem, V_a: Elem, w_n: Elem, w_e: Elem, w_d: Elem) -> Vec3:
    """The wind triangle (ERRATA 15; Beard & McLain Sec 2.3), elementwise: the ground velocity
    ``V_a (cos psi cos gamma_a, sin psi cos gamma_a, -sin gamma_a) + w`` in NED [m/s]."""
    cg = cos(gamma_a)
    return V_a * cos(psi) * cg + w_n, V_a * sin(psi) * cg + w_e, -V_a * sin(gamma_a) + w_d
