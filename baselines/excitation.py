"""GL_excite: GL_range with an azimuth excitation switched on while the range is uncertain.

A law that centres the target drives the line of sight to a constant direction, and there
a bearings-only estimator of a moving target cannot tell the range apart from a constant
offset along the line of sight (``baselines.target_ekf``, ``docs/estimation.md``): the
paper's Lemma 1 problem, for the moving target. This law trades a little centring for
observability. It steers the target to an azimuth set-point ``eta_ref`` instead of 0:

.. math::
    \\eta_{ref}(t) = a(t)\\, A \\sin(2\\pi t / T)\\quad\\text{(weave)}\\quad\\text{or}\\quad
    a(t)\\, A\\quad\\text{(bias)}

with the gain ``A`` [deg] and the level ``a in [0, 1]`` set by the estimator's own relative
range uncertainty ``s = sigma_r / r_hat``: ``a* = clip((s - s_off) / (s_on - s_off), 0, 1)``,
followed by ``a`` at a rate of at most ``1 / tau`` per second (no step in the set-point). The
turn law tracks the set-point exactly on the design model: eq (16) with ``eta - eta_ref``
in the proportional term and the set-point's rate as feed-forward,

.. math::
    \\phi^c = \\tan^{-1}\\left(\\frac{V_g}{g}\\left(\\hat\\rho \\frac{c_\\gamma s_\\eta}{c_\\xi}
              + k_1 (\\eta - \\eta_{ref}) - \\dot\\eta_{ref}\\right)\\right)

gives, with ``eta_dot = rho c_gamma s_eta / c_xi - chi_dot`` (eq 14), ``eta_dot = -k1 (eta - eta_ref)
+ eta_ref_dot``, i.e. ``d(eta - eta_ref)/dt = -k1 (eta - eta_ref)`` (ERRATA 6's argument, stationary model).
The flight-path law (17) is GL_range's. With ``A = 0`` this is GL_range with the chosen
estimator. The image offset is about ``f tan(eta_ref)`` pixels (9.7 px per degree).

The default estimator is the bearings-only :class:`~baselines.target_ekf.TargetEKF`; its
``rho_hat`` feeds the law (as the paper's EKF feeds GL_range) and its ``range_std`` the switch.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .backstepping import BacksteppingPolicy, backstepping_command
from .ekf import RangeEstimator
from .policy import EnvSource
from .target_ekf import TargetEKF

GAIN_DEG = 3.0
"""Default excitation amplitude A [deg]: on 100 held-out ``UAVTrack-v0`` episodes the smallest gain of the
trade-off (``docs/estimation.md``) whose upper quartile of the final range error is below 10 % (at T = 5 s:
2.8 %, IQR 1.2-6.6 %, for 9 px more RMS pixel error than A = 0)."""
PERIOD_S = 5.0
"""Default weave period T [s] (5 s beat 10 and 20 s at every gain of the trade-off)."""
SIGMA_ON, SIGMA_OFF = 0.10, 0.02
"""Relative range uncertainty at which the excitation is fully on / off."""
TAU_S = 2.0
"""Rate limit of the level: full on to off in ``tau`` seconds at the fastest."""
WAVEFORMS = ("sine", "bias")


class ExcitationPolicy(BacksteppingPolicy):
    """GL_range plus the uncertainty-switched azimuth excitation (module docstring).

    Parameters
    ----------
    env
        As :class:`~baselines.backstepping.BacksteppingPolicy`.
    gain_deg : float
        Excitation amplitude ``A`` [deg] (>= 0; 0 is GL_range with the estimator).
    period_s : float
        Weave period ``T`` [s] (unused for the bias).
    waveform : {"sine", "bias"}
    sigma_on, sigma_off : float
        Relative range standard deviations where the excitation is fully on and off
        (``sigma_on > sigma_off >= 0``). ``sigma_off = 0, sigma_on -> 0``: always on.
    tau_s : float
        Rate limit of the level [s].
    estimator : callable ``n -> filter``, optional
        Default ``TargetEKF.factory(env)`` (bearings only).
    **kwargs
        Further :class:`BacksteppingPolicy` options (``k1``, ``k2``).

    Attributes
    ----------
    level : array (n,)
        Excitation level ``a`` after the last call.
    eta_ref : array (n,)
        Set-point used at the last call [rad].
    """

    def __init__(
        self,
        env: EnvSource,
        gain_deg: float = GAIN_DEG,
        period_s: float = PERIOD_S,
        waveform: str = "sine",
        sigma_on: float = SIGMA_ON,
        sigma_off: float = SIGMA_OFF,
        tau_s: float = TAU_S,
        estimator: Callable[[int], RangeEstimator] | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(env, estimator=estimator or TargetEKF.factory(env), **kwargs)
        if not (np.isfinite(gain_deg) and 0 <= gain_deg < 90):
            raise ValueError(f"ExcitationPolicy.gain_deg = {gain_deg!r} must be in [0, 90)")
        if not (np.isfinite(period_s) and period_s > 0):
            raise ValueError(f"ExcitationPolicy.period_s = {period_s!r} must be finite and > 0")
        if waveform not in WAVEFORMS:
            raise ValueError(f"ExcitationPolicy.waveform = {waveform!r} must be one of {WAVEFORMS}")
        if not (0 <= sigma_off < sigma_on < np.inf):
            raise ValueError(f"ExcitationPolicy: need 0 <= sigma_off < sigma_on, got {sigma_off!r}, {sigma_on!r}")
        if not (np.isfinite(tau_s) and tau_s > 0):
            raise ValueError(f"ExcitationPolicy.tau_s = {tau_s!r} must be finite and > 0")
        self.gain = np.radians(gain_deg)
        self.period_s, self.waveform = float(period_s), waveform
        self.sigma_on, self.sigma_off, self.tau_s = float(sigma_on), float(sigma_off), float(tau_s)
        self.level: np.ndarray | None = None
        self.eta_ref: np.ndarray | None = None
        self._t: np.ndarray | None = None

    def diagnostics(self) -> dict[str, np.ndarray]:
        """:meth:`BacksteppingPolicy.diagnostics` plus ``"eta_ref"`` [rad] and ``"excitation_level"``."""
        out = super().diagnostics()
        assert self.eta_ref is not None and self.level is not None  # set by every predict (super() raised before one)
        out["eta_ref"] = self.eta_ref.copy()
        out["excitation_level"] = self.level.copy()
        return out

    def _command(self, obs, starts, eta_m, xi_m, rho=None):
        n = obs.shape[0]
        eta, xi, rho_law, gamma = self._estimate(obs, starts, eta_m, xi_m, rho)
        if self._t is None or self.level is None or self._t.shape[0] != n:  # (set together)
            self._t, self.level = np.zeros(n), np.zeros(n)
        dt = self.k.frame_dt
        self._t = np.where(starts, 0.0, self._t + dt)
        rel = self.ekf.range_std / self.ekf.range  # the estimator's relative range uncertainty
        target = np.clip((np.nan_to_num(rel, nan=np.inf) - self.sigma_off) / (self.sigma_on - self.sigma_off), 0.0, 1.0)
        step = dt / self.tau_s
        self.level = np.where(starts, target, self.level + np.clip(target - self.level, -step, step))
        w = 2.0 * np.pi / self.period_s
        if self.waveform == "sine":
            shape, shape_dot = np.sin(w * self._t), w * np.cos(w * self._t)
        else:
            shape, shape_dot = np.ones(n), np.zeros(n)
        self.eta_ref = self.gain * self.level * shape
        eta_ref_dot = self.gain * self.level * shape_dot  # the level's own rate is left out (<= A / tau)
        # eq (16) with eta - eta_ref in the proportional term and eta_ref_dot as feed-forward; (17) unchanged
        phi_c, gamma_dot = backstepping_command(eta, xi, gamma, rho_law, self.k.V_g, self.k.g, self.k1, self.k2)
        # chi_dot = rho c_g s_e / c_x + k1 (eta - eta_ref) - eta_ref_dot
        chi_dot = self.k.g / self.k.V_g * np.tan(phi_c) - self.k1 * self.eta_ref - eta_ref_dot
        phi_c = np.arctan(self.k.V_g / self.k.g * chi_dot)
        return np.stack([phi_c, gamma_dot], axis=-1)
