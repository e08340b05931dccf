"""stable-baselines3 on the batched core: :class:`UAVTrackSB3VecEnv` and :func:`make_sb3_vec_env`.

SB3 trains on a ``VecEnv``; its ``DummyVecEnv`` steps N single envs in a Python loop.
:class:`UAVTrackSB3VecEnv` is that same interface on one
:class:`~uavtrack_env.core.BatchCore` of N envs (the physics of the single env, stepped
as arrays), with SB3's conventions:

* same-step reset: an env whose episode ends is reset inside ``step_wait``; its last
  observation is in ``infos[i]["terminal_observation"]``;
* ``infos[i]["TimeLimit.truncated"]`` is True when the episode was cut by the time
  limit (not terminated), False otherwise, on every step (as ``DummyVecEnv``);
* ``seed(s)`` gives env ``i`` the seed ``s + i`` at the next ``reset()``, like
  ``DummyVecEnv`` of single envs, which it then equals step for step;
* ``get_attr("config")`` (and ``camera_f``, ``camera_M``, ``camera_az``, ``camera_el``,
  ``frame_dt``, ``observation_space``, ``action_space``) answer per env.

Actions are in physical units (``action_space``: phi^c in [-phi_max, phi_max] rad,
gamma_dot in [-gamma_dot_max, gamma_dot_max] rad/s), as the single env's; finite
values outside are clipped. A policy that acts in [-1, 1] needs a rescaling VecEnv
wrapper on top (``low + (a + 1) (high - low) / 2``), as for the single env.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from . import preset_of, state
from .core import BatchCore, as_actions
from .env import UAVTrackEnv
from .frontend import (
    END_REASON_ARRAY,
    CameraConstants,
    action_space,
    build_config,
    episode_seeds,
    observation_space,
)
from .params import EnvConfig
from .state import F, I
from .task import TIME_LIMIT


class UAVTrackSB3VecEnv(CameraConstants, VecEnv):
    """SB3 ``VecEnv`` of ``n_envs`` UAV tracking envs on one batched core (module docstring).

    Parameters
    ----------
    n_envs : int
    config, preset, **overrides
        As :class:`~uavtrack_env.env.UAVTrackEnv` (``preset`` "paper", "random", "maneuver").
    backend : {"numba", "numpy", None}
        The core's step implementation (None: numba when installed).
    """

    def __init__(
        self,
        n_envs: int = 1,
        config: EnvConfig | None = None,
        preset: str | None = None,
        backend: str | None = None,
        **overrides: Any,
    ) -> None:
        self.config = build_config(preset, config, overrides)
        self.core = BatchCore(self.config, n_envs, backend)
        self.render_mode = None
        super().__init__(self.core.n, observation_space(self.config), action_space(self.config))
        self.env_rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self.info_rows = "all"
        """``"all"``: every env's info at every step (SB3's protocol); ``"ended"``: only the envs whose
        episode ended this step get theirs (the others ``{}``), for a wrapper that reads no other row's
        info on that step (``agents.interface.decision`` holding an action over frames): it skips building them."""
        self._actions: np.ndarray | None = None
        self._started = False

    # ------------------------------------------------------------------ reset / step
    def _reset_envs(self, idx):
        self.core.reset_envs(idx, episode_seeds(self.env_rngs, idx))

    def reset(self) -> np.ndarray:
        for i in range(self.num_envs):
            if self._seeds[i] is not None or self.env_rngs[i] is None:
                self.env_rngs[i], _ = seeding.np_random(self._seeds[i])
        self._reset_envs(range(self.num_envs))
        self._reset_seeds()
        self._reset_options()
        self._started = True
        self.reset_infos = self._info_list(stepped=False, reasons=[""] * self.num_envs)
        return self.core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        c = self.core
        c.advance(as_actions(self._actions, self.num_envs))
        code = c.intsT[I.CODE].copy()
        rewards = c.fsT[F.REWARD].astype(np.float32)
        dones = code > 0
        ended = np.flatnonzero(dones)
        if self.info_rows == "all":
            infos = self._info_list(stepped=True, reasons=END_REASON_ARRAY[code].tolist(), truncated=code == TIME_LIMIT)
        else:  # "ended": only the rows whose episode ended carry their info this step
            infos = [{} for _ in range(self.num_envs)]
            if len(ended):
                code_e = code[ended]
                part = self._info_list(
                    stepped=True, rows=ended, reasons=END_REASON_ARRAY[code_e].tolist(), truncated=code_e == TIME_LIMIT
                )
                for j, i in enumerate(ended):
                    infos[i] = part[j]
        if len(ended):
            terminal = c.obs[ended].copy()
            for j, i in enumerate(ended):
                infos[i]["terminal_observation"] = terminal[j]
            self._reset_envs(ended)
            fresh = self._info_list(stepped=False, rows=ended, reasons=[""] * len(ended))
            for j, i in enumerate(ended):
                self.reset_infos[i] = fresh[j]
        return c.obs.copy(), rewards, dones, infos

    def _info_list(self, stepped, reasons, rows=None, truncated=None):
        """Per-env info dicts (the single env's keys, ``end_reason`` from the list ``reasons`` of the rows;
        ``"TimeLimit.truncated"`` from the bool array ``truncated`` (n,) when given)."""
        batch = state.info_batch(self.core, stepped)
        terms = batch.pop("reward_terms")
        if rows is not None:  # only these rows (the freshly reset ones)
            rows = np.asarray(rows)
            batch = {k: v[rows] for k, v in batch.items()}
            terms = {k: v[rows] for k, v in terms.items()}
        batch["end_reason"] = reasons
        # one list per key (scalars as numpy scalars, as the single env's, vectors as row views), then one
        # dict per row
        cols = [list(v) for v in batch.values()]
        cols += [list(v) for v in terms.values()]
        if truncated is not None:
            cols.append(truncated.tolist())
        return list(map(_row_builder(tuple(batch), tuple(terms), truncated is not None), *cols))

    # ------------------------------------------------------------------ VecEnv plumbing
    def close(self) -> None:
        pass

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if not hasattr(self, attr_name):
            raise AttributeError(f"UAVTrackSB3VecEnv envs have no attribute {attr_name!r}")
        value = getattr(self, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"set_attr({attr_name!r}) is not supported: the {self.num_envs} envs share one configuration; "
            "build a new UAVTrackSB3VecEnv instead"
        )

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        raise AttributeError(f"env_method({method_name!r}) is not supported by UAVTrackSB3VecEnv")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        raise NotImplementedError("UAVTrackSB3VecEnv does not render; render a single UAVTrackEnv")


@functools.cache
def _row_builder(keys: tuple, terms: tuple, truncated: bool):
    """The function ``(v_key..., v_term..., [v_truncated]) -> info dict`` of one row: ``keys`` in order,
    then ``"reward_terms"`` (a dict of ``terms``) if there are terms, then ``"TimeLimit.truncated"``.

    Generated as one dict display (as ``collections.namedtuple`` generates its class): the env builds
    a dict per env per step, and a display with constant keys builds one about twice as fast as
    ``dict(zip(keys, values))``."""
    names = [f"v{k}" for k in range(len(keys) + len(terms) + truncated)]
    items = [f"{k!r}: {v}" for k, v in zip(keys, names, strict=False)]
    if terms:
        inner = ", ".join(f"{t!r}: {v}" for t, v in zip(terms, names[len(keys) :], strict=False))
        items.append(f"'reward_terms': {{{inner}}}")
    if truncated:
        items.append(f"'TimeLimit.truncated': {names[-1]}")
    namespace: dict = {}
    exec(f"def row({', '.join(names)}):\n    return {{{', '.join(items)}}}", namespace)  # noqa: S102
    return namespace["row"]


def make_sb3_vec_env(
    env_id: str,
    n_envs: int = 1,
    seed: int | None = None,
    vectorized: bool = True,
    monitor: bool = True,
    **overrides: Any,
) -> VecEnv:
    """An SB3 VecEnv of ``n_envs`` envs of ``env_id`` (a registered UAVTrack id).

    Parameters
    ----------
    env_id : str
        ``"UAVTrack-Paper-v0"``, ``"UAVTrack-v0"`` or ``"UAVTrack-Maneuver-v0"`` (an
        ``"uavtrack_env:"`` prefix is accepted).
    n_envs : int
    seed : int or None
        Env ``i`` is seeded ``seed + i`` at the first reset (SB3's convention).
    vectorized : bool
        True: :class:`UAVTrackSB3VecEnv` (the batched core). False: SB3's
        ``DummyVecEnv`` of single ``UAVTrackEnv`` (the same episodes, slower).
    monitor : bool
        Wrap in ``VecMonitor`` so that SB3 logs episode returns and lengths.
    **overrides
        Environment parameters (as ``gymnasium.make(env_id, **overrides)``).
    """
    preset = preset_of(env_id)
    if vectorized:
        venv: VecEnv = UAVTrackSB3VecEnv(n_envs, preset=preset, **overrides)
    else:
        venv = DummyVecEnv([lambda: UAVTrackEnv(preset=preset, **overrides) for _ in range(n_envs)])
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv) if monitor else venv
