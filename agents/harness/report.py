"""Output of the benchmark: markdown tables, plots, and the result files of a run folder."""

from __future__ import annotations

import csv
import inspect
import io
import json
import os
import textwrap
import warnings
from typing import TYPE_CHECKING

import numpy as np

from .episodes import END_REASONS, policy_role
from .metrics import BY_NAME, ENV_KINDS, METRIC_TABLE, METRICS, SCORE, paired_metrics, table_metrics
from .stats import performance_profile

if TYPE_CHECKING:
    from matplotlib.figure import Figure

LABELS = {m.name: m.label for m in METRIC_TABLE}
"""Metric name -> table label (from :data:`agents.harness.metrics.METRIC_TABLE`)."""
SHORT = {m.name: m.short for m in METRIC_TABLE}
"""Metric name -> the compact table's column title."""
TABLE_FORMATS = ("compact", "markdown", "csv")
"""How :func:`format_table` writes the tables (``evaluate.py --format``); the first is the default."""
WIDTH = 120
"""The compact tables' width in characters (a wider table continues below, the policy column repeated)."""
TABLE_METRICS = table_metrics("pursuit")
"""The mean-[CI] columns of the pursuit ids' tables (each kind's: :func:`agents.harness.metrics.table_metrics`)."""
PAIRED_METRICS = paired_metrics("pursuit")
"""The metrics compared between agents and baselines on the pursuit ids (:func:`agents.harness.stats.paired`)."""
END_LABELS = {
    "crashed": "crash",
    "overflight": "overfl.",
    "target_lost": "lost",
    "time_limit": "time",
    "ceiling": "ceil.",
}
"""Short column names of end reasons (a reason not listed shows its own name)."""
PROFILE_METRICS = {
    "pursuit": (("time_in_view_s", True), ("rms_px", False), ("return", True)),
    "persistent": ((SCORE["persistent"], True), ("gap_max_s", False), ("rms_px", False)),
}
"""Per env kind, the metrics plotted as performance profiles and whether higher is better."""
CEILING_TAG = "privileged (ceiling)"
"""How the tables label a privileged reference's row."""


def ends_header() -> str:
    """The end-reason column's title, one entry per :data:`END_REASONS`."""
    return " / ".join(END_LABELS.get(r, r) for r in END_REASONS)


def summary_kind(per_policy: dict) -> str:
    """The env kind of one env id's summaries: persistent if any episode has a persistent metric."""
    return "persistent" if any(s[SCORE["persistent"]]["n"] for s in per_policy.values()) else "pursuit"


# --------------------------------------------------------------------------- tables
def _fmt(s: dict, digits: int = 2) -> str:
    if not np.isfinite(s["mean"]):
        return "-"
    return f"{s['mean']:.{digits}f} [{s['lo']:.{digits}f}, {s['hi']:.{digits}f}]"


