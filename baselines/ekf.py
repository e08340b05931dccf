"""RangeEKF: the continuous-discrete extended Kalman filter of Sec IV-B (eqs 19-20).

State ``x = (rho, eta, xi)`` with ``rho = V_g / r``, measurement ``y = (eta, xi)``, input
``u = (phi, gamma)``. Between frames the estimate and its covariance are integrated
(RK4) through the stationary-target model (eqs 13-15 with ERRATA 7) and

.. math::
    \\dot{\\hat x} = f(\\hat x, u), \\qquad \\dot P = A P + P A^T + Q,

with the Jacobian ``A = df/dx`` of ERRATA 8. At a frame with a fresh detection the
discrete update with ``C = [[0, 1, 0], [0, 0, 1]]`` follows (Joseph form). A missed
detection gives a prediction only.

The filter is batched: ``n`` independent filters, ``x`` of shape (n, 3), ``P`` (n, 3, 3).
Defaults and safeguards are ERRATA's ("Parameters the paper does not give").
"""

from __future__ import annotations

import warnings
from typing import Protocol

import numpy as np

from uavtrack_env.dynamics import CHI, PHI, VG, uav_rates_e, wrap_angle
from uavtrack_env.geometry import bearing_model_rates, rho_model_rate
from uavtrack_env.params import CameraParams, G

C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
"""Measurement matrix ``C = dh/dx`` of Sec IV-B (2, 3)."""

P0_DEFAULT = np.diag([0.02**2, 1e-4, 1e-4])
Q_DEFAULT = np.diag([1e-8, 1e-6, 1e-6])
"""ERRATA defaults (docs/errata.md, Defaults): P0, Q, and R = (ASSUMED_SIGMA_PX / f)^2 I."""
ASSUMED_SIGMA_PX = 1.5
"""[px] The pixel noise the baselines' filters ASSUME on each image axis (ERRATA default, R = (1.5 px /
f)^2 I): the RangeEKF's and the TargetEKF's bearing noise, the fix covariance of GeoRange and of the
supervisor's Navigator. Not the env's truth, :attr:`uavtrack_env.params.SensorParams.sigma_px` (1 px on
the registered ids): a filter does not know it."""
RANGE_GUESS = 1000.0
"""ERRATA default initial range guess [m]: rho_hat0 = V_g / 1000."""
VAR_RHO_MAX = 0.05**2


class RangeEstimator(Protocol):
    """The interface of a batch of range estimators that drives GL_range (``BacksteppingPolicy(env,
    estimator=...)``): :class:`RangeEKF`'s, also :class:`~baselines.target_ekf.TargetEKF`'s and
    :class:`~baselines.geo_range.GeoRange`'s. ``x[:, :3]`` is ``(rho_hat, eta_hat, xi_hat)`` (n rows); an
    estimator may also have ``observe(obs)``, which GL_range then calls with the raw observation batch first."""

    @property
    def n(self) -> int: ...
    @property
    def x(self) -> np.ndarray: ...
    @property
    def range(self) -> np.ndarray: ...
    @property
    def range_std(self) -> np.ndarray: ...
    def reset(self, y: np.ndarray, rows: np.ndarray | None = None) -> None: ...
    def predict(self, u0: np.ndarray, u1: np.ndarray | None = None, dt: float | None = None) -> None: ...
    def update(self, z: np.ndarray, mask: np.ndarray | None = None) -> None: ...


def resolve_assumed_sigma_px(value: float | None, old: float | None, old_name: str, who: str) -> float:
    """The assumed pixel noise of a filter's constructor: ``value`` (the keyword ``assumed_sigma_px``;
    None: :data:`ASSUMED_SIGMA_PX`), or ``old``, the same under its former keyword ``old_name``
    (accepted with a DeprecationWarning). ValueError naming ``who`` if both are given."""
    if old is None:
        return ASSUMED_SIGMA_PX if value is None else value
    if value is not None:
        raise ValueError(f"{who}: give assumed_sigma_px or its former name {old_name}, not both")
    warnings.warn(f"{who}({old_name}=...) is deprecated: pass assumed_sigma_px=...", DeprecationWarning, stacklevel=3)
    return old


