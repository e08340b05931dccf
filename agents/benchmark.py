"""The benchmark harness: any policies on the same seeded episodes, metrics, statistics, plots.

Identical episodes: episode ``i`` of an env id is started with ``reset(seed=seed_base + i)``
for every policy, so every policy meets the same initial geometry, target path and sensor
noise (the env draws them from streams that depend on the seed alone, never on the
actions; see :mod:`uavtrack_env.core`). Held-out episodes start at
:data:`HELDOUT_SEED_BASE`, above every seed training uses.

Policies are given as strings: a baseline by name (``gl_range``, ``gl_sliding``; see
:data:`baselines.POLICIES`), a saved agent by path, optionally labelled ``label=path``.
Each must follow SB3's predict protocol on a batch of raw observations, returning
physical-unit actions. A batch of episodes runs at once: through the batched vector env
when it exists (``uavtrack_env.vector_env``), else through a list of single envs;
the policy always receives the whole batch (finished episodes keep their last
observation and their actions are ignored), so per-episode filters stay aligned.

Per-episode metrics (:data:`METRICS`): ``return``, ``length_s``, ``time_in_view_s``
(frames with the target in the image times ``frame_dt``), ``frac_in_view`` (of the
episode's frames), ``rms_px`` (RMS of the true pixel distance from the image centre
over in-view frames, from ``info["pixel_true"]``), ``effort`` (mean over frames of
``((phi_c/phi_max)^2 + (gamma_dot/gamma_dot_max)^2)/2`` for the clipped command),
``range_err_final`` and ``range_err_rms`` (for a policy exposing ``rho_hat``:
``|V_g / rho_hat - range| / range`` at the last frame and as RMS over the episode),
and ``end_reason``.
"""

from __future__ import annotations

import csv
import json
import os
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

HELDOUT_SEED_BASE = 1_000_000
"""Seed of held-out episode 0 (training uses seeds < 1000, periodic evaluation 500,000 + ...)."""
BASELINE_NAMES = ("gl_range", "gl_sliding")
METRICS = (
    "return",
    "length_s",
    "time_in_view_s",
    "frac_in_view",
    "rms_px",
    "effort",
    "range_err_final",
    "range_err_rms",
)
TABLE_METRICS = ("time_in_view_s", "frac_in_view", "rms_px", "return", "effort", "range_err_final", "range_err_rms")
PAIRED_METRICS = ("time_in_view_s", "rms_px", "return", "effort")
END_REASONS = ("crashed", "overflight", "target_lost", "time_limit")
LABELS = {
    "return": "return",
    "length_s": "length [s]",
    "time_in_view_s": "time in view [s]",
    "frac_in_view": "frac. in view",
    "rms_px": "RMS px err (in view)",
    "effort": "effort",
    "range_err_final": "range err (final)",
    "range_err_rms": "range err (RMS)",
}
PRETRAINED_DIR = os.path.join(os.path.dirname(__file__), "pretrained")


