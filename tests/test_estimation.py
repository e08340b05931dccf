"""Range-error metrics from ``diagnostics()["range_hat"]`` against an independent computation from the logged truth."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import uavtrack_env  # noqa: F401  (registers the ids)
from agents.harness.episodes import run_episodes
from baselines import BacksteppingPolicy, TargetEKF
from experiments.estimation_study import run_batch

SEEDS = [1_000_000, 1_000_001, 1_000_002]
KW = {"time_limit_s": 20.0}


def make(env):
    return BacksteppingPolicy(env, estimator=TargetEKF.factory(env))


def logged_truth(seed):
    """One single (non-vector) env episode, logging the policy's range_hat and info["range"] of the same frame."""
    env = gym.make("UAVTrack-v0", **KW)
    policy = make(env)
    obs, info = env.reset(seed=seed)
    r_hat, r = [], []
    while True:
        action, _ = policy.predict(obs)
        r_hat.append(float(policy.ekf.V_g / policy.ekf.x[0, 0]))  # V_g / rho_hat, from the filter's state
        r.append(float(info["range"]))
        obs, _, term, trunc, info = env.step(action)
        if term or trunc:
            return np.array(r_hat), np.array(r)


def test_harness_and_study_range_errors_match_the_logged_truth():
    rows, _ = run_episodes(make, "UAVTrack-v0", SEEDS, env_kwargs=KW)
    study = run_batch(make, "UAVTrack-v0", n=3, seed=SEEDS[0], estimators=("target_ekf",), env_kwargs=KW)
    for i, seed in enumerate(SEEDS):
        r_hat, r = logged_truth(seed)
        rel = np.abs(r_hat - r) / r
        assert abs(rows[i]["range_err_final"] - rel[-1]) < 1e-9
        assert abs(rows[i]["range_err_rms"] - np.sqrt(np.mean(rel**2))) < 1e-9
        assert abs(abs(study["final_err"]["target_ekf"][i]) - rel[-1]) < 1e-9
        assert abs(study["length_s"][i] - 0.05 * len(r)) < 1e-9
    assert rel[0] > 0.3  # the 1000 m guess: the metric is not trivially zero
