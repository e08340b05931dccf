"""GL_sliding: the sliding-mode guidance law of Theorem 2 (eqs 21-22, ERRATA 9), no range needed."""

from __future__ import annotations

import numpy as np

from uavtrack_env.geometry import bearing_model_rates

from .policy import OBS_GAMMA, GuidancePolicy, roll_for_course_rate, sat


def sliding_mode_command(
    eta, xi, gamma, V_g, g, rho_max=0.3, B_phi=0.1, B_gamma=0.1, delta_eta=0.1, delta_gamma=0.1, eta_ref=0.0, xi_ref=0.0
):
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

    Returns
    -------
    phi_c, gamma_dot : array (...)
        Unclipped roll command [rad] and flight-path-angle rate [rad/s].
    """
    eta_drift, xi_rate = bearing_model_rates(rho_max, eta, xi, gamma, 0.0)  # rho_max c_g s_e / c_x, rho_max (...)
    s_eta = np.asarray(eta) - eta_ref  # the surfaces (eta_ref = xi_ref = 0: the paper's, bitwise)
    s_gamma = np.asarray(xi) - gamma - xi_ref
    phi_c = roll_for_course_rate((np.abs(eta_drift) + B_phi) * sat(s_eta / delta_eta), V_g, g)  # (21)
    gamma_dot = (np.abs(xi_rate) + B_gamma) * sat(s_gamma / delta_gamma)  # (22), ERRATA 9
    return phi_c, gamma_dot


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

    Attributes
    ----------
    eta, xi : array (n,)
        Angles used by the law at the last call [rad].
    """

    _GAIN_NAMES = ("rho_max", "B_phi", "B_gamma", "delta_eta", "delta_gamma")

    def __init__(
        self, env, rho_max=0.3, B_phi=0.1, B_gamma=0.1, delta_eta=0.1, delta_gamma=0.1, eta_ref=0.0, xi_ref=0.0
    ):
        super().__init__(env)
        for name, v in zip(self._GAIN_NAMES, (rho_max, B_phi, B_gamma, delta_eta, delta_gamma), strict=True):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"SlidingModePolicy.{name} = {v!r} must be finite and > 0")
            setattr(self, name, float(v))
        for name, v in (("eta_ref", eta_ref), ("xi_ref", xi_ref)):
            if not (np.isfinite(v) and abs(v) < np.pi / 2):
                raise ValueError(f"SlidingModePolicy.{name} = {v!r} [rad] must be finite and in (-pi/2, pi/2)")
            setattr(self, name, float(v))

    @property
    def gains(self):
        """The gain attributes as keyword arguments of :func:`sliding_mode_command`."""
        return {name: getattr(self, name) for name in self._GAIN_NAMES}

    def _command(self, obs, starts, eta, xi):
        phi_c, gamma_dot = sliding_mode_command(
            eta, xi, obs[:, OBS_GAMMA], self.k.V_g, self.k.g, **self.gains, eta_ref=self.eta_ref, xi_ref=self.xi_ref
        )
        return np.stack([phi_c, gamma_dot], axis=-1)
