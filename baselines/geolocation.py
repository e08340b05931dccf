"""TargetTracker: a constant-velocity Kalman filter on geolocation fixes, and dead reckoning.

State ``x = (n, e, v_n, v_e)`` of the target on the ground, in a horizontal frame the
caller chooses (e.g. the aircraft's dead-reckoned position, :func:`dead_reckon_step`,
plus the fix offset of :func:`uavtrack_env.geolocation.geolocate`); measurement
``z = (n, e)`` with covariance ``R`` (:func:`uavtrack_env.geolocation.geolocation_covariance`
or the bound :func:`uavtrack_env.geolocation.geolocation_sigma`). In a dead-reckoned frame
the aircraft's own position error enters as apparent target motion, which ``q`` covers:
it is millimetres per frame (:func:`dead_reckon_step`).

Model: continuous white-noise acceleration (CWNA) of spectral density ``q`` [m^2/s^3]
on each axis (Bar-Shalom, Li, Kirubarajan, *Estimation with Applications to Tracking
and Navigation*, Wiley 2001, Sec 6.2.2), discretised over ``dt``:

.. math::
    F = \\begin{pmatrix} I & dt\\, I \\\\ 0 & I \\end{pmatrix},\\quad
    Q = q \\begin{pmatrix} dt^3/3\\, I & dt^2/2\\, I \\\\ dt^2/2\\, I & dt\\, I \\end{pmatrix},\\quad
    H = (I\\ \\ 0)

Batched: ``n`` independent filters, ``x`` (n, 4), ``P`` (n, 4, 4); every method takes
a boolean ``mask`` (n,) of the rows it touches.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from uavtrack_env.dynamics import wrap_angle

Q_DENSITY = 2.0
"""Default CWNA spectral density q [m^2/s^3] per axis: the benchmark's manoeuvring target.

