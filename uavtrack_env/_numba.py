"""The compiled back end: numba applied to the very functions the numpy back end runs.

Nothing here restates an equation or a step. The elementwise kernels of :mod:`frames`,
:mod:`dynamics`, :mod:`geometry`, :mod:`camera`, :mod:`task` and the step composition of
:mod:`uavtrack_env.step` are registered with :func:`numba.extending.register_jitable`
(the Python functions stay as they are; compiled callers get compiled copies); the
drivers below loop over the envs, calling the composition with one env index. The
SeedSequence hash of :mod:`uavtrack_env.seeding` is compiled too.

Importing this module raises ImportError when numba is missing; :func:`uavtrack_env.core.backend`
then falls back to numpy. Compiled code is cached on disk, in a user cache directory
(:func:`uavtrack_env.cache.numba_cache_dir`, not numba's default ``__pycache__`` inside the
installed package); the cache key includes a hash of the sources compiled here, so an edit to any
of them recompiles. The first use compiles for about 5-10 s (2-core machine); later processes load
the cache.

This module changes no process-wide setting (no LLVM options, no thread count, no environment
variable, no numba config): the cache directory is given to its own functions only.
"""

from __future__ import annotations

import hashlib
from types import FunctionType

import numba
import numpy as np
from numba import types
from numba.core import caching
from numba.extending import overload, register_jitable

from . import _ops, camera, dynamics, frames, geolocation, geometry, seeding, state, step, task, wind
from .cache import numba_cache_dir
from .state import I

_MODULES = (_ops, frames, dynamics, geometry, camera, geolocation, task, state, seeding, step, wind)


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
    frames.R_v_v1_e,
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
    geolocation.tmatvec_e,
    geolocation.ned_from_camera_e,
    geolocation.geolocate_e,
    wind.gust_step_e,
    wind.gusts_e,
    wind.total_e,
    wind.ground_velocity_e,
    task.observation_e,
    task.wind_obs_row,
    task.centre_error,
    task.reward_terms_e,
    task.end_code_e,
    step.state_of,
    step.store_state,
    step.mount_of,
    step.view_rows,
    step.wind_rows,
    step.gust_rows,
    step.sense_rows,
    step.step_rows,
)
for _fn in _JITABLE:
    register_jitable(_fn)


class _UserCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba's user-provided-directory locator, with :func:`~uavtrack_env.cache.numba_cache_dir` as the
    directory (numba reads its ``NUMBA_CACHE_DIR`` once, at import; this one is ours alone)."""

    def __init__(self, py_func: FunctionType, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(numba_cache_dir() / self.get_suitable_cache_subpath(py_file))

    def get_cache_path(self) -> str:
        return self._cache_path


class _CacheImpl(caching.CompileResultCacheImpl):
    # ours only; no fallback into the package's __pycache__ (an unwritable directory: no cache)
    _locator_classes = [_UserCacheLocator]


class _FunctionCache(caching.FunctionCache):
    _impl_class = _CacheImpl


def _cached(dispatcher):
    """``dispatcher`` (not yet compiled) caching to the user cache directory: what ``cache=True``
    (``Dispatcher.enable_caching``) does, with our locator; without a writable directory, no cache."""
    try:
        dispatcher._cache = _FunctionCache(dispatcher.py_func)
    except RuntimeError:  # no locator: the directory cannot be created or written
        pass
    return dispatcher


def _source_hash():
    h = hashlib.sha256()
    for m in (*_MODULES, __import__(__name__, fromlist=["_"])):
        path = m.__file__
        assert path is not None  # a source module
        with open(path, "rb") as fh:
            h.update(fh.read())
    return int(h.hexdigest()[:15], 16)


def _drivers(stamp):
    # ``stamp`` sits in each driver's closure, which numba hashes into its cache key.
    NEED = I.NEED
    BAD_ACTION, NOT_FINITE = step.BAD_ACTION, step.NOT_FINITE
    step_rows, sense_rows, view_rows = step.step_rows, step.sense_rows, step.view_rows

    @_cached
    @numba.njit(error_model="numpy")
    def step_all(
        U: np.ndarray,
        s: np.ndarray,
        fs: np.ndarray,
        ints: np.ndarray,
        buf: np.ndarray,
        noise: np.ndarray,
        obs: np.ndarray,
        prm: np.ndarray,
    ) -> int:
        # BAD_ACTION: a NaN/inf action (nothing moved); NOT_FINITE: a state is not finite after
        # the step; else the number of envs whose next frame needs draws
        n = s.shape[1]
        for i in range(n):
            if not (np.isfinite(U[i, 0]) and np.isfinite(U[i, 1])):
                return BAD_ACTION + 0 * stamp
        UT = U.T
        need = 0
        bad = 0.0
        for i in range(n):
            step_rows(i, i, UT, s, fs, ints, buf, noise, obs, prm)
            need += ints[NEED, i]
            for k in range(s.shape[0]):
                bad += s[k, i] - s[k, i]  # 0 for a finite entry, NaN for NaN or +-inf
        return need if bad == 0.0 else NOT_FINITE

    @_cached
    @numba.njit(error_model="numpy")
    def sense_all(
        rows: np.ndarray,
        reset: bool,
        s: np.ndarray,
        fs: np.ndarray,
        ints: np.ndarray,
        buf: np.ndarray,
        noise: np.ndarray,
        obs: np.ndarray,
        prm: np.ndarray,
    ) -> None:
        for j in range(rows.shape[0] + 0 * stamp):
            sense_rows(rows[j], rows[j], reset, s, fs, ints, buf, noise, obs, prm)

    @_cached
    @numba.njit(error_model="numpy")
    def view_all(rows: np.ndarray, s: np.ndarray, prm: np.ndarray) -> np.ndarray:
        out = np.empty(rows.shape[0] + 0 * stamp, dtype=np.bool_)
        for j in range(rows.shape[0]):
            out[j] = view_rows(rows[j], s, prm)
        return out

    spawn_words = _cached(numba.njit(seeding.spawn_words))
    return step_all, sense_all, view_all, spawn_words


_step_all, _sense_all, _view_all, _spawn_words = _drivers(_source_hash())


class Kernels:
    """The compiled back end (same interface as :class:`uavtrack_env.core._NumpyKernels`)."""

    name = "numba"
    step_all = staticmethod(_step_all)
    sense_rows = staticmethod(_sense_all)
    view_rows = staticmethod(_view_all)
    spawn_words = staticmethod(_spawn_words)
