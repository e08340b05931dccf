"""experiments.held_law: the law with its command held k frames (the decision interval's cost, docs/ppo_v1.md)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401  (registers the ids)
from agents.harness.episodes import make_policy
from experiments.held_law import LAW, Held, held


def _fly(policy, k_frames=45, seed=4):
    env = gym.make("UAVTrack-Persistent-v1")
    obs, _ = env.reset(seed=seed)
    state, start, acts = None, True, []
    for _ in range(k_frames):
        a, state = policy.predict(obs[None], state, np.array([start]))
        start = False
        acts.append(np.asarray(a)[0].copy())
        obs, *_ = env.step(acts[-1])
    return np.array(acts)


def test_k1_is_the_law_and_k_holds_each_command_k_frames_then_restarts_at_episode_start():
    env = gym.make("UAVTrack-Persistent-v1")
    assert np.array_equal(_fly(held(1, env)), _fly(make_policy(LAW, env)))
    acts = _fly(held(5, env))
    blocks = acts.reshape(9, 5, 2)
    assert (blocks == blocks[:, :1]).all() and not (blocks[1:, 0] == blocks[:-1, 0]).all()
    # an episode start decides at once, whatever the count
    h = Held(make_policy(LAW, env), 7)
    obs, _ = env.reset(seed=1)
    _, state = h.predict(obs[None], None, np.array([True]))
    _, state = h.predict(obs[None], state, np.array([False]))
    assert state[1].count[0] == 2
    _, state = h.predict(obs[None], state, np.array([True]))
    assert state[1].count[0] == 1
    with pytest.raises(ValueError, match=r"Held: k.frames = 0 must be an integer in \[1, 100\]"):
        Held(None, 0)
