"""The range estimators under the guidance laws: tables, the excitation trade-off, observability.

Usage::

    python -m experiments.estimation_study [--n 100] [--out docs/figures] [--quick]

Runs every law of :data:`LAWS` on ``UAVTrack-Paper-v0`` and ``UAVTrack-v0`` (held-out
episodes: seeds ``1_000_000 + i``), with every estimator of :data:`ESTIMATORS` running
passively on the law's observations (the estimator inside a law sees the same inputs, so a
passive copy of it gives the same estimate), and prints the table of final range errors
(median and IQR); then sweeps the excitation gain of GL_excite (the trade-off figure) and
computes the observability of each estimator's model along logged trajectories
(:mod:`baselines.observability`). Results and figures are those of ``docs/estimation.md``.

Metrics, from the env's ground truth: the range error of an estimator at a frame is
``(r_hat - r) / r`` with ``r_hat = diagnostics()["range_hat"]`` after the policy's
``predict`` on that frame's observation and ``r = info["range"]`` of the same frame (the
harness's definition, :mod:`agents.harness.episodes`); "final" is the last frame of the episode (before
the step that ends it); pixel error is the RMS over in-view frames of the noise-free
distance from the image centre; time in view is frames in view times ``frame_dt``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from agents.harness.episodes import run_episodes
from baselines import observability
from baselines.backstepping import BacksteppingPolicy
from baselines.excitation import ExcitationPolicy
from baselines.geo_range import GeoRange
from baselines.sliding_mode import SlidingModePolicy
from baselines.target_ekf import TargetEKF, gramian, true_state
from uavtrack_env import config_of

ENV_IDS = ("UAVTrack-Paper-v0", "UAVTrack-v0")
HELD_OUT_SEED = 1_000_000
ALT_SIGMA = 2.0
"""[m] Height uncertainty of the ground below the aircraft assumed by ``target_ekf_alt``."""
GEO_SIGMA_H = 0.1
"""[m] The altitude noise that stands for the geolocation's exact flat ground in its observability bound."""
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "figures"

ESTIMATORS = {
    "paper_ekf": ("paper EKF (RangeEKF)", None),
    "target_ekf": ("target EKF, bearings only", lambda env: TargetEKF.factory(env)),
    "target_ekf_alt": ("target EKF + altitude", lambda env: TargetEKF.factory(env, altitude_sigma=ALT_SIGMA)),
    "geo_range": ("geolocation range", lambda env: GeoRange.factory(env)),
}
"""Estimator name -> (label, ``env -> factory`` for ``BacksteppingPolicy(estimator=)``; None: the paper's EKF)."""

LAWS = {
    "gl_range": ("GL_range (paper EKF)", lambda env: BacksteppingPolicy(env)),
    "gl_sliding": ("GL_sliding", lambda env: SlidingModePolicy(env)),
    "gl_range_tekf": ("GL_range (target EKF)", lambda env: BacksteppingPolicy(env, estimator=TargetEKF.factory(env))),
    "gl_excite": ("GL_excite (target EKF + weave)", lambda env: ExcitationPolicy(env)),
}
"""Law name -> (label, ``env -> policy``)."""


def passive(env, name):
    """A BacksteppingPolicy whose estimator is ``ESTIMATORS[name]`` (its actions unused): a passive estimator."""
    make = ESTIMATORS[name][1]
    return BacksteppingPolicy(env) if make is None else BacksteppingPolicy(env, estimator=make(env))


def target_velocity_v1(target_ned, chi, dt):
    """The target's horizontal velocity in the vehicle-1 frame (T, 2) from a logged track (T, 3):
    central differences of the position, turned by the course ``chi`` (T,)."""
    v = np.gradient(np.asarray(target_ned)[:, :2], dt, axis=0)
    c, s = np.cos(chi), np.sin(chi)
    return np.stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]], axis=-1)