def _row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def format_table(
    summary: dict, paired_results: dict, kinds: dict | None = None, roles: dict | None = None, fmt: str = "markdown"
) -> str:
    """The tables: per env id, mean [95 % CI] per policy (markdown also the IQM); then the paired comparisons.

    ``fmt`` (:data:`TABLE_FORMATS`): ``markdown`` (the full tables of ``table.md``), ``compact``
    (plain text at most :data:`WIDTH` columns: short titles with a legend, mean and the CI's half
    width, no IQM) or ``csv`` (one row per policy and metric). ``kinds``: ``{env_id: "pursuit" |
    "persistent"}`` (:func:`agents.harness.metrics.env_kind`; default :func:`summary_kind`) chooses the
    columns (:func:`agents.harness.metrics.table_metrics`);
    ``roles``: ``{policy label: "agent" | "baseline" | "privileged"}`` (default
    :func:`agents.harness.episodes.policy_role` of the label). Privileged references come last, as
    the ceiling row labelled :data:`CEILING_TAG`.
    """
    if fmt not in TABLE_FORMATS:
        raise ValueError(f"table format {fmt!r} must be one of {TABLE_FORMATS}")
    if fmt == "compact":
        return _compact(summary, paired_results, kinds, roles)
    if fmt == "csv":
        return _csv(summary, paired_results, kinds, roles)
    lines = []
    for env_id, per_policy, kind, role, order in _tables(summary, kinds, roles):
        means, counts = table_metrics(kind), table_metrics(kind, counts=True)
        n = next(iter(per_policy.values()))["n"]
        what = "persistent task, " if kind == "persistent" else ""
        lines.append(f"### {env_id} ({n} episodes, {what}mean [95 % bootstrap CI])")
        lines.append("")
        head = ["policy"] + [LABELS[m] for m in means] + [ends_header()] + [f"{LABELS[m]} (#)" for m in counts]
        lines.append(_row(head))
        lines.append("|" + "---|" * len(head))
        for name in order:
            s = per_policy[name]
            er = s["end_reasons"]
            ends = " / ".join(str(er.get(r, 0)) for r in END_REASONS)
            label = f"{name}: {CEILING_TAG}" if role[name] == "privileged" else name
            cells = [label] + [_fmt(s[m], BY_NAME[m].digits) for m in means]
            cells += [ends] + [str(s[m]["sum"]) for m in counts]
            lines.append(_row(cells))
        lines.append("")
        if any(r == "privileged" for r in role.values()):
            lines.append(
                f"{CEILING_TAG}: reads the ground truth (not available to a policy), an upper reference; "
                "never a baseline, not in the paired comparisons."
            )
            lines.append("")
        if all("iqm" in per_policy[p][m] for p in order for m in means):
            lines.append(f"IQM on {env_id} (interquartile mean: the middle 50 % of episodes) [95 % bootstrap CI]")
            lines.append("")
            head = ["policy"] + [LABELS[m] for m in means]
            lines.append(_row(head))
            lines.append("|" + "---|" * len(head))
            for name in order:
                s = per_policy[name]
                label = f"{name}: {CEILING_TAG}" if role[name] == "privileged" else name
                iq = {m: {"mean": s[m]["iqm"], "lo": s[m]["iqm_lo"], "hi": s[m]["iqm_hi"]} for m in means}
                lines.append(_row([label] + [_fmt(iq[m], BY_NAME[m].digits) for m in means]))
            lines.append("")
        pr = paired_results.get(env_id, {})
        if pr:
            pm = next(iter(pr.values())).keys()
            lines.append(f"Paired differences on {env_id} (agent - baseline, same episodes; p: sign-flip test)")
            lines.append("")
            head = ["agent - baseline"] + [LABELS[m] for m in pm]
            lines.append(_row(head))
            lines.append("|" + "---|" * len(head))
            for pair, res in pr.items():
                cells = [pair]
                for m in pm:
                    r = res[m]
                    if not np.isfinite(r["mean_diff"]):
                        cells.append("-")
                    else:
                        cells.append(f"{r['mean_diff']:+.2f} [{r['lo']:+.2f}, {r['hi']:+.2f}] p={r['p']:.3g}")
                lines.append(_row(cells))
            lines.append("")
    return "\n".join(lines)


def _tables(summary: dict, kinds: dict | None, roles: dict | None):
    """Per env id: ``(env_id, per_policy, kind, role, order)``, the privileged references last."""
    for env_id, per_policy in summary.items():
        kind = (kinds or {}).get(env_id) or summary_kind(per_policy)
        if kind not in ENV_KINDS:
            raise ValueError(f"env kind {kind!r} of {env_id} must be one of {ENV_KINDS}")
        role = {p: (roles or {}).get(p) or policy_role(p) for p in per_policy}
        order = [p for p in per_policy if role[p] != "privileged"] + [p for p in per_policy if role[p] == "privileged"]
        yield env_id, per_policy, kind, role, order


def _pm(mean: float, lo: float, hi: float, digits: int, sign: str = "") -> str:
    """``mean ±h``: h half the CI's width (the CI itself may be asymmetric; markdown and csv give both ends)."""
    if not np.isfinite(mean):
        return "-"
    return f"{mean:{sign}.{digits}f}±{(hi - lo) / 2:.{digits}f}"