That target (:class:`uavtrack_env.params.TargetParams`, ``maneuvering``) holds a turn
rate uniform in +-0.2 rad/s for 3-10 s segments at speeds in 0-12 m/s (lateral
acceleration ``omega v``, rms about 0.8 m/s^2) and follows a new commanded speed with a
2 s lag (rms about 1 m/s^2 over a segment): an acceleration of rms ``sigma_a`` ~ 0.9 m/s^2
per axis with correlation time ``tau`` ~ 1-2 s, whose white-noise equivalent
``q = 2 sigma_a^2 tau`` is 2-3 m^2/s^3. On the env's own target model (400 targets
tracked for 20 s on 20 Hz fixes, then predicted blind) q = 2 gives a mean normalised
error squared of 1.5, 1.9 and 2.1 (2 is consistent) 2, 5 and 10 s ahead, every
prediction inside its 3-sigma ellipse; q = 1 is over-confident at 10 s (4.2, 94 %), q = 3
and more are over-cautious. ``tests/test_geolocation.py`` checks the 10 s case.
"""
Q_DENSITY_CV = 0.01
"""CWNA density [m^2/s^3] for the paper's constant-velocity target (no manoeuvre: q only
keeps the filter from going to sleep). With 1-px fixes it settles to ~0.2 m/s."""
SIGMA_V0 = 8.0
"""Initial velocity standard deviation [m/s] on each axis: the benchmark's targets move
at 0-12 m/s in any heading, so 12 m/s on one axis is a 1.5-sigma start."""
GATE_PROBABILITY = 0.999
"""Probability that a correct fix passes the gate."""
GATE_CHI2 = -2.0 * math.log(1.0 - GATE_PROBABILITY)
"""Gate on the normalised innovation squared ``y^T S^-1 y``: the chi-square quantile with 2
degrees of freedom at :data:`GATE_PROBABILITY` (closed form for 2 dof, ``-2 ln(1 - p)``
= 13.82): a correct fix is rejected once in a thousand."""
REINIT_AFTER = 10
"""Consecutive gated fixes after which the track restarts on the latest fix (0.5 s at
20 Hz): the target has done something the model does not cover (or the track is wrong)."""


def transition(dt: npt.ArrayLike) -> np.ndarray:
    """CWNA transition ``F(dt)`` (..., 4, 4) (Bar-Shalom et al. 2001, Sec 6.2.2)."""
    dt = np.asarray(dt, dtype=float)
    F = np.broadcast_to(np.eye(4), dt.shape + (4, 4)).copy()
    F[..., 0, 2] = F[..., 1, 3] = dt
    return F


def process_noise(dt: npt.ArrayLike, q: npt.ArrayLike) -> np.ndarray:
    """CWNA process noise ``Q(dt)`` (..., 4, 4) for density ``q`` [m^2/s^3] (Bar-Shalom et al. 2001, Sec 6.2.2).

    ``Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]``.
    """
    dt, q = np.broadcast_arrays(np.asarray(dt, dtype=float), np.asarray(q, dtype=float))
    Q = np.zeros(dt.shape + (4, 4))
    q3, q2, q1 = q * dt**3 / 3.0, q * dt**2 / 2.0, q * dt
    for i in (0, 1):
        Q[..., i, i] = q3
        Q[..., i, i + 2] = Q[..., i + 2, i] = q2
        Q[..., i + 2, i + 2] = q1
    return Q


def dead_reckon_step(
    V_g: float | np.ndarray,
    gamma0: npt.ArrayLike,
    gamma1: npt.ArrayLike,
    chi0: npt.ArrayLike,
    chi1: npt.ArrayLike,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The aircraft's ground displacement (dn, de) [m] over one frame, from its own state.

    Trapezoid rule on the course and the flight-path angle over the frame (eqs 3-4 of the
    paper, ``p_n' = V_g cos(chi) cos(gamma)``, ``p_e' = V_g sin(chi) cos(gamma)``):

    .. math::
        \\bar\\chi = \\chi_0 + \\mathrm{wrap}(\\chi_1 - \\chi_0) / 2,\\quad
        \\bar\\gamma = (\\gamma_0 + \\gamma_1) / 2,\\quad
        (\\Delta n, \\Delta e) = V_g\\, dt \\cos\\bar\\gamma\\, (\\cos\\bar\\chi, \\sin\\bar\\chi)

    Error per frame (Taylor expansion of the velocity over the frame), to leading order:

    .. math::
        |e| \\le V_g\\, dt \\left(\\frac{\\Delta\\chi^2 + \\Delta\\gamma^2}{24}
            + \\frac{dt\\, |\\Delta\\omega|}{12}\\right)

    The first term is along track: at constant rates the path is an arc whose chord is
    this step times ``sinc(Theta / 2) = 1 - Theta^2 / 24`` (Theta the turn of the velocity
    vector), in the step's direction (the trapezoid of the velocity instead,
    ``(cos chi_0 + cos chi_1) / 2``, would be 3x worse). The second is across track: the
    turn rate ``omega = (g / V_g) tan(phi)`` changes by ``Delta omega`` over the frame
    while the roll lags its command (eq 9), and the trapezoid misses the mean course by
    ``dt Delta omega / 12`` (Euler-Maclaurin). At the env's limits (V_g = 15 m/s, 20 Hz,
    ``omega <= 0.65`` rad/s, ``gamma_dot <= 0.5`` rad/s, roll rate ``<= alpha_phi 2 phi_max``)
    the first is <= 5e-5 m per frame (<= 0.13 m over a 120 s episode); the
    second <= 1e-3 m per frame but only while the roll moves, <= V_g dt^2 |Delta omega| / 12
    = 4 mm over a full roll reversal. ``tests/test_geolocation.py`` checks the bound
    against the RK4 truth.
    """
    chi_bar = np.asarray(chi0) + 0.5 * wrap_angle(np.asarray(chi1) - np.asarray(chi0))
    ds = V_g * dt * np.cos(0.5 * (np.asarray(gamma0) + np.asarray(gamma1)))
    return ds * np.cos(chi_bar), ds * np.sin(chi_bar)


_EYE4 = np.eye(4)


def _transposed(A):
    """``A^T`` over the last two axes as a C-contiguous copy: numpy multiplies a batch of small
    matrices by it several times faster than by the strided ``swapaxes`` view (the same products)."""
    return np.ascontiguousarray(np.swapaxes(A, -1, -2))


def _as_rows(v: npt.ArrayLike, n: int, shape: tuple[int, ...], name: str) -> np.ndarray:
    """``v`` broadcast to (n,) + shape as float (a copy)."""
    a = np.asarray(v, dtype=float)
    try:
        return np.broadcast_to(a, (n,) + shape).copy()
    except ValueError:
        raise ValueError(f"TargetTracker: {name} of shape {a.shape} does not broadcast to {(n,) + shape}") from None


