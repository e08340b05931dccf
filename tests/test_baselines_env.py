"""The baselines as policies on the envs: paper scenario, SB3 evaluate_policy, batching, input checks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import uavtrack_env  # noqa: F401
from baselines import POLICIES, BacksteppingPolicy, SlidingModePolicy, backstepping_command
from uavtrack_env.overrides import make_config
from uavtrack_env.params import EnvConfig


@pytest.mark.parametrize("name", ["gl_range", "gl_sliding"])
def test_paper_env_target_in_view_until_overflight_or_ground(name):
    env = gym.make("UAVTrack-Paper-v0")
    policy = POLICIES[name](env)
    obs, info = env.reset(seed=0)
    sigma = 1.0 / env.unwrapped.camera_f  # 1 px of angle
    start, done = [True], False
    while not done:
        action, _ = policy.predict(obs, episode_start=start)
        start = [False]
        # the law's angles come from the observation (pixels + attitude) and match the truth to the noise
        assert abs(policy.eta[0] - info["eta"]) < 6 * sigma
        assert abs(policy.xi[0] - info["xi"]) < 6 * sigma
        assert env.action_space.contains(action)
        obs, _, term, trunc, info = env.step(action)
        done = term or trunc
        assert info["visible"] or done
    assert info["visible"], "the target left the image"
    assert info["end_reason"] in ("overflight", "crashed")
    assert info["time"] > 60.0  # the pursuit ends at the target after about a minute (lead: 67.6 s)


@pytest.mark.parametrize("name", ["gl_range", "gl_sliding"])
def test_evaluate_policy_runs_on_a_vectorised_env(name):
    venv = VecMonitor(DummyVecEnv([lambda: gym.make("UAVTrack-v0", time_limit_s=6.0)] * 3))
    venv.seed(7)
    policy = POLICIES[name](venv)
    rewards, lengths = evaluate_policy(policy, venv, n_eval_episodes=4, return_episode_rewards=True)
    assert len(rewards) == 4 and np.all(np.isfinite(rewards))
    assert np.all(np.asarray(lengths) > 0)
    assert policy.n == 3


@pytest.mark.parametrize("cls", [BacksteppingPolicy, SlidingModePolicy])
def test_batch_and_single_predictions_agree(cls):
    """One batched policy vs one policy per env, with missed detections and a mid-episode reset of env 1."""
    envs = [gym.make("UAVTrack-Maneuver-v0") for _ in range(3)]
    obs = np.stack([e.reset(seed=s)[0] for e, s in zip(envs, (1, 2, 3), strict=True)])
    batch = cls(envs[0])
    singles = [cls(e) for e in envs]
    starts = np.ones(3, dtype=bool)
    missed = 0
    for k in range(120):
        a_batch, _ = batch.predict(obs, episode_start=starts)
        for i in range(3):
            a_i, _ = singles[i].predict(obs[i], episode_start=np.array([starts[i]]))
            np.testing.assert_allclose(a_batch[i], a_i, rtol=1e-6, atol=1e-7)
        if cls is BacksteppingPolicy:
            np.testing.assert_allclose(batch.rho_hat, [s.rho_hat[0] for s in singles], rtol=1e-9)
        starts = np.zeros(3, dtype=bool)
        for i, e in enumerate(envs):
            o, _, term, trunc, _ = e.step(a_batch[i])
            if term or trunc or (i == 1 and k == 60):
                o, _ = e.reset(seed=100 + k)
                starts[i] = True
            obs[i] = o
            missed += o[2] < 0.5
    assert missed > 0, "the test should exercise missed detections"


def test_episode_start_resets_the_filter():
    env = gym.make("UAVTrack-Paper-v0")
    policy = BacksteppingPolicy(env)
    obs, _ = env.reset(seed=0)
    for k in range(30):
        a, _ = policy.predict(obs, episode_start=[k == 0])
        obs, *_ = env.step(a)
    assert policy.rho_hat[0] != pytest.approx(15.0 / 1000.0)
    policy.predict(obs, episode_start=[True])
    assert policy.rho_hat[0] == pytest.approx(15.0 / 1000.0)
    np.testing.assert_array_equal(policy.ekf.P[0], policy.ekf.P0)


def test_policies_are_built_from_any_kind_of_env():
    cfg = make_config(EnvConfig(), camera={"fov_deg": 90.0, "frame_rate": 10.0}, V_g=18.0)
    env = gym.make("UAVTrack-v0", config=cfg)
    kinds = [env, env.unwrapped, cfg, DummyVecEnv([lambda: gym.make("UAVTrack-v0", config=cfg)])]
    kinds.append(gym.vector.SyncVectorEnv([lambda: gym.make("UAVTrack-v0", config=cfg)] * 2))
    for kind in kinds:
        for cls in (BacksteppingPolicy, SlidingModePolicy):
            p = cls(kind)
            assert p.k.f == pytest.approx(env.unwrapped.camera_f)
            assert p.k.frame_dt == pytest.approx(env.unwrapped.frame_dt) == pytest.approx(0.1)
            assert p.k.V_g == 18.0
    assert BacksteppingPolicy(env).ekf.rho0 == pytest.approx(18.0 / 1000.0)
    with pytest.raises(ValueError, match="env"):
        SlidingModePolicy(object())


@pytest.mark.parametrize("cls", [BacksteppingPolicy, SlidingModePolicy])
def test_bad_observations_raise(cls):
    env = gym.make("UAVTrack-Paper-v0")
    policy = cls(env)
    obs, _ = env.reset(seed=0)
    bad = obs.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="phi"):
        policy.predict(bad)
    with pytest.raises(ValueError, match="finite"):
        policy.predict(np.stack([obs, np.full(8, np.inf, dtype=np.float32)]))
    with pytest.raises(ValueError, match="shape"):
        policy.predict(obs[:5])
    a, _ = policy.predict(obs)
    assert a.shape == (2,) and a.dtype == np.float32
    a, _ = policy.predict(np.stack([obs] * 4))
    assert a.shape == (4, 2) and a.dtype == np.float32


def test_angles_use_the_attitude_of_the_image_with_delay_and_missed_detections():
    """Noise-free pixels delayed 2 frames with 30 % missed detections: the angles from the observation are
    the true (eta, xi) of the frame the image was taken, not a mix with the current attitude."""
    env = gym.make("UAVTrack-Paper-v0", sigma_px=0.0, delay_frames=2, p_miss=0.3)
    policy = SlidingModePolicy(env)
    obs, info = env.reset(seed=3)
    truth, start, checked, stale = [], [True], 0, 0
    for k in range(300):
        truth.append((info["eta"], info["xi"]))
        a, _ = policy.predict(obs, episode_start=start)
        start = [False]
        m = int(round(obs[3] / env.unwrapped.frame_dt))
        j = k - 2 - m  # frame of the image behind the observed pixels
        if j >= 0:
            np.testing.assert_allclose([policy.eta[0], policy.xi[0]], truth[j], atol=1e-6)
            checked += 1
            stale += m > 0
        obs, _, term, trunc, info = env.step(a)
        assert not (term or trunc)
    assert checked > 250 and stale > 30


def test_diagnostics_report_the_range_estimate_and_angles_per_row():
    env = gym.make("UAVTrack-Maneuver-v0")
    obs = np.stack([env.reset(seed=s)[0] for s in (1, 2)])
    for cls in (BacksteppingPolicy, SlidingModePolicy):
        policy = cls(env)
        with pytest.raises(RuntimeError, match="before the first predict"):
            policy.diagnostics()
        policy.predict(obs)
        d = policy.diagnostics()
        assert {"range_hat", "eta", "xi"} <= set(d) and all(np.shape(v) == (2,) for v in d.values())
        np.testing.assert_array_equal(d["eta"], policy.eta)
        np.testing.assert_array_equal(d["xi"], policy.xi)
        if cls is BacksteppingPolicy:
            np.testing.assert_allclose(d["range_hat"], policy.k.V_g / policy.rho_hat, rtol=1e-12)
            assert np.all(d["range_std"] > 0)
        else:
            assert np.all(np.isnan(d["range_hat"]))  # no range estimate


def test_rho_oracle_applies_to_its_call_only():
    """``predict(rho=...)`` changes that call's command, not the EKF, and leaves nothing behind."""
    env = gym.make("UAVTrack-Paper-v0")
    with_oracle, plain = BacksteppingPolicy(env), BacksteppingPolicy(env)
    obs, info = env.reset(seed=0)
    for k in range(40):
        kw = {"rho": info["rho"]} if k == 20 else {}
        a, _ = with_oracle.predict(obs, episode_start=[k == 0], **kw)
        b, _ = plain.predict(obs, episode_start=[k == 0])
        np.testing.assert_array_equal(with_oracle.ekf.x, plain.ekf.x)  # the EKF runs unchanged
        if k == 20:
            kc = with_oracle.k
            cmd = backstepping_command(with_oracle.eta[0], with_oracle.xi[0], obs[5], info["rho"], kc.V_g, kc.g)
            np.testing.assert_allclose(a, np.clip(cmd, kc.action_low, kc.action_high), rtol=1e-6)
            assert not np.allclose(a, b)
        else:
            np.testing.assert_array_equal(a, b)
        obs, _, _, _, info = env.step(b)
