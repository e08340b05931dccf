"""Residual agents (agents/interface/residual.py): trained end to end by train.py, loaded, run by the harness.

The memory is the supervisor's target tracker inside the agent: an action depends on what was
seen frames earlier, and SB3's ``episode_start`` restarts it.
"""

from __future__ import annotations

import numpy as np
import pytest

from agents.files.loading import load_agent
from agents.harness.episodes import run_episodes
from agents.interface.residual import Residual, check_spec
from agents.training.options import TrainOptions
from agents.training.trainer import train
from uavtrack_env.presets import preset_config
from uavtrack_env.vector_env import UAVTrackVectorEnv

YAML = """
UAVTrack-Persistent-v0:
  n_envs: 16
  n_timesteps: !!float 2048
  policy: 'MlpPolicy'
  residual: "{'base': 'supervised_gl_sliding', 'scale': 0.5}"
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 64
  batch_size: 1024
  n_epochs: 2
  gamma: 0.998
  policy_kwargs: "dict(net_arch=[32, 32], log_std_init=-1.0)"
"""


@pytest.fixture(scope="module")
def agent_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("residual")
    hp = root / "ppo.yml"
    hp.write_text(YAML)
    opts = TrainOptions(
        env_id="UAVTrack-Persistent-v0", out=str(root / "run"), hyperparams=str(hp), eval_episodes=0,
        task_episodes=0, bench_episodes=0, progress_bar=False, env_kwargs={"time_limit_s": 5.0},
    )  # fmt: skip
    res = train(opts)
    return res["final"]


def _episode_obs(n_frames=60, seed=7):
    env = UAVTrackVectorEnv(1, preset="persistent")
    obs, _ = env.reset(seed=seed)
    out = [obs[0].copy()]
    for _ in range(n_frames - 1):
        obs, *_ = env.step(np.array([[0.2, 0.0]]))
        out.append(obs[0].copy())
    return np.array(out)


def test_train_py_residual_agent_loads_and_its_actions_survive_save_and_load(agent_dir):
    seq = _episode_obs()
    runs = []
    for _ in range(2):
        ag = load_agent(agent_dir)
        assert ag.residual is not None and ag.meta["residual"] == {"base": "supervised_gl_sliding", "scale": 0.5}
        assert ag.observation_space.shape == (11,)
        acts = [ag.predict(o, episode_start=np.array([t == 0]), deterministic=True)[0] for t, o in enumerate(seq)]
        runs.append(np.array(acts))
    np.testing.assert_array_equal(runs[0], runs[1])
    cfg = preset_config("persistent")
    hi = np.array([cfg.aircraft.phi_max, cfg.aircraft.gamma_dot_max])
    assert np.all(np.abs(runs[0]) <= hi + 1e-6)


def test_action_depends_on_a_fix_seen_frames_earlier_and_resets_at_episode_start(agent_dir):
    ag = load_agent(agent_dir)
    seq = _episode_obs(200)
    blind = seq.copy()
    blind[1:, 2] = 0.0  # no detection after frame 0 ...
    other = blind.copy()
    other[0, 10] += 1.0  # ... and in the other history, frame 0's fix was 1 km further to the right
    a, b = [], []
    for t in range(len(seq)):
        start = np.array([t == 0])
        a.append(ag.predict(blind[t], episode_start=start)[0])
        b.append(ag.predict(other[t], episode_start=start)[0])
    late = np.abs(np.array(a[80:]) - np.array(b[80:])).max()
    assert late > 1e-5  # same observations since frame 1: any difference 4 s and more later is memory of frame 0
    # a new episode forgets: from the same first observation both histories act the same
    fa = ag.predict(blind[0], episode_start=np.array([True]))[0]
    fb = load_agent(agent_dir).predict(blind[0], episode_start=np.array([True]))[0]
    np.testing.assert_array_equal(fa, fb)


def test_harness_runs_the_residual_agent_batched_with_identical_metrics(agent_dir):
    """Identical by construction (issue 22 item 6): the agent's network runs row by row, so a row's action
    never depends on the batch (before, this relied on BLAS summing a (4, d) and a (2, d) batch alike,
    which fails on some CPUs by 7e-8). Every metric, not only two, is compared exactly."""
    seeds = range(1_000_000, 1_000_004)
    kw = {"time_limit_s": 20.0}
    r4, _ = run_episodes(agent_dir, "UAVTrack-Persistent-v0", seeds, batch=4, env_kwargs=kw)
    for batch in (1, 3):
        rb, _ = run_episodes(agent_dir, "UAVTrack-Persistent-v0", seeds, batch=batch, env_kwargs=kw)
        for x, y in zip(r4, rb, strict=True):
            assert x.keys() == y.keys() and all(x[k] == y[k] or x[k] != x[k] and y[k] != y[k] for k in x), batch


def test_zero_residual_is_the_baseline_and_bad_specs_are_refused():
    env = UAVTrackVectorEnv(3, preset="persistent")
    obs, _ = env.reset(seed=3)
    res = Residual(env, {"base": "supervised_gl_sliding", "scale": 0.5})
    from baselines import POLICIES

    base = POLICIES["supervised_gl_sliding"](env)
    for t in range(30):
        start = np.full(3, t == 0)
        feats, a_b = res.features(obs, start)
        a_ref, _ = base.predict(obs, episode_start=start)
        np.testing.assert_allclose(res.combine(a_b, np.zeros((3, 2))), a_ref, atol=1e-6)
        assert feats.shape == (3, 11 + 2 + 5) and np.all(feats[:, 13:].sum(axis=1) == 1.0)
        obs, *_ = env.step(a_ref)
    for bad in ({"base": "privileged_racetrack", "scale": 0.5}, {"base": "nope", "scale": 0.5},
                {"base": "gl_range", "scale": 3.0}, {"base": "gl_range"}):  # fmt: skip
        with pytest.raises(ValueError, match="residual"):
            check_spec(bad)