def run_batch(law, env_id, n=100, seed=HELD_OUT_SEED, estimators=tuple(ESTIMATORS), series=False, env_kwargs=None):
    """Run ``law`` (a :data:`LAWS` name or an ``env -> policy`` callable) on ``n`` episodes of ``env_id``.

    Episode ``i`` is seed ``seed + i``, the harness's episode (:func:`agents.harness.episodes.run_episodes`,
    one batch of the vector env). Every estimator of ``estimators`` runs passively on the law's observations,
    in the harness's observer.

    Returns
    -------
    dict with per-episode arrays (n,): ``length_s``, ``time_in_view_s``, ``rms_px``,
    ``end_reason``; ``final_err[name]`` (signed relative error at the last frame),
    ``final_rel_std[name]`` (the estimator's ``range_std / range_hat`` there),
    ``rms_err[name]`` (RMS of the relative error over the episode's frames); with
    ``series``: ``log`` (per-frame lists of arrays: time, range, rho, eta, xi, uav_ned,
    target_ned, attitude, pixel, visible, ``err[name]``, ``rel_std[name]``, active; a finished
    episode's truth entries hold its last frame).
    """
    make_law = LAWS[law][1] if isinstance(law, str) else law
    cfg = config_of(env_id, **(env_kwargs or {}))
    policy = make_law(cfg)
    ests = {k: passive(cfg, k) for k in estimators}
    steps, in_view, sq_px = np.zeros(n), np.zeros(n), np.zeros(n)
    final = {k: np.full(n, np.nan) for k in ests}
    final_std = {k: np.full(n, np.nan) for k in ests}
    sq_err = {k: np.zeros(n) for k in ests}
    log = {k: [] for k in ("t", "range", "rho", "eta", "xi", "uav", "target", "att", "px", "visible", "active")}
    log["err"] = {k: [] for k in ests}
    log["rel_std"] = {k: [] for k in ests}
    stepped = np.zeros(n, bool)  # the rows the last step moved (running at the frame before)

    def observe(frame, obs, action, info, active):
        nonlocal stepped
        if frame:  # what the last step gave the rows it moved
            vis = stepped & info["visible"].astype(bool)
            e = np.hypot(info["pixel_true"][:, 0], info["pixel_true"][:, 1])
            steps[:] += stepped
            in_view[:] += vis
            sq_px[:] += np.where(vis, e**2, 0.0)
        stepped = active
        if action is None:
            return
        start = np.full(n, frame == 0)
        for k, est in ests.items():
            est.predict(obs, episode_start=start)
            d = est.diagnostics()
            err = (d["range_hat"] - info["range"]) / info["range"]
            rel_std = d["range_std"] / d["range_hat"]
            final[k] = np.where(active, err, final[k])
            final_std[k] = np.where(active, rel_std, final_std[k])
            sq_err[k] += np.where(active, err**2, 0.0)
            if series:
                log["err"][k].append(np.where(active, err, np.nan))
                log["rel_std"][k].append(np.where(active, rel_std, np.nan))
        if series:
            for key, src in (("t", "time"), ("range", "range"), ("rho", "rho"), ("eta", "eta"), ("xi", "xi"),
                             ("uav", "uav_ned"), ("target", "target_ned"), ("att", "uav_attitude"),
                             ("px", "pixel_true"), ("visible", "visible")):  # fmt: skip
                log[key].append(np.array(info[src], dtype=float))
            log["active"].append(active.copy())

    seeds = range(seed, seed + n)
    rows, _ = run_episodes(policy, env_id, seeds, batch=n, env_kwargs=env_kwargs, backend="vector", traj_episodes=(),
                           observe=observe)  # fmt: skip
    dt = cfg.camera.dt
    out = {
        "env_id": env_id,
        "n": n,
        "dt": dt,
        "length_s": steps * dt,
        "time_in_view_s": in_view * dt,
        "rms_px": np.sqrt(sq_px / np.maximum(in_view, 1)),
        "end_reason": np.array([r["end_reason"] for r in rows], dtype=object),
        "final_err": final,
        "final_rel_std": final_std,
        "rms_err": {k: np.sqrt(sq_err[k] / np.maximum(steps, 1)) for k in ests},
    }
    if series:
        for key in ("t", "range", "rho", "eta", "xi", "uav", "target", "att", "px", "visible", "active"):
            log[key] = np.array(log[key])
        log["err"] = {k: np.array(v) for k, v in log["err"].items()}
        log["rel_std"] = {k: np.array(v) for k, v in log["rel_std"].items()}
        out["log"] = log
    return out


