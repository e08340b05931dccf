"""The fixed camera (Sec II-F, III-C): projection, in-view test, inverse map, sensor model.

Pixels ``(eps_x, eps_y)`` are measured from the image centre, ``eps_x`` right and
``eps_y`` down (ERRATA conventions). The camera frame is x right, y down, z along the
optical axis; ``p^c = lambda (eps_x, eps_y, f)``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._ops import Comps, Elem, Mask, Vec3, stack_last, where
from .frames import R_G_C_E, R_b_g_e, R_v1_c, R_v1_v2_e, R_v2_b_e, matmul_e, matvec_e, transpose


def focal_length(M: float, fov: npt.ArrayLike) -> np.ndarray:
    """Sec III-C: f = M / (2 tan(nu / 2)) [px], ``fov`` = nu in radians."""
    return M / (2.0 * np.tan(0.5 * np.asarray(fov)))


def mount_e(az: Elem, el: Elem) -> tuple[Elem, ...]:
    """Entries (row-major 9-tuple) of the fixed mount rotation R_g^c R_b^g(az, el), eqs (1)-(2)."""
    return matmul_e(R_G_C_E, R_b_g_e(az, el))


def camera_from_v1_e(d1: Elem, d2: Elem, d3: Elem, gamma: Elem, phi: Elem, mount: Comps) -> Vec3:
    """Camera-frame coordinates of a vehicle-1 vector, elementwise (see :func:`camera_from_v1`).

    ``p^c = [R_g^c R_b^g] R_v2^b(phi) R_v1^v2(theta = gamma) p^v1`` with ``mount`` the
    constant bracket (:func:`mount_e`).
    """
    x, y, z = matvec_e(R_v1_v2_e(gamma), d1, d2, d3)
    x, y, z = matvec_e(R_v2_b_e(phi), x, y, z)
    return matvec_e(mount, x, y, z)


def camera_from_v1(
    d_v1: npt.ArrayLike, gamma: npt.ArrayLike, phi: npt.ArrayLike, az: float = 0.0, el: float = 0.0
) -> np.ndarray:
    """Coordinates in the camera frame of a vehicle-1 vector ``d_v1`` (..., 3).

    ``p^c = R_g^c R_b^g(az, el) R_v2^b(phi) R_v1^v2(theta = gamma) p^v1`` (Sec II).
    """
    d = np.asarray(d_v1, dtype=float)
    gamma, phi = np.asarray(gamma, dtype=float), np.asarray(phi, dtype=float)
    return stack_last(camera_from_v1_e(d[..., 0], d[..., 1], d[..., 2], gamma, phi, mount_e(az, el)))


def project_e(d1: Elem, d2: Elem, d3: Elem, gamma: Elem, phi: Elem, f: float, mount: Comps) -> Vec3:
    """Pinhole projection, elementwise: (eps_x, eps_y, z_c) (see :func:`project`).

    .. math::
        \\epsilon_x = f\\,p^c_x / p^c_z,\\quad \\epsilon_y = f\\,p^c_y / p^c_z
    """
    x, y, z = camera_from_v1_e(d1, d2, d3, gamma, phi, mount)
    safe = where(np.abs(z) > 1e-12, z, 1e-12)
    return f * x / safe, f * y / safe, z


def project(
    d_v1: npt.ArrayLike, gamma: npt.ArrayLike, phi: npt.ArrayLike, f: float, az: float = 0.0, el: float = 0.0
) -> Vec3:
    """Pinhole projection of the target into pixels (Sec III-C, forward map).

    Parameters
    ----------
    d_v1 : array (..., 3)
        Target relative to the UAV in the vehicle-1 frame [m].
    gamma, phi : array (...)
        Flight-path angle (= pitch) and roll [rad].
    f : float
        Focal length [px].

    Returns
    -------
    eps_x, eps_y : array (...)
        Pixel coordinates from the image centre (right, down). Meaningful only where
        ``z_c > 0``.
    z_c : array (...)
        Depth along the optical axis [m]; positive in front of the camera.
    """
    d = np.asarray(d_v1, dtype=float)
    gamma, phi = np.asarray(gamma, dtype=float), np.asarray(phi, dtype=float)
    return project_e(d[..., 0], d[..., 1], d[..., 2], gamma, phi, f, mount_e(az, el))


def in_view(eps_x: Elem, eps_y: Elem, z_c: Elem, M: float) -> Mask:
    """The target is inside the M x M image and in front of the camera."""
    half = 0.5 * M
    return (z_c > 0.0) & (np.abs(eps_x) <= half) & (np.abs(eps_y) <= half)


def pixels_to_angles(
    eps_x: npt.ArrayLike,
    eps_y: npt.ArrayLike,
    phi: npt.ArrayLike,
    gamma: npt.ArrayLike,
    f: float,
    az: float = 0.0,
    el: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse map of Sec III-C: pixels and attitude -> (eta, xi).

    .. math::
        p^{v1} = R_{v2}^{v1}(\\theta) R_b^{v2}(\\phi) R_g^b R_c^g (\\epsilon_x, \\epsilon_y, f)^T,
        \\quad \\eta = \\mathrm{atan2}(p_2, p_1),
        \\quad \\xi = -\\tan^{-1}\\frac{p_3}{\\sqrt{p_1^2 + p_2^2}}

    with theta = gamma. The unknown scale lambda cancels.
    """
    eps_x = np.asarray(eps_x, dtype=float)
    pc = np.stack(np.broadcast_arrays(eps_x, np.asarray(eps_y, dtype=float), np.full_like(eps_x, f)), axis=-1)
    R = transpose(R_v1_c(gamma, phi, az, el))
    p = np.einsum("...ij,...j->...i", R, pc)
    rh = np.hypot(p[..., 0], p[..., 1])
    return np.arctan2(p[..., 1], p[..., 0]), -np.arctan2(p[..., 2], rh)


