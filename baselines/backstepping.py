"""GL_range: the backstepping guidance law of Theorem 1 (eqs 16-17) with the range from a RangeEKF."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from uavtrack_env.geometry import bearing_model_rates

from .ekf import RANGE_GUESS, VAR_RHO_MAX, RangeEKF, RangeEstimator
from .policy import (
    OBS_DETECTED,
    OBS_GAMMA,
    OBS_PHI,
    EnvSource,
    GuidancePolicy,
    RecurrentState,
    roll_for_course_rate,
)


def backstepping_command(
    eta: float | np.ndarray,
    xi: float | np.ndarray,
    gamma: float | np.ndarray,
    rho: float | np.ndarray,
    V_g: float,
    g: float,
    k1: float = 1.0,
    k2: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs (16)-(17) (Theorem 1), used as commands (ERRATA 5: ``phi_c := (16)``).

    .. math::
        \\phi^c = \\tan^{-1}\\left(\\frac{V_g}{g}\\left(\\rho \\frac{c_\\gamma s_\\eta}{c_\\xi}
                  + k_1 \\eta\\right)\\right), \\qquad
        \\dot\\gamma = \\rho (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi) + k_2 (\\xi - \\gamma)

    With ``phi = phi_c`` and the stationary-target model (eqs 13-15) this gives
    ``eta_dot = -k1 eta`` and ``d(xi - gamma)/dt = -k2 (xi - gamma)``, so
    ``V = eta^2 / 2 + (xi - gamma)^2 / 2`` decreases at
    ``V_dot = -k1 eta^2 - k2 (xi - gamma)^2`` (ERRATA 6). The bearing terms are
    :func:`uavtrack_env.geometry.bearing_model_rates` at ``chi_dot = 0``.

    Parameters
    ----------
    eta, xi, gamma : array (...)
        Azimuth, elevation (positive up) and flight-path angle [rad].
    rho : array (...)
        ``V_g / r`` [1/s] (estimated or true).
    V_g, g : float
        Ground speed [m/s], gravity [m/s^2].
    k1, k2 : float
        Positive gains [1/s].

    Returns
    -------
    phi_c, gamma_dot : array (...)
        Unclipped roll command [rad] and flight-path-angle rate [rad/s].
    """
    eta_drift, xi_rate = bearing_model_rates(rho, eta, xi, gamma, 0.0)  # rho c_g s_e / c_x, rho (c_g c_e s_x - s_g c_x)
    phi_c = roll_for_course_rate(eta_drift + k1 * eta, V_g, g)  # (16)
    gamma_dot = xi_rate + k2 * (np.asarray(xi) - gamma)  # (17)
    return phi_c, gamma_dot


