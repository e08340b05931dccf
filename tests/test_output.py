"""Output people can read: unknown names answered with the valid ones, train.py saying where it writes first."""

from __future__ import annotations


def test_a_mistyped_policy_name_is_answered_with_the_registered_names(capsys, tmp_path):
    from agents.commands import evaluate_main
    from baselines import POLICIES

    code = evaluate_main(["--policies", "gl_rang", "--env-ids", "UAVTrack-v0", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "did you mean 'gl_range'?" in err and all(name in err for name in POLICIES)
    assert not (tmp_path / "o").exists()


def test_train_prints_its_run_folder_first_and_a_line_per_evaluation(capsys, tmp_path):
    from agents.commands import train_main

    out = tmp_path / "run"
    argv = ["--env-id", "UAVTrack-v0", "--timesteps", "1024", "--n-envs", "2", "--eval-freq", "512"]
    argv += ["--eval-episodes", "1", "--task-episodes", "1", "--bench-episodes", "0", "--no-progress-bar"]
    argv += ["--out", str(out), "--env-kwargs", '{"time_limit_s": 3}']
    assert train_main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"run folder: {out}"
    evals = [line for line in lines if line.startswith("evaluation at ")]
    assert len(evals) == 1 and "time_in_view_s" in evals[0]  # one rollout (2 envs x n_steps 1024) ends at 2,048


def test_help_says_none_for_empty_list_defaults():
    from agents.benchmark import BenchmarkOptions
    from agents.cli import build_parser

    text = build_parser(BenchmarkOptions, "x").format_help()
    assert "(default: [])" not in text and "(default: none)" in text
