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
from agents.interface.decision import DecisionMemory, check_decision

LAW = "supervised_gl_sliding_deviated"


class Held:
    """``law`` (the baselines' predict protocol) whose command is applied every ``k`` frames, held in between.

    The rule is the agents' own (:class:`agents.interface.decision.DecisionMemory`: a row decides at its episode's
    first frame and every ``k`` frames after it); the state is ``(law's state, that memory)``.
    """

    def __init__(self, law: Any, k: int) -> None:
        check_decision({"frames": k}, "Held: k")  # ValueError naming the range
        self.law, self.k = law, k

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        inner, mem = state if state is not None else (None, None)
        a, inner = self.law.predict(observation, inner, episode_start, deterministic)
        a = np.asarray(a)
        rows = a.reshape(-1, a.shape[-1])
        n = len(rows)
        obs = np.asarray(observation, dtype=np.float64).reshape(n, -1)
        if not isinstance(mem, DecisionMemory) or mem.n != n:  # the first call: every row starts
            mem, episode_start = DecisionMemory({"frames": self.k, "stack": 1}, n, obs.shape[1]), None
        decide, _ = mem.begin(obs, episode_start)
        if mem.held is None:
            mem.held = rows.copy()
        mem.held[decide] = rows[decide]
        return mem.held.reshape(a.shape).astype(a.dtype), (inner, mem)


def held(k: int, env: gym.Env) -> Held:
    """:data:`LAW` built for ``env``, held ``k`` frames."""
    return Held(make_policy(LAW, env), k)


def held4(env: gym.Env) -> Held:
    return held(4, env)


def held10(env: gym.Env) -> Held:
    return held(10, env)


def held20(env: gym.Env) -> Held:
    return held(20, env)
