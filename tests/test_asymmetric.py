"""The asymmetric actor-critic (agents.interface.asymmetric): the critic's truth, an actor that never reads it."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces

from agents.interface.asymmetric import (
    N_TRUTH,
    TRUTH_NAMES,
    AsymmetricMlpPolicy,
    TruthMask,
    policy_class,
    truth_features,
)
from agents.interface.decision import DecisionMemory, DecisionVecWrapper, agent_space, check_decision, raw_dim

MANEUVER = "UAVTrack-Persistent-Maneuver-v1"


def _venv(env_id=MANEUVER, n=3, seed=5, **kw):
    from uavtrack_env.sb3 import make_sb3_vec_env

    return make_sb3_vec_env(env_id, n, seed, monitor=False, **kw)


def _course_frame(d, chi):
    """(n, 2) north/east vectors in the course frame of chi: (fwd, right)."""
    c, s = np.cos(chi), np.sin(chi)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]], axis=1)


def test_the_truth_entries_are_the_target_relative_to_the_aircraft_and_its_velocity_and_turn_rate():
    """Against the env's info (positions, course) and finite differences of the target's track: the relative
    position rotated into the course frame, the velocity as the target's displacement over a frame, the turn rate
    as the change of its direction of motion."""
    venv = _venv(n=4)
    venv.reset()
    dt = venv.get_attr("frame_dt")[0]
    core = venv.core
    act = np.zeros((4, 2))
    hist = []
    for _ in range(40):
        _, _, dones, infos = venv.step(act)
        assert not dones.any()
        uav = np.array([i["uav_ned"] for i in infos])
        tgt = np.array([i["target_ned"] for i in infos])
        chi = np.array([i["uav_attitude"][2] for i in infos])
        hist.append((tgt, chi, truth_features(core.sT, core.fsT)))
        np.testing.assert_allclose(hist[-1][2][:, :2] * 1e3, _course_frame(tgt[:, :2] - uav[:, :2], chi), atol=1e-6)
    for k in range(1, len(hist) - 1):
        (t0, _, _), (_, chi1, f1), (t2, _, _) = hist[k - 1], hist[k], hist[k + 1]
        v = (t2[:, :2] - t0[:, :2]) / (2 * dt)  # central difference: O(dt^2 omega^2 v)
        np.testing.assert_allclose(f1[:, 2:4], _course_frame(v, chi1), atol=2e-3)
    tracks = [h[0] for h in hist]
    heading = [np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0]) for a, b in zip(tracks[:-1], tracks[1:], strict=True)]
    omega_fd = np.angle(np.exp(1j * (heading[-1] - heading[0]))) / ((len(heading) - 1) * dt)
    segment_same = np.isclose(hist[0][2][:, 4], hist[-1][2][:, 4])
    assert segment_same.any()
    np.testing.assert_allclose(omega_fd[segment_same], hist[-1][2][segment_same, 4], atol=1e-4)
    assert np.abs(hist[-1][2][:, 4]).max() > 1e-3  # the manoeuvring target turns (the check has teeth)


def test_the_constant_velocity_target_has_no_turn_rate():
    venv = _venv("UAVTrack-Persistent-v1", n=3)
    venv.reset()
    venv.step(np.zeros((3, 2)))
    assert np.array_equal(truth_features(venv.core.sT, venv.core.fsT)[:, 4], np.zeros(3))
    assert len(TRUTH_NAMES) == N_TRUTH == truth_features(venv.core.sT, venv.core.fsT).shape[1]


def _policies(d=20):
    box = spaces.Box(-np.inf, np.inf, (d,), np.float32)
    act = spaces.Box(-1.0, 1.0, (2,), np.float32)
    sched = lambda _: 3e-4  # noqa: E731
    torch.manual_seed(0)
    mlp = AsymmetricMlpPolicy(box, act, sched, n_truth=N_TRUTH)
    pytest.importorskip("sb3_contrib")
    lstm = policy_class("AsymmetricMlpLstmPolicy")(box, act, sched, n_truth=N_TRUTH, lstm_hidden_size=8)
    return mlp, lstm


def test_the_actor_never_reads_the_truth_and_the_critic_does():
    """Bitwise the same actions (and a zero gradient) whatever the last N_TRUTH entries hold; other values."""
    mlp, lstm = _policies()
    rng = np.random.default_rng(1)
    x = torch.as_tensor(rng.normal(size=(6, 20)), dtype=torch.float32)
    y = x.clone()
    y[:, -N_TRUTH:] = torch.as_tensor(rng.normal(scale=50.0, size=(6, N_TRUTH)), dtype=torch.float32)
    y[0, -1] = float("inf")  # a mask that multiplied would turn this into NaN
    with torch.no_grad():
        assert torch.equal(mlp.get_distribution(x).distribution.mean, mlp.get_distribution(y).distribution.mean)
        assert (mlp.predict_values(x[1:]) != mlp.predict_values(y[1:])).all()  # row by row: the truth moves each value
    z = x.clone().requires_grad_(True)
    mlp.get_distribution(z).distribution.mean.sum().backward()
    assert z.grad is not None and torch.all(z.grad[:, -N_TRUTH:] == 0) and torch.any(z.grad[:, :-N_TRUTH] != 0)

    states = lstm.lstm_hidden_state_shape
    h = (torch.zeros(states[0], 6, states[2]), torch.zeros(states[0], 6, states[2]))
    starts = torch.ones(6)
    with torch.no_grad():
        da, _ = lstm.get_distribution(x, h, starts)
        db, _ = lstm.get_distribution(y, h, starts)
        assert torch.equal(da.distribution.mean, db.distribution.mean)
        va = lstm.predict_values(x[1:], (h[0][:, 1:], h[1][:, 1:]), starts[1:])
        vb = lstm.predict_values(y[1:], (h[0][:, 1:], h[1][:, 1:]), starts[1:])
        assert not torch.allclose(va, vb)


def test_the_mask_is_not_a_saved_weight_and_refuses_a_width_it_cannot_mask():
    mlp, _ = _policies()
    assert not any("keep" in k for k in mlp.state_dict())
    assert mlp._get_constructor_parameters()["n_truth"] == N_TRUTH
    box = spaces.Box(-1.0, 1.0, (4,), np.float32)
    with pytest.raises(ValueError, match="n_truth = 4 must be in"):
        TruthMask(box, 4)
    with pytest.raises(ValueError, match="share_features_extractor"):
        AsymmetricMlpPolicy(box, spaces.Box(-1.0, 1.0, (2,), np.float32), lambda _: 1e-3, n_truth=1,
                            share_features_extractor=True)  # fmt: skip


def test_the_wrapper_appends_the_truth_and_leaves_the_episodes_alone():
    """The first columns, rewards and dones are bitwise those of the same wrapper without the truth; the last
    N_TRUTH columns the truth of the decision's frame (from the info); terminal observations carry them too."""
    spec = {"frames": 4, "stack": 2, "tracker": True}
    a = DecisionVecWrapper(_venv(time_limit_s=6.0), **spec)
    b = DecisionVecWrapper(_venv(time_limit_s=6.0), **spec, critic_truth=True)
    assert b.observation_space.shape[0] == a.observation_space.shape[0] + N_TRUTH
    assert agent_space(_venv().observation_space, b.spec).shape == b.observation_space.shape
    assert raw_dim(b.spec, b.observation_space.shape[0], "here") == 11
    oa, ob = a.reset(), b.reset()
    assert np.array_equal(oa, ob[:, :-N_TRUTH])
    rng = np.random.default_rng(2)
    ends = 0
    for _ in range(40):
        act = rng.uniform(-0.6, 0.6, (3, 2))
        oa, ra, da, ia = a.step(act)
        ob, rb, db, ib = b.step(act)
        assert np.array_equal(oa, ob[:, :-N_TRUTH]) and np.array_equal(ra, rb) and np.array_equal(da, db)
        live = np.flatnonzero(~db)  # their info is of the decision's frame (an ended row's: of its last one)
        uav = np.array([ib[i]["uav_ned"] for i in live]).reshape(-1, 3)
        tgt = np.array([ib[i]["target_ned"] for i in live]).reshape(-1, 3)
        chi = np.array([ib[i]["uav_attitude"][2] for i in live])
        rel = _course_frame(tgt[:, :2] - uav[:, :2], chi) * 1e-3
        np.testing.assert_allclose(ob[live, -N_TRUTH:-3], rel, rtol=1e-5, atol=1e-6)
        for i in np.flatnonzero(db):
            ends += 1
            ta, tb = ia[i]["terminal_observation"], ib[i]["terminal_observation"]
            assert tb.shape == (ta.shape[0] + N_TRUTH,) and np.array_equal(ta, tb[:-N_TRUTH])
            assert np.isfinite(tb[-N_TRUTH:]).all() and np.any(tb[-N_TRUTH:] != 0)
    assert ends >= 3  # 6 s episodes: every env ended at least once


