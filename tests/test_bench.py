"""agents.bench's PPO recipe section: the do-nothing reference has the recipe's spaces and does nothing."""

from __future__ import annotations

import numpy as np

from agents.bench import recipe_fps, zero_vec_env


def test_the_do_nothing_env_returns_zeros_and_never_ends():
    from gymnasium import spaces

    box = spaces.Box(-1.0, 1.0, (7,), np.float32)
    env = zero_vec_env(3, box, spaces.Box(-1.0, 1.0, (2,), np.float32))
    obs = env.reset()
    assert obs.shape == (3, 7) and obs.dtype == np.float32 and not obs.any()
    for _ in range(5):
        env.step_async(np.ones((3, 2)))
        obs, rew, done, infos = env.step_wait()
        assert not obs.any() and not rew.any() and not done.any() and infos == [{}, {}, {}]


def test_recipe_fps_trains_the_recipe_on_both_stacks_with_the_same_spaces():
    small = {"n_envs": 4, "n_steps": 8, "batch_size": 16, "n_epochs": 1}
    r = recipe_fps(
        "UAVTrack-Persistent-v1",
        1,
        overrides={**small, "decision": {"frames": 3, "stack": 2, "tracker": True}},
        repeats=1,
    )
    assert r["n_envs"] == 4 and r["decision"] == {"frames": 3, "stack": 2, "tracker": True}
    assert r["spaces"] == r["do_nothing_spaces"] == (((11 + 6) * 2,), (2,))
    assert r["fps"] > 0 and r["do_nothing_fps"] > 0 and np.isclose(r["ratio"], r["fps"] / r["do_nothing_fps"])


def test_recipe_fps_times_a_recurrent_recipe_with_the_critics_truth():
    """The study's recipes beyond ppo.yml: another yaml file, RecurrentPPO, the asymmetric network."""
    import pytest

    pytest.importorskip("sb3_contrib")
    from agents.bench import RECIPES

    small = {"n_envs": 4, "n_steps": 8, "batch_size": 16, "n_epochs": 1}
    decision = {"frames": 3, "stack": 1, "tracker": True, "critic_truth": True}
    r = recipe_fps("UAVTrack-Persistent-v1", 1, {**small, "decision": decision}, repeats=1, algo="ppo_lstm")
    assert r["algo"] == "ppo_lstm" and r["hyperparams"] == "ppo_lstm.yml"
    assert r["spaces"] == r["do_nothing_spaces"] == ((11 + 6 + 5,), (2,))
    assert r["fps"] > 0 and r["do_nothing_fps"] > 0
    r = recipe_fps("UAVTrack-Persistent-v1", 1, small, repeats=1, hyperparams="ppo_tracker.yml")
    assert r["hyperparams"] == "ppo_tracker.yml" and r["decision"] == {"frames": 10, "stack": 4, "tracker": True}
    assert ("UAVTrack-Persistent-v1", "ppo_lstm", None) in RECIPES