def _blocks(head: list[str], rows: list[list[str]], width: int = WIDTH) -> list[str]:
    """An aligned plain-text table; columns past ``width`` continue in a block below (first column repeated)."""
    cols = list(zip(head, *rows, strict=True))
    w = [max(len(c) for c in col) for col in cols]
    out: list[str] = []
    j = 1
    while j < len(cols):
        k, used = j, w[0]
        while k < len(cols) and (k == j or used + 2 + w[k] <= width):
            used += 2 + w[k]
            k += 1
        idx = [0, *range(j, k)]
        if out:
            out.append("")
        for r in [head, *rows]:
            out.append("  ".join(r[i].ljust(w[i]) if i == 0 else r[i].rjust(w[i]) for i in idx).rstrip())
        j = k
    return out


def _legend(items: list[str], width: int = WIDTH) -> list[str]:
    return textwrap.wrap("; ".join(items), width)


def _compact(summary: dict, paired_results: dict, kinds: dict | None, roles: dict | None) -> str:
    lines = []
    for env_id, per_policy, kind, role, order in _tables(summary, kinds, roles):
        means, counts = table_metrics(kind), table_metrics(kind, counts=True)
        n = next(iter(per_policy.values()))["n"]
        what = "persistent task, " if kind == "persistent" else ""
        lines += [f"{env_id}: {n} episodes, {what}mean ±half-width of the 95 % bootstrap CI", ""]
        head = ["policy", *(SHORT[m] for m in means), "ends", *(SHORT[m] for m in counts)]
        rows = []
        for name in order:
            s = per_policy[name]
            cells = [f"{name} *" if role[name] == "privileged" else name]
            cells += [_pm(s[m]["mean"], s[m]["lo"], s[m]["hi"], BY_NAME[m].digits) for m in means]
            cells += ["/".join(str(s["end_reasons"].get(r, 0)) for r in END_REASONS)]
            cells += [str(s[m]["sum"]) for m in counts]
            rows.append(cells)
        lines += _blocks(head, rows)
        legend = [f"{SHORT[m]}: {LABELS[m]}" for m in means if SHORT[m] != LABELS[m].rstrip(".")]
        legend += [f"ends: episodes ended {ends_header().replace(' / ', '/')}"]
        legend += [f"{SHORT[m]}: {LABELS[m]} (episodes)" for m in counts]
        if any(role[p] == "privileged" for p in order):
            legend += [f"*: {CEILING_TAG}, reads the ground truth, an upper reference, not paired"]
        lines += [""] + _legend(legend) + [""]
        pr = paired_results.get(env_id, {})
        if pr:
            pm = list(next(iter(pr.values())))
            lines += [f"Paired differences on {env_id} (agent - baseline, same episodes; p: sign-flip test)", ""]
            rows = []
            for pair, res in pr.items():
                cells = [pair]
                for m in pm:
                    r = res[m]
                    ok = np.isfinite(r["mean_diff"])
                    cells.append(f"{_pm(r['mean_diff'], r['lo'], r['hi'], 2, '+')} p={r['p']:.2g}" if ok else "-")
                rows.append(cells)
            lines += _blocks(["agent - baseline", *(SHORT[m] for m in pm)], rows) + [""]
    lines.append("Full tables (both CI ends, the IQM): table.md in the results folder, or --format markdown.")
    return "\n".join(lines)


