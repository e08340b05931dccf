"""experiments/reproduce_tables.py: the manifest follows results/, and check finds a rerun's differences."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from agents.harness.benchmark import BenchmarkOptions, run_benchmark
from agents.harness.episodes import RENAMED, TUNED_LAW_FACTORY
from experiments import reproduce_tables as rt

REPO = Path(__file__).resolve().parents[1]
SHORT = {"time_limit_s": 6.0}  # 120 frames per episode at most


def test_the_committed_manifest_is_up_to_date_with_results(monkeypatch):
    monkeypatch.chdir(REPO)  # the manifest names folders and agents relative to the checkout's root
    assert rt.published_folders(), "no published folder found under results/"
    stale = rt.stale_folders(rt.MANIFEST_CSV, rt.RESULTS)
    assert stale == [], f"regenerate with `python -m experiments.reproduce_tables manifest --overwrite`: {stale}"
    with open(rt.MANIFEST_MD) as f:
        assert f.read() == rt.manifest_markdown(rt.manifest(rt.RESULTS))


def test_a_stale_checksum_is_named_and_a_differing_manifest_not_overwritten(tmp_path, monkeypatch):
    for name in ("UAVTrack-Wind-v0", "UAVTrack-Wind-v0-moderate"):  # baselines only: no agent to find
        shutil.copytree(REPO / "results" / "wind-test" / name, tmp_path / "results" / "wind-test" / name)
    monkeypatch.chdir(tmp_path)
    rows = rt.manifest("results")
    assert [r["folder"] for r in rows] == [
        "results/wind-test/UAVTrack-Wind-v0",
        "results/wind-test/UAVTrack-Wind-v0-moderate",
    ]
    assert '"sigma_u": 2.12' in rows[1]["command"] and "--append-results" not in rows[0]["command"]
    assert rt.write_manifest(rows, "docs/t.csv", "docs/t.md") == ["docs/t.csv", "docs/t.md"]
    assert rt.stale_folders("docs/t.csv", "results") == []
    path = tmp_path / "results" / "wind-test" / "UAVTrack-Wind-v0-moderate" / "episodes.csv"
    path.write_bytes(path.read_bytes().replace(b"gl_range", b"gl_rangE", 1))
    assert rt.stale_folders("docs/t.csv", "results") == [
        "results/wind-test/UAVTrack-Wind-v0-moderate: episodes_csv_sha256 changed"
    ]
    with pytest.raises(ValueError, match="exists and differs"):
        rt.write_manifest(rt.manifest("results"), "docs/t.csv", "docs/t.md")
    assert rt.write_manifest(rt.manifest("results"), "docs/t.csv", "docs/t.md", overwrite=True) == [
        "docs/t.csv",
        "docs/t.md",
    ]
    assert rt.stale_folders("docs/t.csv", "results") == []


def test_old_policy_names_and_moved_agents_resolve(monkeypatch):
    monkeypatch.chdir(REPO)
    record = rt.read_record("results/v1-test/UAVTrack-Persistent-v1")
    assert "turnback=agents.turnback:pretrained" in record["options"]["policies"]  # as it was run
    assert "agents.turnback:pretrained" in RENAMED
    specs = rt.policies_of(record)
    assert f"turnback={TUNED_LAW_FACTORY}" in specs  # today's factory, the published label
    assert "ppo_s1=agents/pretrained/ppo-v1-study/UAVTrack-Persistent-v1-s1" in specs  # was .../study/...
    assert specs[3:5] == ["gl_range", "gl_sliding"]  # the recorded order
    origin = record["provenance"]["policies"]["UAVTrack-Persistent-v1"]["ppo_s1"]
    origin["files"] = {**origin["files"], "model.zip": "0" * 64}
    with pytest.raises(ValueError, match="no folder holds files with its recorded SHA-256"):
        rt.policies_of(record)


@pytest.fixture
def tiny(tmp_path):
    """A benchmark folder: 2 baselines x 2 short episodes of UAVTrack-v0."""
    out = tmp_path / "published"
    opts = BenchmarkOptions(
        policies=["gl_range", "gl_sliding"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        batch=2,
        out=str(out),
        plots=False,
        progress_bar=False,
        n_boot=50,
        n_perm=50,
        env_kwargs=SHORT,
    )
    run_benchmark(opts)
    return out


def test_check_matches_a_rerun_then_names_an_altered_row_and_column(tiny, tmp_path, capsys):
    record = tmp_path / "verified.csv"
    assert rt.main(["check", str(tiny), "--record", str(record)]) == 0
    assert "matches byte for byte (4 rows)" in capsys.readouterr().out
    path = tiny / "episodes.csv"
    lines = path.read_bytes().decode().splitlines(keepends=True)  # as written: \r\n line ends kept
    header = lines[0].strip().split(",")
    cells = lines[3].split(",")  # row 2: gl_sliding, episode 0
    j = header.index("rms_px")
    old = float(cells[j])
    cells[j] = repr(old * (1 + 1e-6))
    lines[3] = ",".join(cells)
    path.write_bytes("".join(lines).encode())
    assert rt.main(["check", str(tiny), "--record", str(record)]) == 1
    out = capsys.readouterr().out
    assert "1 rows differ; end reasons changed in 0" in out
    assert "row 2 (line 4; policy gl_sliding, episode 0): rms_px" in out
    assert "column rms_px: 1 rows" in out and "relative 1e-06" in out
    assert "policy gl_sliding: 1 rows differ, in rms_px" in out and "policy gl_range" not in out
    with open(record, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["match"] for r in rows] == ["yes", "no"]
    assert rows[1]["rows_differing"] == "1" and rows[1]["largest_rel_column"] == "rms_px"
    assert float(rows[1]["largest_rel_diff"]) == pytest.approx(1e-6, rel=1e-3)


def test_compare_counts_end_reasons_and_takes_two_nans_as_equal(tmp_path):
    head = "env_id,policy,episode,seed,rms_px,end_reason\n"
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text(head + "E,p,0,1,nan,overflight\nE,p,1,2,2.0,crashed\n")
    b.write_text(head + "E,p,0,1,nan,overflight\nE,p,1,2,2.0,time_limit\n")
    cmp = rt.compare_episodes(str(a), str(b))
    assert not cmp["match"] and cmp["end_reasons_changed"] == 1
    assert cmp["differing"] == [(1, "p", "1", ["end_reason"])] and set(cmp["columns"]) == {"end_reason"}
    b.write_text(head + "E,p,0,1,nan,overflight\nE,p,1,2,2.0,crashed\n")
    assert rt.compare_episodes(str(a), str(b))["match"]


def test_bad_folders_are_one_line_and_exit_2(tmp_path, capsys):
    assert rt.main(["check", str(tmp_path / "nope")]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    (empty / "summary.json").write_text(json.dumps({"options": {}, "provenance": {}}))
    assert rt.main(["check", str(empty)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    assert err[0].endswith("nope: no such folder") and "holds no episodes.csv" in err[1]
