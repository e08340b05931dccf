"""Rotation matrices of Sec II, batched over any leading axes.

Each ``R_a_b`` maps a vector's coordinates in frame ``a`` to frame ``b``:
``p^b = R_a^b p^a``. An angle array of shape ``S`` gives matrices of shape
``S + (3, 3)``. The inverse of each is its transpose (:func:`transpose`).
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from ._ops import Comps, Elem, Vec3


def _matrix(entries):
    """Stack a row-major 9-tuple of entries (arrays or scalars) into matrices (..., 3, 3)."""
    e = [np.asarray(v, dtype=float) for v in entries]
    shape = np.broadcast_shapes(*(a.shape for a in e))
    out = np.empty(shape + (9,))
    for k, a in enumerate(e):  # each entry broadcast into its slot (no broadcast copies, no stack)
        out[..., k] = a
    return out.reshape(shape + (3, 3))


def matvec_e(R: Comps, x: Elem, y: Elem, z: Elem) -> Vec3:
    """``R (x, y, z)^T`` for a row-major 9-tuple ``R``, elementwise (numpy or compiled)."""
    return (
        R[0] * x + R[1] * y + R[2] * z,
        R[3] * x + R[4] * y + R[5] * z,
        R[6] * x + R[7] * y + R[8] * z,
    )


def matmul_e(A: Comps, B: Comps) -> tuple[Elem, ...]:
    """Product ``A B`` of two row-major 9-tuples, elementwise."""
    return (
        A[0] * B[0] + A[1] * B[3] + A[2] * B[6],
        A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
        A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
        A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
        A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
        A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
        A[6] * B[0] + A[7] * B[3] + A[8] * B[6],
        A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
        A[6] * B[2] + A[7] * B[5] + A[8] * B[8],
    )


def R_v_v1_e(psi: Elem) -> tuple[Elem, ...]:
    """Entries (row-major 9-tuple) of R_v^v1(psi): yaw about k^v (Sec II-C)."""
    c, s = np.cos(psi), np.sin(psi)
    return (c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)


def R_v1_v2_e(theta: Elem) -> tuple[Elem, ...]:
    """Entries of R_v1^v2(theta): pitch about j^v1 (Sec II-D, ERRATA 1)."""
    c, s = np.cos(theta), np.sin(theta)
    return (c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)


def R_v2_b_e(phi: Elem) -> tuple[Elem, ...]:
    """Entries of R_v2^b(phi): roll about i^v2 (Sec II-E, ERRATA 1)."""
    c, s = np.cos(phi), np.sin(phi)
    return (1.0, 0.0, 0.0, 0.0, c, s, 0.0, -s, c)


def R_b_g_e(az: Elem, el: Elem) -> tuple[Elem, ...]:
    """Entries of R_b^g(az, el), eq (1) with ERRATA 2 (entry (3,2) is s_el s_az)."""
    ca, sa, ce, se = np.cos(az), np.sin(az), np.cos(el), np.sin(el)
    return (ce * ca, ce * sa, -se, -sa, ca, 0.0, se * ca, se * sa, ce)


def R_v_v1(psi: npt.ArrayLike) -> np.ndarray:
    """Vehicle -> vehicle-1 frame: yaw ``psi`` about k^v (Sec II-C)."""
    return _matrix(R_v_v1_e(np.asarray(psi, dtype=float)))


def R_v1_v2(theta: npt.ArrayLike) -> np.ndarray:
    """Vehicle-1 -> vehicle-2 frame: pitch ``theta`` about j^v1 (Sec II-D, ERRATA 1)."""
    return _matrix(R_v1_v2_e(np.asarray(theta, dtype=float)))


def R_v2_b(phi: npt.ArrayLike) -> np.ndarray:
    """Vehicle-2 -> body frame: roll ``phi`` about i^v2 (Sec II-E, ERRATA 1)."""
    return _matrix(R_v2_b_e(np.asarray(phi, dtype=float)))


def R_b_g(az: npt.ArrayLike, el: npt.ArrayLike) -> np.ndarray:
    """Body -> gimbal (camera mount) frame, eq (1) with ERRATA 2 (entry (3,2) is s_el s_az).

    ``az``, ``el`` [rad] are the fixed mount angles; (0, 0) gives the identity.
    """
    return _matrix(R_b_g_e(np.asarray(az, dtype=float), np.asarray(el, dtype=float)))


R_G_C = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Gimbal -> camera frame, eq (2): camera x = image right, y = image down, z = optical axis."""
R_G_C_E = tuple(float(v) for v in R_G_C.ravel())
"""Entries (row-major 9-tuple) of :data:`R_G_C`."""


def R_g_c() -> np.ndarray:
    """Gimbal -> camera frame, eq (2) (a constant; returns a copy of :data:`R_G_C`)."""
    return R_G_C.copy()


def transpose(R: np.ndarray) -> np.ndarray:
    """Inverse of a batch of rotation matrices (their transpose over the last two axes)."""
    return np.swapaxes(R, -1, -2)


def R_v1_c(
    theta: npt.ArrayLike, phi: npt.ArrayLike, az: float | np.ndarray = 0.0, el: float | np.ndarray = 0.0
) -> np.ndarray:
    """Vehicle-1 -> camera frame: R_g^c R_b^g(az, el) R_v2^b(phi) R_v1^v2(theta)."""
    if np.ndim(az) == 0 and np.ndim(el) == 0:  # a fixed mount: R_g^c R_b^g computed once per (az, el)
        mount = _mount_c(float(az), float(el))
    else:
        mount = R_G_C @ R_b_g(az, el)
    return mount @ R_v2_b(phi) @ R_v1_v2(theta)


@functools.lru_cache(maxsize=64)
def _mount_c(az, el):
    """``R_g^c R_b^g(az, el)`` (3, 3) of scalar mount angles, read-only (cached: the mount is fixed)."""
    out = R_G_C @ R_b_g(az, el)
    out.flags.writeable = False
    return out


def R_v_c(
    psi: npt.ArrayLike,
    theta: npt.ArrayLike,
    phi: npt.ArrayLike,
    az: float | np.ndarray = 0.0,
    el: float | np.ndarray = 0.0,
) -> np.ndarray:
    """Vehicle (NED axes) -> camera frame: :func:`R_v1_c` times R_v^v1(psi)."""
    return R_v1_c(theta, phi, az, el) @ R_v_v1(psi)
