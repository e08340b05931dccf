"""Elementwise primitives shared by the numpy path and the compiled (numba) path.

The physics kernels (``*_e`` functions in :mod:`dynamics`, :mod:`geometry`,
:mod:`camera`, :mod:`task`) are written once, elementwise: numpy runs them on arrays
(broadcasting) and :mod:`uavtrack_env._numba` compiles the very same function objects
for scalars. ``sin``/``cos``/``tan`` are numpy's ufuncs (numba compiles them for scalars
too); :func:`where` gets a scalar implementation in :mod:`uavtrack_env._numba`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeAlias, overload

import numpy as np

sin, cos, tan = np.sin, np.cos, np.tan

Elem: TypeAlias = float | np.ndarray
"""An operand of the elementwise kernels: a float (or bool, an int) on the compiled path, one env at
a time; an array on the numpy path, broadcasting over the envs."""
Mask: TypeAlias = bool | np.ndarray
"""A condition of the elementwise kernels: a bool (compiled path) or a bool array (numpy path)."""
Comps: TypeAlias = Sequence[Elem] | np.ndarray
"""Component-first values (a state, a rotation's entries): a tuple of :data:`Elem`, or an array whose
first axis is the component."""
Vec3: TypeAlias = tuple[Elem, Elem, Elem]
"""Three components of a vector (or of a triple of results), each an :data:`Elem`."""
Rows: TypeAlias = int | slice | np.ndarray
"""The envs a composition of :mod:`uavtrack_env.step` works on: one index (compiled), a slice or an
index array (numpy)."""


@overload
def where(cond: Mask, a: Mask, b: Mask) -> Mask: ...
@overload  # (a bool is a float to mypy by promotion only, which its overlap check ignores: hence the "| Mask")
def where(cond: Mask, a: Elem, b: Elem) -> Elem | Mask: ...
def where(cond: Mask, a: Elem, b: Elem) -> Elem:
    """``np.where(cond, a, b)`` (compiled to a scalar select by the numba path)."""
    return np.where(cond, a, b)


def clip(x: Elem, lo: Elem, hi: Elem) -> Elem:
    """``x`` clipped to ``[lo, hi]`` elementwise (same values as ``np.clip``)."""
    return np.minimum(np.maximum(x, lo), hi)


def stack_last(values: Sequence[Elem]) -> np.ndarray:
    """Stack a tuple of broadcastable arrays/scalars along a new last axis (float64)."""
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in values)), axis=-1)