class TargetTracker:
    """A batch of ``n`` constant-velocity Kalman filters on geolocation fixes (filterpy style).

    Parameters
    ----------
    n : int
        Number of independent filters (one per env).
    q : float or array (n,)
        CWNA spectral density [m^2/s^3] per axis; default :data:`Q_DENSITY` (the
        manoeuvring target); :data:`Q_DENSITY_CV` suits the constant-velocity one.
    sigma_v0 : float
        Initial velocity standard deviation [m/s] per axis (:data:`SIGMA_V0`).
    gate : float
        Threshold on the normalised innovation squared (:data:`GATE_CHI2`); ``inf``
        disables gating.
    reinit_after : int
        Consecutive gated fixes that restart a track on the latest fix
        (:data:`REINIT_AFTER`); 0 never restarts.

    Attributes
    ----------
    x : array (n, 4)
        ``(n, e, v_n, v_e)`` estimate [m, m/s].
    P : array (n, 4, 4)
        Its covariance.
    K : array (n, 4, 2)
        Gain of the last update (zero in rows not updated).
    y : array (n, 2)
        Innovation ``z - H x^-`` of the last update.
    S : array (n, 2, 2)
        Its covariance ``H P^- H^T + R``.
    nis : array (n,)
        Normalised innovation squared ``y^T S^-1 y`` of the last fix (NaN where none).
    accepted, gated : bool arrays (n,)
        Of the last :meth:`update`: fixes used, fixes rejected by the gate.
    initialised : bool array (n,)
        Rows holding a track.
    misses : int array (n,)
        Consecutive gated fixes per row.
    """

    def __init__(
        self,
        n: int = 1,
        q: npt.ArrayLike = Q_DENSITY,
        sigma_v0: float = SIGMA_V0,
        gate: float = GATE_CHI2,
        reinit_after: int = REINIT_AFTER,
    ) -> None:
        if int(n) != n or n < 1:
            raise ValueError(f"TargetTracker.n = {n!r} must be an integer >= 1")
        self.n = int(n)
        self.q = _as_rows(q, self.n, (), "q")
        if not np.all(np.isfinite(self.q) & (self.q >= 0)):
            raise ValueError(f"TargetTracker.q = {q!r} must be finite and >= 0")
        if not (np.isfinite(sigma_v0) and sigma_v0 > 0):
            raise ValueError(f"TargetTracker.sigma_v0 = {sigma_v0!r} must be finite and > 0")
        if not gate > 0:
            raise ValueError(f"TargetTracker.gate = {gate!r} must be > 0")
        if int(reinit_after) != reinit_after or reinit_after < 0:
            raise ValueError(f"TargetTracker.reinit_after = {reinit_after!r} must be an integer >= 0")
        self.sigma_v0, self.gate, self.reinit_after = float(sigma_v0), float(gate), int(reinit_after)
        self.x = np.full((self.n, 4), np.nan)  # no track yet: NaN until reset or the first fix
        self.P = np.full((self.n, 4, 4), np.nan)
        self.K = np.zeros((self.n, 4, 2))
        self.y = np.zeros((self.n, 2))
        self.S = np.zeros((self.n, 2, 2))
        self.nis = np.full(self.n, np.nan)
        self.accepted = np.zeros(self.n, dtype=bool)
        self.gated = np.zeros(self.n, dtype=bool)
        self.initialised = np.zeros(self.n, dtype=bool)
        self.misses = np.zeros(self.n, dtype=np.int64)

    def _mask(self, mask):
        m = np.ones(self.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != (self.n,):
            raise ValueError(f"TargetTracker: mask of shape {m.shape} must be ({self.n},)")
        return m

    def reset(self, mask: np.ndarray | None, z: npt.ArrayLike, R: npt.ArrayLike) -> None:
        """Start tracks in the rows of ``mask`` on fixes ``z`` (n, 2) with covariance ``R`` (n, 2, 2).

        ``x = (z, 0, 0)``, ``P = blockdiag(R, sigma_v0^2 I)``.
        """
        m = self._mask(mask)
        z, R = _as_rows(z, self.n, (2,), "z"), _as_rows(R, self.n, (2, 2), "R")
        self.x[m] = 0.0
        self.x[m, :2] = z[m]
        self.P[m] = np.diag([0.0, 0.0, self.sigma_v0**2, self.sigma_v0**2])
        self.P[m, :2, :2] = R[m]
        self.initialised[m] = True
        self.misses[m] = 0

    def predict(self, dt: npt.ArrayLike, mask: np.ndarray | None = None) -> None:
        """Propagate the rows of ``mask`` (default all) by ``dt`` [s] (scalar or (n,)).

        ``x = F x``, ``P = F P F^T + Q`` (CWNA, :func:`transition`, :func:`process_noise`).
        """
        m = self._mask(mask)
        dt = _as_rows(dt, self.n, (), "dt")[m]
        F = transition(dt)
        x = self.x[m]
        x[:, :2] += dt[:, None] * x[:, 2:]  # x = F x (F adds dt times the velocity)
        self.x[m] = x
        P = F @ self.P[m] @ _transposed(F) + process_noise(dt, self.q[m])  # P = F P F^T + Q
        self.P[m] = 0.5 * (P + np.swapaxes(P, -1, -2))

    def update(self, z: npt.ArrayLike, R: npt.ArrayLike, mask: np.ndarray | None = None) -> np.ndarray:
        """Fold in fixes ``z`` (n, 2) with covariance ``R`` (n, 2, 2) where ``mask`` (rows with a fix).

        Rows without a track start one on their fix (:meth:`reset`). Elsewhere the fix is
        gated on ``y^T S^-1 y <= gate`` (chi-square, 2 dof) and, if it passes, used:

        ``y = z - H x``, ``S = H P H^T + R``, ``K = P H^T S^-1``, ``x = x + K y``,
        ``P = (I - K H) P (I - K H)^T + K R K^T`` (Joseph form). After ``reinit_after``
        consecutive gated fixes a row restarts on its fix.

        Returns the bool array (n,) of fixes used (also :attr:`accepted`).
        """
        m = self._mask(mask)
        z, R = _as_rows(z, self.n, (2,), "z"), _as_rows(R, self.n, (2, 2), "R")
        if not (np.isfinite(z).all() and np.isfinite(R).all()):
            m = m & np.all(np.isfinite(z), axis=-1) & np.all(np.isfinite(R), axis=(-1, -2))
        self.K[:] = 0.0
        self.nis[:] = np.nan
        self.accepted[:] = False
        self.gated[:] = False
        new = m & ~self.initialised
        old = m & self.initialised
        if np.any(old):
            x, P, Ro = self.x[old], self.P[old], R[old]
            y = z[old] - x[:, :2]  # y = z - H x
            S = P[:, :2, :2] + Ro  # S = H P H^T + R
            Si = np.linalg.inv(S)
            y0, y1 = y[:, 0], y[:, 1]
            nis = ((y0 * Si[:, 0, 0] * y0 + y0 * Si[:, 0, 1] * y1) + y1 * Si[:, 1, 0] * y0) + y1 * Si[:, 1, 1] * y1
            ok = nis <= self.gate  # nis = y^T S^-1 y, summed in einsum's order
            K = P[:, :, :2] @ Si  # K = P H^T S^-1
            I_KH = np.empty(K.shape[:1] + (4, 4))
            I_KH[:, :, :2] = _EYE4[:, :2] - K  # I - K H
            I_KH[:, :, 2:] = _EYE4[:, 2:]
            Pn = I_KH @ P @ _transposed(I_KH) + K @ Ro @ _transposed(K)  # Joseph form
            rows = np.flatnonzero(old)
            self.y[rows], self.S[rows], self.nis[rows] = y, S, nis
            use = rows[ok]
            if len(use) < len(rows):  # some fixes gated: keep the others' rows
                x, K, y, Pn = x[ok], K[ok], y[ok], Pn[ok]
            self.x[use] = x + (K[:, :, 0] * y[:, 0:1] + K[:, :, 1] * y[:, 1:2])  # x = x + K y
            self.P[use] = 0.5 * (Pn + np.swapaxes(Pn, -1, -2))
            self.K[use] = K
            self.accepted[use] = True
            self.misses[use] = 0
            bad = rows[~ok]
            if len(bad):
                self.gated[bad] = True
                self.misses[bad] += 1
                if self.reinit_after:
                    new |= np.isin(np.arange(self.n), bad[self.misses[bad] >= self.reinit_after])
        if np.any(new):
            self.reset(new, z, R)
            self.accepted[new] = True
            self.gated[new] = False
        return self.accepted.copy()

    def predict_position(self, tau: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Predicted position (n, 2) and its covariance (n, 2, 2) ``tau`` [s] ahead (scalar or (n,)).

        ``H F(tau) x`` and ``H (F P F^T + Q(tau)) H^T``; the filter is not changed.
        """
        tau = _as_rows(tau, self.n, (), "tau")
        F = transition(tau)
        x = np.einsum("nij,nj->ni", F, self.x)
        P = F @ self.P @ np.swapaxes(F, -1, -2) + process_noise(tau, self.q)
        return x[:, :2], P[:, :2, :2]