def med_iqr(x):
    """(median, 25th, 75th percentile) of ``|x|`` over finite entries."""
    a = np.abs(np.asarray(x, dtype=float))
    a = a[np.isfinite(a)]
    return tuple(np.percentile(a, [50, 25, 75])) if a.size else (np.nan,) * 3


def fmt_pct(x):
    m, lo, hi = med_iqr(x)
    return f"{100 * m:.1f} ({100 * lo:.1f}-{100 * hi:.1f})"


def ends(reasons):
    vals, counts = np.unique(np.asarray(reasons, dtype=str), return_counts=True)
    return ", ".join(f"{c} {v}" for v, c in zip(vals, counts, strict=True))


def format_table(results, estimators=tuple(ESTIMATORS)):
    """Markdown table: one row per (env id, law), final |range error| median (IQR) per estimator, and
    median pixel error, time in view and the ends."""
    head = "| id | law | " + " | ".join(ESTIMATORS[k][0] for k in estimators)
    head += " | RMS px (median) | time in view [s] (median) | ends |"
    lines = [head, "|" + "---|" * (len(estimators) + 5)]
    for (env_id, law), r in results.items():
        cells = [fmt_pct(r["final_err"][k]) for k in estimators]
        lines.append(
            f"| {env_id} | {LAWS[law][0] if law in LAWS else law} | " + " | ".join(cells)
            + f" | {np.median(r['rms_px']):.1f} | {np.median(r['time_in_view_s']):.1f} | {ends(r['end_reason'])} |"
        )  # fmt: skip
    return "\n".join(lines)


# ---------------------------------------------------------------------------- trade-off
GAINS = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
PERIODS = (5.0, 10.0, 20.0)


def tradeoff(env_ids=ENV_IDS, gains=GAINS, periods=PERIODS, n=100, seed=HELD_OUT_SEED):
    """GL_excite over excitation gains and weave periods: per (env id, period, gain) the final
    relative range errors of its estimator (target EKF), RMS pixel errors and times in view (n,)."""
    out = {}
    for env_id in env_ids:
        for T in periods:
            for A in gains:
                r = run_batch(lambda env, A=A, T=T: ExcitationPolicy(env, gain_deg=A, period_s=T), env_id, n, seed,
                              estimators=("target_ekf",))  # fmt: skip
                out[(env_id, T, A)] = {
                    "final_err": r["final_err"]["target_ekf"],
                    "rms_px": r["rms_px"],
                    "time_in_view_s": r["time_in_view_s"],
                    "end_reason": r["end_reason"],
                }
    return out