class BacksteppingPolicy(GuidancePolicy):
    """GL_range (Sec IV): eqs (16)-(17) with ``rho_hat`` from a :class:`~baselines.ekf.RangeEKF`.

    At each frame, for each batch row: the EKF is integrated over the last frame with
    the observed attitude ``u = (phi, gamma)`` (linear between the last two
    observations), updated with the measured ``(eta, xi)`` when the observation carries
    a fresh detection (``obs[2] == 1``), and the law is evaluated with ``rho_hat``. With a
    sensor delay the measured angles (computed with the attitude of their image's frame)
    are used as if current: the filter does not re-run the delayed frames. The
    angles in the law are the measured ones after a detection and the EKF's predicted
    ``(eta_hat, xi_hat)`` after a missed one. At an episode start the EKF restarts at
    ``rho_hat0 = V_g / range_guess`` with the angles of that observation.

    .. math::
        \\phi^c = \\tan^{-1}\\left(\\frac{V_g}{g}\\left(\\hat\\rho \\frac{c_\\gamma s_\\eta}{c_\\xi}
                  + k_1 \\eta\\right)\\right), \\qquad
        \\dot\\gamma = \\hat\\rho (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi) + k_2 (\\xi - \\gamma)

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
        Source of the camera, timing and aircraft constants.
    k1, k2 : float
        Gains of eqs (16)-(17) [1/s] (ERRATA default 1).
    P0, Q, R, range_guess, rho_bounds, var_rho_max, ekf_substeps
        :class:`~baselines.ekf.RangeEKF` options (ERRATA defaults).
    estimator : callable ``n -> filter``, optional
        Another range estimator in place of the paper's EKF (the options above are then
        unused), e.g. :meth:`baselines.target_ekf.TargetEKF.factory` or
        :meth:`baselines.geo_range.GeoRange.factory`. The filter has the RangeEKF's
        interface: ``n``, ``x[:, :3] = (rho_hat, eta_hat, xi_hat)``, ``predict(u0, u1)``,
        ``update(z, mask)``, ``reset(y, rows)``, ``range``, ``range_std``; if it has an
        ``observe(obs)`` method, it is given the raw observation batch first at every frame
        (e.g. for the altitude).

    Attributes
    ----------
    ekf : RangeEKF (or the ``estimator``'s filter)
        One filter per batch row: ``ekf.x`` (n, 3), ``ekf.P`` (n, 3, 3).
    rho_hat : array (n,)
        The EKF's ``rho_hat`` after the last call [1/s] (what the law used, unless the
        oracle ``rho=`` of :meth:`predict` overrode it).
    eta, xi : array (n,)
        Angles used by the law at the last call [rad].
    """

    def __init__(
        self,
        env: EnvSource,
        k1: float = 1.0,
        k2: float = 1.0,
        P0: np.ndarray | None = None,
        Q: np.ndarray | None = None,
        R: np.ndarray | None = None,
        range_guess: float = RANGE_GUESS,
        rho_bounds: tuple[float, float] | None = None,
        var_rho_max: float = VAR_RHO_MAX,
        ekf_substeps: int = 1,
        estimator: Callable[[int], RangeEstimator] | None = None,
    ) -> None:
        super().__init__(env)
        for name, v in (("k1", k1), ("k2", k2)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"BacksteppingPolicy.{name} = {v!r} must be finite and > 0")
        self.k1, self.k2 = float(k1), float(k2)
        self._ekf_kwargs: dict[str, Any] = dict(
            V_g=self.k.V_g,
            f=self.k.f,
            frame_dt=self.k.frame_dt,
            g=self.k.g,
            P0=P0,
            Q=Q,
            R=R,
            range_guess=range_guess,
            rho_bounds=rho_bounds,
            var_rho_max=var_rho_max,
            substeps=ekf_substeps,
        )
        if estimator is not None and not callable(estimator):
            raise ValueError(f"BacksteppingPolicy.estimator must be a callable n -> filter, got {estimator!r}")
        self._make_estimator: Callable[[int], RangeEstimator] = estimator or (lambda n: RangeEKF(n, **self._ekf_kwargs))
        self.ekf: RangeEstimator = self._make_estimator(1)  # validates the options now
        self._u_prev: np.ndarray | None = None  # observed (phi, gamma) of the last call (n, 2)

    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        *,
        rho: float | np.ndarray | None = None,
    ) -> tuple[np.ndarray, RecurrentState]:
        """SB3 protocol (see :meth:`GuidancePolicy.predict`).

        ``rho`` (an oracle for diagnostics, keyword only): if given, the law of this call
        uses this ``rho`` (scalar or (n,)), e.g. the true ``info["rho"]``, instead of the
        EKF's; the EKF still runs.
        """
        return self._act(observation, episode_start, rho=rho), state

    def diagnostics(self) -> dict[str, np.ndarray]:
        """:meth:`GuidancePolicy.diagnostics` with the EKF's range estimate ``"range_hat"``
        ``= V_g / rho_hat`` [m] and its first-order standard deviation ``"range_std"`` [m]."""
        out = super().diagnostics()
        out["range_hat"] = self.ekf.range
        out["range_std"] = self.ekf.range_std
        return out

    @property
    def rho_hat(self) -> np.ndarray:
        return self.ekf.x[:, 0].copy()

    def _command(self, obs, starts, eta_m, xi_m, rho=None):
        eta, xi, rho, gamma = self._estimate(obs, starts, eta_m, xi_m, rho)
        phi_c, gamma_dot = backstepping_command(eta, xi, gamma, rho, self.k.V_g, self.k.g, self.k1, self.k2)
        return np.stack([phi_c, gamma_dot], axis=-1)

    def _estimate(self, obs, starts, eta_m, xi_m, rho=None):
        """Run the estimator over the last frame; the law's inputs ``(eta, xi, rho, gamma)`` (n,) each."""
        n = obs.shape[0]
        if self.ekf.n != n:  # a new batch size: every row starts (GuidancePolicy._act), so reset() sets all rows
            self.ekf = self._make_estimator(n)
        if hasattr(self.ekf, "observe"):
            self.ekf.observe(obs)
        u = obs[:, [OBS_PHI, OBS_GAMMA]]  # a copy (fancy indexing)
        z = np.stack([eta_m, xi_m], axis=-1)
        detected = obs[:, OBS_DETECTED] > 0.5
        run = ~starts
        if run.any():
            assert self._u_prev is not None  # set by every call; the first one (and a new batch size) starts all rows
            self.ekf.predict(self._u_prev, u)  # continuous: x_hat, P over the last frame
            self.ekf.update(z, detected & run)  # discrete: only with a fresh detection
        if starts.any():
            self.ekf.reset(z[starts], np.flatnonzero(starts))
        self._u_prev = u
        eta = np.where(detected, eta_m, self.ekf.x[:, 1])
        xi = np.where(detected, xi_m, self.ekf.x[:, 2])
        rho = self.ekf.x[:, 0] if rho is None else np.broadcast_to(np.asarray(rho, dtype=float), (n,))
        self.eta, self.xi = eta, xi  # what the law used
        return eta, xi, rho, u[:, 1]
