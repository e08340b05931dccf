"""Learning curves of training runs: the task metrics each run logged on its validation episodes.

    python -m agents.training.curves runs/study/p1-* --out docs/figures/ppo_v1_curves.png \\
        --csv docs/ppo_v1_curves.csv --lines supervised_gl_sliding_deviated=0.62 privileged_racetrack=0.70

Reads ``task/<metric>`` (default the persistent score, ``frac_horizon_detectable``) from each run's
TensorBoard events (``<run>/tb``, written by :class:`agents.training.callbacks.TaskMetricsCallback` on the run's
validation episodes), with the wall-clock time of each point; writes one CSV row per (run, point) and a
figure of the metric against env frames and against wall-clock minutes: each run thin, the mean over runs
at the points they share thick, with the min-max band; ``--lines`` draws references (e.g. the classical
baselines' and the privileged planner's scores on the same episodes) as horizontal lines.
"""

from __future__ import annotations

import argparse
import csv
import glob
import json
import os
import sys
from datetime import datetime

import numpy as np

from ..harness.metrics import SCORE


def read_curve(run: str, metric: str = SCORE["persistent"]) -> dict:
    """``{"run", "steps", "frames", "minutes", "values"}`` of ``task/<metric>`` in ``run``'s TensorBoard logs.

    ``steps`` are the learner's timesteps (decisions); ``frames`` = steps x the run's decision interval
    (``decision.frames`` of its hyper-parameters in ``run.json``, 1 without one); ``minutes`` since the
    run started (``run.json``'s ``started``; else since the first logged point). ValueError naming the
    run when it has no such scalar."""
    from tensorboard.backend.event_processing.event_accumulator import (  # lazy: tensorboard, to read event files only
        EventAccumulator,
    )

    tag = f"task/{metric}"
    pts = []
    for d in sorted(glob.glob(os.path.join(run, "tb", "*"))):
        ea = EventAccumulator(d, size_guidance={"scalars": 0})
        ea.Reload()
        if tag in ea.Tags().get("scalars", []):
            pts += [(e.wall_time, e.step, e.value) for e in ea.Scalars(tag)]
    if not pts:
        raise ValueError(f"{run}: no {tag} in its TensorBoard logs ({os.path.join(run, 'tb')})")
    pts.sort(key=lambda p: p[1])
    k, t0 = 1, None
    meta = os.path.join(run, "run.json")
    if os.path.isfile(meta):
        with open(meta) as f:
            record = json.load(f)
        hp = record.get("hyperparams") or {}
        if isinstance(record.get("started"), str):  # the run's start: minutes count from it
            t0 = datetime.strptime(record["started"], "%Y-%m-%dT%H:%M:%S%z").timestamp()
        dec = hp.get("decision")
        if isinstance(dec, str):
            from ..files.hparams import parse_literal  # lazy: hparams imports SB3 and torch

            dec = parse_literal(dec, f"{meta}: decision")
        if isinstance(dec, dict):
            k = int(dec.get("frames", 1))
    wall, steps, vals = (np.array(c, float) for c in zip(*pts, strict=True))
    return {
        "run": run,
        "steps": steps,
        "frames": steps * k,
        "minutes": (wall - (wall[0] if t0 is None else t0)) / 60.0,
        "values": vals,
    }


def plot_curves(curves: list[dict], out: str, metric: str, lines: dict[str, float], title: str = "") -> None:
    """The figure of the module docstring."""
    import matplotlib  # lazy: matplotlib, for plots only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib, for plots only

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, x in zip(axes, ("frames", "minutes"), strict=True):
        for c in curves:
            name = os.path.basename(c["run"].rstrip("/"))
            ax.plot(c[x] / (1e6 if x == "frames" else 1), c["values"], lw=0.8, alpha=0.6, label=name)
        n = min(len(c["values"]) for c in curves)
        if len(curves) > 1 and n > 1:
            xs = np.mean([c[x][:n] for c in curves], axis=0) / (1e6 if x == "frames" else 1)
            v = np.array([c["values"][:n] for c in curves])
            ax.plot(xs, v.mean(axis=0), color="k", lw=2, label=f"PPO, mean of {len(curves)} seeds")
            ax.fill_between(xs, v.min(axis=0), v.max(axis=0), color="k", alpha=0.12, label="min-max over seeds")
        for j, (name, y) in enumerate(lines.items()):
            ax.axhline(y, ls="--", lw=1, color=f"C{j + 3}", label=name)
        ax.set_xlabel("env frames [millions]" if x == "frames" else "wall-clock [min]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel(metric + " (validation episodes)")
    axes[1].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.training.curves", description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="training run folders (each with tb/ and run.json)")
    ap.add_argument("--metric", default=SCORE["persistent"], help="task metric (agents.harness.metrics names)")
    ap.add_argument("--out", required=True, help="the figure (PNG; refused if it exists unless --overwrite)")
    ap.add_argument("--csv", default=None, help="also write the points as CSV (run, steps, frames, minutes, value)")
    ap.add_argument("--lines", nargs="*", default=[], help="reference lines as name=value")
    ap.add_argument("--title", default="", help="figure title")
    ap.add_argument("--overwrite", action="store_true", help="replace existing output files")
    a = ap.parse_args(argv)
    try:
        lines = {}
        for item in a.lines:
            name, sep, val = item.rpartition("=")
            if not sep or not name:
                raise ValueError(f"--lines {item!r}: give name=value")
            lines[name] = float(val)
        for path in (a.out, a.csv):
            if path and os.path.exists(path) and not a.overwrite:
                raise ValueError(f"{path} exists: refused (pass --overwrite)")
        curves = [read_curve(r, a.metric) for r in a.runs]
    except ValueError as e:
        print(f"agents.training.curves: error: {e}", file=sys.stderr)
        return 2
    plot_curves(curves, a.out, a.metric, lines, a.title)
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["run", "steps", "frames", "minutes", a.metric])
            for c in curves:
                for s, fr, m, v in zip(c["steps"], c["frames"], c["minutes"], c["values"], strict=True):
                    w.writerow([os.path.basename(c["run"].rstrip("/")), int(s), int(fr), f"{m:.2f}", f"{v:.4f}"])
    print(f"wrote {a.out}" + (f" and {a.csv}" if a.csv else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