def plot_tradeoff(plt, sweep, path):
    env_ids = sorted({k[0] for k in sweep}, key=ENV_IDS.index)
    periods = sorted({k[1] for k in sweep})
    fig, ax = plt.subplots(len(env_ids), 3, figsize=(11, 3.3 * len(env_ids)), squeeze=False)
    for i, env_id in enumerate(env_ids):
        for T, c in zip(periods, ("C0", "C1", "C2", "C3"), strict=False):
            keys = sorted(k for k in sweep if k[0] == env_id and k[1] == T)
            A = np.array([k[2] for k in keys])
            err = np.array([med_iqr(sweep[k]["final_err"]) for k in keys]) * 100
            px = np.array([np.percentile(sweep[k]["rms_px"], [50, 25, 75]) for k in keys])
            tv = np.array([np.percentile(sweep[k]["time_in_view_s"], [50, 25, 75]) for k in keys])
            for a, y, lab in ((ax[i, 0], err, "final |range error| [%]"), (ax[i, 1], px, "RMS pixel error [px]"),
                              (ax[i, 2], tv, "time in view [s]")):  # fmt: skip
                a.plot(A, y[:, 0], c + "o-", label=f"T = {T:g} s (median)")
                a.fill_between(A, y[:, 1], y[:, 2], color=c, alpha=0.15)
                a.set_xlabel("excitation gain A [deg]")
                a.set_ylabel(lab)
                a.grid(alpha=0.3)
            ax[i, 0].axhline(10.0, color="k", ls=":", lw=0.8)
            ax[i, 0].set_yscale("log")
        ax[i, 0].set_title(f"{env_id}: target-EKF range error (IQR shaded)", fontsize=9)
        ax[i, 1].set_title(f"{env_id}: pixel error", fontsize=9)
        ax[i, 2].set_title(f"{env_id}: time in view", fontsize=9)
        ax[i, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


# ---------------------------------------------------------------------------- observability
WINDOW_S = 10.0


MODELS = ("paper_ekf", "target_ekf", "target_ekf_alt", "geo_range")


def observability_along(log, row, dt, f, V_g, g, sigma_px=1.0, window_s=WINDOW_S, last_only=False):
    """Windowed relative-range Cramer-Rao bounds along episode ``row`` of a logged batch (:func:`run_batch`):
    at each frame, on the range AT that frame from the measurements of the window ending there.

    From the logged truth, over windows of ``window_s``: the paper EKF's model (``(rho, eta, xi)``,
    stationary target; what that model could learn if it were right, :func:`baselines.observability.windowed_gramian`),
    the target EKF's model bearings only and with the altitude (``ALT_SIGMA``,
    :func:`baselines.target_ekf.gramian`), and the geolocation's: the same model with the altitude known to
    ``GEO_SIGMA_H`` (a fix is a bearing plus the altitude over flat ground; one fix alone bounds the
    range at ``sigma_xi |cot xi|``). ``sigma_px`` is the env's pixel noise.
    Returns a dict of (T,) arrays (NaN for the first window) and ``t``; with ``last_only`` only the
    window ending at the last frame is computed (arrays of length 1).
    """
    m = log["active"][:, row]
    t = log["t"][m, row]
    att = log["att"][m, row]
    v1 = target_velocity_v1(log["target"][m, row], att[:, 2], dt)
    x5 = true_state(log["rho"][m, row], log["eta"][m, row], log["xi"][m, row], v1)
    u = att[:, :2]
    w = int(round(window_s / dt))
    if len(t) <= w + 1:
        n_out = 1 if last_only else len(t)
        return {"t": t[-n_out:], **{k: np.full(n_out, np.nan) for k in MODELS}}
    if last_only:
        t, x5, u = t[-(w + 1) :], x5[-(w + 1) :], u[-(w + 1) :]
    sb = sigma_px / f
    W3 = observability.windowed_gramian(x5[:, :3], u, dt, w, sb**2 * np.eye(2), at="end")
    out = {"t": t, "paper_ekf": observability.range_crlb(W3)}
    out["target_ekf"] = observability.range_crlb(gramian(x5, u, dt, w, sb, V_g, g))
    out["target_ekf_alt"] = observability.range_crlb(gramian(x5, u, dt, w, sb, V_g, g, sigma_altitude=ALT_SIGMA))
    out["geo_range"] = observability.range_crlb(gramian(x5, u, dt, w, sb, V_g, g, sigma_altitude=GEO_SIGMA_H))
    if last_only:
        out = {k: v[-1:] for k, v in out.items()}
    return out


def summarise_run(r, config):
    """Replace ``r["log"]`` of a :func:`run_batch` result by what the docs use: the median |range error| over the
    running episodes per frame (``err_t``, ``t``) and the final 10-s window's range bound per model (``crlb_final``)."""
    log = r.pop("log")
    t = np.arange(log["t"].shape[0]) * r["dt"]
    r["t"] = t
    r["n_running"] = log["active"].sum(axis=1)
    with np.errstate(all="ignore"):
        r["err_t"] = {k: np.nanmedian(np.abs(v), axis=1) for k, v in log["err"].items()}
    V, g, f = config.aircraft.V_g, config.aircraft.g, config.camera.f
    sigma = max(config.sensor.sigma_px, 0.1)
    crlb = {k: np.full(r["n"], np.nan) for k in MODELS}
    for i in range(r["n"]):
        b = observability_along(log, i, r["dt"], f, V, g, sigma, last_only=True)
        for k in MODELS:
            crlb[k][i] = b[k][0]
    r["crlb_final"] = crlb
    return r


def format_crlb_table(results):
    """Markdown: median [IQR] over episodes of the final 10-s window's relative range bound per model."""
    lines = ["| id | law | " + " | ".join(ESTIMATORS[k][0] + " model" for k in MODELS) + " |",
             "|" + "---|" * (len(MODELS) + 2)]  # fmt: skip
    for (env_id, law), r in results.items():
        cells = []
        for k in MODELS:
            v = r["crlb_final"][k]
            v = np.where(np.isfinite(v), v, 1e9)  # a singular window: no bound
            md, lo, hi = np.percentile(v, [50, 25, 75])
            cells.append(f"{_pct(md)} ({_pct(lo)}-{_pct(hi)})")
        lines.append(f"| {env_id} | {LAWS[law][0]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _pct(v):
    return ">1000" if v >= 10 else f"{100 * v:.2g}"


def plot_errors(plt, results, path):
    """Median |range error| over the running episodes against time, per estimator, per (id, law)."""
    env_ids = [e for e in ENV_IDS if any(k[0] == e for k in results)]
    laws = [law for law in LAWS if any(k[1] == law for k in results)]
    fig, ax = plt.subplots(len(env_ids), len(laws), figsize=(3.2 * len(laws), 3.0 * len(env_ids)),
                           squeeze=False, sharey=True)  # fmt: skip
    for i, env_id in enumerate(env_ids):
        for j, law in enumerate(laws):
            r, a = results[(env_id, law)], ax[i, j]
            keep = r["n_running"] >= max(5, r["n"] // 4)  # at least a quarter of the episodes still running
            for k, c in zip(ESTIMATORS, ("r", "b", "c", "g"), strict=True):
                a.semilogy(r["t"][keep], 100 * np.maximum(r["err_t"][k][keep], 1e-4), c + "-", lw=1.0,
                           label=ESTIMATORS[k][0])  # fmt: skip
            a.axhline(10.0, color="k", ls=":", lw=0.8)
            a.set_title(f"{env_id}\n{LAWS[law][0]}", fontsize=8)
            a.set_xlabel("t [s]")
            a.grid(alpha=0.3, which="both")
        ax[i, 0].set_ylabel("median |range error| [%]")
    ax[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


OBS_CASES = (
    ("UAVTrack-Paper-v0", 0, ("gl_range", "gl_range_tekf", "gl_excite")),
    ("UAVTrack-v0", HELD_OUT_SEED + 7, ("gl_range_tekf", "gl_excite")),
)
"""(id, seed, laws) of the observability figure: the paper's episode, and a head-on start of UAVTrack-v0."""


def plot_observability_cases(plt, path, cases=OBS_CASES):
    """Windowed range bounds of each estimator's model along single episodes, with the estimators' errors."""
    rows = [(env_id, seed, law) for env_id, seed, laws in cases for law in laws]
    fig, ax = plt.subplots(len(rows), 2, figsize=(10, 2.4 * len(rows)), squeeze=False)
    for i, (env_id, seed, law) in enumerate(rows):
        r = run_batch(law, env_id, n=1, seed=seed, series=True)
        cfg = config_of(env_id)
        b = observability_along(r["log"], 0, r["dt"], cfg.camera.f, cfg.aircraft.V_g, cfg.aircraft.g,
                                max(cfg.sensor.sigma_px, 0.1))  # fmt: skip
        m = r["log"]["active"][:, 0]
        for k, c in zip(MODELS, ("r", "b", "c", "g"), strict=True):
            ax[i, 0].semilogy(b["t"], 100 * np.minimum(b[k], 1e3), c + "-", lw=1.0, label=ESTIMATORS[k][0] + " model")
            ax[i, 1].semilogy(b["t"], 100 * np.maximum(np.abs(r["log"]["err"][k][m, 0]), 1e-5), c + "-", lw=1.0,
                              label=ESTIMATORS[k][0])  # fmt: skip
        ax[i, 0].set_ylabel("window bound\nsigma_r / r [%]", fontsize=8)
        ax[i, 1].set_ylabel("|range error| [%]", fontsize=8)
        for a in ax[i]:
            a.set_title(f"{env_id} seed {seed}, {LAWS[law][0]}: {r['end_reason'][0]} at {r['length_s'][0]:.1f} s",
                        fontsize=7)  # fmt: skip
            a.axhline(10.0, color="k", ls=":", lw=0.8)
            a.grid(alpha=0.3, which="both")
    ax[0, 0].legend(fontsize=6)
    ax[0, 1].legend(fontsize=6)
    ax[-1, 0].set_xlabel("t [s]")
    ax[-1, 1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.estimation_study", description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=100, help="episodes per (id, law) [100]")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for the figures")
    ap.add_argument("--quick", action="store_true", help="10 episodes, fewer gains (a smoke run)")
    ap.add_argument("--no-figures", action="store_true")
    ap.add_argument("--skip-tradeoff", action="store_true")
    args = ap.parse_args(argv)
    n = 10 if args.quick else args.n
    t0 = time.time()
    results = {}
    for env_id in ENV_IDS:
        cfg = config_of(env_id)
        for law in LAWS:
            results[(env_id, law)] = summarise_run(run_batch(law, env_id, n, series=True), cfg)
    print(f"final |range error| [%], median (IQR), {n} held-out episodes (seeds {HELD_OUT_SEED} + i)\n")
    print(format_table(results))
    print("\nfraction of episodes whose final error is within 2 sigma of the estimator's own range_std:")
    for (env_id, law), r in results.items():
        cells = []
        for k in ESTIMATORS:
            e, s = np.abs(r["final_err"][k]), r["final_rel_std"][k]
            cells.append(f"{k} {np.mean(e <= 2 * s):.2f}")
        print(f"  {env_id} {law}: " + ", ".join(cells))
    print("\nrelative range bound from the final 10 s of each episode (window CRLB, 1 px noise), median (IQR) [%]:\n")
    print(format_crlb_table(results))
    print(f"[{time.time() - t0:.0f} s]")
    if not args.no_figures:
        import matplotlib  # lazy: matplotlib, only for the figures

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt  # lazy: as above

        args.out.mkdir(parents=True, exist_ok=True)
        plot_errors(plt, results, args.out / "estimation_errors.png")
        plot_observability_cases(plt, args.out / "estimation_observability.png")
    if args.skip_tradeoff:
        return results
    gains = (0.0, 2.0, 4.0, 8.0) if args.quick else GAINS
    sweep = tradeoff(gains=gains, periods=PERIODS, n=n)
    print("\ntrade-off (GL_excite): id, T [s], A [deg]: final |err| median (IQR) %, RMS px median, time in view median")
    for (env_id, T, A), r in sweep.items():
        print(f"  {env_id} T={T:g} A={A:g}: {fmt_pct(r['final_err'])}, {np.median(r['rms_px']):.1f} px, "
              f"{np.median(r['time_in_view_s']):.1f} s, {ends(r['end_reason'])}")  # fmt: skip
    print(f"[{time.time() - t0:.0f} s]")
    if args.no_figures:
        return results, sweep
    plot_tradeoff(plt, sweep, args.out / "excitation_tradeoff.png")
    print(f"figures written to {args.out}")
    return results, sweep


if __name__ == "__main__":
    main()
