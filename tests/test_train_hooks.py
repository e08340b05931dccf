"""The training hooks a tuner uses: hyper-parameter overrides (``--hp``) and the ``report`` callback."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from agents.files.hparams import hyperparam_names
from agents.harness.metrics import METRIC_TABLE, METRICS
from agents.training.options import TrainOptions
from agents.training.trainer import train

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_hp_overrides_reach_the_model_and_run_json(tmp_path, tiny_hp, monkeypatch):
    import agents.training.trainer as training

    seen = {}
    real = training._train_locked

    def spy(opts, model, *args):
        seen["lr"], seen["n_epochs"] = model.learning_rate, model.n_epochs
        return real(opts, model, *args)

    monkeypatch.setattr(training, "_train_locked", spy)
    out = tmp_path / "run"
    hp = {"learning_rate": 1.25e-4, "n_epochs": 2}
    train(TrainOptions(timesteps=128, out=str(out), hyperparams=tiny_hp, bench_episodes=0, progress_bar=False, hp=hp))
    assert seen == {"lr": 1.25e-4, "n_epochs": 2}
    rec = json.loads((out / "run.json").read_text())
    assert rec["hp_overrides"] == hp and rec["options"]["hp"] == hp
    assert rec["hyperparams"]["learning_rate"] == 1.25e-4 and rec["hyperparams"]["n_steps"] == 64  # yaml kept


def test_bad_hp_overrides_are_refused_before_the_run_folder(tmp_path, tiny_hp):
    out = tmp_path / "run"
    common = dict(out=str(out), hyperparams=tiny_hp, bench_episodes=0, progress_bar=False)
    with pytest.raises(ValueError, match=r"unknown hyper-parameter.*learnin_rate.*allowed.*learning_rate"):
        train(TrainOptions(hp={"learnin_rate": 1e-4}, **common))
    with pytest.raises(ValueError, match="must be a number or 'lin_<x>'"):  # the yaml's own rule (lin_<x> schedules)
        train(TrainOptions(hp={"learning_rate": "lin_fast"}, **common))
    with pytest.raises(ValueError, match="policy_kwargs"):  # parsed by the literal parser, like the yaml
        train(TrainOptions(hp={"policy_kwargs": "dict(net_arch=__import__('os'))"}, **common))
    with pytest.raises(ValueError, match="hp = .* must be a dict"):
        TrainOptions(hp=[1]).validate()
    assert not out.exists()
    assert "learning_rate" in hyperparam_names() and "n_envs" in hyperparam_names() and "env" not in hyperparam_names()


def test_hp_flag_parses_a_json_object(tmp_path):
    cmd = [sys.executable, "train.py", "--hp", '{"learnin_rate": 1}', "--out", str(tmp_path / "r")]
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "unknown hyper-parameter" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_report_gets_the_task_metrics_each_evaluation_and_the_benchmark_at_the_end(tmp_path, tiny_hp):
    calls = []
    out = tmp_path / "run"
    opts = TrainOptions(
        timesteps=384, out=str(out), hyperparams=tiny_hp, eval_freq=128, eval_episodes=1, task_episodes=2,
        bench_episodes=2, progress_bar=False, env_kwargs={"time_limit_s": 5.0},
    )  # fmt: skip
    summary = train(opts, report=lambda d: calls.append(d))
    periodic, last = calls[:-1], calls[-1]
    assert [c["timesteps"] for c in periodic] == [128, 256, 384]  # one per task-metric evaluation (rollouts of 128)
    names = {m.name for m in METRIC_TABLE}
    for c in periodic:
        assert "frac_in_view" in c and "rms_px" in c and set(c) - {"timesteps"} <= names
    assert last["done"] is True and last["timesteps"] == 384
    assert last["run_dir"] == str(out) and last["final"] == summary["final"] and last["fps"] == summary["fps"]
    assert last["frac_in_view"] == periodic[-1]["frac_in_view"]  # the final model was evaluated at 384 already
    agent = summary["benchmark"]["UAVTrack-v0"]["ppo_final"]
    assert last["benchmark"] == {m: agent[m]["mean"] for m in METRICS}


def test_the_closing_benchmark_drops_best_when_it_is_final(tmp_path):
    """best/ saved at the final timestep is the final agent: the run's table would repeat every row."""
    import json

    from agents.training.trainer import _same_point

    for name, steps in (("final", 4096), ("best", 4096), ("earlier", 2048)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "agent.json").write_text(json.dumps({"num_timesteps": steps}))
    assert _same_point(str(tmp_path / "best"), str(tmp_path / "final"))
    assert not _same_point(str(tmp_path / "earlier"), str(tmp_path / "final"))
    assert not _same_point(str(tmp_path / "missing"), str(tmp_path / "final"))
