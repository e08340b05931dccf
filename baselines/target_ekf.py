"""TargetEKF: the paper's range EKF with the target's ground velocity in its state (ERRATA 13).

The paper's :class:`~baselines.ekf.RangeEKF` models a target at rest, so the line-of-sight
rate a moving target causes reads as parallax and ``rho_hat`` runs to its bound (ERRATA 13;
the paper names the fix as future work). This filter adds the target's horizontal velocity
``(v1, v2)`` in the vehicle-1 frame (along the course, to its right) to the state and
propagates the relative kinematics of ERRATA 13 written in ``rho = V_g / r``:

.. math::
    x = (\\rho, \\eta, \\xi, v_1, v_2),\\qquad
    a = c_\\eta v_1 + s_\\eta v_2,\\quad b = c_\\eta v_2 - s_\\eta v_1,\\quad
    \\omega = (g / V_g) \\tan\\phi

.. math::
    f(x, u) = \\begin{pmatrix}
        \\rho^2 (c_\\gamma c_\\eta c_\\xi + s_\\gamma s_\\xi) - (\\rho^2 / V_g)\\, c_\\xi\\, a \\\\
        \\rho\\, c_\\gamma s_\\eta / c_\\xi - \\omega + \\rho\\, b / (V_g c_\\xi) \\\\
        \\rho (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi) - \\rho\\, s_\\xi\\, a / V_g \\\\
        \\omega v_2 \\\\
        -\\omega v_1
    \\end{pmatrix}

Rows 1-3 are :func:`uavtrack_env.geometry.moving_target_rates` (``r_dot``, ``eta_dot``,
``xi_dot``) with ``rho_dot = -(rho^2 / V_g) r_dot``; rows 4-5 hold the target's velocity
constant in the inertial frame while vehicle-1 turns with the course at ``omega`` (eq 6,
ERRATA 3). ``v = 0`` gives back the paper's model (:func:`baselines.ekf.model_rates`).
Process noise on ``v`` (white-noise acceleration, density ``q_v``) lets the target turn
and change speed slowly.

Measurements: the bearings ``(eta, xi)`` of every fresh detection (the paper's
``C = [I 0]``), and optionally the onboard altitude ``h`` as the flat-ground relation
``h = -r sin(xi) = -V_g sin(xi) / rho`` (``altitude_sigma``: the terrain's height
uncertainty; ``None``, the default, is the paper's passive, bearings-only setting).

Observability (``docs/estimation.md``, :func:`gramian`): bearings-only, two target
motions give the same bearings from the same flight iff their difference
``delta(t) = delta0 + dv t`` (``dv`` horizontal) stays along the line of sight. In a chase
at a constant inertial line of sight (``u_los`` fixed) ``delta = c u_los`` is such a
difference: the range is unobservable up to a constant offset (the closing speed is
observable from the dive, since the target does not climb). A line of sight that turns in
the inertial frame (a turn, a weave) removes it. With the altitude measurement the
vertical component of ``delta`` must vanish, so every geometry with ``xi != 0`` is
observable.

Batched: ``n`` independent filters, ``x`` (n, 5), ``P`` (n, 5, 5), the interface of
:class:`~baselines.ekf.RangeEKF` (``predict``, ``update``, ``reset``, ``range``,
``range_std``, ``x[:, :3] = (rho, eta, xi)``), so it can drive GL_range
(``BacksteppingPolicy(env, estimator=TargetEKF.factory(env))``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Literal, Self

import numpy as np
import numpy.typing as npt

from uavtrack_env.dynamics import wrap_angle
from uavtrack_env.params import CameraParams, G

from . import observability
from .ekf import RANGE_GUESS, VAR_RHO_MAX, resolve_assumed_sigma_px
from .policy import OBS_ALT, Constants, EnvSource, resolve_config

N_X = 5
RHO, ETA, XI, V1, V2 = range(N_X)
SIGMA_V0 = 8.0
"""Initial velocity standard deviation [m/s] per axis: targets move at 0-12 m/s in any heading
(as :data:`baselines.geolocation.SIGMA_V0`)."""
Q_V = 0.01
"""Default white-acceleration density of the target velocity [m^2/s^3] per axis: a
constant-velocity target with a little room for slow turns (0.01 m^2/s^3 lets the velocity
wander by 0.8 m/s per minute; :data:`baselines.geolocation.Q_DENSITY_CV`)."""
P0_ANGLES = (1e-4, 1e-4)
Q_RHO = 1e-8
"""Process-noise density on rho [1/s^3] (the RangeEKF's ERRATA default)."""
Q_ANGLES = 1e-8
"""Process-noise density on eta and xi [rad^2/s]. The RangeEKF's 1e-6 is a random walk of
3 mrad in 10 s, as large as the line-of-sight change a 4 deg weave makes at 300 m: it hides
the parallax that carries the range. The model is exact for a constant-velocity target (the
attitude is measured), so 1e-8 (0.3 mrad in 10 s) only covers the inputs' interpolation."""


def model_rates(x: npt.ArrayLike, u: npt.ArrayLike, V_g: float, g: float = G) -> np.ndarray:
    """Process model ``f(x, u)`` (n..., 5): ERRATA 13's moving-target kinematics in rho (module docstring).

    Parameters
    ----------
    x : array (..., 5)
        (rho [1/s], eta [rad], xi [rad], v1 [m/s], v2 [m/s]).
    u : array (..., 2)
        (phi [rad], gamma [rad]).
    V_g, g : float
    """
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    rho, eta, xi, v1, v2 = (x[..., i] for i in range(N_X))
    phi, gamma = u[..., 0], u[..., 1]
    cg, sg, ce, se, cx, sx = np.cos(gamma), np.sin(gamma), np.cos(eta), np.sin(eta), np.cos(xi), np.sin(xi)
    a = ce * v1 + se * v2  # target velocity along the horizontal line of sight
    b = ce * v2 - se * v1  # ... and across it (to the right)
    w = g / V_g * np.tan(phi)  # chi_dot, eq (6) with ERRATA 3
    out = np.empty(np.broadcast_shapes(x.shape, u.shape[:-1] + (N_X,)))
    out[..., RHO] = rho * rho * (cg * ce * cx + sg * sx) - rho * rho / V_g * cx * a  # -(rho^2/V) r_dot
    out[..., ETA] = rho * cg * se / cx - w + rho * b / (V_g * cx)  # eta_dot (ERRATA 7, 13)
    out[..., XI] = rho * (cg * ce * sx - sg * cx) - rho * sx * a / V_g  # xi_dot (ERRATA 13)
    out[..., V1] = w * v2  # d/dt R(chi) v_inertial: the frame turns, the velocity does not
    out[..., V2] = -w * v1
    return out


def jacobian(x: npt.ArrayLike, u: npt.ArrayLike, V_g: float, g: float = G) -> np.ndarray:
    """Analytic ``A = df/dx`` (..., 5, 5) of :func:`model_rates`.

    With ``da/deta = b``, ``db/deta = -a``, ``da/dv = (c_eta, s_eta)``, ``db/dv = (-s_eta, c_eta)``
    (each entry below is the derivative of the row of ``f`` named in the comment).
    """
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    rho, eta, xi, v1, v2 = (x[..., i] for i in range(N_X))
    phi, gamma = u[..., 0], u[..., 1]
    cg, sg, ce, se, cx, sx = np.cos(gamma), np.sin(gamma), np.cos(eta), np.sin(eta), np.cos(xi), np.sin(xi)
    a, b = ce * v1 + se * v2, ce * v2 - se * v1
    w = g / V_g * np.tan(phi)
    closing = cg * ce * cx + sg * sx
    shape = np.broadcast_shapes(rho.shape, gamma.shape)
    A = np.zeros(shape + (N_X, N_X))
    r2V = rho * rho / V_g
    # row rho: f = rho^2 closing - (rho^2 / V) c_x a
    A[..., 0, 0] = 2.0 * rho * closing - 2.0 * rho / V_g * cx * a
    A[..., 0, 1] = -rho * rho * cg * se * cx - r2V * cx * b
    A[..., 0, 2] = rho * rho * (-cg * ce * sx + sg * cx) + r2V * sx * a
    A[..., 0, 3] = -r2V * cx * ce
    A[..., 0, 4] = -r2V * cx * se
    # row eta: f = rho c_g s_e / c_x - w + rho b / (V c_x)
    A[..., 1, 0] = cg * se / cx + b / (V_g * cx)
    A[..., 1, 1] = rho * cg * ce / cx - rho * a / (V_g * cx)
    A[..., 1, 2] = rho * (cg * se + b / V_g) * sx / (cx * cx)  # d(1/c_x)/dxi = s_x / c_x^2 (ERRATA 8)
    A[..., 1, 3] = -rho * se / (V_g * cx)
    A[..., 1, 4] = rho * ce / (V_g * cx)
    # row xi: f = rho (c_g c_e s_x - s_g c_x) - rho s_x a / V
    A[..., 2, 0] = cg * ce * sx - sg * cx - sx * a / V_g
    A[..., 2, 1] = -rho * cg * se * sx - rho * sx * b / V_g
    A[..., 2, 2] = rho * closing - rho * cx * a / V_g
    A[..., 2, 3] = -rho * sx * ce / V_g
    A[..., 2, 4] = -rho * sx * se / V_g
    # rows v: (w v2, -w v1)
    A[..., 3, 4] = w
    A[..., 4, 3] = -w
    return A


def altitude_of(x: npt.ArrayLike, V_g: float) -> np.ndarray:
    """Flat-ground altitude of the UAV above the target, ``h = -r sin(xi) = -V_g sin(xi) / rho`` (...)."""
    x = np.asarray(x, dtype=float)
    return -V_g * np.sin(x[..., XI]) / x[..., RHO]


def measurement_matrix(x: npt.ArrayLike, V_g: float, with_altitude: bool) -> np.ndarray:
    """``H = dh/dx`` (..., m, 5): ``[I 0]`` on (eta, xi), and the altitude row
    ``dh/drho = V_g sin(xi) / rho^2``, ``dh/dxi = -V_g cos(xi) / rho`` if ``with_altitude``."""
    x = np.asarray(x, dtype=float)
    m = 3 if with_altitude else 2
    H = np.zeros(x.shape[:-1] + (m, N_X))
    H[..., 0, ETA] = 1.0
    H[..., 1, XI] = 1.0
    if with_altitude:
        rho, xi = x[..., RHO], x[..., XI]
        H[..., 2, RHO] = V_g * np.sin(xi) / (rho * rho)
        H[..., 2, XI] = -V_g * np.cos(xi) / rho
    return H


class TargetEKF:
    """A batch of ``n`` continuous-discrete EKFs on ``x = (rho, eta, xi, v1, v2)`` (module docstring).

    Parameters
    ----------
    n : int
        Number of independent filters.
    V_g : float
        Ground speed [m/s].
    f : float, optional
        Focal length [px] (default that of :class:`~uavtrack_env.params.CameraParams`), for
        ``R = (assumed_sigma_px / f)^2 I`` on the bearings.
    frame_dt : float
        Default prediction interval [s].
    g : float
    range_guess : float
        Initial range [m] (``rho_hat0 = V_g / range_guess``), as the paper's EKF (1000 m).
    sigma_rho0 : float
        Initial standard deviation of ``rho`` [1/s] (the RangeEKF's 0.02).
    sigma_v0 : float
        Initial standard deviation of each velocity component [m/s] (the velocity starts at 0).
    q_v : float
        White-acceleration density on (v1, v2) [m^2/s^3].
    q_angles, q_rho : float
        Process-noise densities on (eta, xi) [rad^2/s] and on rho [1/s^3].
    assumed_sigma_px : float, optional
        The pixel noise the filter assumes on the bearings [px] (default
        :data:`baselines.ekf.ASSUMED_SIGMA_PX`, the RangeEKF's ERRATA 1.5 px; not the env's
        ``sigma_px``). Formerly ``r_pixels``, still accepted (deprecated).
    altitude_sigma : float or None
        If given, the altitude of each update is a measurement of ``-V_g sin(xi) / rho`` with
        this standard deviation [m] (flat ground); None (default): bearings only.
    rho_bounds, var_rho_max
        Safeguards as the RangeEKF's (ERRATA safeguards): ``rho`` clipped to
        ``[V_g / 2000, V_g / 10]``, ``var(rho) <= 0.05^2``.
    substeps : int
        RK4 steps per prediction.

    Attributes
    ----------
    x : array (n, 5)
        ``(rho_hat, eta_hat, xi_hat, v1_hat, v2_hat)``.
    P : array (n, 5, 5)
        Covariance.
    Q : array (5, 5)
        Continuous process-noise density (``P_dot = A P + P A^T + Q``).
    R : array (2, 2) or (3, 3)
        Measurement covariance (bearings [rad^2], and altitude [m^2]).
    K : array (n, 5, m)
        Gain of the last update (zero in rows not updated).
    y : array (n, m)
        Innovation of the last update.
    """

    def __init__(
        self,
        n: int = 1,
        V_g: float = 15.0,
        f: float | None = None,
        frame_dt: float = 0.05,
        g: float = G,
        range_guess: float = RANGE_GUESS,
        sigma_rho0: float = 0.02,
        sigma_v0: float = SIGMA_V0,
        q_v: float = Q_V,
        q_angles: float = Q_ANGLES,
        q_rho: float = Q_RHO,
        assumed_sigma_px: float | None = None,
        altitude_sigma: float | None = None,
        rho_bounds: tuple[float, float] | None = None,
        var_rho_max: float = VAR_RHO_MAX,
        substeps: int = 1,
        *,
        r_pixels: float | None = None,
    ) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"TargetEKF.n = {n!r} must be an integer >= 1")
        assumed_sigma_px = resolve_assumed_sigma_px(assumed_sigma_px, r_pixels, "r_pixels", "TargetEKF")
        f = CameraParams().f if f is None else f
        checks = [("V_g", V_g), ("f", f), ("frame_dt", frame_dt), ("g", g), ("range_guess", range_guess),
                  ("sigma_rho0", sigma_rho0), ("sigma_v0", sigma_v0), ("assumed_sigma_px", assumed_sigma_px),
                  ("var_rho_max", var_rho_max)]  # fmt: skip
        if altitude_sigma is not None:
            checks.append(("altitude_sigma", altitude_sigma))
        for name, v in checks:
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"TargetEKF.{name} = {v!r} must be finite and > 0")
        for name, v in (("q_v", q_v), ("q_angles", q_angles), ("q_rho", q_rho)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"TargetEKF.{name} = {v!r} must be finite and >= 0")
        if int(substeps) != substeps or substeps < 1:
            raise ValueError(f"TargetEKF.substeps = {substeps!r} must be an integer >= 1")
        self.n, self.V_g, self.g = int(n), float(V_g), float(g)
        self.frame_dt, self.substeps = float(frame_dt), int(substeps)
        self.rho0 = self.V_g / range_guess
        self.P0 = np.diag([sigma_rho0**2, *P0_ANGLES, sigma_v0**2, sigma_v0**2])
        self.Q = np.diag([q_rho, q_angles, q_angles, q_v, q_v])
        self.with_altitude = altitude_sigma is not None
        bearing_var = (assumed_sigma_px / f) ** 2
        diag = [bearing_var, bearing_var] + ([float(altitude_sigma) ** 2] if altitude_sigma is not None else [])
        self.R = np.diag(diag)
        lo, hi = (self.V_g / 2000.0, self.V_g / 10.0) if rho_bounds is None else map(float, rho_bounds)
        if not (0 < lo < hi < np.inf):
            raise ValueError(f"TargetEKF.rho_bounds = {rho_bounds!r} must satisfy 0 < low < high < inf")
        self.rho_bounds = (lo, hi)
        self.var_rho_max = float(var_rho_max)
        m = self.R.shape[0]
        self.x = np.zeros((self.n, N_X))
        self.x[:, RHO] = self.rho0
        self.P = np.broadcast_to(self.P0, (self.n, N_X, N_X)).copy()
        self.K = np.zeros((self.n, N_X, m))
        self.y = np.zeros((self.n, m))
        self.altitude = np.full(self.n, np.nan)  # the latest observed altitude (observe())

    @classmethod
    def factory(cls, env: EnvSource, **kwargs: Any) -> Callable[[int], Self]:
        """``n -> TargetEKF(n, ...)`` with ``V_g``, ``f``, ``frame_dt``, ``g`` from ``env``
        (anything :func:`baselines.policy.resolve_config` takes): the ``estimator=`` of
        :class:`~baselines.backstepping.BacksteppingPolicy`."""
        k = Constants.from_config(resolve_config(env))
        base: dict[str, Any] = dict(V_g=k.V_g, f=k.f, frame_dt=k.frame_dt, g=k.g)
        base.update(kwargs)
        return lambda n: cls(n, **base)

    # ------------------------------------------------------------------ read-outs
    @property
    def range(self) -> np.ndarray:
        """``r_hat = V_g / rho_hat`` (n,) [m]."""
        return self.V_g / self.x[:, RHO]

    @property
    def range_std(self) -> np.ndarray:
        """First-order standard deviation of ``r_hat``: ``V_g sqrt(P00) / rho_hat^2`` (n,) [m]."""
        return self.V_g * np.sqrt(np.maximum(self.P[:, RHO, RHO], 0.0)) / self.x[:, RHO] ** 2

    @property
    def velocity(self) -> np.ndarray:
        """Target velocity ``(v1, v2)`` in the vehicle-1 frame (n, 2) [m/s]."""
        return self.x[:, V1:].copy()

    # ------------------------------------------------------------------ filter
    def observe(self, obs: np.ndarray) -> None:
        """Take the onboard altitude (``obs[:, 7]``) of the observation batch, for the next :meth:`update`."""
        self.altitude = np.asarray(obs, dtype=float)[:, OBS_ALT].copy()

    def reset(self, y: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Start filters ``rows`` (default all) from bearings ``y`` (len(rows), 2):
        ``x = (rho_hat0, eta, xi, 0, 0)``, ``P = P0``."""
        rows = np.arange(self.n) if rows is None else np.asarray(rows)
        y = np.asarray(y, dtype=float).reshape(len(rows), 2)
        self.x[rows] = 0.0
        self.x[rows, RHO] = self.rho0
        self.x[rows, ETA:V1] = y
        self.P[rows] = self.P0
        self.K[rows] = 0.0
        self.y[rows] = 0.0

    def _safeguard(self):
        """Clip rho_hat, wrap eta_hat, symmetrise P, cap var(rho_hat) (the RangeEKF's safeguards)."""
        lo, hi = self.rho_bounds
        np.clip(self.x[:, RHO], lo, hi, out=self.x[:, RHO])
        self.x[:, ETA] = wrap_angle(self.x[:, ETA])
        P = 0.5 * (self.P + np.swapaxes(self.P, -1, -2))  # P = (P + P^T) / 2
        over = P[:, RHO, RHO] > self.var_rho_max
        if over.any():
            s = np.ones((self.n, N_X))
            s[over, RHO] = np.sqrt(self.var_rho_max / P[over, RHO, RHO])
            P = P * s[:, :, None] * s[:, None, :]  # P <- S P S: P00 = var_rho_max, still SPD
        self.P = P

    def _rates(self, x, P, u):
        """(x_dot, P_dot) = (f(x, u), A P + P A^T + Q)."""
        AP = jacobian(x, u, self.V_g, self.g) @ P
        return model_rates(x, u, self.V_g, self.g), AP + np.swapaxes(AP, -1, -2) + self.Q

    def predict(self, u0: np.ndarray, u1: np.ndarray | None = None, dt: float | None = None) -> None:
        """Integrate ``x_dot = f(x, u)``, ``P_dot = A P + P A^T + Q`` over ``dt`` (RK4), ``u`` linear in time."""
        dt = self.frame_dt if dt is None else float(dt)
        u0 = np.broadcast_to(np.asarray(u0, dtype=float), (self.n, 2))
        u1 = u0 if u1 is None else np.broadcast_to(np.asarray(u1, dtype=float), (self.n, 2))
        h, du = dt / self.substeps, u1 - u0
        x, P = self.x, self.P
        for i in range(self.substeps):
            ua, um, ub = (u0 + du * ((i + c) / self.substeps) for c in (0.0, 0.5, 1.0))
            k1x, k1P = self._rates(x, P, ua)
            k2x, k2P = self._rates(x + 0.5 * h * k1x, P + 0.5 * h * k1P, um)
            k3x, k3P = self._rates(x + 0.5 * h * k2x, P + 0.5 * h * k2P, um)
            k4x, k4P = self._rates(x + h * k3x, P + h * k3P, ub)
            x = x + (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)  # x_hat(t + h), RK4
            P = P + (h / 6.0) * (k1P + 2.0 * k2P + 2.0 * k3P + k4P)  # P(t + h), RK4
        self.x, self.P = x, P
        self._safeguard()

    def update(self, z: np.ndarray, mask: np.ndarray | None = None, altitude: np.ndarray | None = None) -> None:
        """Measurement update with bearings ``z = (eta, xi)`` (n, 2) where ``mask``.

        With ``altitude_sigma`` the altitude (``altitude`` (n,), default the last :meth:`observe`)
        is the third measurement. ``y = z - h(x-)``, ``S = H P H^T + R``, ``K = P H^T S^-1``,
        ``x+ = x- + K y``, ``P+ = (I - K H) P- (I - K H)^T + K R K^T`` (Joseph form).
        """
        z = np.broadcast_to(np.asarray(z, dtype=float), (self.n, 2))
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(self.n)
        self.K[:] = 0.0
        self.y[:] = 0.0
        if self.with_altitude:
            alt = self.altitude if altitude is None else np.broadcast_to(np.asarray(altitude, dtype=float), (self.n,))
            mask = mask & np.isfinite(alt)
        if not mask.any():
            return
        x, P = self.x[mask], self.P[mask]
        H = measurement_matrix(x, self.V_g, self.with_altitude)  # (k, m, 5)
        y = z[mask] - x[:, ETA:V1]  # y = z - h(x-) on the bearings
        y[:, 0] = wrap_angle(y[:, 0])
        if self.with_altitude:
            y = np.concatenate([y, (alt[mask] - altitude_of(x, self.V_g))[:, None]], axis=-1)  # h - h(x-)
        Ht = np.swapaxes(H, -1, -2)
        PHt = P @ Ht  # P H^T (k, 5, m)
        S = H @ PHt + self.R  # S = H P H^T + R (k, m, m)
        K = np.swapaxes(np.linalg.solve(S, np.swapaxes(PHt, -1, -2)), -1, -2)  # K = P H^T S^-1
        x = x + np.einsum("nij,nj->ni", K, y)  # x+ = x- + K y
        I_KH = np.eye(N_X) - K @ H  # I - K H
        P = I_KH @ P @ np.swapaxes(I_KH, -1, -2) + K @ self.R @ np.swapaxes(K, -1, -2)  # Joseph form
        self.x[mask], self.P[mask], self.K[mask], self.y[mask] = x, P, K, y
        self._safeguard()


def gramian(
    x: npt.ArrayLike,
    u: npt.ArrayLike,
    dt: float,
    window: int,
    sigma_bearing: float,
    V_g: float,
    g: float = G,
    sigma_altitude: float | None = None,
    at: Literal["start", "end"] = "end",
) -> np.ndarray:
    """Windowed observability Gramians of the TargetEKF's model along a logged trajectory.

    :func:`baselines.observability.windowed_gramian` with this model's Jacobian and
    measurement matrix, in the scaled state ``(delta rho / rho, eta, xi, v1, v2)``.

    Parameters
    ----------
    x : array (N, 5)
        True ``(rho, eta, xi, v1, v2)`` per frame (:func:`true_state`).
    u : array (N, 2)
        ``(phi, gamma)`` per frame.
    dt : float
    window : int
        Frames per window.
    sigma_bearing : float
        Bearing noise [rad].
    V_g, g : float
    sigma_altitude : float, optional
        Adds the flat-ground altitude measurement with this noise [m].
    at : {"start", "end"}
        Gramian of the state at the window's start or (default) at its end, the current state.

    Returns
    -------
    W : array (N, 5, 5) (NaN before the first full window); :func:`baselines.observability.range_crlb`
        turns it into the relative range bound.
    """
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    H = measurement_matrix(x, V_g, sigma_altitude is not None)
    r = [sigma_bearing**2] * 2 + ([float(sigma_altitude) ** 2] if sigma_altitude is not None else [])
    return observability.windowed_gramian(
        x, u, dt, window, np.diag(r), jacobian=lambda xx, uu: jacobian(xx, uu, V_g, g), C=H, at=at
    )


def true_state(
    info_rho: npt.ArrayLike, info_eta: npt.ArrayLike, info_xi: npt.ArrayLike, target_velocity_v1: npt.ArrayLike
) -> np.ndarray:
    """Stack the env's logged truth into the TargetEKF state (..., 5): ``(rho, eta, xi, v1, v2)``."""
    v = np.asarray(target_velocity_v1, dtype=float)
    return np.stack([np.asarray(info_rho), np.asarray(info_eta), np.asarray(info_xi), v[..., 0], v[..., 1]], axis=-1)
