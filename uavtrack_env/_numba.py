"""The compiled back end: numba applied to the very physics functions numpy runs.

Nothing here restates an equation. The elementwise kernels of :mod:`dynamics`,
:mod:`geometry`, :mod:`camera`, :mod:`task`, :mod:`frames` and the step composition of
:mod:`core` are registered with :func:`numba.extending.register_jitable` (the Python
functions stay as they are; compiled callers get compiled copies), and the drivers
below loop over the envs, calling the composition with one env index (``step_all``,
its one-env-at-a-time and threaded twins, ``sense_rows``, ``view_rows``), plus
``spawn_words``, numpy's SeedSequence hash compiled (:func:`uavtrack_env.core._spawn_words`).

SIMD: ``step_all`` (batches of :data:`SIMD_MIN_ENVS` or more) runs the frame's RK4
integration (:func:`uavtrack_env.core._advance_rows`) as one loop over the envs that
LLVM vectorises (4 envs per AVX2/AVX-512 instruction). That needs the kernels inlined
(an LLVM inlining threshold raised for this process), rows passed as separate arrays, and
no libm calls in the loop: ``_ops.sin``/``cos``/``tan`` compile to :func:`_sincos`, a
branch-free port of musl's argument reduction and kernels, within 1 ulp of the C library
for |x| <= :data:`ANGLE_LIMIT` (batches with a larger angle step with numpy). The sensing
half (:func:`uavtrack_env.core._finish_rows`) stays a scalar loop.

First use compiles for about 5-10 s (2-core machine) and writes the on-disk cache; later
processes load it in well under a second.

Importing this module raises ImportError when numba is missing or
``UAVTRACK_NO_NUMBA=1``; :func:`uavtrack_env.core.backend` then falls back to numpy.
Compiled code is cached on disk (``cache=True``); the cache key includes a hash of the
sources of every module compiled here, so an edit to any of them recompiles.
"""

from __future__ import annotations

import hashlib
import os

if os.environ.get("UAVTRACK_NO_NUMBA", "") not in ("", "0"):
    raise ImportError("numba disabled by UAVTRACK_NO_NUMBA")

import llvmlite.binding  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import types  # noqa: E402
from numba.extending import overload, register_jitable  # noqa: E402

from . import _ops, camera, core, dynamics, frames, geometry, task  # noqa: E402

# LLVM's default inlining threshold leaves the RK4 kernels as calls, which blocks the
# vectorisation of the integration loop; raise it (an LLVM option of this process: it
# changes inlining decisions only, never results).
llvmlite.binding.set_option("uavtrack_env", "-inline-threshold=50000")
llvmlite.binding.set_option("uavtrack_env", "-runtime-memory-check-threshold=1024")
llvmlite.binding.set_option("uavtrack_env", "-vectorize-memory-check-threshold=1024")

_MODULES = (_ops, frames, dynamics, geometry, camera, task, core)


@overload(_ops.where)
def _where_scalar(cond, a, b):
    if isinstance(cond, types.Boolean):
        return lambda cond, a, b: a if cond else b
    return None


# sin / cos / tan for the compiled kernels: musl's (fdlibm's) argument reduction and
# minimax kernels, written branch-free (select, no switch) so that LLVM vectorises the
# loops over the envs that call them; at most 1 ulp from the C library (tested).
# Valid for |x| <= 2**20 pi/2 (the three-part Cody-Waite reduction); the step driver
# keeps every angle below ANGLE_LIMIT and otherwise steps with the numpy back end.
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1, _PIO2_1T = 1.57079632673412561417e00, 6.07710050650619224932e-11
_PIO2_2, _PIO2_2T = 6.07710050630396597660e-11, 2.02226624879595063154e-21
_PIO2_3, _PIO2_3T = 2.02226624871116645580e-21, 8.47842766036889956997e-32
_TOINT = 1.5 / 2.220446049250313e-16
ANGLE_LIMIT = 1.0e6
"""Largest |angle| [rad] of chi, gamma, phi and the target heading that the compiled step takes."""


