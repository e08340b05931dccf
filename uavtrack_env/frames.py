"""Rotation matrices of Sec II, batched over any leading axes.

Each ``R_a_b`` maps a vector's coordinates in frame ``a`` to frame ``b``:
``p^b = R_a^b p^a``. An angle array of shape ``S`` gives matrices of shape
``S + (3, 3)``. The inverse of each is its transpose (:func:`transpose`).
"""

from __future__ import annotations

import numpy as np


def _rot(c, s, layout):
    c = np.asarray(c, dtype=float)
    s = np.asarray(s, dtype=float)
    out = np.zeros(c.shape + (3, 3))
    for (i, j), (kind, sign) in layout.items():
        out[..., i, j] = sign * (c if kind == "c" else s if kind == "s" else 1.0)
    return out


def R_v_v1(psi):
    """Vehicle -> vehicle-1 frame: yaw ``psi`` about k^v (Sec II-C)."""
    return _rot(np.cos(psi), np.sin(psi), {
        (0, 0): ("c", 1), (0, 1): ("s", 1),
        (1, 0): ("s", -1), (1, 1): ("c", 1),
        (2, 2): ("1", 1),
    })  # fmt: skip


def R_v1_v2(theta):
    """Vehicle-1 -> vehicle-2 frame: pitch ``theta`` about j^v1 (Sec II-D, ERRATA 1)."""
    return _rot(np.cos(theta), np.sin(theta), {
        (0, 0): ("c", 1), (0, 2): ("s", -1),
        (1, 1): ("1", 1),
        (2, 0): ("s", 1), (2, 2): ("c", 1),
    })  # fmt: skip


def R_v2_b(phi):
    """Vehicle-2 -> body frame: roll ``phi`` about i^v2 (Sec II-E, ERRATA 1)."""
    return _rot(np.cos(phi), np.sin(phi), {
        (0, 0): ("1", 1),
        (1, 1): ("c", 1), (1, 2): ("s", 1),
        (2, 1): ("s", -1), (2, 2): ("c", 1),
    })  # fmt: skip


def R_b_g(az, el):
    """Body -> gimbal (camera mount) frame, eq (1) with ERRATA 2 (entry (3,2) is s_el s_az).

    ``az``, ``el`` [rad] are the fixed mount angles; (0, 0) gives the identity.
    """
    az = np.asarray(az, dtype=float)
    el = np.asarray(el, dtype=float)
    ca, sa, ce, se = np.cos(az), np.sin(az), np.cos(el), np.sin(el)
    shape = np.broadcast(az, el).shape
    out = np.zeros(shape + (3, 3))
    out[..., 0, 0] = ce * ca
    out[..., 0, 1] = ce * sa
    out[..., 0, 2] = -se
    out[..., 1, 0] = -sa
    out[..., 1, 1] = ca
    out[..., 2, 0] = se * ca
    out[..., 2, 1] = se * sa
    out[..., 2, 2] = ce
    return out


R_G_C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Gimbal -> camera frame, eq (2): camera x = image right, y = image down, z = optical axis."""


def R_g_c():
    """Gimbal -> camera frame, eq (2) (a constant; returns a copy of :data:`R_G_C`)."""
    return R_G_C.copy()


def transpose(R):
    """Inverse of a batch of rotation matrices (their transpose over the last two axes)."""
    return np.swapaxes(R, -1, -2)


def R_v1_c(theta, phi, az=0.0, el=0.0):
    """Vehicle-1 -> camera frame: R_g^c R_b^g(az, el) R_v2^b(phi) R_v1^v2(theta)."""
    return R_G_C @ R_b_g(az, el) @ R_v2_b(phi) @ R_v1_v2(theta)


def R_v_c(psi, theta, phi, az=0.0, el=0.0):
    """Vehicle (NED axes) -> camera frame: :func:`R_v1_c` times R_v^v1(psi)."""
    return R_v1_c(theta, phi, az, el) @ R_v_v1(psi)
