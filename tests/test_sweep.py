"""uavtrack-sweep (agents.scale.sweep): a small two-trial sweep on a local Ray, the spec's validation, the missing
extra."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
import yaml

from agents.scale.sweep import main
from agents.scale.sweepspec import check_spec, load_spec, settings, trial_name

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TRAIN = {
    "n_envs": 4, "eval_freq": 1024, "eval_episodes": 1, "task_episodes": 2, "bench_episodes": 2,
    "checkpoint_freq": 1024, "env_kwargs": {"time_limit_s": 5.0},
}  # fmt: skip
SPEC = {
    "env_ids": ["UAVTrack-v0"],
    "seeds": [0],
    "timesteps": 2048,
    "hyperparams": {"learning_rate": [3.0e-4, 1.0e-4], "n_steps": [256]},  # 2 trials of 2 rollouts of 1024
    "train": TRAIN,
    "metric": "frac_in_view",
    "mode": "max",
}


def _tree(root) -> set[str]:
    """The files of a run folder, relative; TensorBoard event files (named by host and time) by their folder."""
    out = set()
    for d, _, files in os.walk(root):
        for f in files:
            rel = os.path.relpath(os.path.join(d, f), root)
            out.add(os.path.dirname(rel) + "/<tfevents>" if "tfevents" in f else rel)
    return out


@pytest.fixture
def local_ray():
    """A local Ray of 2 CPUs for the test, shut down after it."""
    pytest.importorskip("ray.tune", reason='needs the ray extra: pip install -e ".[ray]"')
    from agents.rayutil import init_ray

    ray = init_ray(None, num_cpus=2)
    yield ray
    ray.shutdown()


def test_two_trial_sweep_writes_train_py_run_folders_the_best_agent_and_a_summary(tmp_path, local_ray, capsys):
    from agents.files.loading import load_agent
    from agents.training.options import TrainOptions
    from agents.training.trainer import train

    config = tmp_path / "sweep.yml"
    config.write_text(yaml.safe_dump(SPEC))
    out = tmp_path / "sweep"
    assert main(["--config", str(config), "--out", str(out), "--bench-episodes", "2", "--no-progress"]) == 0
    assert "sweep_best" in capsys.readouterr().out  # the benchmark table was printed

    # the reference: the same training by train() (what train.py runs), in its own folder
    spec = load_spec(str(config))
    ref = tmp_path / "ref"
    first = settings(spec)[0]
    train(TrainOptions(**TRAIN, env_id="UAVTrack-v0", seed=0, timesteps=2048, hp=first["hp"], out=str(ref),
                       progress_bar=False))  # fmt: skip
    names = sorted(os.listdir(out / "trials"))
    assert names == sorted(trial_name({"env_id": "UAVTrack-v0", "seed": 0, "setting": s}) for s in settings(spec))
    ref_run = json.loads((ref / "run.json").read_text())
    for name in names:
        run = out / "trials" / name
        assert _tree(run) == _tree(ref), name
        rec = json.loads((run / "run.json").read_text())
        assert set(rec) == set(ref_run) and rec["status"] == "finished" and rec["final_timesteps"] == 2048
        assert load_agent(str(run / "final")).num_timesteps == 2048
    lrs = {json.loads((out / "trials" / n / "run.json").read_text())["hyperparams"]["learning_rate"] for n in names}
    assert lrs == {3.0e-4, 1.0e-4}  # each trial trained its own setting

    record = json.loads((out / "sweep.json").read_text())
    assert record["spec"] == spec.as_dict() and len(record["trials"]) == 2
    assert all(t["status"] == "ok" and t["error"] is None and t["metric"] is not None for t in record["trials"])
    assert all("benchmark/frac_in_view" in t["metrics"] and t["metrics"]["timesteps"] == 2048 for t in record["trials"])
    best = record["best"]["UAVTrack-v0"]
    assert best["metric"] == max(t["metric"] for t in record["trials"])
    agent = load_agent(str(out / "best" / "UAVTrack-v0"))
    assert agent.num_timesteps == 2048 and agent.meta["env_id"] == "UAVTrack-v0"
    assert (out / "benchmark" / "UAVTrack-v0" / "episodes.csv").is_file()
    assert {s["setting"] for s in record["seed_spread"]} == {s["tag"] for s in settings(spec)}
    summary = (out / "summary.md").read_text()
    assert all(n in summary for n in names) and "| sweep_best |" in summary and "gl_range" in summary
    assert not any(p.name.startswith(("tune", "ray_results")) for p in tmp_path.iterdir() if p.name != "sweep")

    # results are never lost: a second sweep into the folder is refused; --resume continues it (nothing left to run)
    assert main(["--config", str(config), "--out", str(out), "--no-progress"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["--out", str(out), "--resume", "--bench-episodes", "2", "--no-progress"]) == 0
    again = json.loads((out / "sweep.json").read_text())
    assert [t["metric"] for t in again["trials"]] == [t["metric"] for t in record["trials"]]
    first = record["wall_time_segments_s"]
    assert len(first) == 1 and again["wall_time_segments_s"][0] == first[0]  # the first run's time is kept
    assert len(again["wall_time_segments_s"]) == 2 and again["wall_time_s"] > first[0]


def test_failed_trials_are_recorded_and_the_command_exits_1_in_one_line(tmp_path, local_ray, capsys):
    # valid names and values for the spec, refused by PPO when the trial builds the model: both trials fail at once
    config = _write(tmp_path, hyperparams={"batch_size": [1]}, seeds=[0, 1])
    out = tmp_path / "sweep"
    assert main(["--config", config, "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no trial of UAVTrack-v0 (2 trials) finished" in err[0] and "batch_size" in err[0], err
    record = json.loads((out / "sweep.json").read_text())
    assert [t["status"] for t in record["trials"]] == ["error", "error"]
    assert all("refused the hyper-parameters" in t["error"] for t in record["trials"]), record["trials"]
    assert record["best"] == {"UAVTrack-v0": None} and not (out / "best").exists()
    assert (out / "summary.md").read_text().count("| error: ") == 2  # shown, not hidden


def _write(tmp_path, **changes) -> str:
    spec = {**SPEC, **changes}
    spec = {k: v for k, v in spec.items() if v is not None}
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump(spec))
    return str(path)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"seedz": [0]}, r"unknown key.*seedz.*allowed"),
        ({"env_ids": []}, r"env_ids: .* non-empty list"),
        ({"env_ids": ["CartPole-v1"]}, r"env_ids: .*not a uavtrack env"),
        ({"seeds": [0, 1000]}, r"seeds: 1000 must be an integer in \[0, 1000\)"),
        ({"seeds": None}, r"seeds: missing"),
        ({"timesteps": 0}, r"timesteps: 0 must be an integer >= 1"),
        ({"metric": "accuracy"}, r"metric: 'accuracy' is not a metric \(one of .*frac_horizon_in_view"),
        ({"metric": "frac_horizon_in_view"}, r"metric: 'frac_horizon_in_view' is not measured on UAVTrack-v0"),
        ({"mode": "best"}, r"mode: 'best' must be max or min"),
        ({"mode": None}, r"mode: missing"),
        ({"train": {"out": "x"}}, r"train: \['out'\] not allowed .*eval_episodes"),
        ({"train": {"eval_episodes": -1}}, r"train: eval_episodes and bench_episodes must be >= 0"),
        ({"train": {"task_episodes": 0}}, r"train: task_episodes must be >= 1"),
        ({"hyperparams": {"learning_rate": []}}, r"hyperparams: learning_rate: .* non-empty list"),
        ({"hyperparams": {"learnin_rate": [1.0e-4]}}, r"hyperparams: .*unknown hyper-parameter.*learnin_rate"),
        ({"hyperparams": {"learning_rate": ["1e-4"]}}, r"hyperparams: learning_rate: '1e-4' is a string to YAML"),
    ],
)
def test_spec_errors_name_the_file_and_the_key(tmp_path, changes, match):
    path = _write(tmp_path, **changes)
    with pytest.raises(ValueError, match=match) as e:
        load_spec(path)
    assert str(e.value).startswith(path)


def test_bad_spec_exits_2_before_ray_or_any_folder(tmp_path, capsys):
    out = tmp_path / "sweep"
    assert main(["--config", _write(tmp_path, seeds=[-1]), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "seeds: -1" in err and len(err.strip().splitlines()) == 1 and not out.exists()
    assert main(["--out", str(out)]) == 2 and "--config" in capsys.readouterr().err


def test_the_example_spec_is_valid():
    spec = load_spec(os.path.join(REPO, "agents", "hyperparams", "sweep_persistent.yml"))
    assert spec.env_ids == ["UAVTrack-Persistent-v0"] and spec.n_trials == len(spec.seeds) * len(settings(spec)) > 2
    assert check_spec(spec.as_dict()).as_dict() == spec.as_dict()


def test_spec_json_reads_back_as_the_same_spec(tmp_path):
    spec = load_spec(_write(tmp_path, hyperparams={"learning_rate": [1.0e-5, 3.0e-4]}))
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec.as_dict()))  # as the sweep writes it (1e-05: a string to YAML 1.1, not to JSON)
    assert load_spec(str(path)).as_dict() == spec.as_dict()


def test_without_ray_the_command_says_how_to_install_it_in_one_line(tmp_path):
    code = (
        "import sys; sys.modules['ray'] = None\n"  # import ray raises ImportError, as without the extra
        "from agents.scale.sweep import main\n"
        f"sys.exit(main(['--config', {_write(tmp_path)!r}, '--out', {str(tmp_path / 'o')!r}]))"
    )
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "needs Ray" in lines[0] and 'pip install -e ".[ray]"' in lines[0], lines
    assert not (tmp_path / "o").exists()
