"""GL_sliding: the sliding-mode guidance law of Theorem 2 (eqs 21-22, ERRATA 9), no range needed."""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from uavtrack_env.geometry import bearing_model_rates

from .policy import (
    OBS_ALT,
    OBS_CRAB,
    OBS_GAMMA,
    OBS_VG,
    EnvSource,
    GuidancePolicy,
    has_air_data,
    roll_for_course_rate,
    sat,
)


def sliding_mode_command(
    eta: float | np.ndarray, xi: float | np.ndarray, gamma: float | np.ndarray, V_g: float, g: float,
    rho_max: float = 0.3, B_phi: float = 0.1, B_gamma: float = 0.1, delta_eta: float = 0.1, delta_gamma: float = 0.1,
    eta_ref: float = 0.0, xi_ref: float = 0.0, crab: float | np.ndarray = 0.0, rho_scale: float | np.ndarray = 1.0,
    gamma_path: float | np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Eqs (21)-(22) with ERRATA 9, used as commands (ERRATA 5: ``phi_c := (21)``).

    .. math::
        \\phi^c = \\tan^{-1}\\left(\\frac{V_g}{g}\\left(\\rho_{max}
                  \\left|\\frac{c_\\gamma s_\\eta}{c_\\xi}\\right| + B_\\phi\\right)
                  \\mathrm{sat}\\left(\\frac{\\eta}{\\delta_\\eta}\\right)\\right), \\qquad
        \\dot\\gamma = \\left(\\rho_{max} |c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi| + B_\\gamma\\right)
                  \\mathrm{sat}\\left(\\frac{\\xi - \\gamma}{\\delta_\\gamma}\\right)

    With ``phi = phi_c``, the stationary-target model (eqs 13-15) and ``rho <= rho_max``,
    ``d|eta|/dt <= -B_phi`` while ``|eta| > delta_eta`` and ``d|xi - gamma|/dt <= -B_gamma``
    while ``|xi - gamma| > delta_gamma``: each error enters its boundary layer in finite
    time and stays (ERRATA 10-11). The bracketed terms are
    :func:`uavtrack_env.geometry.bearing_model_rates` at ``rho = rho_max``, ``chi_dot = 0``.

    Setpoints (beyond the paper; ``docs/errata.md``, "Beyond the paper: deviated pursuit"): with ``eta_ref``,
    ``xi_ref`` the surfaces are ``eta - eta_ref`` and ``xi - gamma - xi_ref`` (``sat`` of those),
    the bounds still the model rates at the measured ``(eta, xi)``. A constant setpoint has the
    same derivative as the angle, so the same reaching condition holds: ``eta`` reaches
    ``eta_ref +- delta_eta`` (the target held ``eta_ref`` right of the course: a deviated pursuit,
    which closes at ``V_g cos(eta_ref)``). Zero setpoints are the paper's law, bitwise.

    Parameters
    ----------
    eta, xi, gamma : array (...)
        Azimuth, elevation (positive up) and flight-path angle [rad].
    V_g, g : float
        Ground speed [m/s], gravity [m/s^2].
    rho_max : float
        Upper bound of ``rho = V_g / r`` [1/s].
    B_phi, B_gamma : float
        Reaching rates [rad/s].
    delta_eta, delta_gamma : float
        Boundary-layer widths of ``sat`` [rad].
    eta_ref, xi_ref : float
        Setpoints of the azimuth and of ``xi - gamma`` [rad] (0: the paper's law).
    crab, rho_scale, gamma_path : array (...), optional
        In wind (ERRATA 19; defaults: still air, the paper's law bitwise): the crab angle ``psi - chi``
        [rad] (the bearing drift is along the ground velocity: ``sin(eta + crab)``), ``V_g / V_a`` (the
        bound ``rho_max`` scales with the ground speed) and the flight path over the ground [rad] that
        the elevation surface aims (``xi - gamma_path``; None: ``gamma``).

    Returns
    -------
    phi_c, gamma_dot : array (...)
        Unclipped roll command [rad] and flight-path-angle rate [rad/s].
    """
    path = gamma if gamma_path is None else gamma_path
    eta_drift, xi_rate = bearing_model_rates(rho_max * rho_scale, np.asarray(eta) + crab, xi, path, 0.0)
    s_eta = np.asarray(eta) - eta_ref  # the surfaces (eta_ref = xi_ref = 0: the paper's, bitwise)
    s_gamma = np.asarray(xi) - path - xi_ref
    phi_c = roll_for_course_rate((np.abs(eta_drift) + B_phi) * sat(s_eta / delta_eta), V_g, g)  # (21)
    gamma_dot = (np.abs(xi_rate) + B_gamma) * sat(s_gamma / delta_gamma)  # (22), ERRATA 9
    return phi_c, gamma_dot


class _WindInputs(TypedDict, total=False):
    """The wind-aware keyword inputs of :func:`sliding_mode_command` (ERRATA 19), per row (n,)."""

    crab: np.ndarray
    rho_scale: np.ndarray
    gamma_path: np.ndarray


class SlidingModePolicy(GuidancePolicy):
    """GL_sliding (Sec V): eqs (21)-(22) (ERRATA 9) from the observed bearing angles.

    Stateless but for the attitude history of :class:`~baselines.policy.GuidancePolicy`:
    each command uses the ``(eta, xi)`` of the observed pixels, computed with the attitude
    of the frame their image was taken (after a missed detection or with a sensor delay,
    an earlier frame), and the current ``gamma``.

    .. math::
        \\phi^c = \\tan^{-1}\\left(\\frac{V_g}{g}\\left(\\rho_{max}
                  \\left|\\frac{c_\\gamma s_\\eta}{c_\\xi}\\right| + B_\\phi\\right)
                  \\mathrm{sat}\\left(\\frac{\\eta}{\\delta_\\eta}\\right)\\right), \\qquad
        \\dot\\gamma = \\left(\\rho_{max} |c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi| + B_\\gamma\\right)
                  \\mathrm{sat}\\left(\\frac{\\xi - \\gamma}{\\delta_\\gamma}\\right)

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
        Source of the camera, timing and aircraft constants.
    rho_max : float
        Upper bound of ``rho`` [1/s] (ERRATA default 0.3, i.e. ranges down to 50 m at 15 m/s).
    B_phi, B_gamma : float
        [rad/s] (ERRATA default 0.1).
    delta_eta, delta_gamma : float
        [rad] (ERRATA default 0.1).
    eta_ref, xi_ref : float
        Setpoints [rad] of ``eta`` and ``xi - gamma`` (default 0: the paper's law; a deviated
        pursuit otherwise, :func:`sliding_mode_command`), ``|.| < pi / 2``.
    wind_aware : bool
        On an observation with the air data (the wind ids; ERRATA 19): the bearing drift along the ground
        velocity (the crab angle), the bound ``rho_max`` scaled by ``V_g / V_a``, and the elevation
        surface on the flight path over the ground, ``asin(dh/dt / V_g)`` from the altitude's change
        over the last frame. Default False (the paper's law; ``gl_sliding_wind`` sets it).

    Attributes
    ----------
    eta, xi : array (n,)
        Angles used by the law at the last call [rad].
    """

    _GAIN_NAMES = ("rho_max", "B_phi", "B_gamma", "delta_eta", "delta_gamma")
    # the gains and setpoints, set by name in __init__ (validated)
    rho_max: float
    B_phi: float
    B_gamma: float
    delta_eta: float
    delta_gamma: float
    eta_ref: float
    xi_ref: float

    def __init__(
        self, env: EnvSource, rho_max: float = 0.3, B_phi: float = 0.1, B_gamma: float = 0.1, delta_eta: float = 0.1,
        delta_gamma: float = 0.1, eta_ref: float = 0.0, xi_ref: float = 0.0, wind_aware: bool = False,
    ) -> None:  # fmt: skip
        super().__init__(env)
        self.wind_aware = bool(wind_aware)
        self._h_prev: np.ndarray | None = None  # (n,) the last frame's altitude (wind_aware: the path over the ground)
        self.gamma_path: np.ndarray | None = None  # (n,) wind_aware: the path over the ground the last call aimed [rad]
        for name, v in zip(self._GAIN_NAMES, (rho_max, B_phi, B_gamma, delta_eta, delta_gamma), strict=True):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"SlidingModePolicy.{name} = {v!r} must be finite and > 0")
            setattr(self, name, float(v))
        for name, v in (("eta_ref", eta_ref), ("xi_ref", xi_ref)):
            if not (np.isfinite(v) and abs(v) < np.pi / 2):
                raise ValueError(f"SlidingModePolicy.{name} = {v!r} [rad] must be finite and in (-pi/2, pi/2)")
            setattr(self, name, float(v))

    @property
    def gains(self) -> dict[str, float]:
        """The gain attributes as keyword arguments of :func:`sliding_mode_command`."""
        return {name: getattr(self, name) for name in self._GAIN_NAMES}

    def _command(self, obs, starts, eta, xi):
        wind: _WindInputs = {}
        if self.wind_aware and has_air_data(obs):  # ERRATA 19
            h, V_g, gamma = obs[:, OBS_ALT], obs[:, OBS_VG], obs[:, OBS_GAMMA]
            if self._h_prev is None or len(self._h_prev) != len(h):
                self._h_prev = np.full(len(h), np.nan)
            prev = np.where(starts, np.nan, self._h_prev)
            climb = (h - prev) / self.k.frame_dt  # NaN on a row's first frame: its path is gamma
            path = np.arcsin(np.clip(climb / np.maximum(V_g, 1e-3), -1.0, 1.0))
            self._h_prev = h.copy()
            self.gamma_path = np.where(np.isnan(path), gamma, path)
            wind = {"crab": obs[:, OBS_CRAB], "rho_scale": V_g / self.k.V_g, "gamma_path": self.gamma_path}
        phi_c, gamma_dot = sliding_mode_command(
            eta, xi, obs[:, OBS_GAMMA], self.k.V_g, self.k.g, **self.gains, eta_ref=self.eta_ref, xi_ref=self.xi_ref,
            **wind,
        )  # fmt: skip
        return np.stack([phi_c, gamma_dot], axis=-1)


def gl_sliding_wind(env: EnvSource) -> SlidingModePolicy:
    """``gl_sliding_wind`` (``baselines.POLICIES``): :class:`SlidingModePolicy` with ``wind_aware=True`` (ERRATA 19)."""
    return SlidingModePolicy(env, wind_aware=True)
