"""The compiled back end: numba applied to the very physics functions numpy runs.

Nothing here restates an equation. The elementwise kernels of :mod:`dynamics`,
:mod:`geometry`, :mod:`camera`, :mod:`task`, :mod:`frames` and the step composition of
:mod:`core` are registered with :func:`numba.extending.register_jitable` (the Python
functions stay as they are; compiled callers get compiled copies), and the drivers
below loop over the envs, calling the composition with one env index (``step_all``,
its threaded twin, ``sense_rows``, ``view_rows``), plus ``spawn_words``, numpy's
SeedSequence hash compiled (:func:`uavtrack_env.core._spawn_words`).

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

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import types  # noqa: E402
from numba.extending import overload, register_jitable  # noqa: E402

from . import _ops, camera, core, dynamics, frames, geometry, task  # noqa: E402

_MODULES = (_ops, frames, dynamics, geometry, camera, task, core)


@overload(_ops.where)
def _where_scalar(cond, a, b):
    if isinstance(cond, types.Boolean):
        return lambda cond, a, b: a if cond else b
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
    core._mount,
    core._view_rows,
    core._sense_rows,
    core._step_rows,
)
for _fn in _JITABLE:
    register_jitable(_fn)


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

    @numba.njit(cache=True, error_model="numpy")
    def step_all(U, s, fs, ints, buf, noise, obs, P):
        n = s.shape[1]
        for i in range(n):
            if not (np.isfinite(U[i, 0]) and np.isfinite(U[i, 1])):
                return -1 - 0 * stamp
        need = 0
        for i in range(n):
            _step_rows(i, i, U, s, fs, ints, buf, noise, obs, P)
            need += ints[NEED, i]
        return need

    @numba.njit(cache=True, parallel=True, error_model="numpy")
    def step_all_parallel(U, s, fs, ints, buf, noise, obs, P):
        n = s.shape[1]
        for i in range(n):
            if not (np.isfinite(U[i, 0]) and np.isfinite(U[i, 1])):
                return -1 - 0 * stamp
        need = 0
        for i in numba.prange(n):
            _step_rows(i, i, U, s, fs, ints, buf, noise, obs, P)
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
    return step_all, step_all_parallel, sense_rows, view_rows, spawn_words


PARALLEL_MIN_ENVS = 1024
"""With ``UAVTRACK_THREADS=k`` (k > 1), batches of at least this many envs step on k of
numba's threads (``prange``); each env's arithmetic is the same, so results do not
change. Off by default: on a shared 2-core machine the threads measured slower."""
_step_all, _step_all_parallel, _sense_rows_drv, _view_rows_drv, _spawn_words = _drivers(_source_hash())


def _threads():
    env = os.environ.get("UAVTRACK_THREADS", "")
    return int(env) if env.strip() else 1


def _step_for(n):
    """The step driver for a batch of ``n`` envs: threaded (see :data:`PARALLEL_MIN_ENVS`) or not."""
    k = _threads()
    if n >= PARALLEL_MIN_ENVS and k > 1:
        numba.set_num_threads(min(k, numba.config.NUMBA_NUM_THREADS))
        return _step_all_parallel
    return _step_all


class Kernels:
    """The compiled back end (same interface as :class:`uavtrack_env.core._NumpyKernels`)."""

    name = "numba"
    step_all = staticmethod(_step_all)
    step_for = staticmethod(_step_for)
    sense_rows = staticmethod(_sense_rows_drv)
    view_rows = staticmethod(_view_rows_drv)
    spawn_words = staticmethod(_spawn_words)
