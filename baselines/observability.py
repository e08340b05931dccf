"""Observability of the range from bearings (Sec IV-B2): Lemma 1 and numeric local measures.

Lemma 1 (with ERRATA 12) is a SUFFICIENT condition: ``(rho, eta, xi)`` of eqs (19)-(20) is
observable at ``t`` if ``eta != 0`` or ``xi != theta (= gamma)`` or ``phi != 0``; with
``gamma_dot != 0`` it is observable even at ``eta = 0, xi = gamma, phi = 0``.

Two numeric measures along a trajectory (both on the EKF's stationary-target model,
:func:`baselines.ekf.model_rates`, so they say what the filter can learn, not what the
moving-target truth allows):

* :func:`lie_observability_matrix` / :func:`lie_observability` -- the local
  observability matrix of the output and its first two time derivatives along the model
  with the current input rates, ``O = d(y, y_dot, y_ddot)/dx`` (central finite
  differences), scaled to relative ``rho``; its smallest singular value is zero exactly
  on the unobservable set.
* :func:`windowed_gramian` / :func:`range_crlb` -- the observability Gramian of the
  model linearised along a logged trajectory over a sliding window,
  ``W = sum_k Phi_k^T C^T R^-1 C Phi_k``, and the Cramer-Rao bound it implies on the
  relative error of ``rho`` (hence of the range) from that window's measurements alone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
import numpy.typing as npt

from .ekf import C as C_PAPER
from .ekf import jacobian, model_rates

_paper_jacobian = jacobian


def lemma1_condition(
    eta: float | np.ndarray,
    xi: float | np.ndarray,
    gamma: float | np.ndarray,
    phi: float | np.ndarray,
    atol: float = 1e-3,
) -> np.ndarray:
    """Lemma 1 (sufficient, ERRATA 12): ``|eta| > atol or |xi - gamma| > atol or |phi| > atol``.

    Parameters
    ----------
    eta, xi, gamma, phi : array (...)
        [rad]; ``theta = gamma`` (zero angle of attack).
    atol : float
        What counts as "not zero" [rad].

    Returns
    -------
    bool array (...)
        True where Lemma 1 guarantees observability.
    """
    return lemma1_margin(eta, xi, gamma, phi) > atol


def lemma1_margin(
    eta: float | np.ndarray, xi: float | np.ndarray, gamma: float | np.ndarray, phi: float | np.ndarray
) -> np.ndarray:
    """Distance from Lemma 1's unobservable set: ``max(|eta|, |xi - gamma|, |phi|)`` [rad]."""
    return np.maximum(np.maximum(np.abs(eta), np.abs(np.asarray(xi) - gamma)), np.abs(phi))


def _output_derivatives(x, u, u_dot, V_g, g, h_u=1e-6):
    """``(y, y_dot, y_ddot)`` (..., 6) of ``y = C x`` along the model ``x_dot = f(x, u)``.

    ``y_dot = C f``, ``y_ddot = C (A f + (df/du) u_dot)``, the input term by a central
    difference along ``u_dot``.
    """
    f = model_rates(x, u, V_g, g)
    A = jacobian(x, u)
    du = h_u * u_dot
    f_u = (model_rates(x, u + du, V_g, g) - model_rates(x, u - du, V_g, g)) / (2.0 * h_u)  # (df/du) u_dot
    xdd = np.einsum("...ij,...j->...i", A, f) + f_u
    return np.concatenate([x[..., 1:], f[..., 1:], xdd[..., 1:]], axis=-1)


def lie_observability_matrix(
    x: npt.ArrayLike,
    u: npt.ArrayLike,
    u_dot: npt.ArrayLike,
    V_g: float,
    g: float,
    T: float = 1.0,
    rel_step: float = 1e-5,
) -> np.ndarray:
    """Scaled local observability matrix ``O S`` (..., 6, 3) of eqs (19)-(20).

    ``O = d(y, T y_dot, T^2 y_ddot)/dx`` by central differences of
    :func:`_output_derivatives`, with ``S = diag(rho, 1, 1)`` so the first column is the
    sensitivity to a RELATIVE change of ``rho`` (range). ``T`` [s] weights the derivative
    rows.

    Parameters
    ----------
    x : array (..., 3)
        (rho, eta, xi).
    u, u_dot : array (..., 2)
        (phi, gamma) and their rates (phi_dot, gamma_dot).
    V_g, g : float
    """
    x = np.asarray(x, dtype=float)
    u = np.broadcast_to(np.asarray(u, dtype=float), x.shape[:-1] + (2,))
    u_dot = np.broadcast_to(np.asarray(u_dot, dtype=float), x.shape[:-1] + (2,))
    scale = np.stack([x[..., 0], np.ones(x.shape[:-1]), np.ones(x.shape[:-1])], axis=-1)  # S = diag(rho, 1, 1)
    w = np.array([1.0, 1.0, T, T, T * T, T * T])
    cols = []
    for j in range(3):
        h = rel_step * scale[..., j]
        dx = np.zeros(x.shape)
        dx[..., j] = h
        d = _output_derivatives(x + dx, u, u_dot, V_g, g) - _output_derivatives(x - dx, u, u_dot, V_g, g)
        cols.append(w * d / (2.0 * rel_step))  # d(out)/d(x_j / s_j)
    return np.stack(cols, axis=-1)


