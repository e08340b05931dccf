"""One episode as a picture: top-down trajectories with the in-view stretches marked, and the in-view timeline.

    python -m agents.harness.episode_plot --policy supervised_gl_sliding --env-id UAVTrack-Persistent-v0 \\
        --seed 1000000 --out docs/figures/persistent_episode.png

``--policy`` is anything the harness takes (a baseline name, an agent folder). The episode is
run by the harness's own loop (:func:`agents.harness.episodes.run_episodes`), so "in view" is the
benchmark's (``info["visible"]``).
"""

from __future__ import annotations

import argparse
import os

import numpy as np
import numpy.typing as npt

from uavtrack_env import config_of

from ..cli import run_main
from ..files.safeio import check_env_id
from .episodes import parse_spec, run_episodes


def plot_episode(
    uav: npt.ArrayLike, target: npt.ArrayLike, visible: npt.ArrayLike, dt: float, title: str, path: str
) -> str:
    """Write a PNG: left, North-up map of the UAV (grey, in-view stretches in colour) and the
    target; right-bottom, the in-view timeline. ``uav``/``target`` (T, 3) NED, ``visible`` (T,)."""
    import matplotlib  # lazy: matplotlib, for plots only

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: matplotlib, for plots only

    uav, target, visible = np.asarray(uav), np.asarray(target), np.asarray(visible, dtype=bool)
    t = np.arange(len(visible)) * dt
    fig = plt.figure(figsize=(11, 5.2))
    ax = fig.add_axes((0.05, 0.1, 0.5, 0.8))
    ax.plot(uav[:, 1], uav[:, 0], color="0.75", lw=1, label="UAV, target out of view")
    seg = np.where(visible, uav[:, 1], np.nan), np.where(visible, uav[:, 0], np.nan)
    ax.plot(*seg, color="tab:blue", lw=2, label="UAV, target in view")
    ax.plot(target[:, 1], target[:, 0], color="tab:red", lw=2, label="target")
    ax.plot(uav[0, 1], uav[0, 0], "o", color="tab:blue")
    ax.plot(target[0, 1], target[0, 0], "o", color="tab:red")
    ax.set_aspect("equal")
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title, fontsize=10)
    ax2 = fig.add_axes((0.62, 0.55, 0.35, 0.33))
    ax2.plot(t, -uav[:, 2], color="0.3")
    ax2.set_ylabel("altitude [m]")
    ax2.set_xticklabels([])
    ax3 = fig.add_axes((0.62, 0.18, 0.35, 0.3))
    ax3.fill_between(t, 0, visible.astype(float), step="post", color="tab:blue", lw=0)
    ax3.set_yticks([0, 1], ["out", "in view"])
    ax3.set_xlabel("time [s]")
    ax3.set_title(f"in view {visible.mean():.0%} of {t[-1] + dt:.0f} s", fontsize=9)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Plot one benchmark episode (top-down map + in-view timeline).")
    p.add_argument(
        "--policy", required=True, help="baseline name, agent folder or package.module:factory (label=target accepted)"
    )
    p.add_argument("--env-id", default="UAVTrack-Persistent-v0", help="registered env id")
    p.add_argument("--seed", type=int, default=1_000_000, help="episode seed (held-out episodes start at 1,000,000)")
    p.add_argument("--out", required=True, help="PNG path")
    a = p.parse_args(argv)

    def run() -> int:
        check_env_id(a.env_id, "--env-id")
        label, target = parse_spec(a.policy)
        rows, series = run_episodes(target, a.env_id, [a.seed], batch=1, traj_episodes=(0,))
        traj = series["traj"][0]
        visible = ~np.isnan(np.asarray(series["pixel_err"][0], dtype=float))

        dt = config_of(a.env_id).camera.dt
        uav, tgt = traj["uav"][1:], traj["target"][1:]  # the traj starts at the reset frame, the series after step 1
        n = min(len(visible), len(uav))
        plot_episode(uav[:n], tgt[:n], visible[:n], dt, f"{label} on {a.env_id}, seed {a.seed}", a.out)
        print(f"{a.out}: {label}, in view {visible.mean():.1%} of the episode's frames, end {rows[0]['end_reason']}")
        return 0

    return run_main("python -m agents.harness.episode_plot", run)


if __name__ == "__main__":
    raise SystemExit(main())
