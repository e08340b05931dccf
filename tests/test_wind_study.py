"""experiments/wind_study.py: the bins hold the wind each episode met, and the tables follow the rows."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from uavtrack_env.env import UAVTrackEnv

_PATH = Path(__file__).resolve().parents[1] / "experiments" / "wind_study.py"
_spec = importlib.util.spec_from_file_location("wind_study", _PATH)
ws = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ws)


def test_bins_cover_the_wind_ids_range_and_refuse_beyond():
    assert ws.bin_of(0.0) == 0 and ws.bin_of(1.999) == 0 and ws.bin_of(2.0) == 1 and ws.bin_of(8.0) == 3
    with pytest.raises(ValueError, match="outside the bins"):
        ws.bin_of(8.01)


def test_steady_wind_is_the_wind_a_single_env_meets_on_the_seed():
    seeds = [600_000, 600_001, 600_002]
    got = ws.steady_wind("UAVTrack-Persistent-Wind-v1", seeds)
    for s in seeds:
        _, info = UAVTrackEnv(preset="persistent_wind_v1").reset(seed=s)
        assert got[s] == pytest.approx(float(np.hypot(*info["wind_steady_ned"][:2])), abs=1e-12)
    assert all(0.0 <= v <= 8.0 for v in got.values()) and len(set(got.values())) == 3


def test_the_study_reads_a_folder_and_pairs_per_bin(tmp_path):
    """A fabricated episodes.csv: policy b scores a + 0.1 everywhere, so every bin's paired difference is 0.1."""
    seeds = list(range(600_000, 600_040))
    wind = ws.steady_wind("UAVTrack-Persistent-Wind-v1", seeds)
    rng = np.random.default_rng(0)
    with open(tmp_path / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["env_id", "policy", "seed", "frac_horizon_detectable", "left_band"])
        w.writeheader()
        for s in seeds:
            x = rng.uniform(0.2, 0.8)
            w.writerow({"env_id": "UAVTrack-Persistent-Wind-v1", "policy": "a", "seed": s,
                        "frac_horizon_detectable": x, "left_band": 0.0})  # fmt: skip
            w.writerow({"env_id": "UAVTrack-Persistent-Wind-v1", "policy": "b", "seed": s,
                        "frac_horizon_detectable": x + 0.1, "left_band": 1.0})  # fmt: skip
    rows, paired = ws.study([str(tmp_path)], ["light"], "UAVTrack-Persistent-Wind-v1", [("b", "a")], n_boot=200)
    counts = np.bincount([ws.bin_of(v) for v in wind.values()], minlength=4)
    assert [r["n"] for r in rows if r["policy"] == "a"] == list(counts)
    assert [r["band_exits"] for r in rows if r["policy"] == "b"] == list(counts)
    assert all(r["mean"] == pytest.approx(0.1) for r in paired if r["n"] > 0)
    text = ws.markdown(rows, paired, "UAVTrack-Persistent-Wind-v1")
    assert "| b - a |" in text and "(n = " in text