def lie_observability(
    x: npt.ArrayLike, u: npt.ArrayLike, u_dot: npt.ArrayLike, V_g: float, g: float, T: float = 1.0
) -> np.ndarray:
    """Smallest singular value of :func:`lie_observability_matrix` (...) (0: unobservable)."""
    return np.linalg.svd(lie_observability_matrix(x, u, u_dot, V_g, g, T), compute_uv=False)[..., -1]


def windowed_gramian(
    x: npt.ArrayLike,
    u: npt.ArrayLike,
    dt: float,
    window: int,
    R: np.ndarray,
    jacobian: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    C: npt.ArrayLike | None = None,
    at: Literal["start", "end"] = "start",
) -> np.ndarray:
    """Observability Gramians of the linearised model over sliding windows of a trajectory.

    For each frame ``k >= window``: ``W_k = sum_{j=k-window}^{k} Phi_j^T C^T R^-1 C Phi_j``
    with ``Phi_j`` the transition matrix of ``delta x_dot = A(x(t), u(t)) delta x`` from
    frame ``k - window`` to ``j`` (Sec IV-B's Jacobian ``A``, ERRATA 8; second-order
    expansion of ``exp(A dt)`` per frame with ``A`` averaged over the frame), in the scaled state ``(delta rho / rho,
    delta eta, delta xi, ...)`` at the window start.

    Parameters
    ----------
    x : array (N, d)
        Logged (true) state at each frame, ``rho`` first: ``(rho, eta, xi)`` for the
        paper's model.
    u : array (N, 2)
        Logged ``(phi, gamma)``.
    dt : float
        Frame period [s].
    window : int
        Frames per window.
    R : array (m, m)
        Measurement covariance (``(eta, xi)`` [rad^2] for the paper's model).
    jacobian : callable ``(x, u) -> A`` (N, d, d), optional
        The model's Jacobian; default the paper's EKF (:func:`baselines.ekf.jacobian`).
    C : array (m, d) or (N, m, d), optional
        Measurement matrix, constant or per frame; default the paper's ``C``.
    at : {"start", "end"}
        Whose state the Gramian is of: the window's first frame (default) or its last, the
        current state, ``W_end = (Phi^-1 S_end)^T W (Phi^-1 S_end)`` (``Phi`` from the scaled start
        state to the end state, ``S_end = diag(rho_end, 1, ...)``), so :func:`range_crlb` bounds the
        relative error of the range at the end from the window's measurements.

    Returns
    -------
    W : array (N, d, d)
        Gramian of the window ending at each frame (NaN for ``k < window``).
    """
    x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
    N, d = x.shape
    window = int(window)
    if not 1 <= window < N:
        raise ValueError(f"window = {window} must be in [1, {N - 1}] frames")
    A = (jacobian or _paper_jacobian)(x, u)
    Ad = np.empty_like(A)
    Ad[:-1] = 0.5 * (A[:-1] + A[1:]) * dt  # A averaged over the frame (trapezoid) times dt
    Ad[-1] = A[-1] * dt
    F = np.eye(d) + Ad + 0.5 * Ad @ Ad  # Phi(t_k+1, t_k) ~ exp(A dt), per frame (N, d, d)
    C = C_PAPER if C is None else np.asarray(C, dtype=float)
    Cm = np.broadcast_to(C, (N,) + C.shape[-2:])
    info = np.swapaxes(Cm, -1, -2) @ np.linalg.inv(R) @ Cm  # C^T R^-1 C per frame (N, d, d)
    starts = np.arange(N - window)
    S = np.broadcast_to(np.eye(d), (len(starts), d, d)).copy()
    S[:, 0, 0] = x[starts, 0]
    Phi = S  # Phi_0 = S (scaled state at the window start)
    W = np.einsum("nji,njk,nkl->nil", Phi, info[starts], Phi)
    for j in range(window):
        Phi = F[starts + j] @ Phi
        W += np.einsum("nji,njk,nkl->nil", Phi, info[starts + j + 1], Phi)
    if at == "end":
        S_end = np.broadcast_to(np.eye(d), (len(starts), d, d)).copy()
        S_end[:, 0, 0] = x[starts + window, 0]
        M = np.linalg.solve(Phi, S_end)  # Phi^-1 S_end: scaled end state -> scaled start state
        W = np.swapaxes(M, -1, -2) @ W @ M
    elif at != "start":
        raise ValueError(f"at = {at!r} must be 'start' or 'end'")
    out = np.full((N, d, d), np.nan)
    out[starts + window] = W
    return out


def range_crlb(W: npt.ArrayLike) -> np.ndarray:
    """Cramer-Rao bound on the relative error of ``rho`` (= of the range, to first order).

    ``sqrt((W^-1)_00)`` for Gramians ``W`` (..., 3, 3) from :func:`windowed_gramian`
    (dimensionless; 0.1 means no unbiased estimator can do better than 10 % from that
    window's data alone). ``inf`` where ``W`` is singular.
    """
    W = np.asarray(W, dtype=float)
    out = np.full(W.shape[:-2], np.inf)
    ok = np.all(np.isfinite(W), axis=(-1, -2))
    if ok.any():
        Wk = W[ok]
        det = np.linalg.det(Wk)
        good = np.abs(det) > 1e-300
        inv00 = np.full(det.shape, np.inf)
        inv00[good] = np.linalg.inv(Wk[good])[:, 0, 0]
        out[ok] = np.sqrt(np.where(inv00 > 0, inv00, np.inf))
    out[~ok] = np.nan
    return out