def model_rates(x: np.ndarray, u: np.ndarray, V_g: float, g: float = G) -> np.ndarray:
    """EKF process model ``f(x, u)`` of eq (19) with ERRATA 7 (stationary target).

    .. math::
        f(x, u) = \\begin{pmatrix}
            \\rho^2 (c_\\gamma c_\\eta c_\\xi + s_\\gamma s_\\xi) \\\\
            \\rho\\, c_\\gamma s_\\eta / c_\\xi - (g / V_g) \\tan\\phi \\\\
            \\rho (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi)
        \\end{pmatrix}

    Rows 1 and 2-3 are :func:`uavtrack_env.geometry.rho_model_rate` (eq 13) and
    :func:`uavtrack_env.geometry.bearing_model_rates` (eqs 14-15) with
    ``chi_dot`` from eq (6), the env's own UAV kinematics
    (:func:`uavtrack_env.dynamics.uav_rates_e`).

    Parameters
    ----------
    x : array (..., 3)
        (rho [1/s], eta [rad], xi [rad]).
    u : array (..., 2)
        (phi [rad], gamma [rad]).

    Returns
    -------
    array (..., 3)
    """
    rho, eta, xi = x[..., 0], x[..., 1], x[..., 2]
    phi, gamma = u[..., 0], u[..., 1]
    out = np.empty(np.broadcast_shapes(x.shape, u.shape[:-1] + (3,)))
    out[..., 0] = rho_model_rate(rho, eta, xi, gamma)
    # component-first UAV state for the env's kinematics: chi_dot needs only phi and V_g
    uav: list[float | np.ndarray] = [0.0] * 7
    uav[PHI], uav[VG] = phi, V_g
    chi_dot = uav_rates_e(uav, phi, 0.0, 1.0, g, np.inf, 0.0, 0.0, 0.0)[CHI] + np.zeros_like(phi)  # eq (6), ERRATA 3
    out[..., 1], out[..., 2] = bearing_model_rates(rho, eta, xi, gamma, chi_dot)
    return out


