"""Wrappers a learned agent needs: actions in [-1, 1] and normalised observations.

The learner sees a symmetric unit action box (the scale PPO's Gaussian policy and
SAC's tanh squashing expect); the wrapper maps it affinely to the env's physical
action box (phi^c [rad], gamma_dot [rad/s]). Observations are normalised by SB3's
:class:`~stable_baselines3.common.vec_env.VecNormalize`; its running statistics are
saved beside the model as data (``vecnormalize.json``, see :mod:`agents.files.loading`) and frozen
at evaluation.
"""

from __future__ import annotations

from typing import TypeVar

import gymnasium as gym
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

VECNORMALIZE_FILE = "vecnormalize.json"
"""Name of the normalisation statistics saved beside every model zip (JSON data, no pickle)."""
VECNORMALIZE_PICKLE = "vecnormalize.pkl"
"""The pickled statistics of older runs and rl-zoo3 (loaded only with ``trust=True``)."""


def unit_to_physical(u: npt.ArrayLike, low: npt.ArrayLike, high: npt.ArrayLike) -> np.ndarray:
    """Map unit actions ``u`` in [-1, 1] (batch axis first) to the box [low, high].

    .. math:: a = \\ell + \\tfrac{1}{2}(u + 1)(h - \\ell)

    ``u`` is clipped to [-1, 1] first, so the result always lies in the box. ``low`` and
    ``high`` must have one entry per action component (ValueError otherwise, rather than
    broadcasting a wrong-length bound).
    """
    u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    if low.shape != high.shape or low.shape != u.shape[-1:]:
        raise ValueError(f"action bounds of shapes {low.shape}/{high.shape} for actions of shape {u.shape}")
    return low + 0.5 * (u + 1.0) * (high - low)


def physical_to_unit(a: npt.ArrayLike, low: npt.ArrayLike, high: npt.ArrayLike) -> np.ndarray:
    """Inverse of :func:`unit_to_physical` (no clipping): ``u = 2 (a - l) / (h - l) - 1``."""
    a = np.asarray(a, dtype=np.float64)
    low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
    return 2.0 * (a - low) / (high - low) - 1.0


def _physical_bounds(box, who: str):
    """(low, high) float64 of a bounded Box; ValueError naming ``who`` otherwise."""
    if not isinstance(box, spaces.Box) or not np.all(np.isfinite(box.low)) or not np.all(np.isfinite(box.high)):
        raise ValueError(f"{who} needs a bounded Box action space, got {box}")
    return box.low.astype(np.float64), box.high.astype(np.float64)


class UnitActionWrapper(gym.ActionWrapper):
    """Expose a ``Box(-1, 1)`` action space; forward physical-unit actions to the env.

    Used for training (``env_wrapper`` in the rl-zoo yaml). Finite unit actions outside
    [-1, 1] are clipped; NaN/inf still reach the env, which raises ``ValueError``.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.phys_low, self.phys_high = _physical_bounds(env.action_space, "UnitActionWrapper")
        self.action_space = spaces.Box(-1.0, 1.0, shape=env.action_space.shape, dtype=np.float32)

    def action(self, action: npt.ArrayLike) -> np.ndarray:
        a = np.asarray(action, dtype=np.float64)
        if not np.all(np.isfinite(a)):
            return a  # let the env raise its clear error
        return unit_to_physical(a, self.phys_low, self.phys_high).astype(self.env.action_space.dtype)


class UnitActionVecWrapper(VecEnvWrapper):
    """The SB3 ``VecEnv`` counterpart of :class:`UnitActionWrapper` (for batched envs)."""

    def __init__(self, venv: VecEnv) -> None:
        self.phys_low, self.phys_high = _physical_bounds(venv.action_space, "UnitActionVecWrapper")
        super().__init__(venv, action_space=spaces.Box(-1.0, 1.0, shape=venv.action_space.shape, dtype=np.float32))

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64)
        if np.all(np.isfinite(a)):  # NaN/inf reach the env, which raises
            a = unit_to_physical(a, self.phys_low, self.phys_high).astype(np.float32)
        self.venv.step_async(a)

    def step_wait(self) -> VecEnvStepReturn:
        return self.venv.step_wait()

    def reset(self) -> VecEnvObs:
        return self.venv.reset()


_W = TypeVar("_W")


def find_wrapper(venv: object, cls: type[_W]) -> _W | None:
    """The first wrapper of class ``cls`` in an SB3 VecEnv wrapper stack, outermost first (None: none)."""
    while venv is not None:
        if isinstance(venv, cls):
            return venv
        venv = getattr(venv, "venv", None)
    return None