def angles_to_pixels(
    eta: npt.ArrayLike,
    xi: npt.ArrayLike,
    phi: npt.ArrayLike,
    gamma: npt.ArrayLike,
    f: float,
    az: float = 0.0,
    el: float = 0.0,
) -> Vec3:
    """Forward map from bearing angles: pixels of a unit vector at (eta, xi).

    The inverse of :func:`pixels_to_angles`; returns (eps_x, eps_y, z_c).
    """
    eta, xi = np.asarray(eta, dtype=float), np.asarray(xi, dtype=float)
    d = np.stack(np.broadcast_arrays(np.cos(xi) * np.cos(eta), np.cos(xi) * np.sin(eta), -np.sin(xi)), axis=-1)
    return project(d, gamma, phi, f, az, el)


def measure_e(
    eps_x: Elem, eps_y: Elem, visible: Mask, n_x: Elem, n_y: Elem, u: Elem, sigma_px: float, p_miss: float
) -> tuple[Elem, Elem, Mask]:
    """Sensor model, elementwise (see :func:`measure`): (z_x, z_y, detected).

    .. math::
        z = \\epsilon + \\sigma_{px} n,\\ n \\sim N(0, I);\\quad
        \\text{detected} = \\text{visible} \\wedge (u \\ge p_{miss}),\\ u \\sim U[0, 1)
    """
    return eps_x + sigma_px * n_x, eps_y + sigma_px * n_y, visible & (u >= p_miss)


def measure(
    eps_x: npt.ArrayLike,
    eps_y: npt.ArrayLike,
    visible: npt.ArrayLike,
    normal_draws: npt.ArrayLike,
    uniform_draw: npt.ArrayLike,
    sigma_px: float,
    p_miss: float,
) -> tuple[Elem, Elem, Mask]:
    """Sensor model: Gaussian pixel noise and missed detections.

    The random draws come from the caller's noise stream (always drawn, whether or not
    the target is in view, so the sequence depends on the seed alone).

    Parameters
    ----------
    eps_x, eps_y : array (...)
        Noise-free pixels.
    visible : bool array (...)
    normal_draws : array (..., 2)
        Standard normal draws.
    uniform_draw : array (...)
        Uniform [0, 1) draw; the frame is a missed detection when it is below ``p_miss``.

    Returns
    -------
    z_x, z_y : array (...)
        Measured pixels.
    detected : bool array (...)
    """
    n = np.asarray(normal_draws, dtype=float)
    return measure_e(
        np.asarray(eps_x), np.asarray(eps_y), np.asarray(visible), n[..., 0], n[..., 1],
        np.asarray(uniform_draw), sigma_px, p_miss,
    )  # fmt: skip
