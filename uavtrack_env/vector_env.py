"""UAVTrackVectorEnv: N UAV tracking environments stepped at once as arrays.

The same :class:`~uavtrack_env.core.BatchCore` as :class:`~uavtrack_env.env.UAVTrackEnv`
(which is this core with N = 1), so physics, camera, sensor models, reward and episode
end are the same functions. Env ``i`` of ``reset(seed=s)`` is the single env reset with
``seed=s + i`` (as Gymnasium's ``SyncVectorEnv``), and every later episode of env ``i``
draws its seed from env ``i``'s own ``np_random``, as the single env's ``reset()`` does:
for the same seeds and actions, observations, rewards, terminations, truncations and
infos equal those of N independent single envs.
"""

from __future__ import annotations

from typing import Any, TypeGuard

import numpy as np
import numpy.typing as npt
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import state
from .core import BatchCore, as_actions
from .frontend import (
    END_REASON_ARRAY,
    CameraConstants,
    action_space,
    build_config,
    episode_seeds,
    observation_space,
)
from .params import EnvConfig
from .state import REWARD_TERMS, F, I
from .task import end_flags


def _autoreset_mode(mode) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        if mode == AutoresetMode.DISABLED:
            raise ValueError("autoreset_mode = AutoresetMode.DISABLED is not supported; use NEXT_STEP or SAME_STEP")
        return mode
    for m in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        if isinstance(mode, str) and mode.replace("_", "").lower() in (
            m.value.lower(),
            m.name.replace("_", "").lower(),
        ):
            return m
    raise ValueError(f"autoreset_mode = {mode!r} must be AutoresetMode.NEXT_STEP or AutoresetMode.SAME_STEP")


