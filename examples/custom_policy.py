"""Benchmark your own policy next to the paper's guidance laws.

A policy is any object with stable-baselines3's ``predict`` protocol on RAW observations,
returning PHYSICAL actions (roll command [rad], flight-path-angle rate [rad/s]); the harness
builds it from a factory called with a gymnasium env of the episodes' id (a class is a factory).

From the command line (the repository root is the working directory, so ``examples`` imports)::

    python evaluate.py --policies gl_range gl_sliding mine=examples.custom_policy:ProportionalPolicy \\
        --env-ids UAVTrack-v0 --episodes 20 --out out/mine
    uavtrack-evaluate --policies gl_range mine=uavtrack_examples.custom_policy:ProportionalPolicy ...
                                                # from an installed wheel (it ships examples/ as uavtrack_examples)

or from Python: ``python examples/custom_policy.py`` (below). The table gets a ``mine`` row
with 95 % confidence intervals, and paired differences ``mine - gl_range`` and
``mine - gl_sliding`` on the same episodes.
"""

from __future__ import annotations

import numpy as np


class ProportionalPolicy:
    """Roll towards the target's pixel column, pitch towards its row (a proportional law on the image).

    ``env``: the gymnasium env the harness passes (anything with an ``action_space`` works);
    ``k_phi`` [rad per half image], ``k_gamma`` [rad/s per half image].
    """

    def __init__(self, env, k_phi: float = 0.8, k_gamma: float = 1.0):
        self.low = np.asarray(env.action_space.low, dtype=np.float64)
        self.high = np.asarray(env.action_space.high, dtype=np.float64)
        self.k_phi, self.k_gamma = k_phi, k_gamma

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        # observation: eps_x/(M/2), eps_y/(M/2), fresh-detection flag, time since it, phi, gamma, V_g, altitude
        action = np.stack([self.k_phi * obs[..., 0], -self.k_gamma * obs[..., 1]], axis=-1)
        return np.clip(action, self.low, self.high), state


def main(episodes: int = 10, out: str = "out/custom_policy") -> dict:
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    opts = BenchmarkOptions(
        # a factory object works in Python; on the command line name it as module:attribute
        policies=["gl_range", "gl_sliding", "mine=examples.custom_policy:ProportionalPolicy"],
        env_ids=["UAVTrack-v0"],
        episodes=episodes,
        out=out,
        plots=False,
    )
    result = run_benchmark(opts)
    print(result["table"])
    return result


if __name__ == "__main__":
    import os
    import sys

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # the repository root
    main()
