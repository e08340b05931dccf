"""The wind study (issue 21): every policy's score per steady-wind bin, from benchmark folders.

    python experiments/wind_study.py results/wind-test/UAVTrack-Persistent-Wind-v1 \
        --env-id UAVTrack-Persistent-Wind-v1 --label light [FOLDER --label ... ] \
        --pairs supervised_gl_sliding_wind=supervised_gl_sliding --out docs/wind_study

reads each folder's ``episodes.csv`` (written by ``evaluate.py``: every policy on the same seeded
episodes; the harness is the one rollout loop), finds each episode's steady wind on the registered id
by resetting the same seeds once more (the wind is drawn from the episode's own stream, so these are
the winds every policy met; a folder run with env kwargs that change only the gusts met the same
steady wind, and a still-air folder is binned by the wind its episode has on the registered id, so
that every label's bins hold the same episodes), bins the episodes by the steady wind's speed
(:data:`WIND_BINS`) and writes, per turbulence label, policy and bin, the mean of the id's score
(``frac_horizon_detectable``, persistent; ``time_in_view_s``, pursuit) with its 95 % bootstrap CI,
the band exits (persistent) or the targets reached (pursuit), and for each ``--pairs`` entry the paired
difference per bin with its sign-flip p. Writes ``<out>.md`` (the tables), ``<out>.csv`` (one row per
label, policy and bin) and ``<out>.png`` (score against wind speed).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
from collections import defaultdict

import numpy as np

from agents.harness.metrics import SCORE, env_kind
from agents.harness.stats import bootstrap_ci, sign_flip_pvalue
from uavtrack_env import config_of
from uavtrack_env.vector_env import UAVTrackVectorEnv

WIND_BINS = ((0.0, 2.0), (2.0, 4.0), (4.0, 6.0), (6.0, 8.0))
"""[m/s] The steady-wind bins of the study (the wind ids draw 0-8 m/s)."""


def steady_wind(env_id: str, seeds: list[int], env_kwargs: dict | None = None) -> dict[int, float]:
    """``{seed: steady wind speed [m/s]}`` of each episode: one reset of the same seeds."""
    cfg = config_of(env_id, **(env_kwargs or {}))
    envs = UAVTrackVectorEnv(num_envs=len(seeds), config=cfg)
    _, info = envs.reset(seed=list(seeds))
    envs.close()
    return {s: float(np.hypot(*w[:2])) for s, w in zip(seeds, info["wind_steady_ned"], strict=True)}


def bin_of(speed: float) -> int:
    """Index of the bin of ``speed`` in :data:`WIND_BINS` (the last bin includes its top)."""
    for i, (lo, hi) in enumerate(WIND_BINS):
        if lo <= speed < hi:
            return i
    if speed == WIND_BINS[-1][1]:
        return len(WIND_BINS) - 1
    raise ValueError(f"steady wind {speed} m/s is outside the bins {WIND_BINS}")


def read_folder(folder: str, env_id: str) -> tuple[dict, dict, str]:
    """``({policy: {seed: row}}, env_kwargs, kind)`` of ``env_id`` in a benchmark folder."""
    rows: dict[str, dict[int, dict]] = defaultdict(dict)
    with open(os.path.join(folder, "episodes.csv"), newline="") as f:
        for row in csv.DictReader(f):
            if row["env_id"] == env_id:
                rows[row["policy"]][int(row["seed"])] = row
    if not rows:
        raise ValueError(f"{folder}/episodes.csv has no episodes of {env_id}")
    env_kwargs = {}
    summary = os.path.join(folder, "summary.json")
    if os.path.exists(summary):
        with open(summary) as f:
            env_kwargs = json.load(f).get("options", {}).get("env_kwargs") or {}
    kind = env_kind(config_of(env_id, **env_kwargs))
    return dict(rows), env_kwargs, kind


def study(folders, labels, env_id, pairs, n_boot=10_000):
    """The per-bin rows: one dict per (label, policy, bin), and the paired rows."""
    out, paired_rows = [], []
    for folder, label in zip(folders, labels, strict=True):
        rows, env_kwargs, kind = read_folder(folder, env_id)
        score = SCORE[kind]
        seeds = sorted(next(iter(rows.values())))
        wind = steady_wind(env_id, seeds)  # the registered id's: the same bins for every label (module docstring)
        bins = {s: bin_of(wind[s]) for s in seeds}
        for policy, by_seed in rows.items():
            for b, (lo, hi) in enumerate(WIND_BINS):
                sel = [s for s in seeds if bins[s] == b]
                x = np.array([float(by_seed[s][score]) for s in sel])
                mean, lo_ci, hi_ci = bootstrap_ci(x, n_boot=n_boot)
                row = {"label": label, "policy": policy, "bin": f"{lo:g}-{hi:g}", "n": len(sel), "score": score,
                       "mean": mean, "ci_lo": lo_ci, "ci_hi": hi_ci}  # fmt: skip
                if kind == "persistent":
                    row["band_exits"] = sum(float(by_seed[s]["left_band"]) > 0.5 for s in sel)
                else:
                    row["reached"] = sum(float(by_seed[s]["reached_target"]) > 0.5 for s in sel)
                    row["crash_away"] = sum(float(by_seed[s]["crash_away"]) > 0.5 for s in sel)
                    row["rms_px"] = float(np.nanmean([float(by_seed[s]["rms_px"]) for s in sel]))
                out.append(row)
        for a, b in pairs:
            if a not in rows or b not in rows:
                continue
            for k, (lo, hi) in enumerate(WIND_BINS):
                sel = [s for s in seeds if bins[s] == k]
                d = np.array([float(rows[a][s][score]) - float(rows[b][s][score]) for s in sel])
                mean, lo_ci, hi_ci = bootstrap_ci(d, n_boot=n_boot)
                paired_rows.append(
                    {"label": label, "pair": f"{a} - {b}", "bin": f"{lo:g}-{hi:g}", "n": len(sel),
                     "mean": mean, "ci_lo": lo_ci, "ci_hi": hi_ci, "p": sign_flip_pvalue(d)}
                )  # fmt: skip
    return out, paired_rows


def _cell(c: dict, persistent: bool) -> str:
    if persistent:
        return f"{c['mean']:.3f} [{c['ci_lo']:.3f}, {c['ci_hi']:.3f}] ({c['band_exits']})"
    return (
        f"{c['mean']:.1f} [{c['ci_lo']:.1f}, {c['ci_hi']:.1f}] ({c['reached']}; {c['crash_away']}; {c['rms_px']:.0f})"
    )


def markdown(rows, paired_rows, env_id) -> str:
    """The study's tables as markdown."""
    lines = [f"## {env_id}", ""]
    persistent = "band_exits" in rows[0]
    what = "band exits" if persistent else "reached the target; crashed away from it; RMS px error in view"
    for label in dict.fromkeys(r["label"] for r in rows):
        sub = [r for r in rows if r["label"] == label]
        bins = list(dict.fromkeys(r["bin"] for r in sub))
        ns = {r["bin"]: r["n"] for r in sub}
        lines += [
            f"**{label}**: `{sub[0]['score']}` per steady-wind bin [m/s], mean [95 % CI] ({what})",
            "",
            "| policy | " + " | ".join(f"{b} (n = {ns[b]})" for b in bins) + " |",
            "|---|" + "---|" * len(bins),
        ]
        for policy in dict.fromkeys(r["policy"] for r in sub):
            cells = {r["bin"]: r for r in sub if r["policy"] == policy}
            lines.append(f"| {policy} | " + " | ".join(_cell(cells[b], persistent) for b in bins) + " |")
        lines.append("")
        psub = [r for r in paired_rows if r["label"] == label]
        if psub:
            lines += ["| paired difference | " + " | ".join(bins) + " |", "|---|" + "---|" * len(bins)]
            for pair in dict.fromkeys(r["pair"] for r in psub):
                cells = {r["bin"]: r for r in psub if r["pair"] == pair}
                lines.append(
                    f"| {pair} | "
                    + " | ".join(
                        f"{c['mean']:+.3f} [{c['ci_lo']:+.3f}, {c['ci_hi']:+.3f}], p = {c['p']:.2g}"
                        for c in (cells[b] for b in bins)
                    )
                    + " |"
                )
            lines.append("")
    return "\n".join(lines)