@dataclass
class BenchmarkOptions:
    """Options of ``python evaluate.py`` (every field is a command-line flag).

    ``policies`` empty: every agent in ``agents/pretrained/`` (on its own env id) and
    both baselines. ``env_ids`` empty: the env ids of those pretrained agents.
    ``batch`` episodes run at once through the vector env; ``workers`` > 1 runs the
    (env id, policy) jobs in that many processes (same results; each process pays its
    own imports and numba compilation, so it helps only for many long jobs).
    """

    HELP: ClassVar[dict[str, str]] = {
        "policies": "baseline names (gl_range, gl_sliding) and agent folders, optionally label=path",
        "env_ids": "env ids to run on",
        "episodes": "episodes per (policy, env id); episode i uses seed seed_base + i",
        "seed_base": "seed of episode 0 (the default is the held-out benchmark seeds)",
        "batch": "episodes run at once through the vector env",
        "out": "output folder; None: runs/benchmark/<time>",
        "plots": "write box plots, pixel error over time and trajectories",
        "progress_bar": "show a progress bar",
        "backend": "auto | vector | single",
        "n_boot": "bootstrap resamples for the 95 %% confidence intervals",
        "n_perm": "sign flips for the paired tests",
        "traj_episode": "episode whose trajectories are plotted",
        "workers": "processes over (env id, policy) jobs",
        "env_kwargs": "env overrides for every env id",
    }

    policies: list[str] = field(default_factory=list)
    env_ids: list[str] = field(default_factory=list)
    episodes: int = 100
    seed_base: int = HELDOUT_SEED_BASE
    batch: int = 100
    out: str | None = None
    plots: bool = True
    progress_bar: bool = True
    backend: str = "auto"
    n_boot: int = 10_000
    n_perm: int = 10_000
    traj_episode: int = 0
    workers: int = 1
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def validate(self):
        if self.episodes < 1:
            raise ValueError(f"episodes = {self.episodes} must be >= 1")
        if self.batch < 1:
            raise ValueError(f"batch = {self.batch} must be >= 1")
        if self.backend not in ("auto", "vector", "single"):
            raise ValueError(f"backend = {self.backend!r} must be one of auto, vector, single")
        if self.workers < 1:
            raise ValueError(f"workers = {self.workers} must be >= 1")
        if not 0 <= self.traj_episode < self.episodes:
            raise ValueError(f"traj_episode = {self.traj_episode} must be in [0, episodes = {self.episodes})")


# --------------------------------------------------------------------------- policies
def available_baselines() -> list[str]:
    """The baseline names importable now (both, once :mod:`baselines` exists)."""
    try:
        from baselines import POLICIES
    except ImportError:
        return []
    return [n for n in BASELINE_NAMES if n in POLICIES]


def pretrained_agents(root: str = PRETRAINED_DIR) -> dict[str, str]:
    """``{env_id: folder}`` of the committed agents (folders holding an ``agent.json``)."""
    out = {}
    if not os.path.isdir(root):
        return out
    for name in sorted(os.listdir(root)):
        folder = os.path.join(root, name)
        meta = os.path.join(folder, "agent.json")
        if os.path.isfile(meta):
            with open(meta) as f:
                out[json.load(f).get("env_id", name)] = folder
    return out


def parse_spec(spec: str) -> tuple[str, str]:
    """``"gl_range"`` -> (gl_range, gl_range); ``"label=path"`` -> (label, path); ``"path"`` -> (stem, path)."""
    if "=" in spec:
        label, target = spec.split("=", 1)
        return label, target
    if spec in BASELINE_NAMES:
        return spec, spec
    stem = os.path.basename(os.path.normpath(spec))
    if stem in ("model.zip", "final", "best"):
        stem = os.path.basename(os.path.dirname(os.path.normpath(spec))) + "/" + stem.removesuffix(".zip")
    return stem.removesuffix(".zip"), spec


def make_policy(target, env, cache: dict | None = None):
    """A baseline (by name, built from ``env``), a saved agent (by path, cached), or ``target``
    itself if it already has a ``predict`` method (or is a callable ``env -> policy``)."""
    if hasattr(target, "predict"):
        return target
    if callable(target):
        return target(env)
    if target in BASELINE_NAMES:
        from baselines import POLICIES

        return POLICIES[target](env)
    from .loading import load_agent

    if cache is not None and target in cache:
        return cache[target]
    agent = load_agent(target)
    if cache is not None:
        cache[target] = agent
    return agent


