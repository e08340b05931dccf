"""Elementwise primitives shared by the numpy path and the compiled (numba) path.

The physics kernels (``*_e`` functions in :mod:`dynamics`, :mod:`geometry`,
:mod:`camera`, :mod:`task`) are written once, elementwise: numpy runs them on arrays
(broadcasting) and :mod:`uavtrack_env._numba` compiles the very same function objects
for scalars. The few numpy calls that numba does not compile for scalars are wrapped
here; :mod:`uavtrack_env._numba` gives them a scalar implementation.
"""

from __future__ import annotations

import numpy as np


def where(cond, a, b):
    """``np.where(cond, a, b)`` (compiled to a scalar select by the numba path)."""
    return np.where(cond, a, b)


def sin(x):
    """``np.sin(x)`` (the compiled path uses a branch-free kernel SIMD can vectorise, see :mod:`._numba`)."""
    return np.sin(x)


def cos(x):
    """``np.cos(x)`` (compiled: as :func:`sin`)."""
    return np.cos(x)


def tan(x):
    """``np.tan(x)`` (compiled: ``sin / cos`` of one shared argument reduction)."""
    return np.tan(x)


def clip(x, lo, hi):
    """``x`` clipped to ``[lo, hi]`` elementwise (same values as ``np.clip``)."""
    return np.minimum(np.maximum(x, lo), hi)


def stack_last(values):
    """Stack a tuple of broadcastable arrays/scalars along a new last axis (float64)."""
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values)), axis=-1)
