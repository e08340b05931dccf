"""The deviated law acting every k frames: what the learned agents' decision interval costs the law itself.

    python evaluate.py --env-ids UAVTrack-Persistent-v1 --seed-base 600000 --episodes 50 \\
        --policies supervised_gl_sliding_deviated experiments.held_law:held4 experiments.held_law:held10 \\
        experiments.held_law:held20

The agents of the PPO study act every k frames with the command held in between
(:mod:`agents.interface.decision`). :class:`Held` gives a baseline the same constraint: the law is called on every
frame (its filters and mode logic see every observation, as the agents' tracker does) and its command is applied
on every k-th frame of an episode only, held in between. If the held law scores as the law does, a policy with
that interval can fly the law's pattern: the interval is not what keeps an agent below it (``docs/ppo_v1.md``,
"Session 10").
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from agents.harness.episodes import make_policy

LAW = "supervised_gl_sliding_deviated"


class Held:
    """``law`` (the baselines' predict protocol) whose command is applied every ``k`` frames, held in between.

    The state is ``(law's state, frames since each row's last decision, the held commands)``; a row decides at
    its episode's first frame and every ``k`` frames after it.
    """

    def __init__(self, law: Any, k: int) -> None:
        if not isinstance(k, int) or k < 1:
            raise ValueError(f"k = {k!r} must be an integer >= 1")
        self.law, self.k = law, k

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        inner, count, held = state if state is not None else (None, None, None)
        a, inner = self.law.predict(observation, inner, episode_start, deterministic)
        a = np.asarray(a)
        rows = a.reshape(-1, a.shape[-1])
        n = len(rows)
        if count is None or len(count) != n:  # the first call: every row starts
            count, held, start = np.zeros(n, np.int64), rows.copy(), np.ones(n, bool)
        else:
            start = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        count[start] = 0
        decide = start | (count % self.k == 0)
        held[decide] = rows[decide]
        count += 1
        return held.reshape(a.shape).astype(a.dtype), (inner, count, held)


def held(k: int, env: gym.Env) -> Held:
    """:data:`LAW` built for ``env``, held ``k`` frames."""
    return Held(make_policy(LAW, env), k)


def held4(env: gym.Env) -> Held:
    return held(4, env)


def held10(env: gym.Env) -> Held:
    return held(10, env)


def held20(env: gym.Env) -> Held:
    return held(20, env)