@register_jitable(inline="always")
def _sincos(x):
    """(sin x, cos x): musl's ``__rem_pio2`` (three-part Cody-Waite, all parts always)
    and its ``__sin``/``__cos`` minimax kernels; the quadrant picked with selects."""
    fn = (x * _INVPIO2 + _TOINT) - _TOINT
    r = x - fn * _PIO2_1
    w = fn * _PIO2_1T
    t = r
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    z = y0 * y0
    ww = z * z
    rs = _S2 + z * (_S3 + z * _S4) + z * ww * (_S5 + z * _S6)
    v = z * y0
    sn = y0 - ((z * (0.5 * y1 - v * rs) - y1) - v * _S1)
    rc = z * (_C1 + z * (_C2 + z * _C3)) + ww * ww * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w1 = 1.0 - hz
    cs = w1 + (((1.0 - w1) - hz) + (z * rc - y0 * y1))
    q = np.int64(fn)
    odd = (q & 1) != 0
    s_abs = cs if odd else sn
    c_abs = sn if odd else cs
    return (1.0 - (q & 2)) * s_abs, (1.0 - ((q + 1) & 2)) * c_abs


@overload(_ops.sin, inline="always")
def _sin_scalar(x):
    if isinstance(x, types.Float):
        return lambda x: _sincos(x)[0]
    return None


@overload(_ops.cos, inline="always")
def _cos_scalar(x):
    if isinstance(x, types.Float):
        return lambda x: _sincos(x)[1]
    return None


@overload(_ops.tan, inline="always")
def _tan_scalar(x):
    if isinstance(x, types.Float):

        def impl(x):
            sn, cs = _sincos(x)
            return sn / cs

        return impl
    return None


_JITABLE = (
    _ops.clip,
    frames.matvec_e,
    frames.matmul_e,
    frames.R_v1_v2_e,
    frames.R_v2_b_e,
    frames.R_b_g_e,
    dynamics.uav_rates_e,
    dynamics.target_rates_e,
    dynamics.joint_rates_e,
    dynamics._axpy,
    dynamics.rk4_step_e,
    dynamics.integrate_frame_e,
    geometry.relative_v1_e,
    geometry.spherical_e,
    geometry.rho_e,
    camera.camera_from_v1_e,
    camera.project_e,
    camera.in_view,
    camera.measure_e,
    task.observation_e,
    task.centre_error,
    task.reward_terms_e,
    task.end_code_e,
    core._state,
    core._store_state,
    core._advance_rows,
    core._mount,
    core._view_rows,
    core._sense_rows,
    core._step_rows,
    core._finish_rows,
)
for _fn in _JITABLE:
    register_jitable(_fn)


@register_jitable(inline="always")
def _batch_status(U, s):
    """0: the batch may step; -1: a NaN/inf action; -2: an angle (chi, gamma, phi or the
    target heading) beyond :data:`ANGLE_LIMIT` or NaN. Nothing moves in either error case."""
    big = 0.0
    for i in range(s.shape[1]):
        if not (np.isfinite(U[i, 0]) and np.isfinite(U[i, 1])):
            return -1
        a = max(
            max(abs(s[dynamics.CHI, i]), abs(s[dynamics.GAMMA, i])),
            max(abs(s[dynamics.PHI, i]), abs(s[dynamics.TH, i])),
        )
        big = max(big, a)
    return 0 if big <= ANGLE_LIMIT else -2


def _source_hash():
    h = hashlib.sha256()
    for m in (*_MODULES, __import__(__name__, fromlist=["_"])):
        with open(m.__file__, "rb") as fh:
            h.update(fh.read())
    return int(h.hexdigest()[:15], 16)