def jacobian(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Jacobian ``A = df/dx`` of the EKF model (Sec IV-B, ERRATA 8: A23 has cos^2 xi).

    .. math::
        A = \\begin{pmatrix}
        2\\rho (c_\\gamma c_\\eta c_\\xi + s_\\gamma s_\\xi) & -\\rho^2 c_\\gamma s_\\eta c_\\xi
            & \\rho^2 (-c_\\gamma c_\\eta s_\\xi + s_\\gamma c_\\xi) \\\\
        c_\\gamma s_\\eta / c_\\xi & \\rho c_\\gamma c_\\eta / c_\\xi
            & \\rho c_\\gamma s_\\eta s_\\xi / c_\\xi^2 \\\\
        c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi & -\\rho c_\\gamma s_\\eta s_\\xi
            & \\rho (c_\\gamma c_\\eta c_\\xi + s_\\gamma s_\\xi)
        \\end{pmatrix}

    ``phi`` enters ``f`` only through ``chi_dot``, which does not depend on ``x``.

    Parameters
    ----------
    x : array (..., 3)
    u : array (..., 2)

    Returns
    -------
    A : array (..., 3, 3)
    """
    rho, eta, xi = x[..., 0], x[..., 1], x[..., 2]
    gamma = u[..., 1]
    cg, sg, ce, se, cx, sx = np.cos(gamma), np.sin(gamma), np.cos(eta), np.sin(eta), np.cos(xi), np.sin(xi)
    closing = cg * ce * cx + sg * sx  # c_g c_e c_x + s_g s_x
    A = np.empty(np.broadcast_shapes(rho.shape, gamma.shape) + (3, 3))
    A[..., 0, 0] = 2.0 * rho * closing
    A[..., 0, 1] = -rho * rho * cg * se * cx
    A[..., 0, 2] = rho * rho * (-cg * ce * sx + sg * cx)
    A[..., 1, 0] = cg * se / cx
    A[..., 1, 1] = rho * cg * ce / cx
    A[..., 1, 2] = rho * cg * se * sx / (cx * cx)  # ERRATA 8
    A[..., 2, 0] = cg * ce * sx - sg * cx
    A[..., 2, 1] = -rho * cg * se * sx
    A[..., 2, 2] = rho * closing
    return A


class RangeEKF:
    """A batch of ``n`` continuous-discrete EKFs estimating ``rho = V_g / r`` (Sec IV-B).

    Parameters
    ----------
    n : int
        Number of independent filters (batch rows).
    V_g : float
        Ground speed [m/s] (eq 6 in the model, and the safeguard bounds).
    f : float, optional
        Focal length [px]; sets the default ``R = (ASSUMED_SIGMA_PX / f)^2 I``. Default: that of
        :class:`~uavtrack_env.params.CameraParams` (554.3 px).
    frame_dt : float
        Time between frames [s] (the default prediction interval).
    g : float
        Gravity [m/s^2].
    P0 : array (3, 3), optional
        Initial covariance; default ``diag(0.02^2, 1e-4, 1e-4)`` (ERRATA).
    Q : array (3, 3), optional
        Process-noise spectral density; default ``diag(1e-8, 1e-6, 1e-6)`` (ERRATA).
    R : array (2, 2), optional
        Measurement-noise covariance of ``y = (eta, xi)`` [rad^2]; default
        ``(ASSUMED_SIGMA_PX / f)^2 I`` with :data:`ASSUMED_SIGMA_PX` = 1.5 px (ERRATA).
    range_guess : float
        Initial range guess [m]; ``rho_hat0 = V_g / range_guess`` (ERRATA: 1000 m).
    rho_bounds : (float, float), optional
        Safeguard: ``rho_hat`` is clipped to these; default ``(V_g / 2000, V_g / 10)``.
    var_rho_max : float
        Safeguard: ``P[0, 0]`` is capped at this (row and column 0 are scaled, which keeps
        P positive definite); default ``0.05^2``.
    substeps : int
        RK4 steps per prediction interval. One is enough at 20 Hz: on a weaving
        paper-scenario run ``r_hat`` differs from an 8-step integration by 2e-7 (relative).

    Attributes
    ----------
    x : array (n, 3)
        State estimate ``(rho_hat, eta_hat, xi_hat)``.
    P : array (n, 3, 3)
        Estimate covariance (symmetric positive definite).
    K : array (n, 3, 2)
        Kalman gain of the last update (zero in rows that were not updated).
    y : array (n, 2)
        Innovation ``y_k - h(x^-)`` of the last update (angles wrapped).
    """

    def __init__(
        self,
        n: int = 1,
        V_g: float = 15.0,
        f: float | None = None,
        frame_dt: float = 0.05,
        g: float = G,
        P0: np.ndarray | None = None,
        Q: np.ndarray | None = None,
        R: np.ndarray | None = None,
        range_guess: float = RANGE_GUESS,
        rho_bounds: tuple[float, float] | None = None,
        var_rho_max: float = VAR_RHO_MAX,
        substeps: int = 1,
    ) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"RangeEKF.n = {n!r} must be an integer >= 1")
        f = CameraParams().f if f is None else f
        for name, v in (("V_g", V_g), ("f", f), ("frame_dt", frame_dt), ("g", g), ("range_guess", range_guess)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"RangeEKF.{name} = {v!r} must be finite and > 0")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"RangeEKF.substeps = {substeps!r} must be an integer >= 1")
        if not (np.isfinite(var_rho_max) and var_rho_max > 0):
            raise ValueError(f"RangeEKF.var_rho_max = {var_rho_max!r} must be finite and > 0")
        self.n, self.V_g, self.g, self.frame_dt, self.substeps = int(n), float(V_g), float(g), frame_dt, int(substeps)
        self.P0 = self._spd("P0", P0_DEFAULT if P0 is None else P0, 3)
        self.Q = self._spd("Q", Q_DEFAULT if Q is None else Q, 3, allow_zero=True)
        self.R = self._spd("R", (ASSUMED_SIGMA_PX / f) ** 2 * np.eye(2) if R is None else R, 2)
        self.rho0 = self.V_g / range_guess
        lo, hi = (self.V_g / 2000.0, self.V_g / 10.0) if rho_bounds is None else map(float, rho_bounds)
        if not (0 < lo < hi < np.inf):
            raise ValueError(f"RangeEKF.rho_bounds = {rho_bounds!r} must satisfy 0 < low < high < inf")
        self.rho_bounds = (lo, hi)
        self.var_rho_max = float(var_rho_max)
        self.x = np.zeros((self.n, 3))  # (rho_hat, eta_hat, xi_hat)
        self.x[:, 0] = self.rho0
        self.P = np.broadcast_to(self.P0, (self.n, 3, 3)).copy()
        self.K = np.zeros((self.n, 3, 2))
        self.y = np.zeros((self.n, 2))

    @staticmethod
    def _spd(name, M, dim, allow_zero=False):
        M = np.array(M, dtype=float)
        if M.shape != (dim, dim) or not np.all(np.isfinite(M)) or not np.allclose(M, M.T):
            raise ValueError(f"RangeEKF.{name} must be a finite symmetric ({dim}, {dim}) matrix")
        ev = np.linalg.eigvalsh(M)
        if ev.min() < 0 or (not allow_zero and ev.min() <= 0):
            raise ValueError(f"RangeEKF.{name} must be positive {'semi-' if allow_zero else ''}definite")
        return M

    # ------------------------------------------------------------------ helpers
    @property
    def range(self) -> np.ndarray:
        """Range estimate ``r_hat = V_g / rho_hat`` (n,) [m]."""
        return self.V_g / self.x[:, 0]

    @property
    def range_std(self) -> np.ndarray:
        """First-order standard deviation of ``r_hat``: ``V_g sqrt(P00) / rho_hat^2`` (n,) [m]."""
        return self.V_g * np.sqrt(self.P[:, 0, 0]) / self.x[:, 0] ** 2

    def reset(self, y: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Start filters ``rows`` (default all) from measurements ``y`` (len(rows), 2).

        ``x = (rho_hat0, eta, xi)``, ``P = P0`` (ERRATA: angles from the first measurement).
        """
        rows = np.arange(self.n) if rows is None else np.asarray(rows)
        y = np.asarray(y, dtype=float).reshape(len(rows), 2)
        self.x[rows, 0] = self.rho0
        self.x[rows, 1:] = y
        self.P[rows] = self.P0
        self.K[rows] = 0.0
        self.y[rows] = 0.0

    def _safeguard(self):
        """ERRATA safeguards: clip rho_hat, cap var(rho_hat), keep P symmetric; wrap eta_hat."""
        lo, hi = self.rho_bounds
        np.clip(self.x[:, 0], lo, hi, out=self.x[:, 0])
        self.x[:, 1] = wrap_angle(self.x[:, 1])
        P = 0.5 * (self.P + np.swapaxes(self.P, -1, -2))  # P = (P + P^T) / 2
        over = P[:, 0, 0] > self.var_rho_max
        if over.any():
            s = np.ones((self.n, 3))
            s[over, 0] = np.sqrt(self.var_rho_max / P[over, 0, 0])
            P = P * s[:, :, None] * s[:, None, :]  # P <- S P S, S = diag(s): P00 = var_rho_max, still SPD
        self.P = P

    def _rates(self, x, P, u):
        """(x_dot, P_dot) = (f(x, u), A P + P A^T + Q)."""
        A = jacobian(x, u)
        AP = A @ P
        return model_rates(x, u, self.V_g, self.g), AP + np.swapaxes(AP, -1, -2) + self.Q  # P_dot = A P + P A^T + Q

    # ------------------------------------------------------------------ filter
    def predict(self, u0: np.ndarray, u1: np.ndarray | None = None, dt: float | None = None) -> None:
        """Integrate ``x`` and ``P`` over ``dt`` (default ``frame_dt``) by RK4.

        Parameters
        ----------
        u0, u1 : array (n, 2)
            Inputs ``(phi, gamma)`` at the start and the end of the interval; ``u`` is
            interpolated linearly between them (``u1 = u0``: held).
        dt : float, optional
        """
        dt = self.frame_dt if dt is None else float(dt)
        u0 = np.broadcast_to(np.asarray(u0, dtype=float), (self.n, 2))
        u1 = u0 if u1 is None else np.broadcast_to(np.asarray(u1, dtype=float), (self.n, 2))
        h = dt / self.substeps
        du = u1 - u0
        x, P = self.x, self.P
        for i in range(self.substeps):
            ua = u0 + du * (i / self.substeps)
            um = u0 + du * ((i + 0.5) / self.substeps)
            ub = u0 + du * ((i + 1.0) / self.substeps)
            k1x, k1P = self._rates(x, P, ua)
            k2x, k2P = self._rates(x + 0.5 * h * k1x, P + 0.5 * h * k1P, um)
            k3x, k3P = self._rates(x + 0.5 * h * k2x, P + 0.5 * h * k2P, um)
            k4x, k4P = self._rates(x + h * k3x, P + h * k3P, ub)
            x = x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)  # x_hat(t + h), RK4 of x_dot = f(x, u)
            P = P + (h / 6.0) * (k1P + 2.0 * k2P + 2.0 * k3P + k4P)  # P(t + h), RK4 of P_dot
        self.x, self.P = x, P
        self._safeguard()

    def update(self, z: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Measurement update with ``z = (eta, xi)`` (n, 2) in the rows where ``mask`` is true.

        ``K = P C^T (C P C^T + R)^-1``, ``x+ = x- + K (z - C x-)``, Joseph form
        ``P+ = (I - K C) P- (I - K C)^T + K R K^T``.
        """
        z = np.broadcast_to(np.asarray(z, dtype=float), (self.n, 2))
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(self.n)
        self.K[:] = 0.0
        self.y[:] = 0.0
        if not mask.any():
            return
        x, P = self.x[mask], self.P[mask]
        y = z[mask] - x[:, 1:]  # y = z - h(x-), h(x) = C x = (eta, xi)
        y[:, 0] = wrap_angle(y[:, 0])
        PCt = P[:, :, 1:]  # P C^T (n, 3, 2)
        S = PCt[:, 1:, :] + self.R  # S = C P C^T + R (n, 2, 2)
        K = np.linalg.solve(S, np.swapaxes(PCt, -1, -2))  # K^T = S^-1 C P  (S, P symmetric)
        K = np.swapaxes(K, -1, -2)  # K = P C^T S^-1 (n, 3, 2)
        x = x + np.einsum("nij,nj->ni", K, y)  # x+ = x- + K y
        I_KC = np.eye(3) - K @ C  # I - K C
        P = I_KC @ P @ np.swapaxes(I_KC, -1, -2) + K @ self.R @ np.swapaxes(K, -1, -2)  # Joseph form
        self.x[mask], self.P[mask], self.K[mask], self.y[mask] = x, P, K, y
        self._safeguard()
