"""agents.training.curves: learning curves read back from TensorBoard logs, frames from the decision interval."""

from __future__ import annotations

import json
import os

import pytest


def _run(folder, values, frames=10):
    from torch.utils.tensorboard import SummaryWriter

    w = SummaryWriter(os.path.join(folder, "tb", "ppo_1"))
    for i, v in enumerate(values):
        w.add_scalar("task/frac_horizon_detectable", v, (i + 1) * 1000)
    w.close()
    record = {"started": "2026-01-01T00:00:00+0000", "hyperparams": {"decision": f"{{'frames': {frames}, 'stack': 4}}"}}
    with open(os.path.join(folder, "run.json"), "w") as f:
        json.dump(record, f)


def test_curves_read_back_with_frames_and_refuse_to_overwrite(tmp_path):
    from agents.training.curves import main, read_curve

    a, b = tmp_path / "a", tmp_path / "b"
    _run(str(a), [0.1, 0.3, 0.5])
    _run(str(b), [0.2, 0.4], frames=1)
    c = read_curve(str(a))
    assert list(c["steps"]) == [1000, 2000, 3000] and list(c["frames"]) == [10000, 20000, 30000]
    assert c["values"] == pytest.approx([0.1, 0.3, 0.5])
    assert list(read_curve(str(b))["frames"]) == [1000, 2000]
    out, csv = tmp_path / "c.png", tmp_path / "c.csv"
    assert main([str(a), str(b), "--out", str(out), "--csv", str(csv), "--lines", "law=0.4"]) == 0
    assert out.stat().st_size > 0 and len(csv.read_text().splitlines()) == 1 + 3 + 2
    assert main([str(a), "--out", str(out)]) == 2  # exists: refused
    assert main([str(tmp_path), "--out", str(tmp_path / "d.png")]) == 2  # no logs: one line, exit 2
