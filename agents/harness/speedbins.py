"""The persistent score per target-speed bin, beside the kinematic bound (issue 19's per-bin table).

    python -m agents.harness.speedbins runs/benchmark/<time> --env-id UAVTrack-Persistent-v1

reads a benchmark folder's ``episodes.csv`` (every policy on the same seeded episodes), finds each
episode's mean target speed and initial range by flying the same seeds once more with level,
wings-level flight (the target's path is drawn from its own stream and never depends on the UAV's
actions, so these are the episodes every policy met), bins the episodes by speed
(:data:`SPEED_BINS`) and prints, per policy and bin, the mean fraction detectable with its 95 % bootstrap
CI, beside the bound of :mod:`baselines.ceiling_bound` averaged over the same episodes (the image-edge
model, which the planners can be compared with, and the image-corner bound, which no policy can beat).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
from collections import defaultdict

import numpy as np

from baselines.ceiling_bound import (
    SPEED_BINS,  # the bins of the bound and of its tables, written once
    episode_bound,
)
from baselines.policy import RecurrentState
from uavtrack_env import config_of

from .episodes import run_episodes
from .metrics import SCORE
from .stats import bootstrap_ci


class LevelFlight:
    """Wings-level, constant flight-path angle: the command (phi^c, gamma_dot) = (0, 0) on every row, every frame
    (SB3's ``predict`` protocol; no state)."""

    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, RecurrentState]:
        return np.zeros((len(observation), 2)), None  # the harness passes a batch (n, obs_dim)


def episode_geometry(env_id: str, seeds: list[int], env_kwargs: dict | None = None) -> dict[int, tuple[float, float]]:
    """``{seed: (mean target speed [m/s], initial 3-D range [m])}`` of each episode, from one level flight
    (:class:`LevelFlight`, zero commands) over the horizon, flown by the harness's own loop
    (:func:`agents.harness.episodes.run_episodes`, one batch, the vector backend) with an observer that sums
    the target's ground path frame by frame. RuntimeError if such a flight ends early (then the speed would not
    cover the horizon)."""
    seeds = [int(s) for s in seeds]
    env_kwargs = dict(env_kwargs or {})
    n = len(seeds)
    path, steps = np.zeros(n), np.zeros(n, dtype=np.int64)
    r0 = np.zeros(n)
    last: dict[str, np.ndarray] = {}  # the target's ground position at the previous call, and who was active

    def observe(frame: int, obs: np.ndarray, action: np.ndarray | None, truth: dict, active: np.ndarray) -> None:
        tgt = np.array(truth["target_ned"][:, :2], float)
        if frame == 0:
            r0[:] = np.array(truth["range"], float)
        else:  # the rows active at the previous call stepped from there to here
            m = last["active"]
            path[m] += np.hypot(*(tgt[m] - last["tgt"][m]).T)
            steps[m] += 1
        last["tgt"], last["active"] = tgt, active

    metrics, _ = run_episodes(
        lambda env: LevelFlight(),
        env_id,
        seeds,
        batch=max(n, 1),
        env_kwargs=env_kwargs,
        backend="vector",
        traj_episodes=(),
        observe=observe,
    )
    if any(m["end_reason"] != "time_limit" for m in metrics):
        raise RuntimeError(f"{env_id}: a level flight left the band; cannot measure the target's speed")
    dt = config_of(env_id, **env_kwargs).camera.dt
    return {s: (float(p / (k * dt)), float(r)) for s, p, k, r in zip(seeds, path, steps, r0, strict=True)}


def bin_of(speed: float) -> int | None:
    """Index of the bin of ``speed`` in :data:`SPEED_BINS` (None: outside them)."""
    for i, (lo, hi) in enumerate(SPEED_BINS):
        if lo <= speed < hi or (i == len(SPEED_BINS) - 1 and speed == hi):
            return i
    return None


def read_episodes(folder: str, env_id: str) -> dict[str, dict[int, float]]:
    """``{policy: {seed: score}}`` of ``env_id`` in a benchmark folder's ``episodes.csv``."""
    path = os.path.join(folder, "episodes.csv")
    out: dict[str, dict[int, float]] = defaultdict(dict)
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if row["env_id"] == env_id:
                out[row["policy"]][int(row["seed"])] = float(row[SCORE["persistent"]])
    if not out:
        raise ValueError(f"{path} has no episodes of {env_id}")
    return dict(out)


def bin_table(scores: dict[str, dict[int, float]], geometry: dict[int, tuple[float, float]], n_boot: int = 2000) -> str:
    """Markdown: a row per policy, a column per bin (mean [95 % CI], n), then the bound rows."""

    seeds = sorted(geometry)
    bins = {s: bin_of(geometry[s][0]) for s in seeds}
    counts = [sum(b == i for b in bins.values()) for i in range(len(SPEED_BINS))]
    head = "| policy | " + " | ".join(
        f"{lo:g}-{hi:g} m/s (n = {c})" for (lo, hi), c in zip(SPEED_BINS, counts, strict=True)
    )
    lines = [head + " |", "|---" * (len(SPEED_BINS) + 1) + "|"]
    for policy, per in scores.items():
        cells = []
        for i in range(len(SPEED_BINS)):
            v = [per[s] for s in seeds if bins[s] == i and s in per]
            if not v:
                cells.append("-")
                continue
            m, lo, hi = bootstrap_ci(np.array(v), n_boot)
            cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]")
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    speed = np.array([geometry[s][0] for s in seeds])
    r0 = np.array([geometry[s][1] for s in seeds])
    for label, corner in (("bound, image edge (30 deg, a model)", False), ("bound, image corner (a true bound)", True)):
        b = episode_bound(speed, r0, corner=corner)
        cells = [
            f"{np.mean(b[[bins[s] == i for s in seeds]]):.3f}" if counts[i] else "-" for i in range(len(SPEED_BINS))
        ]
        lines.append(f"| *{label}* | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.harness.speedbins", description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="a benchmark output folder (with episodes.csv)")
    ap.add_argument("--env-id", required=True, help="a persistent id in that folder")
    ap.add_argument("--out", default=None, help="also write the table to this markdown file")
    a = ap.parse_args(argv)
    try:
        scores = read_episodes(a.folder, a.env_id)
    except (OSError, ValueError, KeyError) as e:
        print(f"agents.harness.speedbins: error: {e}", file=sys.stderr)
        return 2
    seeds = sorted({s for per in scores.values() for s in per})
    table = bin_table(scores, episode_geometry(a.env_id, seeds))
    print(table)
    if a.out:
        with open(a.out, "w") as f:
            f.write(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
