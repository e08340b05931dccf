"""train.py end to end, run records, and resuming (timesteps and VecNormalize statistics continue)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
import yaml

from agents.files.hparams import HYPERPARAMS_DIR, load_hyperparams, parse_literal, split_hyperparams
from agents.files.loading import load_agent
from agents.files.saving import agent_metadata
from agents.training.options import TrainOptions
from agents.training.trainer import train

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = sys.executable


@pytest.mark.slow
def test_train_py_end_to_end_leaves_a_loadable_model(tmp_path):
    out = tmp_path / "run"
    cmd = [PY, "train.py", "--timesteps", "2048", "--out", str(out), "--n-envs", "2", "--eval-freq", "1024"]
    cmd += ["--eval-episodes", "1", "--checkpoint-freq", "1024", "--bench-episodes", "1", "--no-progress-bar"]
    cmd += ["--env-kwargs", '{"time_limit_s": 10.0}']  # short episodes keep evaluation and benchmark quick
    env = {**os.environ, "PYTHONPATH": REPO}
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=240, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "gl_range" in res.stdout and "ppo_final" in res.stdout  # the benchmark table was printed
    agent = load_agent(str(out / "final"))
    assert agent.num_timesteps == 2048
    for sub in ("best", "checkpoints/step_000001024", "checkpoints/step_000002048"):
        assert os.path.isfile(out / sub / "model.zip") and os.path.isfile(out / sub / "vecnormalize.json"), sub
        assert not os.path.exists(out / sub / "vecnormalize.pkl"), sub  # no pickle is written
    rec = json.loads((out / "run.json").read_text())
    assert rec["seed"] == 0 and rec["final_timesteps"] == 2048 and rec["fps"] > 0
    assert rec["git_commit"] and "stable_baselines3" in rec["packages"] and "torch" in rec["packages"]
    assert rec["env_config"]["task"]["time_limit_s"] == 10.0 and rec["options"]["env_kwargs"] == {"time_limit_s": 10.0}
    assert rec["hyperparams"]["gamma"] == load_hyperparams("UAVTrack-v0")["gamma"]
    assert os.listdir(out / "tb"), "no TensorBoard log"
    assert (out / "benchmark" / "episodes.csv").is_file()


def _obs_count(folder):
    with open(os.path.join(folder, "vecnormalize.json")) as f:
        rms = json.load(f)["obs_rms"]
    return rms["count"], np.array(rms["mean"])


def test_resume_continues_timesteps_and_normalisation(tmp_path, tiny_hp):
    common = dict(hyperparams=tiny_hp, n_envs=2, eval_episodes=0, bench_episodes=0, progress_bar=False)
    first = train(TrainOptions(timesteps=256, out=str(tmp_path / "a"), checkpoint_freq=128, **common))
    c1, m1 = _obs_count(first["final"])
    assert c1 > 256  # one update per env step (+ resets)
    second = train(TrainOptions(timesteps=512, out=str(tmp_path / "b"), resume=first["final"], **common))
    assert load_agent(second["final"]).num_timesteps == 512
    c2, m2 = _obs_count(second["final"])
    # statistics continued: 256 more env steps on top of the first run's count (a fresh start would give ~c1)
    assert 256 <= c2 - c1 <= 256 + 4
    assert not np.allclose(m1, m2)
    rec = json.loads((tmp_path / "b" / "run.json").read_text())
    assert rec["start_timesteps"] == 256 and rec["resumed_from"].endswith("model.zip")
    # resuming a run that already reached its budget is refused, before any folder is made
    with pytest.raises(ValueError, match="already at the run's budget --timesteps 512"):
        train(TrainOptions(timesteps=512, out=str(tmp_path / "c"), resume=second["final"], **common))
    assert not (tmp_path / "c").exists()


def test_bad_options_raise():
    with pytest.raises(ValueError, match="algo"):
        TrainOptions(algo="dqn").validate()
    with pytest.raises(ValueError, match="seed"):
        TrainOptions(seed=2_000_000).validate()
    with pytest.raises(ValueError, match="no hyper-parameters"):
        load_hyperparams("CartPole-v1")
    with pytest.raises(FileNotFoundError, match="no agent at"):
        train(TrainOptions(resume="/nonexistent/run/final", bench_episodes=0, progress_bar=False))


def test_zoo_style_entry_is_parsed_like_rl_zoo():
    algo_kwargs, setup = split_hyperparams(load_hyperparams("UAVTrack-v0"))
    assert setup["env_wrapper"] == ["agents.wrappers.UnitActionWrapper"]
    assert setup["normalize"]["norm_obs"] is True
    assert isinstance(algo_kwargs["policy_kwargs"], dict)
    assert "n_timesteps" not in algo_kwargs and "normalize" not in algo_kwargs


def test_train_leaves_torch_threads_alone_and_saves_the_trained_envs_bounds(tmp_path, tiny_hp):
    before = torch.get_num_threads()
    torch.set_num_threads(3)
    try:
        kw = {"phi_max_deg": 30.0, "gamma_dot_max": 0.3}
        opts = TrainOptions(timesteps=128, out=str(tmp_path / "run"), hyperparams=tiny_hp, n_envs=2, env_kwargs=kw)
        opts.eval_episodes, opts.bench_episodes, opts.checkpoint_freq, opts.progress_bar = 0, 0, 64, False
        summary = train(opts)
        assert torch.get_num_threads() == 3
        for folder in (summary["final"], str(tmp_path / "run" / "checkpoints" / "step_000000128")):
            meta = json.loads(open(os.path.join(folder, "agent.json")).read())
            np.testing.assert_allclose(meta["action_high"], [np.radians(30.0), 0.3], rtol=1e-6)
            np.testing.assert_allclose(meta["action_low"], [-np.radians(30.0), -0.3], rtol=1e-6)
        agent = load_agent(summary["final"])
        assert torch.get_num_threads() == 3
        a, _ = agent.predict(np.zeros((4, 8), dtype=np.float32))
        assert np.all(np.abs(a) <= [np.radians(30.0) + 1e-6, 0.3 + 1e-6])
    finally:
        torch.set_num_threads(before)


def test_agent_metadata_uses_the_env_kwargs():
    class Model:
        num_timesteps = 7

    default = agent_metadata(Model(), "UAVTrack-v0", "ppo", None)
    narrow = agent_metadata(Model(), "UAVTrack-v0", "ppo", None, {"phi_max_deg": 20.0})
    assert default["action_high"][0] == pytest.approx(np.radians(45.0))
    assert narrow["action_high"][0] == pytest.approx(np.radians(20.0))
    assert narrow["action_high"][1] == default["action_high"][1] and narrow["num_timesteps"] == 7


@pytest.mark.parametrize("key", ["policy_kwargs", "normalize"])
def test_yaml_strings_run_no_code(tmp_path, monkeypatch, key):
    monkeypatch.chdir(tmp_path)
    hp = load_hyperparams("UAVTrack-v0")
    hp[key] = "__import__('os').system('touch MARKER') or False"
    path = tmp_path / "evil.yml"
    path.write_text(yaml.safe_dump({"UAVTrack-v0": hp}))
    opts = TrainOptions(hyperparams=str(path), out=str(tmp_path / "run"), bench_episodes=0, progress_bar=False)
    with pytest.raises(ValueError, match=rf"evil\.yml: UAVTrack-v0: {key} = .*is not allowed"):
        train(opts)
    assert not (tmp_path / "MARKER").exists() and not os.path.exists(os.path.join(REPO, "MARKER"))
    for text in ("open('x')", "nn.Module", "dict(**{'a': 1})", "[1, 2] + [3]", "os.system", "lambda: 0"):
        with pytest.raises(ValueError, match="is not allowed"):
            parse_literal(text, "f.yml: E: k")


def _old_split(hp):
    """The parsing train.py did with eval() before parse_literal (the reference; trusted input only)."""
    hp = dict(hp)
    norm = hp.pop("normalize", False)
    norm = eval(norm) if isinstance(norm, str) else norm
    pk = hp.get("policy_kwargs")
    return ({} if norm is True else norm), (eval(pk, {"dict": dict}) if isinstance(pk, str) else pk)


def test_repo_yaml_parses_to_the_same_values_as_before():
    with open(os.path.join(HYPERPARAMS_DIR, "ppo.yml")) as f:
        table = yaml.safe_load(f)
    for env_id in table:
        algo_kwargs, setup = split_hyperparams(load_hyperparams(env_id))
        norm, pk = _old_split(load_hyperparams(env_id))
        assert setup["normalize"] == norm and algo_kwargs["policy_kwargs"] == pk, env_id
    algo_kwargs, setup = split_hyperparams(load_hyperparams("UAVTrack-v0"))
    assert setup["normalize"] == {"norm_obs": True, "norm_reward": True}
    assert algo_kwargs["policy_kwargs"] == {"net_arch": [64, 64], "log_std_init": -0.5}


def test_rl_zoo_yaml_strings_parse_like_eval():
    rl_zoo3 = pytest.importorskip("rl_zoo3")
    import glob

    from torch import nn

    n, refused = 0, []
    for path in sorted(glob.glob(os.path.join(os.path.dirname(rl_zoo3.__file__), "hyperparams", "*.yml"))):
        with open(path) as f:
            table = yaml.safe_load(f)
        for entry in table.values():
            for key, text in entry.items():
                if isinstance(text, str) and key in ("policy_kwargs", "normalize", "replay_buffer_kwargs"):
                    n += 1
                    try:
                        value = parse_literal(text, key)
                    except ValueError:
                        refused.append(text)
                        continue
                    assert value == eval(text, {"dict": dict, "nn": nn}), text
    assert n > 50 and all("RMSpropTFLike" in t for t in refused), refused


def test_task_metrics_reach_tensorboard_and_the_budget_sets_the_schedule(tmp_path):
    """A tiny persistent-id run: task/* metrics from the harness are logged to TensorBoard."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "run"
    opts = TrainOptions(
        env_id="UAVTrack-Persistent-v0", timesteps=4096, n_envs=8, out=str(out), eval_episodes=1, task_episodes=2,
        eval_freq=1024, bench_episodes=0, progress_bar=False, env_kwargs={"time_limit_s": 5.0},
    )  # fmt: skip
    res = train(opts)
    assert "final" in res
    run = json.load(open(out / "run.json"))
    assert run["options"]["checkpoint_freq"] == 100_000  # None: max(100,000, budget / 10)
    events = [os.path.join(d, f) for d, _, fs in os.walk(out / "tb") for f in fs if "tfevents" in f]
    tags = set()
    for e in events:
        acc = EventAccumulator(e)
        acc.Reload()
        tags |= set(acc.Tags()["scalars"])
    assert {"task/frac_horizon_in_view", "task/left_band", "task/reacquisitions"} <= tags, sorted(tags)