# --------------------------------------------------------------------------- env batches
class _SingleBatch:
    """B single envs stepped in a loop (the fallback backend)."""

    def __init__(self, env_id: str, n: int, env_kwargs: dict):
        import gymnasium as gym

        import uavtrack_env  # noqa: F401

        self.envs = [gym.make(env_id, **env_kwargs) for _ in range(n)]
        self.n = n
        self.unwrapped = self.envs[0].unwrapped

    def reset(self, seeds):
        obs, infos = zip(*(e.reset(seed=int(s)) for e, s in zip(self.envs, seeds, strict=True)), strict=True)
        self.obs = np.array(obs)
        return self.obs.copy(), _stack_truth(infos)

    def step(self, actions, active):
        n = self.n
        rew = np.zeros(n)
        term, trunc = np.zeros(n, bool), np.zeros(n, bool)
        reasons = [""] * n
        infos = [None] * n
        for i in np.flatnonzero(active):
            o, r, te, tr, info = self.envs[i].step(actions[i])
            self.obs[i], rew[i], term[i], trunc[i], infos[i] = o, r, te, tr, info
            reasons[i] = info.get("end_reason", "")
        filler = next(x for x in infos if x is not None)
        truth = _stack_truth([x if x is not None else filler for x in infos])
        return self.obs.copy(), rew, term, trunc, truth, reasons

    def close(self):
        for e in self.envs:
            e.close()


class _VectorBatch:
    """The batched vector env of issue 5 (``uavtrack_env.vector_env.UAVTrackVectorEnv``)."""

    def __init__(self, env_id: str, n: int, env_kwargs: dict):
        import gymnasium as gym

        import uavtrack_env  # noqa: F401

        self.env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
        self.n = n
        self.unwrapped = self.env
        mode = self.env.metadata.get("autoreset_mode")
        self.same_step = getattr(mode, "name", str(mode)).upper().endswith("SAME_STEP")

    def reset(self, seeds):
        obs, info = self.env.reset(seed=[int(s) for s in seeds])
        self.obs = np.array(obs)
        return self.obs.copy(), _vector_truth(info)

    def step(self, actions, active):
        obs, rew, term, trunc, info = self.env.step(np.asarray(actions, dtype=np.float32))
        done = np.asarray(term) | np.asarray(trunc)
        truth = _vector_truth(info)
        reasons = [""] * self.n
        er = info.get("end_reason")
        if er is not None:
            mask = info.get("_end_reason", done)
            for i in np.flatnonzero(mask & done):
                reasons[i] = str(er[i])
        if self.same_step and np.any(done) and "final_info" in info:
            fin = _vector_truth(info["final_info"])
            for k in truth:
                truth[k][done] = fin[k][done]
            if "final_obs" in info:
                obs = np.array(obs)
                for i in np.flatnonzero(done):
                    obs[i] = info["final_obs"][i]
        self.obs = np.where(active[:, None], np.asarray(obs), self.obs)
        return self.obs.copy(), np.asarray(rew, float), np.asarray(term), np.asarray(trunc), truth, reasons

    def close(self):
        self.env.close()


_TRUTH_KEYS = ("pixel_true", "visible", "range", "uav_ned", "target_ned")


def _stack_truth(infos) -> dict[str, np.ndarray]:
    return {k: np.array([info[k] for info in infos]) for k in _TRUTH_KEYS}


def _vector_truth(info) -> dict[str, np.ndarray]:
    out = {}
    for k in _TRUTH_KEYS:
        if k not in info:
            raise KeyError(f"the vector env's info lacks {k!r} (has {sorted(info)})")
        out[k] = np.array(info[k])
    return out


def vector_backend_available() -> bool:
    try:
        from uavtrack_env.vector_env import UAVTrackVectorEnv  # noqa: F401
    except ImportError:
        return False
    return True


def make_batch(env_id: str, n: int, env_kwargs: dict, backend: str = "auto"):
    if backend == "auto":
        backend = "vector" if vector_backend_available() else "single"
    return (_VectorBatch if backend == "vector" else _SingleBatch)(env_id, n, env_kwargs)