def figure(rows, path, env_id):
    """Score against the bin centre, one panel per turbulence label, one line per policy."""
    import matplotlib  # lazy: an optional plotting dependency

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy, as above

    labels = list(dict.fromkeys(r["label"] for r in rows))
    cols = min(2, len(labels))
    rows_ = -(-len(labels) // cols)
    fig, axes = plt.subplots(rows_, cols, figsize=(6 * cols, 3.6 * rows_), sharey=True, squeeze=False)
    for ax in axes.flat[len(labels) :]:
        ax.set_visible(False)
    centres = [0.5 * (lo + hi) for lo, hi in WIND_BINS]
    for ax, label in zip(axes.flat, labels, strict=False):
        sub = [r for r in rows if r["label"] == label]
        for policy in dict.fromkeys(r["policy"] for r in sub):
            c = [r for r in sub if r["policy"] == policy]
            m = np.array([r["mean"] for r in c])
            err = np.array([[r["mean"] - r["ci_lo"] for r in c], [r["ci_hi"] - r["mean"] for r in c]])
            ax.errorbar(
                centres, m, yerr=err, marker="o", capsize=3, label=policy, ls="--" if "privileged" in policy else "-"
            )
        ax.set_title(f"{env_id}: {label}", fontsize=9)
        ax.set_xlabel("steady wind [m/s]")
        ax.set_xticks(centres, [f"{lo:g}-{hi:g}" for lo, hi in WIND_BINS])
        ax.grid(alpha=0.3)
    for row in axes:
        row[0].set_ylabel(rows[0]["score"])
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="benchmark folders (evaluate.py --out) of one id, same seeds")
    ap.add_argument("--env-id", required=True, help="the id the folders ran")
    ap.add_argument("--label", action="append", default=[], help="one turbulence label per folder, in order")
    ap.add_argument("--pairs", nargs="*", default=[], help="A=B: paired differences A - B per bin")
    ap.add_argument("--out", required=True, help="output path without extension (.md, .csv, .png written)")
    args = ap.parse_args(argv)
    if len(args.label) != len(args.folders):
        print(f"error: {len(args.folders)} folders need as many --label (got {len(args.label)})", file=sys.stderr)
        return 2
    pairs = []
    for p in args.pairs:
        if p.count("=") != 1:
            print(f"error: --pairs entry {p!r} must be A=B", file=sys.stderr)
            return 2
        pairs.append(tuple(p.split("=")))
    try:
        rows, paired_rows = study(args.folders, args.label, args.env_id, pairs)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for ext in (".md", ".csv", ".png"):
        if os.path.exists(args.out + ext):
            print(f"error: {args.out + ext} exists (results are never overwritten)", file=sys.stderr)
            return 2
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    text = markdown(rows, paired_rows, args.env_id)
    with open(args.out + ".md", "w") as f:
        f.write(text + "\n")
    with open(args.out + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=sorted({k for r in rows for k in r}))
        w.writeheader()
        w.writerows(rows)
    figure(rows, args.out + ".png", args.env_id)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
