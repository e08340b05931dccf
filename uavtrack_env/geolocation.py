"""Flat-earth geolocation of a detection, and its first-order error.

Source: R. W. Beard and T. W. McLain, *Small Unmanned Aircraft: Theory and Practice*,
Princeton University Press 2012, Sec 13.3 "Geolocation" (range to the target from the
flat-earth model). With the unit line of sight in the camera frame
``l^c = (eps_x, eps_y, f) / sqrt(eps_x^2 + eps_y^2 + f^2)`` the book writes

.. math::
    p_{obj}^i = p_{MAV}^i + L\\, R_b^i R_g^b R_c^g\\, l^c,\\qquad
    L = \\frac{h}{k^i \\cdot R_b^i R_g^b R_c^g\\, l^c}

(``h`` the height above the ground plane, ``k^i`` the down axis). The scale of the ray
cancels in ``L l``, so the unnormalised ray ``q = R_c^v (eps_x, eps_y, f)`` is used:
``(d_n, d_e) = (h / q_d) (q_n, q_e)``. (Cited by section: no copy of the book was at hand
to check its equation numbers against.)

Here the camera -> vehicle rotation is the env's own chain, each factor transposed
(ERRATA conventions: ``p^v = R_v1^v(chi) R_v2^v1(theta) R_b^v2(phi) R_g^b R_c^g p^c`` with
``theta = gamma``, ``psi = chi``: no wind, no angle of attack). The ground plane is the
env's target plane ``t_d = 0`` (:func:`uavtrack_env.scenarios.initial_state` sets
``s[TD] = 0`` and :func:`uavtrack_env.dynamics.target_rates_e` has ``t_d' = 0``), so the
height of the aircraft above it is ``h = t_d - p_d = -p_d``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._ops import Comps, Elem, Mask, Vec3, stack_last, where
from .camera import mount_e
from .frames import R_v1_v2_e, R_v2_b_e, R_v_v1_e

# ---------------------------------------------------------------------------
# The ray and its ground intersection (elementwise kernels)
# ---------------------------------------------------------------------------


def tmatvec_e(R: Comps, x: Elem, y: Elem, z: Elem) -> Vec3:
    """``R^T (x, y, z)^T`` for a row-major 9-tuple ``R``: the inverse rotation, elementwise."""
    return (
        R[0] * x + R[3] * y + R[6] * z,
        R[1] * x + R[4] * y + R[7] * z,
        R[2] * x + R[5] * y + R[8] * z,
    )


def ned_from_camera_e(cx: Elem, cy: Elem, cz: Elem, phi: Elem, gamma: Elem, chi: Elem, mount: Comps) -> Vec3:
    """NED (vehicle-frame) coordinates of a camera-frame vector, elementwise.

    .. math::
        p^v = R_v^{v1}(\\chi)^T R_{v1}^{v2}(\\gamma)^T R_{v2}^b(\\phi)^T [R_g^c R_b^g]^T p^c

    (Sec II of the paper, ERRATA conventions; the transposes of the factors the env's
    projection :func:`uavtrack_env.camera.camera_from_v1_e` and
    :func:`uavtrack_env.geometry.relative_v1_e` apply). ``mount`` is
    :func:`uavtrack_env.camera.mount_e` ``(az, el)``.
    """
    x, y, z = tmatvec_e(mount, cx, cy, cz)  # gimbal/camera -> body
    x, y, z = tmatvec_e(R_v2_b_e(phi), x, y, z)  # body -> vehicle-2
    x, y, z = tmatvec_e(R_v1_v2_e(gamma), x, y, z)  # vehicle-2 -> vehicle-1
    return tmatvec_e(R_v_v1_e(chi), x, y, z)  # vehicle-1 -> vehicle (NED)


def geolocate_e(
    eps_x: Elem, eps_y: Elem, phi: Elem, gamma: Elem, chi: Elem, h: Elem, f: float, mount: Comps
) -> tuple[Elem, Elem, Mask]:
    """Flat-earth geolocation, elementwise: (d_n, d_e, valid) (Beard & McLain Sec 13.3).

    .. math::
        q = R_c^v (\\epsilon_x, \\epsilon_y, f)^T,\\quad
        \\lambda = h / q_d,\\quad (d_n, d_e) = \\lambda\\,(q_n, q_e)

    Parameters
    ----------
    eps_x, eps_y : pixels from the image centre (right, down) [px].
    phi, gamma, chi : roll, flight-path angle (= pitch), course (= yaw) [rad].
    h : height of the camera above the ground plane [m] (``-p_d`` for the env's target).
    f : focal length [px].
    mount : :func:`uavtrack_env.camera.mount_e` ``(az, el)`` (row-major 9-tuple).

    Returns
    -------
    d_n, d_e : the target's ground offset North and East of the aircraft [m]; NaN where
        not valid.
    valid : the ray points below the horizon (``q_d > 0``) and meets the plane in front of
        the camera (``lambda > 0``, i.e. ``h > 0``; the ray ``(eps, f)`` itself is in
        front by construction).
    """
    qn, qe, qd = ned_from_camera_e(eps_x, eps_y, f, phi, gamma, chi, mount)
    valid = (qd > 0.0) & (h > 0.0)
    lam = h / where(valid, qd, 1.0)
    return where(valid, lam * qn, np.nan), where(valid, lam * qe, np.nan), valid


def geolocate(
    pixel: npt.ArrayLike, attitude: npt.ArrayLike, altitude: npt.ArrayLike, f: float, az: float = 0.0, el: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Batched :func:`geolocate_e`: ground offsets of detections (Beard & McLain Sec 13.3).

    Parameters
    ----------
    pixel : array (..., 2)
        ``(eps_x, eps_y)`` [px] (the env's ``info["pixel_true"]`` or a measurement).
    attitude : array (..., 3)
        ``(phi, gamma, chi)`` [rad] (the layout of ``info["uav_attitude"]``).
    altitude : array (...)
        Height above the ground plane [m]: ``-info["uav_ned"][..., 2]`` for the env.
    f : float
        Focal length [px].
    az, el : float
        Camera mount angles [rad] (0, 0: forward camera).

    Returns
    -------
    d : array (..., 2)
        Target minus aircraft position (North, East) [m]; NaN where not valid.
    valid : bool array (...)
    """
    p, a = np.asarray(pixel, dtype=float), np.asarray(attitude, dtype=float)
    dn, de, valid = geolocate_e(
        p[..., 0], p[..., 1], a[..., 0], a[..., 1], a[..., 2], np.asarray(altitude, dtype=float), f, mount_e(az, el)
    )
    return stack_last((dn, de)), np.asarray(valid)


# ---------------------------------------------------------------------------
# First-order error for pixel noise
# ---------------------------------------------------------------------------


def geolocation_sigma_e(dn: Elem, de: Elem, h: Elem, f: float, sigma_px: float) -> tuple[Elem, Elem]:
    """Bound on the 1-sigma ground error of a fix, elementwise: (sigma_along, sigma_cross) [m].

    Derivation (first order). Pixel noise ``sigma`` [px] on each axis turns the line of
    sight by an angle of at most ``sigma / f`` on each axis: at the image centre the map
    pixel -> direction is ``1/f`` times a rotation, and off axis (angle ``t`` from the
    optical axis) its singular values are ``cos(t)/f`` (tangential) and ``cos^2(t)/f``
    (radial), both smaller. At slant range ``R = sqrt(d_n^2 + d_e^2 + h^2)`` the ray
    then misses the target by ``R sigma / f`` on each of two axes perpendicular to it,
    isotropically (the image noise is isotropic, whatever the roll). Sliding along the
    ray to the ground plane keeps the horizontal axis across the line of sight and
    stretches the other one, which makes the angle ``delta`` (the depression,
    ``sin(delta) = h / R``) with the ray, by ``1 / sin(delta)``:

    .. math::
        \\sigma_{along} \\approx \\frac{R}{f} \\frac{\\sigma}{\\sin\\delta} = \\frac{R^2 \\sigma}{f h},
        \\qquad \\sigma_{cross} \\approx \\frac{R}{f} \\sigma

    along and across the horizontal line of sight ``(d_n, d_e)``. Equality holds at the
    image centre; elsewhere it bounds the first-order covariance
    (:func:`geolocation_covariance_e`) from above. Attitude, altitude and flat-earth
    errors are not included (their sensitivity: Redding, McLain, Beard, Taylor,
    "Vision-based target localization from a fixed-wing miniature air vehicle", ACC 2006).
    """
    R = np.sqrt(dn * dn + de * de + h * h)
    s_cross = R * sigma_px / f
    return s_cross * R / h, s_cross


def along_cross_to_ne_e(dn: Elem, de: Elem, s_along: Elem, s_cross: Elem) -> Vec3:
    """NE covariance entries ``(P_nn, P_ne, P_ee)`` of along/cross standard deviations, elementwise.

    .. math::
        P = \\sigma_a^2\\, u u^T + \\sigma_c^2\\, u_\\perp u_\\perp^T,\\quad
        u = (d_n, d_e) / \\|(d_n, d_e)\\|

    (``u = (1, 0)`` straight below, where ``sigma_a = sigma_c`` anyway.)
    """
    rh = np.hypot(dn, de)
    pos = rh > 0.0
    inv = 1.0 / where(pos, rh, 1.0)
    cn, ce = where(pos, dn * inv, 1.0), where(pos, de * inv, 0.0)
    a2, c2 = s_along * s_along, s_cross * s_cross
    return a2 * cn * cn + c2 * ce * ce, (a2 - c2) * cn * ce, a2 * ce * ce + c2 * cn * cn


def geolocation_covariance_e(
    eps_x: Elem, eps_y: Elem, phi: Elem, gamma: Elem, chi: Elem, h: Elem, f: float, mount: Comps, sigma_px: float
) -> Vec3:
    """First-order NE covariance of a fix for pixel noise ``sigma_px``, elementwise: (P_nn, P_ne, P_ee).

    Differentiating :func:`geolocate_e`, ``d = h q_h / q_d`` with ``dq/d eps_j = c_j``
    (``c_x``, ``c_y`` the camera's x and y axes in NED):

    .. math::
        J_j = \\frac{\\partial d}{\\partial \\epsilon_j}
            = \\lambda \\left(c_{j,h} - c_{j,d}\\, \\frac{d}{h}\\right),\\quad
        P = \\sigma^2 (J_x J_x^T + J_y J_y^T)

    Exact to first order in the pixel noise (everywhere in the image); below the bound
    of :func:`geolocation_sigma_e`, with which it agrees at the image centre. NaN where
    the fix is not valid.
    """
    qn, qe, qd = ned_from_camera_e(eps_x, eps_y, f, phi, gamma, chi, mount)
    xn, xe, xd = ned_from_camera_e(1.0, 0.0, 0.0, phi, gamma, chi, mount)  # c_x
    yn, ye, yd = ned_from_camera_e(0.0, 1.0, 0.0, phi, gamma, chi, mount)  # c_y
    valid = (qd > 0.0) & (h > 0.0)
    inv = 1.0 / where(valid, qd, 1.0)  # lambda / h
    un, ue = qn * inv, qe * inv  # d / h
    jxn, jxe = h * inv * (xn - xd * un), h * inv * (xe - xd * ue)
    jyn, jye = h * inv * (yn - yd * un), h * inv * (ye - yd * ue)
    s2 = where(valid, sigma_px * sigma_px, np.nan)
    return s2 * (jxn * jxn + jyn * jyn), s2 * (jxn * jxe + jyn * jye), s2 * (jxe * jxe + jye * jye)


def _matrix2(entries):
    """(P_nn, P_ne, P_ee) -> symmetric matrices (..., 2, 2)."""
    nn, ne, ee = (np.asarray(v, dtype=float) for v in entries)
    out = np.empty(np.broadcast_shapes(nn.shape, ne.shape, ee.shape) + (2, 2))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = nn, ne, ne, ee
    return out


def geolocation_sigma(
    d: npt.ArrayLike, altitude: npt.ArrayLike, f: float, sigma_px: float = 1.0
) -> tuple[Elem, Elem, np.ndarray]:
    """Batched :func:`geolocation_sigma_e`: the along/cross 1-sigma bound [m] of fixes ``d`` (..., 2).

    Returns ``(sigma_along, sigma_cross)`` and the NE covariance (..., 2, 2) they give
    (:func:`along_cross_to_ne_e`), usable as the tracker's ``R``.
    """
    d = np.asarray(d, dtype=float)
    dn, de = d[..., 0], d[..., 1]
    s_a, s_c = geolocation_sigma_e(dn, de, np.asarray(altitude, dtype=float), f, sigma_px)
    return s_a, s_c, _matrix2(along_cross_to_ne_e(dn, de, s_a, s_c))


def geolocation_covariance(
    pixel: npt.ArrayLike,
    attitude: npt.ArrayLike,
    altitude: npt.ArrayLike,
    f: float,
    sigma_px: float = 1.0,
    az: float = 0.0,
    el: float = 0.0,
) -> np.ndarray:
    """Batched :func:`geolocation_covariance_e`: first-order NE covariance (..., 2, 2) of fixes.

    Arguments as :func:`geolocate`; ``sigma_px`` the pixel noise on each axis [px].
    """
    p, a = np.asarray(pixel, dtype=float), np.asarray(attitude, dtype=float)
    entries = geolocation_covariance_e(
        p[..., 0], p[..., 1], a[..., 0], a[..., 1], a[..., 2], np.asarray(altitude, dtype=float),
        f, mount_e(az, el), sigma_px,
    )  # fmt: skip
    return _matrix2(entries)