def test_the_truth_needs_the_batched_env():
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make(MANEUVER)])
    with pytest.raises(ValueError, match="critic_truth: the critic's truth is read from the batched env"):
        DecisionVecWrapper(venv, frames=2, critic_truth=True)


def test_the_memory_gives_zeros_where_the_truth_was():
    spec = check_decision({"frames": 2, "stack": 1, "critic_truth": True})
    mem = DecisionMemory(spec, 2, 3)
    mem.begin(np.arange(6.0).reshape(2, 3), None)
    x = mem.inputs(np.array([0, 1]))
    assert x.shape == (2, 3 + N_TRUTH) and np.array_equal(x[:, :3], mem.stack) and not x[:, 3:].any()
    with pytest.raises(ValueError, match="critic_truth = 1 must be true or false"):
        check_decision({"critic_truth": 1})


def test_the_loader_refuses_a_network_that_does_not_match_the_truth_setting(tmp_path):
    """An agent.json whose critic_truth and network disagree, or whose n_truth is not N_TRUTH, is refused by name."""
    from agents.files.loading import load_agent
    from agents.training.options import TrainOptions
    from agents.training.trainer import train

    opts = TrainOptions(
        env_id=MANEUVER,
        timesteps=64,
        n_envs=2,
        out=str(tmp_path / "run"),
        eval_episodes=0,
        task_episodes=0,
        bench_episodes=0,
        progress_bar=False,
        hp={"n_steps": 32, "batch_size": 64, "n_epochs": 1, "decision": {"frames": 2, "critic_truth": True}},
        env_kwargs={"time_limit_s": 10.0},
    )
    final = train(opts)["final"]
    agent = load_agent(final)
    assert agent.meta["policy"] == "AsymmetricMlpPolicy" and agent.observation_space.shape == (11,)
    meta_path = f"{final}/agent.json"
    meta = json.load(open(meta_path))
    for change, message in (
        ({"policy": "MlpPolicy"}, "decision.critic_truth = True"),
        ({"policy_kwargs": {**meta["policy_kwargs"], "n_truth": 3}}, "n_truth = 3 must be 5"),
        ({"decision": {"frames": 2, "stack": 1}}, "decision.critic_truth = False"),
    ):
        json.dump({**meta, **change}, open(meta_path, "w"))
        with pytest.raises(ValueError, match=message):
            load_agent(final)
    from agents.files.hparams import policy_network

    setup = {"decision": {"critic_truth": True}}
    with pytest.raises(ValueError, match="decision.critic_truth needs algo in"):
        policy_network("sac", setup, {}, "here")
    kwargs: dict = {"policy_kwargs": {"net_arch": [8]}}
    assert policy_network("ppo", setup, kwargs, "here") is AsymmetricMlpPolicy
    assert kwargs["policy_kwargs"] == {"net_arch": [8], "n_truth": N_TRUTH}
    assert policy_network("ppo", {"decision": {"tracker": True}}, kwargs, "here") == "MlpPolicy"
