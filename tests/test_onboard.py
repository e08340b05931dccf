"""The onboard tracker's entries (agents.interface.onboard) against the env's ground truth, and its checks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401  (registers the ids)
from agents.interface.decision import DecisionVecWrapper, check_decision
from agents.interface.onboard import N_TRACKER, TRACKER_NAMES, OnboardTracker

ENV = "UAVTrack-Persistent-v1"


def _fly(seed=4, seconds=90.0):
    """One episode flown by the supervised law; per frame the tracker's entries, the truth's offset to the
    target and its velocity in the course frame, and the detection flag."""
    from baselines import POLICIES

    env = gym.make(ENV, time_limit_s=seconds)
    law = POLICIES["supervised_gl_sliding"](env)
    tracker = OnboardTracker(env.unwrapped.config)
    obs, info = env.reset(seed=seed)
    rows, start, prev = [], True, None
    while True:
        feats = tracker.features(obs[None], np.array([start]))[0]
        chi = obs[8]
        c, s = np.cos(chi), np.sin(chi)
        d = (info["target_ned"] - info["uav_ned"])[:2]
        v = np.full(2, np.nan) if prev is None else (info["target_ned"][:2] - prev) / env.unwrapped.config.camera.dt
        prev = info["target_ned"][:2].copy()
        truth = [c * d[0] + s * d[1], -s * d[0] + c * d[1], c * v[0] + s * v[1], -s * v[0] + c * v[1]]
        rows.append((feats, np.array(truth), obs[2] > 0.5))
        act, _ = law.predict(obs[None], episode_start=np.array([start]))
        start = False
        obs, _, term, trunc, info = env.step(act[0])
        if term or trunc:
            break
    feats = np.array([r[0] for r in rows])
    return feats, np.array([r[1] for r in rows]), np.array([r[2] for r in rows])


def test_the_track_follows_the_true_target_from_the_fixes_only():
    feats, truth, detected = _fly()
    have = feats[:, TRACKER_NAMES.index("has_track")] > 0.5
    assert not have[0] or detected[0]  # a track only after a fix
    assert have[-1] and have.mean() > 0.9
    later = np.flatnonzero(have)[200:]  # after 10 s of track
    est = feats[later, :4] * np.array([1e3, 1e3, 1.0, 1.0])  # [m, m, m/s, m/s]
    # each entry, one at a time: a wrong sign, a swapped axis or a km/m slip breaks its correlation or its
    # error; the fixes' pixel noise leaves metres (position) and tenths of m/s (velocity)
    for k, (name, tol) in enumerate(zip(TRACKER_NAMES[:4], (10.0, 10.0, 1.0, 1.0), strict=True)):
        err = np.median(np.abs(est[:, k] - truth[later, k]))
        assert np.corrcoef(est[:, k], truth[later, k])[0, 1] > 0.95 and err < tol, (name, err)
    pos_err = np.hypot(*(est[:, :2] - truth[later, :2]).T)
    sigma = feats[later, TRACKER_NAMES.index("track_sigma_km")] * 1e3
    assert np.all(sigma > 0) and np.median(pos_err) < 3 * np.median(sigma) + 5.0


def test_rows_restart_at_episode_start_and_are_zero_without_a_track():
    env = gym.make(ENV)
    tracker = OnboardTracker(env.unwrapped.config)
    obs, _ = env.reset(seed=1)
    blind = obs.copy()
    blind[2] = 0.0  # not detected: no fix, no track
    f = tracker.features(np.stack([obs, blind]), np.array([True, True]))
    assert f.shape == (2, N_TRACKER)
    assert (f[0, -1] == 1.0) == bool(obs[2] > 0.5)
    assert np.array_equal(f[1], np.zeros(N_TRACKER))
    tracker.features(np.stack([obs, obs]), np.array([False, False]))
    f = tracker.features(np.stack([blind, blind]), np.array([False, True]))  # row 1 starts again, unseen
    assert f[0, -1] == float(obs[2] > 0.5) and np.array_equal(f[1], np.zeros(N_TRACKER))


def test_the_tracker_needs_the_navigation_entries_and_a_bool():
    with pytest.raises(ValueError, match="nav_obs"):
        OnboardTracker(gym.make("UAVTrack-v0").unwrapped.config)
    with pytest.raises(ValueError, match="decision.tracker = 'yes' must be true or false"):
        check_decision({"frames": 2, "tracker": "yes"})
    assert check_decision({"frames": 2, "tracker": False}) == {"frames": 2, "stack": 1}
    assert check_decision({"tracker": True}) == {"frames": 1, "stack": 1, "tracker": True}


def test_the_wrapper_appends_the_entries_to_every_stacked_observation():
    from uavtrack_env.sb3 import make_sb3_vec_env

    venv = DecisionVecWrapper(make_sb3_vec_env(ENV, 2, 5, monitor=False), frames=3, stack=2, tracker=True)
    assert venv.observation_space.shape == (2 * (11 + N_TRACKER),)
    o = venv.reset()
    d = 11 + N_TRACKER
    assert np.array_equal(o[:, :d], o[:, d:])  # the first observation repeated
    o2, *_ = venv.step(np.zeros((2, 2)))
    assert np.array_equal(o2[:, d:], o[:, :d])  # newest first
    assert np.array_equal(o2[:, 11:d], venv.tracker.last.astype(np.float32))  # this frame's entries


def test_a_linear_schedule_falls_to_zero_and_names_bad_text():
    from agents.files.hparams import LinearSchedule, split_hyperparams

    hp, _ = split_hyperparams({"learning_rate": "lin_3e-4", "clip_range": 0.2})
    lr = hp["learning_rate"]
    assert lr(1.0) == pytest.approx(3e-4) and lr(0.25) == pytest.approx(7.5e-5) and lr(0.0) == 0.0
    assert repr(lr) == "lin_0.0003" and lr == LinearSchedule(3e-4)
    for bad in ("lin_", "lin_-1", "exp_3e-4", "3e-4x"):
        with pytest.raises(ValueError, match="learning_rate"):
            split_hyperparams({"learning_rate": bad}, "src")
    from stable_baselines3 import PPO

    from uavtrack_env.sb3 import make_sb3_vec_env

    model = PPO("MlpPolicy", make_sb3_vec_env(ENV, 2, 0, monitor=False), n_steps=16, batch_size=32, **hp)
    model.learn(32)
    assert model.policy.optimizer.param_groups[0]["lr"] < 3e-4  # SB3 applied the decay