@pytest.mark.slow
def test_train_py_command_line_on_the_persistent_id_with_the_shipped_yaml(tmp_path):
    """`python train.py --env-id UAVTrack-Persistent-v0 --timesteps <small> --out <tmp>` with the shipped yaml."""
    import os
    import subprocess
    import sys

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = tmp_path / "run"
    cmd = [sys.executable, "train.py", "--env-id", "UAVTrack-Persistent-v0", "--timesteps", "2048", "--n-envs", "16",
           "--out", str(out), "--bench-episodes", "0", "--eval-episodes", "0", "--task-episodes", "0",
           "--no-progress-bar", "--env-kwargs", '{"time_limit_s": 5.0}']  # fmt: skip
    res = subprocess.run(cmd, cwd=repo, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    ag = load_agent(str(out / "final"))
    assert ag.meta["residual"]["base"] == "supervised_gl_sliding"
    obs = _episode_obs(3)
    a1 = [ag.predict(o, episode_start=np.array([t == 0]))[0] for t, o in enumerate(obs)]
    a2 = [load_agent(str(out / "final")).predict(obs[0], episode_start=np.array([True]))[0]]
    np.testing.assert_array_equal(a1[0], a2[0])


def test_the_clock_counts_frames_since_each_rows_episode_start():
    from agents.interface.residual import residual_space

    env = UAVTrackVectorEnv(2, preset="persistent")
    obs, _ = env.reset(seed=5)
    res = Residual(env, {"base": "supervised_gl_sliding", "scale": 0.25, "clock": True})
    T = preset_config("persistent").frame_steps
    seen = []
    for t in range(4):
        feats, a_b = res.features(obs, np.array([t == 0, t in (0, 2)]))  # row 1 restarts at frame 2
        assert feats.shape == (2, 11 + 2 + 5 + 1)
        seen.append(feats[:, -1] * T)
        obs, *_ = env.step(a_b)
    np.testing.assert_allclose(seen, [[0, 0], [1, 1], [2, 0], [3, 1]], atol=1e-3)
    np.testing.assert_allclose(res.terminal_features(obs[0], a_b[0], 0)[-1] * T, 4, atol=1e-3)
    assert residual_space(env.single_observation_space, res.spec).shape == (19,)
    assert check_spec({"base": "supervised_gl_sliding", "scale": 0.25, "clock": False}) == {
        "base": "supervised_gl_sliding", "scale": 0.25}  # fmt: skip
    with pytest.raises(ValueError, match="residual clock"):
        check_spec({"base": "supervised_gl_sliding", "scale": 0.25, "clock": "yes"})


def test_a_clock_agent_trains_loads_and_acts_on_the_elapsed_time(tmp_path):
    hp = tmp_path / "ppo.yml"
    hp.write_text(YAML.replace("'scale': 0.5}", "'scale': 0.5, 'clock': True}"))
    opts = TrainOptions(
        env_id="UAVTrack-Persistent-v0", out=str(tmp_path / "run"), hyperparams=str(hp), eval_episodes=0,
        task_episodes=0, bench_episodes=0, progress_bar=False, env_kwargs={"time_limit_s": 5.0},
    )  # fmt: skip
    final = train(opts)["final"]
    ag = load_agent(final)
    assert ag.meta["residual"]["clock"] is True and ag.model.observation_space.shape == (19,)
    o = _episode_obs(1)[0]
    # the same observation at every frame: the baseline restarts each time, only the clock moves
    acts = [ag.predict(o, episode_start=np.array([True]))[0] for _ in range(2)]
    np.testing.assert_array_equal(acts[0], acts[1])
    # the network reads the clock: the same features but the elapsed share give another action
    feats, _ = ag.residual.features(o[None], np.array([True]))
    assert feats[0, -1] == 0.0
    late = feats.copy()
    late[:, -1] = 0.9
    u0, _ = ag.model.predict(ag.normalize(feats), deterministic=True)
    u1, _ = ag.model.predict(ag.normalize(late), deterministic=True)
    assert np.abs(u1 - u0).max() > 1e-6


def test_with_the_clock_the_time_limit_is_a_true_end_for_the_learner():
    from agents.training.vecenvs import make_train_vec_env

    for clock, expect in ((False, True), (True, False)):
        spec = {"base": "supervised_gl_sliding", "scale": 0.25, **({"clock": True} if clock else {})}
        venv = make_train_vec_env("UAVTrack-Persistent-v0", 2, 0, "fast", {"time_limit_s": 0.5}, spec)
        venv.reset()
        for _ in range(30):
            _, _, dones, infos = venv.step(np.zeros((2, 2), np.float32))
            if dones.any():
                break
        assert dones.all() and all(info.get("TimeLimit.truncated") is expect for info in infos)
        assert infos[0]["terminal_observation"].shape == ((19,) if clock else (18,))
        venv.close()
