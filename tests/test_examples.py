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


def test_trailing_gap_counts_the_frames_out_of_view_at_the_end():
    nan = float("nan")
    gap = _example("persistent_headroom").trailing_gap([[1.0, nan, nan, nan], [nan, 2.0, 3.0, 4.0], [nan, nan]])
    assert gap.tolist() == [0.75, 0.0, 1.0]


@pytest.mark.slow
def test_persistent_headroom_measures_against_the_harness(tmp_path):
    """Short episodes: the base row is the harness's supervised law, the oracle bounds every variant."""
    import numpy as np

    from agents.harness.episodes import run_episodes

    mod = _example("persistent_headroom")
    env_id, seeds, kw = "UAVTrack-Persistent-v0", [3, 4, 5], {"time_limit_s": 40.0}
    r = mod.headroom(env_id, seeds, kw)
    rows, _ = run_episodes("supervised_gl_sliding", env_id, seeds, env_kwargs=kw)
    assert r["supervised_gl_sliding"] == np.mean([x["frac_horizon_in_view"] for x in rows])
    variants = r["supervisor_parameters"]
    assert set(variants) == {f"{k}={v:g}" for k, vs in mod.SUPERVISOR_GRID.items() for v in vs}
    oracle = r["per_episode_oracle"]["mean"]
    assert all(oracle >= v["mean"] - 1e-12 for v in variants.values()) and oracle >= r["supervised_gl_sliding"]
    for v in variants.values():
        assert abs(v["mean"] - v["diff"] - r["supervised_gl_sliding"]) < 1e-12
    priv, _ = run_episodes("privileged_racetrack", env_id, seeds, env_kwargs=kw)
    assert r["privileged_racetrack"]["mean"] == np.mean([x["frac_horizon_in_view"] for x in priv])
    assert 0.0 <= r["trailing_gap"]["mean"] <= 1.0
