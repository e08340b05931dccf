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
    from agents.cli import build_parser
    from agents.harness.benchmark import BenchmarkOptions

    text = build_parser(BenchmarkOptions, "x").format_help()
    assert "(default: [])" not in text and "(default: none)" in text


def test_the_printed_tables_fit_120_columns_and_the_other_formats_hold_the_same_numbers(capsys, tmp_path):
    """Every default policy of a persistent and a pursuit id (11 and 8): the compact tables are <= 120 wide;
    csv and markdown (table.md, unchanged) from the same summary."""
    import csv
    import io
    import json

    from agents.commands import evaluate_main
    from agents.harness.report import format_table

    out = tmp_path / "o"
    argv = ["--env-ids", "UAVTrack-Persistent-v1", "UAVTrack-v0", "--episodes", "2", "--no-plots", "--out", str(out)]
    argv += ["--env-kwargs", '{"time_limit_s": 2}', "--n-boot", "20", "--n-perm", "20", "--no-progress-bar"]
    assert evaluate_main(argv) == 0
    text = capsys.readouterr().out
    run = json.loads((out / "summary.json").read_text())
    assert len(run["summary"]["UAVTrack-Persistent-v1"]) >= 10 and len(run["summary"]["UAVTrack-v0"]) >= 8
    assert max(len(line) for line in text.splitlines()) <= 120
    assert (
        "supervised_gl_sliding_deviated" in text and "privileged_weave *" in text and "detect: frac. detectable" in text
    )
    assert (out / "table.md").read_text().startswith("### UAVTrack-Persistent-v1")  # the file stays markdown
    args = (run["summary"], run["paired"], run["env_kinds"], run["roles"])
    rows = list(csv.DictReader(io.StringIO(format_table(*args, fmt="csv"))))
    mean = {(r["policy"], r["metric"]): float(r["value"]) for r in rows if r["table"] == "mean"}
    s = run["summary"]["UAVTrack-v0"]["gl_range"]["time_in_view_s"]
    assert mean[("gl_range", "time_in_view_s")] == s["mean"]
    assert f"{s['mean']:.1f}±{(s['hi'] - s['lo']) / 2:.1f}" in text
    assert format_table(*args, fmt="markdown") in (out / "table.md").read_text()


def test_an_unknown_table_format_is_one_line_and_status_2(capsys):
    import pytest

    from agents.commands import evaluate_main

    with pytest.raises(SystemExit) as e:  # argparse's exit, one line (agents.cli.OneLineParser)
        evaluate_main(["--format", "html", "--policies", "gl_range"])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "compact" in err


def _overlaps(boxes) -> bool:
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def test_the_figures_have_labels_that_do_not_overlap_a_legend_for_the_marks_and_a_handful_of_paths(tmp_path):
    """11 policies on a persistent id: the box plot's names and ticks are apart, its legend names the mean
    marker; the trajectory plot draws 4 paths and one target, its legend inside the figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from agents.harness.benchmark import BenchmarkOptions, run_benchmark
    from agents.harness.report import MAX_TRAJECTORIES, box_figure, trajectory_figure

    env_id = "UAVTrack-Persistent-v1"
    opts = BenchmarkOptions(env_ids=[env_id], episodes=2, out=str(tmp_path), progress_bar=False, n_boot=20, n_perm=20)
    opts.env_kwargs = {"time_limit_s": 2.0}
    res = run_benchmark(opts)
    per, series = res["episodes"][env_id], res["series"][env_id]
    assert len(per) >= 10 and len(res["plots"]) == 4 and all((tmp_path / p).exists() for p in res["plots"])

    fig = box_figure(env_id, per, "persistent")
    FigureCanvasAgg(fig).draw()
    r = fig.canvas.get_renderer()
    for ax in fig.axes:
        if ax.get_visible():
            assert not _overlaps([t.get_window_extent(r) for t in ax.get_yticklabels() if t.get_text()])
            assert not _overlaps([t.get_window_extent(r) for t in ax.get_xticklabels() if t.get_text()])
    assert {t.get_text() for t in fig.axes[0].get_yticklabels()} == set(per)
    marks = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "mean" in marks and "median" in marks

    fig = trajectory_figure(env_id, per, series, 0, "persistent", res["roles"])
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    paths = [line for line in ax.get_lines() if line.get_label() in per]
    assert len(paths) == MAX_TRAJECTORIES == 4
    assert all(res["roles"][line.get_label()] != "privileged" for line in paths)
    ours = [p for p in per if res["roles"][p] != "privileged"]
    best = max(ours, key=lambda p: sum(e["frac_horizon_detectable"] for e in per[p]))
    assert paths[0].get_label() == best
    entries = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(entries) <= 8 and entries.count("target") == 1
    assert fig.bbox.contains(*fig.legends[0].get_window_extent().min)
    targets = [series[p]["traj"][0]["target"] for p in per]  # one target path: the same for every policy
    assert all((t == targets[0]).all() for t in targets)