# --------------------------------------------------------------------------- episodes
def run_episodes(
    target: str,
    env_id: str,
    seeds,
    batch: int = 100,
    env_kwargs: dict | None = None,
    backend: str = "auto",
    traj_episodes=(0,),
    cache: dict | None = None,
    progress=None,
):
    """Run policy ``target`` on the episodes ``seeds`` of ``env_id``.

    ``target``: a baseline name, an agent path, a policy object or a factory ``env -> policy``
    (see :func:`make_policy`; a factory or name builds a fresh policy per batch).

    Returns ``(metrics, series)``: ``metrics`` a list of per-episode dicts
    (:data:`METRICS` + ``end_reason``, ``episode``, ``seed``), ``series`` a dict with
    ``pixel_err`` (list of per-frame true pixel distances, NaN out of view) for every
    episode and ``traj`` ``{episode: {"uav": (T, 3), "target": (T, 3)}}`` for the
    episodes in ``traj_episodes``.
    """
    env_kwargs = dict(env_kwargs or {})
    seeds = [int(s) for s in seeds]
    metrics, pixel_err, trajs = [], [], {}
    for start in range(0, len(seeds), batch):
        chunk = seeds[start : start + batch]
        m, px, tr = _run_chunk(target, env_id, chunk, start, env_kwargs, backend, traj_episodes, cache, progress)
        metrics += m
        pixel_err += px
        trajs.update(tr)
    return metrics, {"pixel_err": pixel_err, "traj": trajs}


def _run_chunk(target, env_id, seeds, first, env_kwargs, backend, traj_episodes, cache, progress):
    n = len(seeds)
    envs = make_batch(env_id, n, env_kwargs, backend)
    try:
        cfg = envs.unwrapped.config
        policy = make_policy(target, cfg, cache)
        low = np.array([-cfg.aircraft.phi_max, -cfg.aircraft.gamma_dot_max])
        high = -low
        dt = cfg.camera.dt
        obs, truth = envs.reset(seeds)
        active = np.ones(n, bool)
        episode_start = np.ones(n, bool)
        state = None
        steps = np.zeros(n, np.int64)
        ret, effort, in_view = np.zeros(n), np.zeros(n), np.zeros(n, np.int64)
        sq_px = np.zeros(n)
        rerr_sq, rerr_n, rerr_last = np.zeros(n), np.zeros(n, np.int64), np.full(n, np.nan)
        # per frame, for every row: the pixel error (NaN out of view) and the positions of the rows in traj_episodes;
        # a row is active for its first steps[i] frames, so its series is the first steps[i] entries
        tw = np.array([i for i in range(n) if first + i in set(traj_episodes)], dtype=np.int64)
        px_hist, uav_hist, tgt_hist = [], [truth["uav_ned"][tw]], [truth["target_ned"][tw]]
        reasons = [""] * n
        while active.any():
            action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
            action = np.asarray(action, dtype=np.float64).reshape(n, 2)
            rho_hat = getattr(policy, "rho_hat", None)
            if rho_hat is not None:
                rho_hat = np.asarray(rho_hat, dtype=np.float64).reshape(-1)
                est = obs[:, 6] / rho_hat
                err = np.abs(est - truth["range"]) / truth["range"]
                rerr_sq += np.where(active, err**2, 0.0)
                rerr_n += active
                rerr_last = np.where(active, err, rerr_last)
            episode_start = np.zeros(n, bool)
            if not np.all(np.isfinite(action[active])):
                raise ValueError(f"policy {target!r} returned a non-finite action on {env_id}")
            a = np.clip(action, low, high)
            # finished episodes: any valid action, ignored
            obs, rew, term, trunc, truth, why = envs.step(np.where(active[:, None], a, 0.0), active)
            vis = truth["visible"].astype(bool)
            e = np.hypot(truth["pixel_true"][:, 0], truth["pixel_true"][:, 1])
            u = a / high
            seen = active & vis
            ret += np.where(active, rew, 0.0)
            effort += np.where(active, 0.5 * (u[:, 0] ** 2 + u[:, 1] ** 2), 0.0)
            in_view += seen
            sq_px += np.where(seen, e**2, 0.0)
            steps += active
            px_hist.append(np.where(vis, e, np.nan))
            if tw.size:
                uav_hist.append(truth["uav_ned"][tw])
                tgt_hist.append(truth["target_ned"][tw])
            done = active & (np.asarray(term) | np.asarray(trunc))
            for i in np.flatnonzero(done):
                reasons[i] = why[i] or ("time_limit" if trunc[i] else "terminated")
            if progress is not None and done.any():
                progress.update(int(done.sum()))
            active &= ~done
        out = []
        for i in range(n):
            out.append(
                {
                    "episode": first + i,
                    "seed": seeds[i],
                    "return": float(ret[i]),
                    "length_s": float(steps[i] * dt),
                    "time_in_view_s": float(in_view[i] * dt),
                    "frac_in_view": float(in_view[i] / steps[i]),
                    "rms_px": float(np.sqrt(sq_px[i] / in_view[i])) if in_view[i] else float("nan"),
                    "effort": float(effort[i] / steps[i]),
                    "range_err_final": float(rerr_last[i]),
                    "range_err_rms": float(np.sqrt(rerr_sq[i] / rerr_n[i])) if rerr_n[i] else float("nan"),
                    "end_reason": reasons[i],
                }
            )
        px = np.array(px_hist)  # (frames, n)
        px_series = [px[: steps[i], i].tolist() for i in range(n)]
        uav, tgt = np.array(uav_hist), np.array(tgt_hist)  # (frames + 1, len(tw), 3)
        trajs = {
            first + int(i): {"uav": uav[: steps[i] + 1, j].copy(), "target": tgt[: steps[i] + 1, j].copy()}
            for j, i in enumerate(tw)
        }
        return out, px_series, trajs
    finally:
        envs.close()


