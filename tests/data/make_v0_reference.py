"""Regenerate ``v0_reference.npz``: observations, rewards, terminated and truncated of every v0 id on
fixed seeds and fixed actions, for ``tests/test_v0_reference.py``.

Run it only when a change of observations, rewards or episode ends is intended (and say so in the
commit): ``python tests/data/make_v0_reference.py``. The checked-in file was written by main 314fb09's code.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import uavtrack_env

STEPS = 150  # per id; episodes that end restart with the next seed
SHORT = {"time_limit_s": 2.0}  # the "<id>@short" runs: 40-frame episodes, so truncation is covered too
SEEDS = (3, 11, 29, 47)
PATH = Path(__file__).with_name("v0_reference.npz")


def rollout(env_id: str, actions: np.ndarray, backend: str | None = None, **overrides):
    """The single env through ``gym.make`` (its wrappers included) on ``actions``; ``backend`` "numba" or
    "numpy" swaps the env's core for one on that back end (None: the default)."""
    env = gym.make(env_id, **overrides)
    if backend is not None:
        from uavtrack_env.core import BatchCore

        env.unwrapped.core = BatchCore(env.unwrapped.config, 1, backend)
    seeds = iter(SEEDS)
    obs, _ = env.reset(seed=next(seeds))
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": []}
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        out["obs"].append(obs)
        out["reward"].append(r)
        out["terminated"].append(term)
        out["truncated"].append(trunc)
        if term or trunc:
            obs, _ = env.reset(seed=next(seeds, None))
            out["obs"].append(obs)
    env.close()
    return {
        "obs": np.asarray(out["obs"]),
        "reward": np.asarray(out["reward"], dtype=np.float64),
        "terminated": np.asarray(out["terminated"], dtype=bool),
        "truncated": np.asarray(out["truncated"], dtype=bool),
    }


def actions_for(env_id: str) -> np.ndarray:
    space = gym.make(env_id).action_space
    rng = np.random.default_rng(sum(map(ord, env_id)))
    return rng.uniform(space.low, space.high, size=(STEPS, 2)).astype(np.float32)


def main():
    arrays = {}
    for env_id in uavtrack_env.ENV_IDS:
        acts = actions_for(env_id)
        arrays[f"{env_id}/actions"] = acts
        for k, v in rollout(env_id, acts).items():
            arrays[f"{env_id}/{k}"] = v
        for k, v in rollout(env_id, acts, **SHORT).items():
            arrays[f"{env_id}@short/{k}"] = v
    np.savez_compressed(PATH, **arrays)
    print(PATH, PATH.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
