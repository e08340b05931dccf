"""GeoRange: the flat-ground geolocation range, filtered, with the RangeEKF's interface.

Each fresh detection is geolocated on the ground plane with the onboard attitude and
altitude (:func:`uavtrack_env.geolocation.geolocate`, Beard & McLain Sec 13.3), with its
first-order covariance (:func:`uavtrack_env.geolocation.geolocation_sigma`), and the
fixes are filtered by a constant-velocity Kalman filter
(:class:`baselines.geolocation.TargetTracker`) in a frame the aircraft dead-reckons from
its own state (:func:`baselines.geolocation.dead_reckon_step`; the course from the roll,
``chi_dot = (g / V_g) tan(phi)``, eq 6, since the classic observation has no course). The
range is that of the filtered target from the dead-reckoned aircraft at the observed
altitude:

.. math::
    \\hat d = \\hat t - \\hat p,\\qquad \\hat r = \\sqrt{|\\hat d|^2 + h^2},\\qquad
    \\sigma_r = \\frac{|\\hat d|}{\\hat r} \\sqrt{u^T P_{tt} u},\\ u = \\hat d / |\\hat d|

Observability (``docs/estimation.md``): a single fix gives the range whenever the line of
sight is below the horizon; its relative error from pixel noise is
``sigma_xi |cot(xi)|`` (``sigma_xi = assumed_sigma_px / f``, on the optical axis) plus the relative
error of the height above the target, so it is poor only near the horizon (a shallow line of
sight, at low altitude or long range) and needs no manoeuvre. It rests on the flat-ground
assumption (the target on the plane ``h`` below the aircraft).

The fix of an update is made from the bearings ``(eta, xi)`` the policy computed (with
the attitude of the image's frame, so a sensor delay is handled as for the EKF),
re-projected to pixels at the current attitude (:func:`uavtrack_env.camera.angles_to_pixels`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Self

import numpy as np

from uavtrack_env import camera
from uavtrack_env.geolocation import geolocate, geolocation_sigma
from uavtrack_env.params import CameraParams, G

from .ekf import RANGE_GUESS, resolve_assumed_sigma_px
from .geolocation import GATE_CHI2, Q_DENSITY_CV, REINIT_AFTER, SIGMA_V0, TargetTracker, dead_reckon_step
from .policy import OBS_ALT, OBS_DETECTED, OBS_GAMMA, OBS_PHI, Constants, EnvSource, resolve_config

MAX_FIX_REL_SIGMA = 0.1
"""Fixes whose first-order along-line-of-sight standard deviation (at the track's predicted
offset) exceeds this fraction of the ground distance are not used, and the tracker coasts:
near the horizon the flat-ground fix is not Gaussian but skewed (and the rays the noise lifts
above the horizon have no fix at all). With 1.5 px noise, ``sigma_along / d ~ sigma_xi r / h``
puts the cut at a depression of about 1.5 deg (the paper scenario's last 10 s, at ground
level behind the target). On 20 paper episodes under GL_range the final error is 17 % with
every fix, 7 % with this cut (0.2: 6 %)."""
Q_GEO = Q_DENSITY_CV
"""Default CWNA density of the tracker [m^2/s^3]: the constant-velocity target's 0.01
(:data:`baselines.geolocation.Q_DENSITY_CV`); the manoeuvring target wants ``Q_DENSITY`` (2)."""


class GeoRange:
    """A batch of ``n`` filtered flat-ground geolocation range estimators (module docstring).

    Parameters
    ----------
    n : int
    V_g : float
        Ground speed [m/s].
    f : float, optional
        Focal length [px] (default :class:`~uavtrack_env.params.CameraParams`).
    frame_dt : float
        Frame period [s].
    g : float
    az, el : float
        Camera mount angles [rad].
    assumed_sigma_px : float, optional
        The pixel noise the fixes' covariance assumes [px] (default
        :data:`baselines.ekf.ASSUMED_SIGMA_PX`, the RangeEKF's 1.5 px; not the env's ``sigma_px``).
        Formerly ``sigma_px``, still accepted (deprecated).
    q : float
        Tracker's CWNA density [m^2/s^3].
    sigma_v0, gate, reinit_after
        :class:`~baselines.geolocation.TargetTracker` options.
    range_guess : float
        Range [m] reported before the first fix.
    max_fix_rel_sigma : float
        :data:`MAX_FIX_REL_SIGMA` (``inf``: use every valid fix).

    Attributes
    ----------
    x : array (n, 3)
        ``(rho_hat, eta_hat, xi_hat)`` of the filtered geometry (the RangeEKF's read-out).
    tracker : TargetTracker
        The target ``(n, e, v_n, v_e)`` in the dead-reckoned frame.
    chi, p : arrays (n,), (n, 2)
        Dead-reckoned course [rad] and ground position [m] (0 at the episode start).
    altitude : array (n,)
        The latest observed altitude [m].
    """

    def __init__(
        self,
        n: int = 1,
        V_g: float = 15.0,
        f: float | None = None,
        frame_dt: float = 0.05,
        g: float = G,
        az: float = 0.0,
        el: float = 0.0,
        assumed_sigma_px: float | None = None,
        q: float = Q_GEO,
        sigma_v0: float = SIGMA_V0,
        gate: float = GATE_CHI2,
        reinit_after: int = REINIT_AFTER,
        range_guess: float = RANGE_GUESS,
        max_fix_rel_sigma: float = MAX_FIX_REL_SIGMA,
        *,
        sigma_px: float | None = None,
    ) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"GeoRange.n = {n!r} must be an integer >= 1")
        assumed_sigma_px = resolve_assumed_sigma_px(assumed_sigma_px, sigma_px, "sigma_px", "GeoRange")
        f = CameraParams().f if f is None else f
        for name, v in (("V_g", V_g), ("f", f), ("frame_dt", frame_dt), ("g", g),
                        ("assumed_sigma_px", assumed_sigma_px), ("range_guess", range_guess)):  # fmt: skip
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"GeoRange.{name} = {v!r} must be finite and > 0")
        if not max_fix_rel_sigma > 0:
            raise ValueError(f"GeoRange.max_fix_rel_sigma = {max_fix_rel_sigma!r} must be > 0")
        self.max_fix_rel_sigma = float(max_fix_rel_sigma)
        self.n, self.V_g, self.f, self.frame_dt, self.g = int(n), float(V_g), float(f), float(frame_dt), float(g)
        self.az, self.el, self.assumed_sigma_px = float(az), float(el), float(assumed_sigma_px)
        self.rho0 = self.V_g / range_guess
        self.tracker = TargetTracker(self.n, q=q, sigma_v0=sigma_v0, gate=gate, reinit_after=reinit_after)
        self.chi = np.zeros(self.n)
        self.p = np.zeros((self.n, 2))
        self.altitude = np.full(self.n, np.nan)
        self.u = np.zeros((self.n, 2))  # (phi, gamma) of the latest frame
        self.detected = np.ones(self.n, dtype=bool)  # the latest observation's detection flag
        self.x = np.zeros((self.n, 3))
        self.x[:, 0] = self.rho0
        self._std = np.full(self.n, np.nan)

    @classmethod
    def factory(cls, env: EnvSource, **kwargs: Any) -> Callable[[int], Self]:
        """``n -> GeoRange(n, ...)`` with the constants of ``env`` (the ``estimator=`` of GL_range)."""
        k = Constants.from_config(resolve_config(env))
        base: dict[str, Any] = dict(V_g=k.V_g, f=k.f, frame_dt=k.frame_dt, g=k.g, az=k.az, el=k.el)
        base.update(kwargs)
        return lambda n: cls(n, **base)

    # ------------------------------------------------------------------ read-outs
    @property
    def range(self) -> np.ndarray:
        """``r_hat`` (n,) [m] (``V_g / rho0`` before the first fix)."""
        return self.V_g / self.x[:, 0]

    @property
    def range_std(self) -> np.ndarray:
        """First-order standard deviation of ``r_hat`` (n,) [m] (NaN before the first fix)."""
        return self._std.copy()

    @property
    def velocity(self) -> np.ndarray:
        """Filtered target velocity in the vehicle-1 frame (n, 2) [m/s]."""
        c, s = np.cos(self.chi), np.sin(self.chi)
        vn, ve = self.tracker.x[:, 2], self.tracker.x[:, 3]
        return np.stack([c * vn + s * ve, -s * vn + c * ve], axis=-1)

    def _readout(self):
        """Refresh ``x = (V_g / r, eta, xi)`` and the range std from the tracker and the dead reckoning."""
        d = self.tracker.x[:, :2] - self.p  # target minus aircraft (n, e)
        h = np.where(np.isfinite(self.altitude), self.altitude, 0.0)
        dh = np.hypot(d[:, 0], d[:, 1])
        r = np.sqrt(dh * dh + h * h)
        c, s = np.cos(self.chi), np.sin(self.chi)
        d1, d2 = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]  # R_v^v1(chi) d
        ok = self.tracker.initialised & (r > 0)
        self.x[:, 0] = np.where(ok, self.V_g / np.where(ok, r, 1.0), self.rho0)
        self.x[:, 1] = np.where(ok, np.arctan2(d2, d1), self.x[:, 1])
        self.x[:, 2] = np.where(ok, -np.arctan2(h, dh), self.x[:, 2])  # xi = -atan(d3 / |d|), d3 = h
        u = d / np.where(dh > 0, dh, 1.0)[:, None]
        var_h = np.einsum("ni,nij,nj->n", u, self.tracker.P[:, :2, :2], u)  # u^T P_tt u
        self._std = np.where(ok, dh / np.where(ok, r, 1.0) * np.sqrt(np.maximum(var_h, 0.0)), np.nan)

    def _fix(self, z, rows):
        """Geolocated fixes (k, 2), covariances (k, 2, 2) and usable flags (k,) of bearings ``z`` (k, 2) in ``rows``.

        The covariance is :func:`uavtrack_env.geolocation.geolocation_sigma`'s (exact on the
        optical axis, where the laws hold the target) evaluated at the track's predicted ground
        offset, not at the noisy fix: a fix's own first-order covariance is smaller the shorter
        the fix, which near the horizon weights short fixes more and biases the track short.
        Usable: valid (below the horizon) and ``sigma_along <= max_fix_rel_sigma |d|`` at that
        predicted offset. Rows without a track use the fix itself.
        """
        phi, gamma = self.u[rows, 0], self.u[rows, 1]
        ex, ey, _ = camera.angles_to_pixels(z[:, 0], z[:, 1], phi, gamma, self.f, self.az, self.el)
        pix = np.stack([ex, ey], axis=-1)
        att = np.stack([phi, gamma, self.chi[rows]], axis=-1)
        h = self.altitude[rows]
        d, valid = geolocate(pix, att, h, self.f, self.az, self.el)
        ref = np.where(self.tracker.initialised[rows, None], self.tracker.x[rows, :2] - self.p[rows], d)
        s_along, _, R = geolocation_sigma(ref, h, self.f, self.assumed_sigma_px)
        with np.errstate(invalid="ignore"):
            valid = valid & (s_along <= self.max_fix_rel_sigma * np.hypot(ref[:, 0], ref[:, 1]))
        return self.p[rows] + d, R, valid

    # ------------------------------------------------------------------ filter
    def observe(self, obs: np.ndarray) -> None:
        """Take the observed altitude and attitude of the batch (called before predict/update)."""
        obs = np.asarray(obs, dtype=float)
        self.altitude = obs[:, OBS_ALT].copy()
        self.u = obs[:, [OBS_PHI, OBS_GAMMA]].copy()
        self.detected = obs[:, OBS_DETECTED] > 0.5

    def reset(self, y: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Restart ``rows``: dead reckoning at the origin, course 0, a track on the fix of bearings ``y``
        if the last observation carried a detection (and the fix is valid)."""
        rows = np.arange(self.n) if rows is None else np.asarray(rows)
        y = np.asarray(y, dtype=float).reshape(len(rows), 2)
        self.chi[rows] = 0.0
        self.p[rows] = 0.0
        self.tracker.initialised[rows] = False
        self.x[rows, 0] = self.rho0
        self.x[rows, 1:] = y
        mask = np.zeros(self.n, dtype=bool)
        mask[rows] = True
        self.update(_scatter(y, rows, self.n), mask & self.detected)

    def predict(self, u0: np.ndarray, u1: np.ndarray | None = None, dt: float | None = None) -> None:
        """Dead-reckon the aircraft over ``dt`` with ``(phi, gamma)`` from ``u0`` to ``u1`` and predict the tracker.

        ``chi += dt (g / V_g) (tan phi0 + tan phi1) / 2`` (eq 6, trapezoid), the ground step of
        :func:`baselines.geolocation.dead_reckon_step`, then ``x = F x``, ``P = F P F^T + Q``.
        """
        dt = self.frame_dt if dt is None else float(dt)
        u0 = np.broadcast_to(np.asarray(u0, dtype=float), (self.n, 2))
        u1 = u0 if u1 is None else np.broadcast_to(np.asarray(u1, dtype=float), (self.n, 2))
        chi1 = self.chi + dt * self.g / self.V_g * 0.5 * (np.tan(u0[:, 0]) + np.tan(u1[:, 0]))
        dn, de = dead_reckon_step(self.V_g, u0[:, 1], u1[:, 1], self.chi, chi1, dt)
        self.chi = chi1
        self.p = self.p + np.stack([dn, de], axis=-1)
        self.tracker.predict(dt, self.tracker.initialised)
        self._readout()

    def update(self, z: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Fold in the fixes of bearings ``z`` (n, 2) in the rows of ``mask`` (rows without a track start one)."""
        z = np.broadcast_to(np.asarray(z, dtype=float), (self.n, 2))
        mask = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool).reshape(self.n)
        rows = np.flatnonzero(mask & np.isfinite(self.altitude))
        if len(rows):
            fix, R, valid = self._fix(z[rows], rows)
            rows, fix, R = rows[valid], fix[valid], R[valid]
            m = np.zeros(self.n, dtype=bool)
            m[rows] = True
            self.tracker.update(_scatter(fix, rows, self.n), _scatter(R, rows, self.n, eye=True), m)
        self._readout()


def _scatter(v, rows, n, eye=False):
    """``v`` (k, ...) placed in rows ``rows`` of an (n, ...) array (identity / zero elsewhere)."""
    out = np.broadcast_to(np.eye(v.shape[-1]) if eye else np.zeros(v.shape[1:]), (n,) + v.shape[1:]).copy()
    out[rows] = v
    return out