# --------------------------------------------------------------------------- statistics
def bootstrap_ci(x, n_boot: int = 10_000, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """(mean, low, high): the percentile bootstrap CI of the mean of ``x`` (NaNs dropped)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    if x.size == 1:
        return float(x[0]), float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [a, 1.0 - a])
    return float(x.mean()), float(lo), float(hi)


def sign_flip_pvalue(d, n_perm: int = 10_000, seed: int = 0) -> float:
    """Two-sided p-value of the paired sign-flip permutation test of mean(d) = 0.

    Under H0 each paired difference is symmetric about 0, so flipping signs at random
    gives the null distribution of the mean; exact enumeration for <= 16 pairs.
    ``p = (1 + #{|mean*| >= |mean|}) / (1 + n_perm)`` (never 0).
    """
    d = np.asarray(d, dtype=np.float64)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return float("nan")
    obs = abs(d.mean())
    if np.all(d == 0):
        return 1.0
    if d.size <= 16:
        signs = 1 - 2 * ((np.arange(2**d.size)[:, None] >> np.arange(d.size)) & 1)
        null = np.abs((signs * d).mean(axis=1))
        return float(np.mean(null >= obs - 1e-12 * max(obs, 1.0)))
    rng = np.random.default_rng(seed)
    signs = rng.choice(np.array([-1.0, 1.0]), size=(n_perm, d.size))
    null = np.abs((signs * d).mean(axis=1))
    return float((1 + np.sum(null >= obs - 1e-12 * max(obs, 1.0))) / (1 + n_perm))


def summarize(episodes: list[dict], n_boot: int = 10_000) -> dict:
    """Per metric (mean, CI low, CI high, n) and end-reason counts for one policy x env id."""
    out = {"n": len(episodes), "end_reasons": {r: 0 for r in END_REASONS}}
    for ep in episodes:
        out["end_reasons"][ep["end_reason"]] = out["end_reasons"].get(ep["end_reason"], 0) + 1
    for m in METRICS:
        mean, lo, hi = bootstrap_ci([ep[m] for ep in episodes], n_boot)
        out[m] = {"mean": mean, "lo": lo, "hi": hi, "n": int(np.isfinite([ep[m] for ep in episodes]).sum())}
    return out


def paired(a: list[dict], b: list[dict], metric: str, n_boot: int = 10_000, n_perm: int = 10_000) -> dict:
    """Paired comparison of ``a - b`` on ``metric`` over episodes present in both (by seed)."""
    by_seed = {ep["seed"]: ep[metric] for ep in b}
    d = np.array([ep[metric] - by_seed[ep["seed"]] for ep in a if ep["seed"] in by_seed], dtype=np.float64)
    mean, lo, hi = bootstrap_ci(d, n_boot)
    return {"mean_diff": mean, "lo": lo, "hi": hi, "p": sign_flip_pvalue(d, n_perm), "n": int(np.isfinite(d).sum())}


def _fmt(s: dict, digits: int = 2) -> str:
    if not np.isfinite(s["mean"]):
        return "-"
    return f"{s['mean']:.{digits}f} [{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]"


def format_table(summary: dict, paired_results: dict) -> str:
    """Markdown tables: per env id, mean [95 % CI] per policy; then the paired comparisons."""
    lines = []
    for env_id, per_policy in summary.items():
        n = next(iter(per_policy.values()))["n"]
        lines.append(f"### {env_id} ({n} episodes, mean [95 % bootstrap CI])")
        lines.append("")
        head = ["policy"] + [LABELS[m] for m in TABLE_METRICS] + ["crash / overfl. / lost / time"]
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
        for name, s in per_policy.items():
            er = s["end_reasons"]
            ends = " / ".join(str(er.get(r, 0)) for r in END_REASONS)
            cells = [name] + [
                _fmt(s[m], 3 if m in ("frac_in_view", "effort", "range_err_final", "range_err_rms") else 1)
                for m in TABLE_METRICS
            ]
            lines.append("| " + " | ".join(cells + [ends]) + " |")
        lines.append("")
        pr = paired_results.get(env_id, {})
        if pr:
            lines.append(f"Paired differences on {env_id} (agent - baseline, same episodes; p: sign-flip test)")
            lines.append("")
            head = ["agent - baseline"] + [LABELS[m] for m in PAIRED_METRICS]
            lines.append("| " + " | ".join(head) + " |")
            lines.append("|" + "---|" * len(head))
            for pair, res in pr.items():
                cells = [pair]
                for m in PAIRED_METRICS:
                    r = res[m]
                    if not np.isfinite(r["mean_diff"]):
                        cells.append("-")
                    else:
                        cells.append(f"{r['mean_diff']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] p={r['p']:.3g}")
                lines.append("| " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines)


# --------------------------------------------------------------------------- plots
def make_plots(out: str, episodes: dict, series: dict, traj_episode: int) -> list[str]:
    """Box plots per metric, pixel error over time, one episode's trajectories. Returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []

    def save(fig, name):
        fig.tight_layout()
        paths.append(os.path.join(out, name))
        fig.savefig(paths[-1], dpi=90)
        plt.close(fig)

    for env_id, per_policy in episodes.items():
        names = list(per_policy)
        tag = env_id.replace("/", "_")
        metrics = ("time_in_view_s", "frac_in_view", "rms_px", "return", "effort", "range_err_final")
        fig, axes = plt.subplots(2, 3, figsize=(14, 8))
        for ax, m in zip(axes.flat, metrics, strict=True):
            data = [np.array([ep[m] for ep in per_policy[p]], float) for p in names]
            data = [d[np.isfinite(d)] for d in data]
            keep = [i for i, d in enumerate(data) if d.size]
            if keep:
                ax.boxplot([data[i] for i in keep], showmeans=True)
                ax.set_xticks(range(1, len(keep) + 1), [names[i] for i in keep], rotation=20, fontsize=8)
            ax.set_title(LABELS[m])
            ax.grid(alpha=0.3)
        fig.suptitle(f"{env_id}: per-episode metrics ({len(per_policy[names[0]])} episodes)")
        save(fig, f"box_{tag}.png")

        fig, axes = plt.subplots(1, 2, figsize=(14, 5))
        for p in names:
            px = series[env_id][p]["pixel_err"]
            dt = series[env_id][p]["dt"]
            T = max(len(s) for s in px)
            arr = np.full((len(px), T), np.nan)
            for i, s in enumerate(px):
                arr[i, : len(s)] = s
            t = np.arange(1, T + 1) * dt
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns late in time
                med = np.nanmedian(arr, axis=0)
                q1, q3 = np.nanquantile(arr, 0.25, axis=0), np.nanquantile(arr, 0.75, axis=0)
            (line,) = axes[0].plot(t, med, label=p)
            axes[0].fill_between(t, q1, q3, color=line.get_color(), alpha=0.2)
            tr = px[traj_episode]
            axes[1].plot(np.arange(1, len(tr) + 1) * dt, tr, label=p)
        axes[0].set_title("true pixel distance from centre: median and IQR over episodes in flight")
        axes[1].set_title(f"episode {traj_episode}")
        for ax in axes:
            ax.set_xlabel("time [s]")
            ax.set_ylabel("|pixel error| [px]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        save(fig, f"pixel_error_{tag}.png")

        fig, ax = plt.subplots(figsize=(8, 8))
        for p in names:
            tr = series[env_id][p]["traj"].get(traj_episode)
            if tr is None:
                continue
            (line,) = ax.plot(tr["uav"][:, 1], tr["uav"][:, 0], label=f"{p} UAV")
            ax.plot(tr["uav"][-1, 1], tr["uav"][-1, 0], "x", color=line.get_color())
            ax.plot(tr["target"][:, 1], tr["target"][:, 0], "--", color=line.get_color(), lw=1, label=f"{p} target")
        first = series[env_id][names[0]]["traj"].get(traj_episode)
        if first is not None:
            ax.plot(first["uav"][0, 1], first["uav"][0, 0], "ko", label="UAV start")
            ax.plot(first["target"][0, 1], first["target"][0, 0], "k^", label="target start")
        ax.set_xlabel("East [m]")
        ax.set_ylabel("North [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"{env_id}: episode {traj_episode} (seed {per_policy[names[0]][traj_episode]['seed']})")
        save(fig, f"trajectories_{tag}.png")
    return paths


# --------------------------------------------------------------------------- the harness
def default_policies(env_id: str) -> list[str]:
    agents = pretrained_agents()
    specs = [f"ppo_pretrained={agents[env_id]}"] if env_id in agents else []
    return specs + available_baselines()


def run_benchmark(opts: BenchmarkOptions) -> dict:
    """Run the benchmark; write CSV/JSON/table/plots into ``opts.out``; return results.

    Returns ``{"episodes": {env_id: {policy: [metrics]}}, "summary": ..., "paired": ...,
    "table": str, "out": folder, "plots": [paths]}``.
    """
    opts.validate()
    env_ids = list(opts.env_ids) or sorted(pretrained_agents()) or ["UAVTrack-v0"]
    out = opts.out or os.path.join("runs", "benchmark", time.strftime("%Y%m%d-%H%M%S"))
    os.makedirs(out, exist_ok=True)
    seeds = [opts.seed_base + i for i in range(opts.episodes)]
    per_env_specs = {e: (list(opts.policies) or default_policies(e)) for e in env_ids}
    for e, specs in per_env_specs.items():
        if not specs:
            raise ValueError(f"no policies to run on {e}: give policies (baselines by name, agents by path)")
    total = sum(len(s) for s in per_env_specs.values()) * opts.episodes
    progress = None
    if opts.progress_bar:
        from tqdm.auto import tqdm

        progress = tqdm(total=total, desc="episodes", unit="ep")
    jobs = []
    for env_id in env_ids:
        labels = set()
        for spec in per_env_specs[env_id]:
            label, target = parse_spec(spec)
            if label in labels:
                raise ValueError(f"two policies named {label!r}: label them with label=path")
            labels.add(label)
            if target not in BASELINE_NAMES:
                from .loading import resolve_agent_files

                resolve_agent_files(target)  # fail early, naming the path
            jobs.append((env_id, label, target))
    kw = dict(batch=opts.batch, env_kwargs=opts.env_kwargs, backend=opts.backend, traj_episodes=(opts.traj_episode,))
    results = {}
    t0 = time.perf_counter()
    try:
        if opts.workers > 1 and len(jobs) > 1:
            # one process per (env id, policy) job; each job is deterministic, so results do not depend on workers
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(opts.workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(run_episodes, t, e, seeds, **kw): (e, lab) for e, lab, t in jobs}
                for fut in as_completed(futs):
                    results[futs[fut]] = fut.result()
                    if progress is not None:
                        progress.update(opts.episodes)
        else:
            cache = {}
            for env_id, label, target in jobs:
                if progress is not None:
                    progress.set_postfix_str(f"{env_id} {label}")
                results[(env_id, label)] = run_episodes(target, env_id, seeds, cache=cache, progress=progress, **kw)
    finally:
        if progress is not None:
            progress.close()
    episodes, series = {}, {}
    frame_dt = {e: env_config(e, opts.env_kwargs).camera.dt for e in env_ids}
    for env_id, label, _ in jobs:
        m, s = results[(env_id, label)]
        s["dt"] = frame_dt[env_id]
        episodes.setdefault(env_id, {})[label] = m
        series.setdefault(env_id, {})[label] = s
    wall = time.perf_counter() - t0

    summary = {e: {p: summarize(eps, opts.n_boot) for p, eps in per.items()} for e, per in episodes.items()}
    paired_results = {}
    for env_id, per in episodes.items():
        agents = [p for p in per if p not in BASELINE_NAMES]
        bases = [p for p in per if p in BASELINE_NAMES]
        paired_results[env_id] = {
            f"{a} - {b}": {m: paired(per[a], per[b], m, opts.n_boot, opts.n_perm) for m in PAIRED_METRICS}
            for a in agents
            for b in bases
        }
    table = format_table(summary, paired_results)

    rows = [{"env_id": e, "policy": p, **ep} for e, per in episodes.items() for p, eps in per.items() for ep in eps]
    with open(os.path.join(out, "episodes.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["env_id", "policy", "episode", "seed", *METRICS, "end_reason"])
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out, "episodes.json"), "w") as f:
        json.dump(rows, f, indent=1, default=float)
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(
            {
                "summary": summary,
                "paired": paired_results,
                "options": {k: getattr(opts, k) for k in opts.__dataclass_fields__},
                "seeds": [seeds[0], seeds[-1]],
                "wall_time_s": wall,
            },
            f,
            indent=1,
            default=str,
        )
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(table + "\n")
    plots = make_plots(out, episodes, series, opts.traj_episode) if opts.plots else []
    return {
        "episodes": episodes,
        "summary": summary,
        "paired": paired_results,
        "table": table,
        "out": out,
        "plots": plots,
        "series": series,
        "wall_time_s": wall,
    }


def env_config(env_id: str, env_kwargs: dict):
    """The :class:`~uavtrack_env.params.EnvConfig` of ``env_id`` with ``env_kwargs`` applied."""
    import gymnasium as gym

    import uavtrack_env  # noqa: F401

    env = gym.make(env_id, **env_kwargs)
    cfg = env.unwrapped.config
    env.close()
    return cfg
