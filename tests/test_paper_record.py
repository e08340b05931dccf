"""The reproduction record's machinery (experiments.paper_reproduction): batched logs equal single-env episodes, the
oscillation metrics, and the stationary-model fit against an exact case."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import uavtrack_env  # noqa: F401
from baselines import BacksteppingPolicy, SlidingModePolicy
from experiments.paper_reproduction import metrics, run_logs, stationary_fit


def test_batched_logs_equal_single_env_episodes():
    seeds = [3, 4]
    logs = run_logs("gl_sliding", seeds, passive_ekf=True, time_limit_s=3.0)
    for seed, log in zip(seeds, logs, strict=True):
        env = gym.make("UAVTrack-Paper-v0", time_limit_s=3.0)
        law, ekf = SlidingModePolicy(env), BacksteppingPolicy(env)
        obs, info = env.reset(seed=seed)
        t, r_hat, act, px = [], [], [], []
        ended = False
        while True:
            ekf.predict(obs)
            a, _ = law.predict(obs)
            t.append(info["time"])
            r_hat.append(ekf.diagnostics()["range_hat"][0])
            act.append(a)
            px.append(info["pixel_true"])
            if ended:
                break
            obs, _, term, trunc, info = env.step(a)
            ended = term or trunc
        assert log["end_reason"] == "time_limit"
        np.testing.assert_allclose(log["t"], t)
        np.testing.assert_allclose(log["range_hat"], r_hat, rtol=1e-12)
        np.testing.assert_allclose(log["action"], np.array(act, dtype=float), rtol=1e-6)
        np.testing.assert_allclose(log["px_true"], px, rtol=1e-9)
    m = metrics(logs[0])
    assert m["length_s"] == logs[0]["t"][-1] and m["overshoot_y_before_10s"] >= 0.0


def test_stationary_fit_recovers_rho_where_the_model_is_exact():
    """Target at rest: the stationary model is the truth, so both channels' rho from the true bearing rates
    equal the true rho (while the UAV turns in, eta and xi - gamma are far from zero)."""
    log = run_logs("gl_sliding", [0], passive_ekf=True, paper_target_speed=0.0, time_limit_s=4.0)[0]
    fit = stationary_fit(log, window=(0.5, 2.5))
    assert abs(fit["rho_az"] / fit["rho_true"] - 1.0) < 0.02, fit
    assert abs(fit["rho_el"] / fit["rho_true"] - 1.0) < 0.02, fit
    moving = stationary_fit(run_logs("gl_sliding", [0], passive_ekf=True, time_limit_s=4.0)[0], window=(0.5, 2.5))
    assert abs(moving["rho_az"] / moving["rho_true"] - 1.0) > 0.2  # a moving target is not explained
