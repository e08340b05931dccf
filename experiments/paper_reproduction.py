"""Reproduce Sec VI of Sun & Pack (Figs 4-10) on ``UAVTrack-Paper-v0``, over many seeds.

(About 570 lines, over the project's 400: one script holds the record's metrics, its tables and
seven figures, each a short function over the same episode logs.)

Usage::

    python -m experiments.paper_reproduction [--out docs/figures] [--seed 0] [--seeds 16]

Runs GL_range (backstepping + EKF, Sec IV) and GL_sliding (Sec V) on the paper's
scenario, prints a table of metrics per law for one seed (the figures' episode) and the
same metrics over ``--seeds`` seeds (0 .. N-1; the seed changes only the pixel noise) as
median [min, max], and writes the figures:

=======================  =====================================================
file                     content
=======================  =====================================================
fig04_gl_range_topdown   top-down trajectories of UAV and target (Fig 4)
fig05_gl_range_inputs    roll command and roll [deg]; flight-path-angle rate
                         command [deg/s]; flight-path angle [deg] (Fig 5), one
                         axis each
fig06_gl_range_camera    target track in the image; pixels and distance to the
                         image centre over time (Fig 6)
fig07_gl_range_range     EKF range estimate (+- 2 sigma) vs the true range (Fig 7)
fig08-10 gl_sliding      the same as Figs 4-6 for GL_sliding (Figs 8-10)
observability            Lemma 1 margin, local observability and the windowed
                         Cramer-Rao bound on the range, both laws
=======================  =====================================================

Three diagnostic rows join the table: GL_range with the TRUE ``rho`` in the law (an
oracle, not a baseline); a passive EKF run on GL_sliding's observations (its range
estimate on a trajectory it does not steer); GL_range with the target at rest (the
EKF's model is then exact, ERRATA 13: what is left is Lemma 1). A last table dissects the
passive EKF's steady state on GL_sliding (:func:`stationary_fit`).

Metrics (all from the env's ground truth ``info``, which the policies never see):
pixel error is the noise-free distance of the target from the image centre [px];
"crossings < 10 s" counts the sign changes of eps_x before 10 s with a 2 px
hysteresis (an oscillation that swings from below -2 px to above +2 px counts once per
swing); "overshoot" the largest excursion of eps_x (eps_y) past the centre (opposite to its
initial side) before 10 s; oscillation is measured by total variation per second over the
whole episode, ``sum |x_k+1 - x_k| / T``, of the noise-free eps_x and eps_y [px/s], of the
roll phi and the roll command phi^c [deg/s] and of the gamma_dot command [deg/s per s]
(a smooth transient adds its amplitude once; chatter and oscillation add at every swing);
the range estimate "converged" if ``|r_hat - r| / r <= 10 %`` at every frame of the last
10 s; "range err at 10 s" is ``r_hat - r`` [m] at t = 10 s.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from agents.harness.episodes import run_episodes
from agents.harness.signals import crossings, overshoot, total_variation
from baselines import observability
from baselines.backstepping import BacksteppingPolicy
from baselines.ekf import RangeEKF, jacobian, model_rates
from baselines.sliding_mode import SlidingModePolicy
from uavtrack_env import config_of

ENV_ID = "UAVTrack-Paper-v0"
SEED = 0
SEEDS = 16
HYSTERESIS_PX = 2.0
CONVERGED_REL = 0.10
CONVERGED_LAST_S = 10.0
WINDOW_S = 5.0
_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = _ROOT / "docs" / "figures" if (_ROOT / "pyproject.toml").exists() else Path("figures")
"""The checkout's docs/figures when run from a checkout; ``./figures`` from an installed package
(never into site-packages)."""


class TrueRho:
    """GL_range flown with the TRUE ``rho`` in its law (the oracle row, a diagnostic): a privileged policy
    (the harness hands it the truth of each frame, :mod:`agents.harness.episodes`)."""

    privileged = True

    def __init__(self, law: BacksteppingPolicy):
        self.law, self.rho = law, None

    def observe_truth(self, truth):
        self.rho = truth["rho"]

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.law.predict(obs, state, episode_start, deterministic, rho=self.rho)


def run_logs(
    law: str,
    seeds=(SEED,),
    env_id: str = ENV_ID,
    true_rho: bool = False,
    passive_ekf: bool = False,
    estimator=None,
    **overrides,
):
    """Run episodes of ``law`` ("gl_range" or "gl_sliding"), one per seed, as one batch, and log them.

    The episodes are the harness's (:func:`agents.harness.episodes.run_episodes`, the vector env: episode
    ``i`` is row ``i`` reset with ``seeds[i]``, which equals a single env reset with that seed); the log is
    its observer's.
    ``true_rho``: GL_range uses the true ``rho`` (diagnostic, :class:`TrueRho`). ``passive_ekf``: a
    BacksteppingPolicy's EKF also runs on the observations (its commands unused; with
    ``estimator``, that filter factory instead of the paper's EKF, see
    :class:`~baselines.backstepping.BacksteppingPolicy`). ``overrides``: env parameters
    (e.g. ``paper_target_speed=0.0``).

    Returns
    -------
    list of dicts of arrays (one per seed), one row per frame from the reset to the frame
    the episode ends on (the policy's action and estimate there too), plus ``end_reason``, ``dt``, ``config``;
    ``innovation`` (frames, 2) is the estimator's last innovation [rad] (zero where it made no update).
    """
    seeds = [int(s) for s in seeds]
    n = len(seeds)
    cfg = config_of(env_id, **overrides)
    if law == "gl_range":
        policy = est = BacksteppingPolicy(cfg, estimator=estimator)
    elif law == "gl_sliding":
        policy = SlidingModePolicy(cfg)
        est = BacksteppingPolicy(cfg, estimator=estimator) if passive_ekf else None
    else:
        raise ValueError(f"law = {law!r} must be 'gl_range' or 'gl_sliding'")
    flown = TrueRho(policy) if true_rho else policy
    keys = ("t", "uav", "target", "att", "action", "px_true", "px_obs", "detected", "visible", "range", "rho")
    keys += ("eta", "xi", "range_hat", "range_std", "innovation")
    frames = []
    half = 0.5 * cfg.camera.M
    logging = np.ones(n, bool)  # rows logged at this frame (running, or on the frame they ended)

    def observe(frame, obs, action, info, active):
        nonlocal logging
        start = np.full(n, frame == 0)
        if action is None:  # the frame the last episodes ended on: the law's action and estimate there too
            if true_rho:
                flown.observe_truth(info)
            action = np.asarray(flown.predict(obs, episode_start=start)[0], dtype=np.float64)
        if est is not None and est is not policy:
            est.predict(obs, episode_start=start)
        diag = est.diagnostics() if est is not None else None
        frames.append(
            {
                "t": info["time"], "uav": info["uav_ned"], "target": info["target_ned"], "att": info["uav_attitude"],
                "action": action, "px_true": info["pixel_true"], "px_obs": obs[:, :2] * half,
                "detected": obs[:, 2] > 0.5, "visible": info["visible"], "range": info["range"], "rho": info["rho"],
                "eta": info["eta"], "xi": info["xi"],
                "range_hat": diag["range_hat"] if diag else np.full(n, np.nan),
                "range_std": diag["range_std"] if diag else np.full(n, np.nan),
                "innovation": est.ekf.y[:, :2].copy() if est is not None else np.zeros((n, 2)),
                "logging": logging.copy(),
            }
        )  # fmt: skip
        logging = active

    rows, _ = run_episodes(flown, env_id, seeds, batch=n, env_kwargs=overrides, backend="vector", traj_episodes=(),
                           observe=observe)  # fmt: skip
    logs = []
    for i in range(n):
        frames_i = [f for f in frames if f["logging"][i]]
        log = {k: np.asarray([f[k][i] for f in frames_i], dtype=float) for k in keys}
        log.update(end_reason=rows[i]["end_reason"], dt=cfg.camera.dt, config=cfg, seed=seeds[i])
        logs.append(log)
    return logs


def run_episode(law: str, seed: int = SEED, env_id: str = ENV_ID, true_rho: bool = False, passive_ekf: bool = False,
                **overrides):  # fmt: skip
    """One episode of :func:`run_logs` (the same log)."""
    return run_logs(law, [seed], env_id, true_rho, passive_ekf, **overrides)[0]


def metrics(log):
    """The table row of one logged episode (see the module docstring)."""
    t = log["t"]
    e = np.hypot(log["px_true"][:, 0], log["px_true"][:, 1])
    late = (t >= 10.0) & (log["visible"] > 0)
    early = t < 10.0
    rel = (log["range_hat"] - log["range"]) / log["range"]
    last = t >= t[-1] - CONVERGED_LAST_S
    has_est = np.all(np.isfinite(rel))
    T = t[-1] - t[0]
    at10 = int(np.argmin(np.abs(t - 10.0)))
    return {
        "length_s": t[-1],
        "end_reason": log["end_reason"],
        "rms_px_after_10s": float(np.sqrt(np.mean(e[late] ** 2))) if late.any() else math.nan,
        "max_px_after_10s": float(e[late].max()) if late.any() else math.nan,
        "crossings_before_10s": crossings(log["px_true"][early, 0], HYSTERESIS_PX),
        "overshoot_before_10s": overshoot(log["px_true"][early, 0]),
        "overshoot_y_before_10s": overshoot(log["px_true"][early, 1]),
        "std_eps_x_before_10s": float(np.std(log["px_true"][early, 0])),
        "tv_px_x": total_variation(log["px_true"][:, 0], T),
        "tv_px_y": total_variation(log["px_true"][:, 1], T),
        "tv_roll": total_variation(np.degrees(log["att"][:, 0]), T),
        "tv_roll_cmd": total_variation(np.degrees(log["action"][:, 0]), T),
        "tv_gamma_dot_cmd": total_variation(np.degrees(log["action"][:, 1]), T),
        "in_view_frac": float(np.mean(log["visible"])),
        "final_range_err": float(rel[-1]) if has_est else math.nan,
        "range_err_10s_m": float(log["range_hat"][at10] - log["range"][at10]) if has_est else math.nan,
        "converged": bool(np.all(np.abs(rel[last]) <= CONVERGED_REL)) if has_est else None,
    }


SPREAD_METRICS = (
    ("length [s]", "length_s", "{:.2f}"),
    ("RMS px >10 s", "rms_px_after_10s", "{:.2f}"),
    ("max px >10 s", "max_px_after_10s", "{:.2f}"),
    ("crossings eps_x <10 s", "crossings_before_10s", "{:.0f}"),
    ("overshoot eps_x <10 s [px]", "overshoot_before_10s", "{:.2f}"),
    ("overshoot eps_y <10 s [px]", "overshoot_y_before_10s", "{:.2f}"),
    ("TV eps_x [px/s]", "tv_px_x", "{:.2f}"),
    ("TV eps_y [px/s]", "tv_px_y", "{:.2f}"),
    ("TV phi [deg/s]", "tv_roll", "{:.2f}"),
    ("TV phi^c [deg/s]", "tv_roll_cmd", "{:.2f}"),
    ("TV gamma_dot cmd [deg/s/s]", "tv_gamma_dot_cmd", "{:.2f}"),
    ("final range err [%]", "final_range_err", "{:+.1f}", 100.0),
    ("range err at 10 s [m]", "range_err_10s_m", "{:+.0f}"),
)
"""(column, metric key, format[, scale]) of :func:`format_spread_table`."""


def spread(values):
    """(median, min, max) of the finite ``values``."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    return (float(np.median(v)), float(v.min()), float(v.max())) if v.size else (math.nan,) * 3


def format_spread_table(rows_by_name):
    """Markdown table of ``{name: [metrics per seed]}``: median [min, max] per metric, and the ends."""
    head = "| law | seeds | " + " | ".join(c[0] for c in SPREAD_METRICS) + " | ends |"
    lines = [head, "|" + "---|" * (len(SPREAD_METRICS) + 3)]
    for name, rows in rows_by_name.items():
        cells = []
        for col in SPREAD_METRICS:
            key, fmt = col[1], col[2]
            scale = col[3] if len(col) > 3 else 1.0
            m, lo, hi = spread([r[key] * scale if r[key] is not None else None for r in rows])
            cells.append("-" if math.isnan(m) else f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]")
        reasons, counts = np.unique([r["end_reason"] for r in rows], return_counts=True)
        ends = ", ".join(f"{c} {r}" for r, c in zip(reasons, counts, strict=True))
        lines.append(f"| {name} | {len(rows)} | " + " | ".join(cells) + f" | {ends} |")
    return "\n".join(lines)


def format_table(rows):
    """Plain-text (markdown) table of ``{name: metrics}``."""
    cols = [
        ("length [s]", lambda m: f"{m['length_s']:.2f}"),
        ("end", lambda m: m["end_reason"]),
        ("RMS px >10 s", lambda m: f"{m['rms_px_after_10s']:.2f}"),
        ("max px >10 s", lambda m: f"{m['max_px_after_10s']:.2f}"),
        ("eps_x crossings <10 s", lambda m: str(m["crossings_before_10s"])),
        ("overshoot eps_x <10 s [px]", lambda m: f"{m['overshoot_before_10s']:.2f}"),
        ("std eps_x <10 s [px]", lambda m: f"{m['std_eps_x_before_10s']:.2f}"),
        ("in view", lambda m: f"{100 * m['in_view_frac']:.1f} %"),
        (
            "final range err",
            lambda m: "-" if math.isnan(m["final_range_err"]) else f"{100 * m['final_range_err']:+.1f} %",
        ),
        ("converged", lambda m: "-" if m["converged"] is None else ("yes" if m["converged"] else "no")),
    ]
    head = "| law | " + " | ".join(c for c, _ in cols) + " |"
    sep = "|" + "---|" * (len(cols) + 1)
    lines = [head, sep]
    for name, m in rows.items():
        lines.append(f"| {name} | " + " | ".join(fn(m) for _, fn in cols) + " |")
    return "\n".join(lines)


def observability_series(log):
    """Lemma 1 margin, Lie-derivative measure and windowed range CRLB along a logged episode."""
    cfg = log["config"]
    dt = log["dt"]
    x = np.stack([log["rho"], log["eta"], log["xi"]], axis=-1)
    u = np.stack([log["att"][:, 0], log["att"][:, 1]], axis=-1)  # (phi, gamma)
    u_dot = np.gradient(u, dt, axis=0)
    V_g, g = cfg.aircraft.V_g, cfg.aircraft.g
    sigma = max(cfg.sensor.sigma_px, 0.1) / cfg.camera.f
    W = observability.windowed_gramian(x, u, dt, int(round(WINDOW_S / dt)), sigma**2 * np.eye(2))
    return {
        "margin": observability.lemma1_margin(log["eta"], log["xi"], u[:, 1], u[:, 0]),
        "lie": observability.lie_observability(x, u, u_dot, V_g, g),
        "crlb": observability.range_crlb(W),
    }


class FrozenRhoEKF(RangeEKF):
    """The paper's EKF with ``rho_dot := 0`` in its model (row 1 of ``f`` and of ``A``): a diagnostic only,
    to separate the stationary model's range dynamics (``rho_dot = rho^2 (...)``) from its bearing channels."""

    def _rates(self, x, P, u):
        A = jacobian(x, u)
        A[..., 0, :] = 0.0
        f = model_rates(x, u, self.V_g, self.g)
        f[..., 0] = 0.0
        AP = A @ P
        return f, AP + np.swapaxes(AP, -1, -2) + self.Q


FIT_WINDOW = (15.0, 55.0)
"""[s] The steady part of the paper-scenario chase (after the turn-in, before the ground)."""


def stationary_fit(log, window=FIT_WINDOW):
    """What the stationary-target model needs to explain the measured bearings of a logged episode.

    Over ``window``: the ``rho`` that makes each channel of the EKF's model (eqs 14-15 with ERRATA 7) match the
    TRUE bearing rates (central differences of ``info["eta"]``, ``info["xi"]``):

    .. math::
        \\rho_{az} = (\\dot\\eta + \\dot\\chi)\\, c_\\xi / (c_\\gamma s_\\eta),\\qquad
        \\rho_{el} = \\dot\\xi / (c_\\gamma c_\\eta s_\\xi - s_\\gamma c_\\xi)

    and the logged estimator's ``rho_hat = V_g / r_hat``, the true ``rho`` and the mean innovations [px].
    Medians over the window's frames.
    """
    t, dt = log["t"], log["dt"]
    m = (t >= window[0]) & (t <= window[1])
    V, g = log["config"].aircraft.V_g, log["config"].aircraft.g
    f = log["config"].camera.f
    eta, xi, gamma, phi = log["eta"], log["xi"], log["att"][:, 1], log["att"][:, 0]
    eta_dot, xi_dot = np.gradient(eta, dt), np.gradient(xi, dt)
    chi_dot = g / V * np.tan(phi)
    cg, sg, ce, se, cx, sx = np.cos(gamma), np.sin(gamma), np.cos(eta), np.sin(eta), np.cos(xi), np.sin(xi)
    return {
        "rho_az": float(np.median(((eta_dot + chi_dot) * cx / (cg * se))[m])),
        "rho_el": float(np.median((xi_dot / (cg * ce * sx - sg * cx))[m])),
        "rho_hat": float(np.median((V / log["range_hat"])[m])),
        "rho_true": float(np.median(log["rho"][m])),
        "innov_eta_px": float(np.median(log["innovation"][m, 0]) * f),
        "innov_xi_px": float(np.median(log["innovation"][m, 1]) * f),
        "xi_minus_gamma_deg": float(np.degrees(np.median((xi - gamma)[m]))),
        "eta_deg": float(np.degrees(np.median(eta[m]))),
    }


def format_fit_table(fits_by_name):
    """Markdown table of ``{name: [stationary_fit per seed]}`` (median [min, max] over seeds)."""
    cols = (
        ("rho_hat [1/s]", "rho_hat"),
        ("true rho", "rho_true"),
        ("rho_az (truth rates)", "rho_az"),
        ("rho_el (truth rates)", "rho_el"),
        ("mean innovation eta [px]", "innov_eta_px"),
        ("mean innovation xi [px]", "innov_xi_px"),
        ("eta [deg]", "eta_deg"),
        ("xi - gamma [deg]", "xi_minus_gamma_deg"),
    )
    lines = ["| estimator (passive on GL_sliding unless named) | " + " | ".join(c for c, _ in cols) + " |",
             "|" + "---|" * (len(cols) + 1)]  # fmt: skip
    for name, fits in fits_by_name.items():
        cells = []
        for _, k in cols:
            md, lo, hi = spread([f_[k] for f_ in fits])
            cells.append(f"{md:.3f} [{lo:.3f}, {hi:.3f}]")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------------- figures
def _save(plt, fig, path):
    """Lay out, write (80 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def plot_topdown(plt, log, title, path):
    fig, ax = plt.subplots(figsize=(5, 4.5))
    ax.plot(log["uav"][:, 1], log["uav"][:, 0], "b-", label="UAV")
    ax.plot(log["target"][:, 1], log["target"][:, 0], "r--", label="target")
    ax.plot(log["uav"][0, 1], log["uav"][0, 0], "bo", ms=4)
    ax.plot(log["target"][0, 1], log["target"][0, 0], "ro", ms=4)
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"{title}: top-down view ({log['end_reason']} at {log['t'][-1]:.1f} s)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(plt, fig, path)


def plot_inputs(plt, log, title, path):
    """Roll command and roll [deg], the gamma_dot command [deg/s] and gamma [deg]: one axis per unit."""
    fig, ax = plt.subplots(3, 1, figsize=(6, 6), sharex=True)
    t = log["t"]
    ax[0].plot(t, np.degrees(log["action"][:, 0]), "b-", label=r"$\phi^c$ (command)")
    ax[0].plot(t, np.degrees(log["att"][:, 0]), "c--", label=r"$\phi$")
    ax[0].set_ylabel("roll [deg]")
    ax[1].plot(t, np.degrees(log["action"][:, 1]), "b-", label=r"$\dot\gamma$ (command)")
    ax[1].set_ylabel(r"$\dot\gamma$ [deg/s]")
    ax[2].plot(t, np.degrees(log["att"][:, 1]), "m-", label=r"$\gamma$")
    ax[2].set_ylabel(r"$\gamma$ [deg]")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_title(f"{title}: control inputs", fontsize=9)
    _save(plt, fig, path)


def plot_camera(plt, log, title, path, M):
    fig, ax = plt.subplots(1, 2, figsize=(9, 4))
    px = log["px_true"]
    h = 0.5 * M
    ax[0].plot([-h, h, h, -h, -h], [-h, -h, h, h, -h], "k-", lw=0.8)
    ax[0].plot(px[:, 0], px[:, 1], "b-", lw=0.8)
    ax[0].plot(px[0, 0], px[0, 1], "go", ms=4, label="start")
    ax[0].plot(px[-1, 0], px[-1, 1], "rx", ms=6, label="end")
    ax[0].plot(0, 0, "k+", ms=10)
    ax[0].set_xlim(-h * 1.05, h * 1.05)
    ax[0].set_ylim(h * 1.05, -h * 1.05)  # image y down
    ax[0].set_aspect("equal")
    ax[0].set_xlabel(r"$\epsilon_x$ [px] (right)")
    ax[0].set_ylabel(r"$\epsilon_y$ [px] (down)")
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"{title}: (a) target in the image", fontsize=9)
    t = log["t"]
    ax[1].plot(t, px[:, 0], "b-", lw=0.8, label=r"$\epsilon_x$")
    ax[1].plot(t, px[:, 1], "r-", lw=0.8, label=r"$\epsilon_y$")
    ax[1].plot(t, np.hypot(px[:, 0], px[:, 1]), "k-", lw=1.2, label="distance to centre")
    ax[1].axvline(10.0, color="0.6", ls=":")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("[px]")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    ax[1].set_title("(b) pixel coordinates (noise-free)", fontsize=9)
    _save(plt, fig, path)


def plot_range(plt, log, passive, at_rest, path):
    fig, ax = plt.subplots(2, 1, figsize=(6, 5), sharex=False)
    t = log["t"]
    ax[0].plot(t, log["range"], "b-", label="true range")
    ax[0].plot(t, log["range_hat"], "r--", label=r"EKF $\hat r = V_g / \hat\rho$")
    lo = np.maximum(log["range_hat"] - 2 * log["range_std"], 0.0)
    ax[0].fill_between(t, lo, log["range_hat"] + 2 * log["range_std"], color="r", alpha=0.15, label=r"$\pm 2\sigma$")
    ax[0].set_ylim(0, 1.3 * max(log["range"].max(), np.nanmax(log["range_hat"])))
    ax[0].set_ylabel("range [m]")
    ax[0].legend(fontsize=8)
    ax[0].set_title("GL_range: estimated and true range (Fig 7)", fontsize=9)
    rel = 100 * (log["range_hat"] - log["range"]) / log["range"]
    ax[1].plot(t, rel, "r-", label="GL_range (EKF in the loop)")
    if passive is not None:
        ax[1].plot(passive["t"], 100 * (passive["range_hat"] - passive["range"]) / passive["range"], "g-",
                   label="passive EKF on GL_sliding")  # fmt: skip
    if at_rest is not None:
        ax[1].plot(at_rest["t"], 100 * (at_rest["range_hat"] - at_rest["range"]) / at_rest["range"], "b-",
                   label="GL_range, target at rest")  # fmt: skip
    ax[1].axhspan(-100 * CONVERGED_REL, 100 * CONVERGED_REL, color="0.85")
    ax[1].set_ylabel("range error [%]")
    ax[1].set_xlabel("t [s]")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    _save(plt, fig, path)


def plot_observability(plt, logs, obs_series, path):
    fig, ax = plt.subplots(3, 1, figsize=(6.5, 7), sharex=True)
    colors = {"GL_range": "r", "GL_sliding": "g", "GL_range, target at rest": "b"}
    for name, log in logs.items():
        s, c, t = obs_series[name], colors[name], log["t"]
        ax[0].semilogy(t, np.degrees(np.maximum(s["margin"], 1e-4)), c + "-", lw=0.8, label=name)
        ax[1].semilogy(t, np.maximum(s["lie"], 1e-8), c + "-", lw=0.8, label=name)
        ax[2].semilogy(t, 100 * s["crlb"], c + "-", lw=0.8, label=name + " (window CRLB)")
        rel_std = 100 * log["range_std"] / log["range_hat"]
        if np.all(np.isfinite(rel_std)) and name == "GL_range":
            ax[2].semilogy(t, rel_std, c + ":", lw=1.0, label=name + r" EKF $\sigma_r / \hat r$")
    ax[0].set_ylabel("Lemma 1 margin\nmax(|η|,|ξ-γ|,|φ|) [deg]", fontsize=8)
    ax[1].set_ylabel(r"$\sigma_{min}$ of scaled" + "\nLie obs. matrix [1]", fontsize=8)
    ax[2].set_ylabel(f"rel. range error bound\nfrom last {WINDOW_S:.0f} s [%]", fontsize=8)
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    ax[0].set_title(
        "Observability of the range along the paper-scenario runs (EKF's stationary-target model)", fontsize=9
    )
    _save(plt, fig, path)


def seed_runs(seeds):
    """Every configuration of the tables on ``seeds``: ``{name: [log per seed]}``."""
    r = run_logs("gl_range", seeds)
    s = run_logs("gl_sliding", seeds, passive_ekf=True)
    return {
        "GL_range": r,
        "GL_sliding": s,
        "GL_range, true rho (oracle)": run_logs("gl_range", seeds, true_rho=True),
        "GL_range, target at rest": run_logs("gl_range", seeds, paper_target_speed=0.0),
        "passive EKF on GL_sliding": s,
    }


def fit_runs(seeds):
    """The passive EKF's steady state on GL_sliding (and GL_range's own), with two diagnostic variants."""
    q8 = np.diag([1e-8, 1e-8, 1e-8])
    return {
        "paper EKF (ERRATA defaults)": run_logs("gl_sliding", seeds, passive_ekf=True),
        "paper EKF, Q_eta = Q_xi = 1e-8": run_logs(
            "gl_sliding", seeds, passive_ekf=True, estimator=lambda n: RangeEKF(n, Q=q8)
        ),
        "paper EKF with rho_dot := 0 (FrozenRhoEKF)": run_logs(
            "gl_sliding", seeds, passive_ekf=True, estimator=lambda n: FrozenRhoEKF(n)
        ),
        "paper EKF in GL_range's loop": run_logs("gl_range", seeds),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m experiments.paper_reproduction", description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for the PNGs (default docs/figures)")
    ap.add_argument("--seed", type=int, default=SEED, help="reset seed of the figures' episode (pixel noise only) [0]")
    ap.add_argument("--seeds", type=int, default=SEEDS, help=f"seeds 0 .. N-1 of the spread tables [{SEEDS}]")
    ap.add_argument("--no-figures", action="store_true", help="print the tables only")
    args = ap.parse_args(argv)

    runs = {name: logs[0] for name, logs in seed_runs([args.seed]).items()}
    rows = {name: metrics(log) for name, log in runs.items()}
    rows["GL_sliding"]["final_range_err"] = math.nan
    rows["GL_sliding"]["converged"] = None
    print(f"{ENV_ID}, seed {args.seed} (metrics from the ground truth; pixel error noise-free)\n")
    print(format_table(rows))
    seeds = list(range(args.seeds))
    spread_rows = {name: [metrics(lg) for lg in logs] for name, logs in seed_runs(seeds).items()}
    for r in spread_rows["GL_sliding"]:
        r["final_range_err"] = r["range_err_10s_m"] = math.nan
    print(f"\nseeds 0-{seeds[-1]}: median [min, max] over {len(seeds)} seeds\n")
    print(format_spread_table(spread_rows))
    fits = {name: [stationary_fit(lg) for lg in logs] for name, logs in fit_runs(seeds).items()}
    print(f"\nthe stationary model's steady state, {FIT_WINDOW[0]:.0f}-{FIT_WINDOW[1]:.0f} s, seeds 0-{seeds[-1]}\n")
    print(format_fit_table(fits))
    if args.no_figures:
        return rows, spread_rows, fits
    import matplotlib  # lazy: matplotlib, only for the figures

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as above

    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    M = runs["GL_range"]["config"].camera.M
    r, s = runs["GL_range"], runs["GL_sliding"]
    plot_topdown(plt, r, "GL_range", out / "fig04_gl_range_topdown.png")
    plot_inputs(plt, r, "GL_range", out / "fig05_gl_range_inputs.png")
    plot_camera(plt, r, "GL_range", out / "fig06_gl_range_camera.png", M)
    plot_range(plt, r, s, runs["GL_range, target at rest"], out / "fig07_gl_range_range.png")
    plot_topdown(plt, s, "GL_sliding", out / "fig08_gl_sliding_topdown.png")
    plot_inputs(plt, s, "GL_sliding", out / "fig09_gl_sliding_inputs.png")
    plot_camera(plt, s, "GL_sliding", out / "fig10_gl_sliding_camera.png", M)
    logs = {"GL_range": r, "GL_sliding": s, "GL_range, target at rest": runs["GL_range, target at rest"]}
    plot_observability(plt, logs, {k: observability_series(v) for k, v in logs.items()}, out / "observability.png")
    print(f"\nfigures written to {out}")
    return rows, spread_rows, fits


if __name__ == "__main__":
    main()
