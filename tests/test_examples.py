"""The examples run as the README shows them."""

from __future__ import annotations

import importlib.util
import os

import pytest
from PIL import Image

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _example(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(REPO, "examples", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_record_episode_writes_the_video_a_gif_and_a_still(tmp_path):
    pytest.importorskip("moviepy", reason='needs the video extra: pip install -e ".[video]"')
    pytest.importorskip("imageio", reason='needs the video extra: pip install -e ".[video]"')
    still = tmp_path / "still.png"
    out = _example("record_episode").main(
        ["--out", str(tmp_path / "v"), "--gif", "--still", str(still), "--max-steps", "12"]
    )
    assert out["steps"] == 12 and os.path.getsize(out["mp4"]) > 1000 and os.path.getsize(out["gif"]) > 1000
    with Image.open(still) as im:
        assert im.size[0] > 400 and im.size[1] > 300


def test_the_custom_policy_example_runs_in_the_harness_from_the_repo_root(tmp_path, monkeypatch, capsys):
    from agents.commands import evaluate_main

    monkeypatch.chdir(REPO)
    argv = ["--policies", "gl_range", "mine=examples.custom_policy:ProportionalPolicy", "--env-ids", "UAVTrack-v0"]
    argv += ["--episodes", "2", "--env-kwargs", '{"time_limit_s": 4.0}', "--n-boot", "100", "--n-perm", "100"]
    argv += ["--no-plots", "--no-progress-bar", "--out", str(tmp_path / "out")]
    assert evaluate_main(argv) == 0
    rows = [line.split("  ")[0] for line in capsys.readouterr().out.splitlines()]  # the compact table's first column
    assert "mine" in rows and "mine - gl_range" in rows