def _csv(summary: dict, paired_results: dict, kinds: dict | None, roles: dict | None) -> str:
    """Rows ``table, env_id, policy, role, metric, n, value, lo, hi, p``: ``table`` mean (value the mean),
    iqm, count (value the episodes counted), ends (value the episodes with that end reason) or paired."""

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["table", "env_id", "policy", "role", "metric", "n", "value", "lo", "hi", "p"])
    for env_id, per_policy, kind, role, order in _tables(summary, kinds, roles):
        for name in order:
            s = per_policy[name]
            for m in table_metrics(kind):
                w.writerow(["mean", env_id, name, role[name], m, s["n"], s[m]["mean"], s[m]["lo"], s[m]["hi"], ""])
            for m in table_metrics(kind):
                if "iqm" in s[m]:
                    row = ["iqm", env_id, name, role[name], m, s["n"], s[m]["iqm"], s[m]["iqm_lo"], s[m]["iqm_hi"], ""]
                    w.writerow(row)
            for m in table_metrics(kind, counts=True):
                w.writerow(["count", env_id, name, role[name], m, s["n"], s[m]["sum"], "", "", ""])
            for r in END_REASONS:
                w.writerow(["ends", env_id, name, role[name], r, s["n"], s["end_reasons"].get(r, 0), "", "", ""])
        for pair, res in paired_results.get(env_id, {}).items():
            for m, r in res.items():
                w.writerow(["paired", env_id, pair, "", m, r["n"], r["mean_diff"], r["lo"], r["hi"], r["p"]])
    return buf.getvalue().rstrip("\n")


