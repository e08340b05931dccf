"""Target-relative geometry in the vehicle-1 frame (Sec III-B) and its model rates.

``r`` is the 3-D range, ``eta`` the azimuth of the target from the course and ``xi``
its elevation, POSITIVE UP (ERRATA conventions: a target below has ``xi < 0``),
``rho = V_g / r``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._ops import Comps, Elem, Vec3, cos, sin, stack_last
from .dynamics import CHI, PD, PE, PN, TD, TE, TH, TN, TV, VG


def relative_v1_e(s: Comps) -> Vec3:
    """``d^v1 = R_v^v1(chi) (t - p)`` (Sec II-C, psi = chi with no wind), elementwise.

    ``s`` is the component-first joint state (``s[PN]`` ... scalars or arrays); returns
    the 3-tuple (d1, d2, d3).
    """
    dn = s[TN] - s[PN]
    de = s[TE] - s[PE]
    dd = s[TD] - s[PD]
    c, sn = cos(s[CHI]), sin(s[CHI])
    return c * dn + sn * de, -sn * dn + c * de, dd


def relative_v1(s: npt.ArrayLike) -> np.ndarray:
    """Target position relative to the UAV in the vehicle-1 frame, (..., 3).

    ``d^v1 = R_v^v1(chi) (t - p)`` (Sec II-C, psi = chi with no wind); see :func:`relative_v1_e`.
    """
    s = np.asarray(s, dtype=float)
    return stack_last(relative_v1_e(np.moveaxis(s, -1, 0)))


def spherical_e(d1: Elem, d2: Elem, d3: Elem) -> Vec3:
    """(r, eta, xi) of a vehicle-1 vector, elementwise (Sec III-C); see :func:`spherical`."""
    rh = np.hypot(d1, d2)
    r = np.sqrt(rh * rh + d3 * d3)
    return r, np.arctan2(d2, d1), -np.arctan2(d3, rh)


def spherical(d: npt.ArrayLike) -> Vec3:
    """(r, eta, xi) of a vehicle-1 vector ``d`` (..., 3) (Sec III-C).

    ``eta = atan2(d2, d1)``, ``xi = -atan(d3 / sqrt(d1^2 + d2^2))``.
    """
    d = np.asarray(d, dtype=float)
    return spherical_e(d[..., 0], d[..., 1], d[..., 2])


def rho_e(V_g: Elem, r: Elem) -> Elem:
    """``rho = V_g / r`` (Sec III-B), elementwise."""
    return V_g / r


def relative_geometry(s: npt.ArrayLike) -> tuple[Elem, Elem, Elem, Elem]:
    """(r, eta, xi, rho) from the joint inertial state ``s`` (..., 12) (Sec III-B)."""
    s = np.asarray(s, dtype=float)
    r, eta, xi = spherical(relative_v1(s))
    return r, eta, xi, rho_e(s[..., VG], r)


def target_velocity_v1(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Target's horizontal velocity (v1, v2) in the vehicle-1 frame (ERRATA 13)."""
    vn = s[..., TV] * np.cos(s[..., TH])
    ve = s[..., TV] * np.sin(s[..., TH])
    c, sn = np.cos(s[..., CHI]), np.sin(s[..., CHI])
    return c * vn + sn * ve, -sn * vn + c * ve


def range_model_rates(r: Elem, eta: Elem, xi: Elem, gamma: Elem, chi_dot: Elem, V_g: Elem) -> Vec3:
    """Eqs (10)-(12): (r_dot, eta_dot, xi_dot) for a STATIONARY target.

    .. math::
        \\dot r = -V_g (c_\\gamma c_\\eta c_\\xi + s_\\gamma s_\\xi),\\quad
        \\dot\\eta = \\frac{V_g c_\\gamma s_\\eta}{r c_\\xi} - \\dot\\chi,\\quad
        \\dot\\xi = \\frac{V_g}{r}(c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi)
    """
    rho = rho_e(V_g, r)
    eta_dot, xi_dot = bearing_model_rates(rho, eta, xi, gamma, chi_dot)
    r_dot = -V_g * (np.cos(gamma) * np.cos(eta) * np.cos(xi) + np.sin(gamma) * np.sin(xi))
    return r_dot, eta_dot, xi_dot


def bearing_model_rates(rho: Elem, eta: Elem, xi: Elem, gamma: Elem, chi_dot: Elem) -> tuple[Elem, Elem]:
    """Eqs (14)-(15): (eta_dot, xi_dot) in terms of rho = V_g / r (stationary target).

    .. math::
        \\dot\\eta = \\rho \\frac{c_\\gamma s_\\eta}{c_\\xi} - \\dot\\chi,\\quad
        \\dot\\xi = \\rho (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi)
    """
    cg, sg = np.cos(gamma), np.sin(gamma)
    ce, se = np.cos(eta), np.sin(eta)
    cx, sx = np.cos(xi), np.sin(xi)
    return rho * cg * se / cx - chi_dot, rho * (cg * ce * sx - sg * cx)


def rho_model_rate(rho: Elem, eta: Elem, xi: Elem, gamma: Elem) -> Elem:
    """Eq (13): rho_dot = rho^2 (c_gamma c_eta c_xi + s_gamma s_xi) (stationary target)."""
    return rho * rho * (np.cos(gamma) * np.cos(eta) * np.cos(xi) + np.sin(gamma) * np.sin(xi))


def moving_target_rates(
    r: Elem, eta: Elem, xi: Elem, gamma: Elem, chi_dot: Elem, V_g: Elem, v1: Elem, v2: Elem
) -> Vec3:
    """ERRATA 13: (r_dot, eta_dot, xi_dot) for a target moving at (v1, v2) in the v1 frame.

    .. math::
        \\dot r = (10) + c_\\xi (c_\\eta v_1 + s_\\eta v_2),\\quad
        \\dot\\eta = (11) + \\frac{c_\\eta v_2 - s_\\eta v_1}{r c_\\xi},\\quad
        \\dot\\xi = (12) - \\frac{s_\\xi (c_\\eta v_1 + s_\\eta v_2)}{r}
    """
    r_dot, eta_dot, xi_dot = range_model_rates(r, eta, xi, gamma, chi_dot, V_g)
    ce, se, cx, sx = np.cos(eta), np.sin(eta), np.cos(xi), np.sin(xi)
    along = ce * v1 + se * v2
    return r_dot + cx * along, eta_dot + (ce * v2 - se * v1) / (r * cx), xi_dot - sx * along / r
