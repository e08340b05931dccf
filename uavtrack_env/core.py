"""The batched simulation shared by every front end: :class:`BatchCore` and the back-end choice.

:class:`~uavtrack_env.env.UAVTrackEnv` is a core of N = 1; the Gymnasium vector env and
the SB3 VecEnv are cores of N. The step itself is :mod:`uavtrack_env.step` (the
composition of the physics kernels); the arrays it works on are named in
:mod:`uavtrack_env.state`; the per-episode random streams come from
:mod:`uavtrack_env.seeding`. The core owns the arrays, the random generators and the
draws (initial states at reset, the target model's segment when one ends, a noise block
every :data:`~uavtrack_env.seeding.NOISE_BLOCK` frames), which stay in Python. The target
model is an entry of :data:`uavtrack_env.targets.MODELS`, picked by ``TargetParams.model``.

Two back ends run the same step: numba (the compiled :mod:`uavtrack_env._numba`) when it
is installed, numpy otherwise or with the environment variable ``UAVTRACK_NO_NUMBA=1``;
both give the same numbers (to rounding, tested).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from . import dynamics, scenarios, seeding, step, targets, task, wind
from .dynamics import TN, TV
from .params import EnvConfig
from .seeding import NOISE_BLOCK
from .state import FLOAT_COLUMNS, INT_COLUMNS, REWARD_ROWS, F, I, parameter_vector

_MAX_RESAMPLE = 100
_STATE_NAMES = ("p_n", "p_e", "p_d", "chi", "gamma", "phi", "V_g", "t_n", "t_e", "t_d", "h", "v")  # dynamics' order


def as_actions(actions: Any, n: int, single: bool = False) -> np.ndarray:  # any input: validated here
    """The actions as a C-contiguous float64 array (n, 2), or ValueError on a wrong type or shape.

    ``single``: ``actions`` is one env's action, shape (2,) (returned as (1, 2)). NaN/inf are
    rejected, and finite values clipped to the bounds (Gymnasium Box convention, as
    ``ClipAction`` does), by the step itself.
    """
    a = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
    if a.dtype.kind not in "iuf":  # no bools, complex numbers, strings or objects (numpy would convert them)
        raise ValueError(f"action must be real numbers (phi_c, gamma_dot), got {actions!r} (dtype {a.dtype})")
    a = np.ascontiguousarray(a, dtype=np.float64)
    want = (2,) if single else (n, 2)
    if a.shape != want:
        raise ValueError(f"action must have shape {want}, got {np.shape(actions)}")
    return a.reshape(1, 2) if single else a


class Backend(Protocol):
    """A step back end, a class (:class:`_NumpyKernels`, :class:`uavtrack_env._numba.Kernels`): its
    ``name``, the step of every env, the sensing and the in-view test of some, the compiled
    SeedSequence hash (or None). Read-only members: a class object matches it."""

    @property
    def name(self) -> str: ...
    @property
    def step_all(self) -> Callable[..., int]: ...
    @property
    def sense_rows(self) -> Callable[..., None]: ...
    @property
    def view_rows(self) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]: ...
    @property
    def spawn_words(self) -> Callable[[int, np.ndarray], np.ndarray] | None: ...


class _NumpyKernels:
    """The numpy back end: :mod:`uavtrack_env.step` on all envs at once."""

    name = "numpy"
    step_all = staticmethod(step.step_numpy)
    sense_rows = staticmethod(step.sense_numpy)
    view_rows = staticmethod(step.view_numpy)
    spawn_words = None


def _numba_disabled() -> bool:
    return os.environ.get("UAVTRACK_NO_NUMBA", "").strip().lower() not in ("", "0", "false", "no")


def backend(name: str | None = None) -> Backend:
    """The step back end: ``"numba"`` (compiled), ``"numpy"`` or None (numba if available).

    ``UAVTRACK_NO_NUMBA=1`` (or ``true``/``yes``) in the environment makes None mean numpy.
    """
    if name is None:
        if _numba_disabled():
            return _NumpyKernels
        try:
            from . import _numba  # lazy: numba is the optional fast extra
        except ImportError:
            return _NumpyKernels
        return _numba.Kernels
    if name == "numpy":
        return _NumpyKernels
    if name == "numba":
        from . import _numba  # lazy: numba is the optional fast extra (ImportError if it is missing)

        return _numba.Kernels
    raise ValueError(f"backend = {name!r} must be 'numba', 'numpy' or None")


class BatchCore:
    """State and step of N environments (see the module docstring).

    Parameters
    ----------
    config : EnvConfig
    n : int
        Number of environments.
    backend_name : {"numba", "numpy", None}
        The step implementation (None: numba when installed, see :func:`backend`).
    """

    def __init__(self, config: EnvConfig, n: int, backend_name: str | None = None) -> None:
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
        if int(n) != n or n < 1:
            raise ValueError(f"num_envs = {n!r} must be an integer >= 1")
        self.config = config
        self.n = n = int(n)
        self.dt = config.camera.dt
        self._kern = backend(backend_name)
        self.target_model = targets.get(config.target.model)  # uavtrack_env.targets: how the target moves
        self.target_data: list = [None] * n  # the model's per-env data (its new_data at each reset)
        self.P = parameter_vector(config)
        # component-first storage (uavtrack_env.state); (N, ...) views below
        self.sT = np.zeros((dynamics.N_STATE, n))
        self.fsT = np.zeros((len(FLOAT_COLUMNS), n))
        self.intsT = np.zeros((len(INT_COLUMNS), n), dtype=np.int64)
        self.buf = np.zeros((int(config.sensor.delay_frames) + 1, 5, n))  # delayed (z_x, z_y, detected, fix)
        self.has_wind = config.wind.enabled
        # standard normal x, y; uniform; with wind the five gust normals of uavtrack_env.wind
        self.noise = np.zeros((n, NOISE_BLOCK, 3 + wind.GUST_STATES * self.has_wind))
        self.obsT = np.zeros((task.OBS_ROWS, n), dtype=np.float32)  # every entry; front ends show obs_dim
        self.obs_dim = len(task.obs_names(config))
        self._rngs: list[tuple[np.random.Generator, ...] | None] = [None] * n  # seeding.STREAMS per env
        self._words = np.zeros((len(seeding.STREAMS), 8), dtype=np.int64)
        self._argt = (self.sT, self.fsT, self.intsT, self.buf, self.noise, self.obsT, self.P)  # the step's arrays

    s = property(lambda self: self.sT.T, doc="Joint truth state (N, 12) (a view).")
    obs = property(lambda self: self.obsT[: self.obs_dim].T, doc="Observations (N, obs_dim) float32 (a view).")
    backend_name = property(lambda self: self._kern.name, doc="The back end in use: 'numba' or 'numpy'.")

    def _args(self):
        return self._argt

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_kern"] = self._kern.name
        del state["_argt"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state["_kern"] = backend(state["_kern"])
        self.__dict__.update(state)
        self._argt = (self.sT, self.fsT, self.intsT, self.buf, self.noise, self.obsT, self.P)

    # ------------------------------------------------------------------ reset
    def reset_envs(self, idx: Iterable[int], episode_seeds: Iterable[int]) -> None:
        """Start new episodes in envs ``idx`` (sequence of ints) from ``episode_seeds``."""
        idx = [int(i) for i in idx]
        spawn = self._kern.spawn_words
        for i, seed in zip(idx, episode_seeds, strict=True):
            seed = int(seed)
            gens = self._rngs[i]
            if spawn is not None and 0 <= seed < 2**63 and gens is not None:
                # compiled SeedSequence hash, reusing the env's generator objects (same streams)
                seeding.set_streams(gens, spawn(seed, self._words))
            else:
                self._rngs[i] = seeding.spawn_streams(seed)
        rows = np.asarray(idx, dtype=np.int64)
        # initial states, each redrawn from its own geometry stream until the target is in view
        pending = idx
        for _ in range(_MAX_RESAMPLE):
            for i in pending:
                self.sT[:, i] = scenarios.initial_state(self.config, self._streams(i)[0])
            ok = self._kern.view_rows(np.asarray(pending, dtype=np.int64), self.sT, self.P)
            pending = [i for i, v in zip(pending, ok, strict=True) if not v]
            if not pending:
                break
        else:
            hint = (
                "the paper_* start fields put the target outside the image"
                if self.config.scenario.kind == "paper"
                else "reduce ScenarioParams.eta0_max_deg or the altitude/range ratio"
            )
            raise ValueError(
                f"the scenario parameters never start with the target in view ({_MAX_RESAMPLE} draws): {hint}"
            )
        self.fsT[:, rows] = 0.0
        self.intsT[:, rows] = 0
        model = self.target_model
        for i in idx:
            if model.new_data is not None:
                self.target_data[i] = model.new_data(self.config.target, self._streams(i)[1])
            self._set_segment(i, model.first)
            if self.has_wind:
                self._start_wind(i)
            self._refill_noise(i)
        if self.has_wind:
            step.wind_rows(rows, self.fsT, self.P)
        self._kern.sense_rows(rows, True, *self._argt)

    def _streams(self, i: int) -> tuple[np.random.Generator, ...]:
        """Env ``i``'s :data:`~uavtrack_env.seeding.STREAMS` (made at its first reset)."""
        gens = self._rngs[i]
        assert gens is not None, f"env {i} was never reset"
        return gens

    def _start_wind(self, i):
        """The steady wind and the stationary gust states of env ``i``'s episode, from its wind stream."""
        rng, w = self._rngs[i][3], self.config.wind
        self.fsT[F.WS_N, i], self.fsT[F.WS_E, i], self.fsT[F.WDIR_C, i], self.fsT[F.WDIR_S, i] = wind.steady_draw(
            rng, w
        )
        self.fsT[F.GUST0 : F.GUST4 + 1, i] = wind.stationary_states(rng, w, self.config.aircraft.V_g)

    def _set_segment(self, i, draw):
        """The target inputs of env ``i`` for its next segment, from the model's ``draw`` (first or next)."""
        x = self.sT[TN : TV + 1, i]  # (t_n, t_e, t_d, heading, speed): targets.HEADING, targets.SPEED
        frames, omega, v_c = draw(self._rngs[i][1], self.config.target, 1.0 / self.dt, x, self.target_data[i])
        self.fsT[F.W0, i], self.fsT[F.W1, i] = omega, v_c
        self.intsT[I.SEG, i] = frames

    def _refill_noise(self, i):
        rng = self._rngs[i][2]
        self.noise[i, :, 0:2] = rng.standard_normal((NOISE_BLOCK, 2))
        self.noise[i, :, 2] = rng.random(NOISE_BLOCK)
        if self.has_wind:
            self.noise[i, :, 3:] = self._rngs[i][3].standard_normal((NOISE_BLOCK, wind.GUST_STATES))
        self.intsT[I.CURSOR, i] = 0

    # ------------------------------------------------------------------ step
    def advance(self, actions: np.ndarray) -> None:
        """Advance every env one frame; ``actions`` a C-contiguous float64 array (N, 2).

        Finite values are clipped to the bounds; NaN/inf raises ValueError (and nothing
        moves). Results are left in :attr:`obsT`, :attr:`fsT` and :attr:`intsT`. A state
        that is not finite after the step raises FloatingPointError naming the env and its
        state (a guard: :class:`~uavtrack_env.params.EnvConfig` only accepts step sizes
        that integrate stably); the step itself checks it (:data:`uavtrack_env.step.NOT_FINITE`),
        in the same compiled call on the numba back end.
        """
        need = self._kern.step_all(actions, *self._argt)
        if need == step.BAD_ACTION:  # the step found the NaN/inf; name the first rows only (4,096 envs: 49 kB)
            bad = np.flatnonzero(~np.isfinite(actions).all(axis=1))
            rows = ", ".join(f"env {i}: {actions[i].tolist()}" for i in bad[:3]) + (", ..." if bad.size > 3 else "")
            raise ValueError(f"action must be finite: {bad.size} of {len(actions)} envs got NaN/inf ({rows})")
        if need == step.NOT_FINITE:
            self._non_finite()
        if need:
            # the next frame needs draws: a manoeuvre segment or a noise block
            ints, nxt = self.intsT, self.target_model.next
            for i in np.flatnonzero(ints[I.NEED]):
                if nxt is not None and ints[I.SEG, i] <= 0:
                    self._set_segment(i, nxt)
                if ints[I.CURSOR, i] >= NOISE_BLOCK:
                    self._refill_noise(i)

    def _non_finite(self):
        """Raise FloatingPointError naming the first env whose state is not finite (never returned)."""
        i = int(np.flatnonzero(~np.isfinite(self.sT).all(axis=0))[0])
        state = ", ".join(f"{k}={v:.6g}" for k, v in zip(_STATE_NAMES, self.sT[:, i], strict=True))
        raise FloatingPointError(
            f"env {i} of {self.n}: the simulated state is not finite after the step ({state}); "
            "the configuration passed validation, so please report it with its parameters"
        )

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """Advance every env one frame with ``actions`` (N, 2) (validated and clipped).

        Returns (obs, reward, terminated, truncated, end_code, terms) with ``terms`` the
        reward terms in the order of :data:`uavtrack_env.state.REWARD_TERMS`. ``obs`` is
        the core's own buffer.
        """
        self.advance(as_actions(actions, self.n))
        code = self.intsT[I.CODE].copy()
        terminated, truncated = task.end_flags(code)
        terms = tuple(self.fsT[r].copy() for r in REWARD_ROWS)
        return self.obs, self.fsT[F.REWARD].copy(), terminated, truncated, code, terms