# --------------------------------------------------------------------------- files
def write_results(out: str, episodes: dict, summary: dict, paired_results: dict, table: str, run_info: dict) -> None:
    """``episodes.csv`` / ``episodes.json`` (one row per episode), ``summary.json`` (``summary``,
    ``paired`` and the entries of ``run_info``) and ``table.md`` into the folder ``out``."""
    rows = [{"env_id": e, "policy": p, **ep} for e, per in episodes.items() for p, eps in per.items() for ep in eps]
    with open(os.path.join(out, "episodes.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["env_id", "policy", "episode", "seed", *METRICS, "end_reason"])
        w.writeheader()
        w.writerows(rows)
    with open(os.path.join(out, "episodes.json"), "w") as f:
        json.dump(rows, f, indent=1, default=float)
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump({"summary": summary, "paired": paired_results, **run_info}, f, indent=1, default=str)
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(table + "\n")


# --------------------------------------------------------------------------- plots
def _episodes_kind(per_policy: dict) -> str:
    finite = any(np.isfinite(ep[SCORE["persistent"]]) for eps in per_policy.values() for ep in eps)
    return "persistent" if finite else "pursuit"


MAX_TRAJECTORIES = 4
"""The trajectory plot draws this many policies' paths: the best by the mean score (:data:`SCORE`)."""


def _boxplot_horizontal(ax) -> dict:
    """The keyword of a horizontal boxplot (``orientation`` from matplotlib 3.10, ``vert`` before)."""

    horizontal = "orientation" in inspect.signature(ax.boxplot).parameters
    return {"orientation": "horizontal"} if horizontal else {"vert": False}


def make_plots(
    out: str, episodes: dict, series: dict, traj_episode: int, kinds: dict | None = None, roles: dict | None = None
) -> list[str]:
    """Box plots per metric (the first six table columns of the env's kind), performance profiles
    (:data:`PROFILE_METRICS`), pixel error over time, one episode's trajectories (of the
    :data:`MAX_TRAJECTORIES` best policies by the mean score; ``roles`` as in :func:`format_table`, the
    privileged references never among them). Returns the PNG paths. Drawn on matplotlib ``Figure``
    objects (no pyplot: the backend and pyplot's state stay as they were)."""
    paths = []
    for env_id, per_policy in episodes.items():
        tag = env_id.replace("/", "_")
        kind = (kinds or {}).get(env_id) or _episodes_kind(per_policy)
        figures = {
            f"box_{tag}.png": box_figure(env_id, per_policy, kind),
            f"profile_{tag}.png": profile_figure(env_id, per_policy, kind),
            f"pixel_error_{tag}.png": pixel_error_figure(series[env_id], traj_episode),
            f"trajectories_{tag}.png": trajectory_figure(env_id, per_policy, series[env_id], traj_episode, kind, roles),
        }
        for name, fig in figures.items():
            paths.append(os.path.join(out, name))
            fig.savefig(paths[-1], dpi=90)
    return paths


def _legend_below(fig, handles, ncol: int = 4) -> None:
    """One legend for the figure, under its axes, in rows of at most ``ncol`` entries."""
    labels = [h.get_label() for h in handles]
    fig.legend(handles, labels, loc="outside lower center", ncol=min(ncol, len(labels)), fontsize=8, frameon=False)


def _style(k: int) -> dict:
    """The line style of the ``k``-th policy: ten colours, then the same dashed."""
    return {"color": f"C{k % 10}", "ls": "-" if k < 10 else "--"}


def box_figure(env_id: str, per_policy: dict, kind: str) -> Figure:
    """Horizontal box plots of the first six table metrics, one row per policy (the first on top); the
    legend says what the marks are."""
    from matplotlib.figure import Figure  # lazy: matplotlib, for plots only
    from matplotlib.lines import Line2D  # lazy: matplotlib, for plots only
    from matplotlib.patches import Patch  # lazy: matplotlib, for plots only
    from matplotlib.ticker import MaxNLocator  # lazy: matplotlib, for plots only

    names = list(per_policy)
    metrics = table_metrics(kind)[:6]
    fig = Figure(figsize=(15, 2.0 + 0.55 * len(names)), layout="constrained")
    axes = fig.subplots(2, 3, sharey=True)
    pos = np.arange(len(names), 0, -1)
    for ax, m in zip(axes.flat, metrics, strict=False):
        data = [np.array([ep[m] for ep in per_policy[p]], float) for p in names]
        data = [d[np.isfinite(d)] for d in data]
        keep = [i for i, d in enumerate(data) if d.size]
        if keep:
            ax.boxplot(
                [data[i] for i in keep], positions=pos[keep], showmeans=True, widths=0.6, **_boxplot_horizontal(ax)
            )
        ax.set_yticks(pos, names, fontsize=8)
        ax.set_ylim(0.4, len(names) + 0.6)
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.set_title(LABELS[m] + ("" if len(keep) == len(names) else " (blank: no value)"), fontsize=10)
        ax.grid(alpha=0.3, axis="x")
    for ax in list(axes.flat)[len(metrics) :]:
        ax.set_visible(False)
    marks = [
        Line2D([], [], marker="^", color="tab:green", ls="", label="mean"),
        Line2D([], [], color="tab:orange", label="median"),
        Patch(facecolor="none", edgecolor="k", label="box: middle 50 % of episodes"),
        Line2D([], [], color="k", marker="|", label="whiskers: to the last episode within 1.5 box lengths"),
        Line2D([], [], marker="o", mfc="none", color="k", ls="", label="circles: episodes beyond"),
    ]
    _legend_below(fig, marks, ncol=len(marks))
    fig.suptitle(f"{env_id}: per-episode metrics ({len(per_policy[names[0]])} episodes)")
    return fig


def profile_figure(env_id: str, per_policy: dict, kind: str) -> Figure:
    """Performance profiles of :data:`PROFILE_METRICS` with 95 % bootstrap bands."""
    from matplotlib.figure import Figure  # lazy: matplotlib, for plots only

    names = list(per_policy)
    profiles = PROFILE_METRICS[kind]
    fig = Figure(figsize=(5 * len(profiles), 4.5 + 0.2 * len(names)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(profiles)))
    lines = {}
    for ax, (m, higher) in zip(axes, profiles, strict=True):
        values = {p: np.array([ep[m] for ep in per_policy[p]], float) for p in names}
        finite = np.concatenate([v[np.isfinite(v)] for v in values.values()])
        if finite.size == 0:
            continue
        taus = np.linspace(finite.min(), finite.max(), 101)
        for k, p in enumerate(names):
            prof = performance_profile(values[p], taus, higher_is_better=higher)
            (lines[p],) = ax.plot(taus, prof["frac"], label=p, **_style(k))
            ax.fill_between(taus, prof["lo"], prof["hi"], color=_style(k)["color"], alpha=0.2)
        ax.set_xlabel(LABELS[m] + ("" if higher else " (lower is better)"))
        ax.set_ylabel(f"fraction of episodes {'>' if higher else '<'} threshold")
        ax.grid(alpha=0.3)
    if lines:
        _legend_below(fig, list(lines.values()))
    fig.suptitle(f"{env_id}: performance profiles (95 % bootstrap bands; Agarwal et al. 2021)")
    return fig


def pixel_error_figure(series: dict, traj_episode: int) -> Figure:
    """The true pixel distance over time: median and IQR over the episodes, and one episode."""
    from matplotlib.figure import Figure  # lazy: matplotlib, for plots only

    names = list(series)
    fig = Figure(figsize=(14, 5 + 0.2 * len(names)), layout="constrained")
    axes = fig.subplots(1, 2)
    lines = []
    for k, p in enumerate(names):
        px, dt = series[p]["pixel_err"], series[p]["dt"]
        T = max(len(s) for s in px)
        arr = np.full((len(px), T), np.nan)
        for i, s in enumerate(px):
            arr[i, : len(s)] = s
        t = np.arange(1, T + 1) * dt
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns late in time
            med = np.nanmedian(arr, axis=0)
            q1, q3 = np.nanquantile(arr, 0.25, axis=0), np.nanquantile(arr, 0.75, axis=0)
        lines += axes[0].plot(t, med, label=p, **_style(k))
        axes[0].fill_between(t, q1, q3, color=_style(k)["color"], alpha=0.2)
        tr = px[traj_episode]
        axes[1].plot(np.arange(1, len(tr) + 1) * dt, tr, **_style(k))
    axes[0].set_title("true pixel distance from centre: median and IQR over episodes in flight", fontsize=10)
    axes[1].set_title(f"episode {traj_episode} (gaps: target out of view)", fontsize=10)
    for ax in axes:
        ax.set_xlabel("time [s]")
        ax.set_ylabel("|pixel error| [px]")
        ax.grid(alpha=0.3)
    _legend_below(fig, lines)
    return fig


def trajectory_figure(
    env_id: str, per_policy: dict, series: dict, traj_episode: int, kind: str, roles: dict[str, str] | None = None
) -> Figure:
    """Top-down paths of episode ``traj_episode``: the :data:`MAX_TRAJECTORIES` best policies by the mean
    score (no privileged reference) and the target's path (the same for every policy: the env draws it
    from the episode's seed alone)."""
    from matplotlib.figure import Figure  # lazy: matplotlib, for plots only
    from matplotlib.lines import Line2D  # lazy: matplotlib, for plots only

    names = list(per_policy)
    score = SCORE[kind]
    role = {p: (roles or {}).get(p) or policy_role(p) for p in names}
    ranked = sorted(
        (p for p in names if role[p] != "privileged" and series[p]["traj"].get(traj_episode) is not None),
        key=lambda p: -np.nanmean([ep[score] for ep in per_policy[p]]),
    )
    shown = ranked[:MAX_TRAJECTORIES]
    fig = Figure(figsize=(8, 8.6), layout="constrained")
    ax = fig.subplots()
    handles = []
    for k, p in enumerate(shown):
        tr = series[p]["traj"][traj_episode]
        handles += ax.plot(tr["uav"][:, 1], tr["uav"][:, 0], color=f"C{k}", label=p)
        ax.plot(tr["uav"][-1, 1], tr["uav"][-1, 0], "x", color=f"C{k}", ms=9, mew=2)
    if shown:
        tr = max((series[p]["traj"][traj_episode] for p in shown), key=lambda t: len(t["target"]))  # the longest
        handles += ax.plot(tr["target"][:, 1], tr["target"][:, 0], "k--", lw=1, label="target")
        handles += ax.plot(tr["uav"][0, 1], tr["uav"][0, 0], "ko", label="UAV start")
        handles += ax.plot(tr["target"][0, 1], tr["target"][0, 0], "k^", label="target start")
        handles.append(Line2D([], [], marker="x", color="k", ls="", mew=2, label="UAV at the end"))
    ax.set_xlabel("East [m]")
    ax.set_ylabel("North [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    _legend_below(fig, handles)
    seed = per_policy[names[0]][traj_episode]["seed"]
    which = f"\nthe {len(shown)} best of {len(names)} by mean {LABELS[score]}" if len(shown) < len(names) else ""
    ax.set_title(f"{env_id}: episode {traj_episode} (seed {seed}){which}", fontsize=10)
    return fig