def _drivers(stamp):
    # ``stamp`` sits in each driver's closure, which numba hashes into its cache key.
    NEED = core.NEED
    _step_rows, _sense_rows, _view_rows = core._step_rows, core._sense_rows, core._view_rows
    _advance_rows, _finish_rows = core._advance_rows, core._finish_rows
    P_SUB = core.P_SUB

    @numba.njit(cache=True, error_model="numpy")
    def step_all(U, s, fs, ints, buf, noise, obs, P, s_rows, fs_rows, ints_rows, U_rows):
        # -1: a NaN/inf action; -2: an angle beyond ANGLE_LIMIT (nothing moved in either case).
        # ``*_rows``: tuples of the rows of s, fs, ints and of a (2, N) scratch for the actions,
        # separate arrays to LLVM, so that the integration loop vectorises (SIMD over the envs)
        n = s.shape[1]
        status = _batch_status(U, s)
        if status != 0:
            return status + 0 * stamp
        ua, ub = U_rows
        for i in range(n):
            ua[i] = U[i, 0]
            ub[i] = U[i, 1]
        sub = int(P[P_SUB])
        # the literal 1 lets LLVM drop the substep loop, which the vectoriser needs
        if sub == 1:
            for i in range(n):
                _advance_rows(i, U_rows, s_rows, fs_rows, ints_rows, P, 1)
        else:
            for i in range(n):
                _advance_rows(i, U_rows, s_rows, fs_rows, ints_rows, P, sub)
        need = 0
        for i in range(n):
            _finish_rows(i, i, s, fs, ints, buf, noise, obs, P)
            need += ints[NEED, i]
        return need

    @numba.njit(cache=True, error_model="numpy")
    def step_all_scalar(U, s, fs, ints, buf, noise, obs, P):
        # small batches: one env at a time (fewer arguments to unbox per call); same numbers
        n = s.shape[1]
        status = _batch_status(U, s)
        if status != 0:
            return status + 0 * stamp
        UT = U.T
        need = 0
        for i in range(n):
            _step_rows(i, i, UT, s, fs, ints, buf, noise, obs, P)
            need += ints[NEED, i]
        return need

    @numba.njit(cache=True, parallel=True, error_model="numpy")
    def step_all_parallel(U, s, fs, ints, buf, noise, obs, P, s_rows, fs_rows, ints_rows, U_rows):
        n = s.shape[1]
        status = _batch_status(U, s)
        if status != 0:
            return status + 0 * stamp
        UT = U.T
        need = 0
        for i in numba.prange(n):
            _step_rows(i, i, UT, s, fs, ints, buf, noise, obs, P)
            need += ints[NEED, i]
        return need

    @numba.njit(cache=True, error_model="numpy")
    def sense_rows(rows, reset, s, fs, ints, buf, noise, obs, P):
        for j in range(rows.shape[0] + 0 * stamp):
            _sense_rows(rows[j], rows[j], reset, s, fs, ints, buf, noise, obs, P)

    @numba.njit(cache=True, error_model="numpy")
    def view_rows(rows, s, P):
        out = np.empty(rows.shape[0] + 0 * stamp, dtype=np.bool_)
        for j in range(rows.shape[0]):
            out[j] = _view_rows(rows[j], s, P)
        return out

    spawn_words = numba.njit(cache=True)(core._spawn_words)
    return step_all, step_all_scalar, step_all_parallel, sense_rows, view_rows, spawn_words


PARALLEL_MIN_ENVS = 1024
"""With ``UAVTRACK_THREADS=k`` (k > 1), batches of at least this many envs step on k of
numba's threads (``prange``); each env's arithmetic is the same, so results do not
change. Off by default: on a shared 2-core machine the threads measured slower."""
SIMD_MIN_ENVS = 32
"""Batches of at least this many envs step through the SIMD driver (below, one env at a time)."""
_step_all, _step_all_scalar, _step_all_parallel, _sense_rows_drv, _view_rows_drv, _spawn_words = _drivers(
    _source_hash()
)


def _threads():
    env = os.environ.get("UAVTRACK_THREADS", "")
    return int(env) if env.strip() else 1


def _step_for(n):
    """The step driver for a batch of ``n`` envs: threaded (see :data:`PARALLEL_MIN_ENVS`), SIMD
    (:data:`SIMD_MIN_ENVS`) or one env at a time; all give the same numbers."""
    k = _threads()
    if n >= PARALLEL_MIN_ENVS and k > 1:
        numba.set_num_threads(min(k, numba.config.NUMBA_NUM_THREADS))
        return _step_all_parallel
    return _step_all if n >= SIMD_MIN_ENVS else _step_all_scalar


class Kernels:
    """The compiled back end (same interface as :class:`uavtrack_env.core._NumpyKernels`)."""

    name = "numba"
    step_all = staticmethod(_step_all_scalar)
    step_for = staticmethod(_step_for)
    sense_rows = staticmethod(_sense_rows_drv)
    view_rows = staticmethod(_view_rows_drv)
    spawn_words = staticmethod(_spawn_words)

    @staticmethod
    def bind(args):
        """The arguments of :func:`step_for`'s driver: ``args``, and for the SIMD and threaded
        drivers the rows of s, fs, ints and a (2, N) scratch for the actions."""
        s, fs, ints = args[0], args[1], args[2]
        if _step_for(s.shape[1]) is _step_all_scalar:
            return args
        scratch = np.zeros((2, s.shape[1]))
        return (*args, tuple(s), tuple(fs), tuple(ints), tuple(scratch))