def _is_seed(v: object) -> TypeGuard[int | np.integer]:
    """A seed Gymnasium accepts: a non-negative integer (not a bool)."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and bool(v >= 0)


class UAVTrackVectorEnv(CameraConstants, VectorEnv):
    """N :class:`~uavtrack_env.env.UAVTrackEnv` at once (observation, action, reward,
    episode end and info as documented there).

    Parameters
    ----------
    num_envs : int
    render_mode : None
        Rendering is per single env; the vector env does not render.
    config, preset, **overrides
        As :class:`~uavtrack_env.env.UAVTrackEnv`. ``max_episode_steps`` (given to
        ``gymnasium.make_vec``; the registered ids have none: the config sets the length) caps the episode
        like Gymnasium's ``TimeLimit`` wrapper on a single env: ``time_limit_s`` becomes
        ``min(time_limit_s, max_episode_steps * frame_dt)`` (a cap never lengthens an episode).
    autoreset_mode : AutoresetMode or str
        ``NEXT_STEP`` (Gymnasium's default: the step after an episode's end resets that
        env and returns its first observation, reward 0) or ``SAME_STEP`` (the ending step
        returns the next episode's first observation, with the last one in
        ``infos["final_obs"]`` and its info in ``infos["final_info"]``).
    backend : {"numba", "numpy", None}
        The core's step implementation (None: numba when installed and not disabled by
        ``UAVTRACK_NO_NUMBA=1``).

    Infos are Gymnasium vector infos: each key of the single env's info, at every step and
    reset, holds an array with a leading env axis and ``"_key"`` masks which envs carry it
    (all of them, except the envs a ``reset_mask`` leaves out). ``end_reason`` is an object
    array of strings ("" where the episode runs); ``reward_terms`` are zeros for an env that
    was just reset.
    """

    metadata = {"render_modes": [], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        preset: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        backend: str | None = None,
        max_episode_steps: int | None = None,
        **overrides: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError(
                f"render_mode = {render_mode!r}: UAVTrackVectorEnv does not render; use None "
                "(render a single UAVTrackEnv instead)"
            )
        if max_episode_steps is not None:
            base = build_config(preset, config, overrides)
            if int(max_episode_steps) < base.frame_steps:  # the TimeLimit wrapper's cut, as the env's own limit
                base = base.replace(task=base.task.replace(time_limit_s=int(max_episode_steps) * base.camera.dt))
            config, preset, overrides = base, None, {}
        self.config = build_config(preset, config, overrides)
        self.core = BatchCore(self.config, num_envs, backend)
        self.num_envs = self.core.n
        self.render_mode = None
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {
            **self.metadata,
            "render_fps": int(round(self.config.camera.frame_rate)),
            "autoreset_mode": self.autoreset_mode,
        }
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = action_space(self.config)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.env_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every env (or those in ``options["reset_mask"]``); env ``i`` gets ``seed + i``.

        ``seed``: a non-negative int, None, or a list of num_envs ints/None (ValueError
        otherwise, e.g. ``1.5``). The first reset must reset every env: a ``reset_mask``
        that leaves a never-reset env out raises ValueError.
        """
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif _is_seed(seed):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, (list, tuple, np.ndarray)) and all(v is None or _is_seed(v) for v in seed):
            seeds = [None if v is None else int(v) for v in seed]
            if len(seeds) != n:
                raise ValueError(f"seed must be an int, None or a list of num_envs={n} seeds, got {len(seeds)}")
        else:
            raise ValueError(f"seed = {seed!r} must be a non-negative integer, None, or a list of num_envs={n} of them")
        mask = np.ones(n, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},), got {mask!r}")
            never = [int(i) for i in np.flatnonzero(~mask) if self.env_rngs[i] is None]
            if never:
                raise ValueError(
                    f"options['reset_mask'] leaves envs {never} unreset, but they were never reset: "
                    "the first reset must reset every env"
                )
        idx = np.flatnonzero(mask)
        for i in idx:
            if seeds[i] is not None or self.env_rngs[i] is None:
                # env i's own np_random, as gymnasium.Env.reset(seed=...) makes it
                self.env_rngs[i], _ = seeding.np_random(seeds[i])
        self._reset_envs(idx)
        self._autoreset[idx] = False
        self._started = True
        infos = self._infos(stepped=False, mask=mask)
        return self.core.obs.copy(), infos

    def _reset_envs(self, idx):
        self.core.reset_envs(idx, episode_seeds(self.env_rngs, idx))

    # ------------------------------------------------------------------ step
    def step(self, actions: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        c = self.core
        c.advance(as_actions(actions, self.num_envs))
        code = c.intsT[I.CODE].copy()
        done = code > 0
        rewards = c.fsT[F.REWARD].copy()
        terminations, truncations = end_flags(code)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            restart = np.flatnonzero(self._autoreset)
            if len(restart):
                # envs that ended last step start a new episode instead (Gymnasium NEXT_STEP)
                self._reset_envs(restart)
                rewards[restart] = 0.0
                terminations[restart] = False
                truncations[restart] = False
            infos = self._infos(stepped=True)
            if len(restart):
                self._unmark_stepped(infos, restart)
            self._autoreset = terminations | truncations
            return c.obs.copy(), rewards, terminations, truncations, infos
        # SAME_STEP: the ending step returns the next episode's first observation
        ended = np.flatnonzero(done)
        if len(ended):
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in ended:
                final_obs[i] = c.obs[i].copy()
            final_info = self._infos(stepped=True, mask=done)
            self._reset_envs(ended)
        infos = self._infos(stepped=True)
        if len(ended):
            self._unmark_stepped(infos, ended)
            infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
            infos["final_info"], infos["_final_info"] = final_info, done.copy()
        return c.obs.copy(), rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ infos
    def _infos(self, stepped, mask=None):
        """Vector infos of the current state (all envs; ``mask`` the envs that carry them): every key
        of the single env's info, ``end_reason`` from each env's end code ("" while it runs)."""
        c = self.core
        n = self.num_envs
        full = mask is None
        mask = np.ones(n, dtype=bool) if full else mask
        info = state.info_batch(c, stepped)
        terms_now = info.pop("reward_terms")
        out = {}
        for k, v in info.items():
            if not full:
                v = np.where(mask.reshape((n,) + (1,) * (v.ndim - 1)), v, np.zeros_like(v))
            out[k], out["_" + k] = v, mask.copy()
        terms = {}
        for k, v in terms_now.items():
            terms[k] = v if full else np.where(mask, v, 0.0)
            terms["_" + k] = mask.copy()
        out["reward_terms"], out["_reward_terms"] = terms, mask.copy()
        reasons = END_REASON_ARRAY[c.intsT[I.CODE]]
        if not full:
            reasons[~mask] = None  # as SyncVectorEnv leaves the entries of envs without an info
        out["end_reason"], out["_end_reason"] = reasons, mask.copy()
        return out

    @staticmethod
    def _unmark_stepped(infos, rows):
        """Envs ``rows`` were just reset: their info is a reset info (reward terms zero, end_reason "")."""
        rt = infos["reward_terms"]
        for k in REWARD_TERMS:
            rt[k][rows] = 0.0

    def close_extras(self, **kwargs: Any) -> None:
        pass
