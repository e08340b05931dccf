"""The benchmark harness: any policies on the same seeded episodes, metrics, statistics, plots.

Identical episodes: episode ``i`` of an env id is started with ``reset(seed=seed_base + i)``
for every policy, so every policy meets the same initial geometry, target path and sensor
noise (the env draws them from streams that depend on the seed alone, never on the
actions; see :mod:`uavtrack_env.core`). The seeds come from the named splits of
:mod:`agents.harness.splits` (``--split train | validation | test``; default validation): the published
tables are the test split's, scored once; ``--select`` (choose the best policy) refuses test seeds.

This module holds the options (:class:`BenchmarkOptions`, the flags of ``python evaluate.py``)
and the orchestration (:func:`run_benchmark`); the work is done by

- :mod:`agents.harness.episodes`: policies from strings and their roles (agent, baseline, privileged
  reference), env batches, the episode loop (which hands privileged policies the truth);
- :mod:`agents.harness.metrics`: the per-episode metrics, declared once (:data:`~agents.harness.metrics.METRIC_TABLE`),
  and the env kinds (pursuit, persistent) that choose the table columns;
- :mod:`agents.harness.stats`: bootstrap CIs and paired sign-flip tests;
- :mod:`agents.harness.report`: tables, plots and the result files;
- :mod:`agents.harness.results`: provenance (summary.json) and the shared ``results/<env_id>.csv`` files.

"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, fields
from typing import Any

from ..files.loaders import loader_for
from ..files.safeio import write_json
from ..rayutil import require_ray
from .episodes import (
    default_policies,
    env_config,
    is_import_spec,
    is_registered,
    parse_spec,
    policy_role,
    pretrained_agents,
    resolve_import_spec,
    run_episodes,
)
from .metrics import SCORE, env_kind, paired_metrics
from .progress import BenchmarkProgress
from .rayeval import run_jobs_on_ray
from .report import TABLE_FORMATS, format_table, make_plots, write_results
from .results import append_results, check_comparable, provenance
from .splits import SPLITS, check_selection, split_of, split_seeds
from .stats import paired, reward_alignment, summarize


@dataclass
class BenchmarkOptions:
    """Options of ``python evaluate.py`` (every field is a command-line flag, its help in ``metadata``).

    ``policies`` empty: every agent in ``agents/pretrained/`` (on its own env id), every
    baseline and, on the persistent ids, the privileged references (the ceiling rows).
    ``env_ids`` empty: the env ids of those pretrained agents.
    ``batch`` episodes run at once through the vector env; ``workers`` > 1 runs the
    (env id, policy) jobs in that many processes (same results; each process pays its
    own imports and numba compilation, so it helps only for many long jobs);
    ``ray_address`` runs every chunk of ``batch`` episodes as a Ray task, on this machine or
    a cluster (same results; :mod:`agents.harness.rayeval`).
    """

    policies: list[str] = field(
        default_factory=list,
        metadata={
            "help": "registered names (gl_range, gl_sliding, privileged_racetrack ...), agent folders and "
            "package.module:factory (your own policy: factory(env) -> policy), each optionally label=...; none: "
            "every default policy of each id (its pretrained agent, the tuned supervised law, the baselines, "
            "the ceiling rows)"
        },
    )
    env_ids: list[str] = field(
        default_factory=list, metadata={"help": "env ids to run on; none: the ids with a pretrained agent"}
    )
    episodes: int = field(
        default=100, metadata={"help": "episodes per (policy, env id); episode i uses seed seed_base + i"}
    )
    split: str = field(
        default="validation",
        metadata={
            "help": "named seeds (agents.harness.splits): train, validation (choose as often as you like) or test (the "
            "published tables: run once per release, never to choose)"
        },
    )
    seed_base: int | None = field(
        default=None,
        metadata={"help": "seed of episode 0 instead of the split's first (e.g. 1000000: the v0 tables' seeds)"},
    )
    select: bool = field(
        default=False,
        metadata={
            "help": "choose the best policy per env id by the score (agents.harness.metrics.SCORE), written to "
            "selected.json; refused on test seeds"
        },
    )
    batch: int = field(default=100, metadata={"help": "episodes run at once through the vector env"})
    out: str | None = field(default=None, metadata={"help": "output folder; None: runs/benchmark/<time>"})
    overwrite: bool = field(
        default=False, metadata={"help": "write into a non-empty --out (otherwise refused: results are never lost)"}
    )
    plots: bool = field(default=True, metadata={"help": "write box plots, pixel error over time and trajectories"})
    progress_bar: bool = field(
        default=True,
        metadata={
            "help": "show the progress: a bar on a terminal, otherwise (a pipe, a log) one line per finished job"
        },
    )
    format: str = field(
        default=TABLE_FORMATS[0],
        metadata={
            "help": "the printed tables: compact (plain text within 120 columns, short titles explained below them, "
            "mean ±half the 95 %% CI), markdown (table.md: both CI ends and the IQM) or csv (one row per policy "
            "and metric); table.md is always written in markdown",
            "choices": TABLE_FORMATS,
        },
    )
    backend: str = field(default="auto", metadata={"help": "auto | vector | single"})
    n_boot: int = field(default=10_000, metadata={"help": "bootstrap resamples for the 95 %% confidence intervals"})
    n_perm: int = field(default=10_000, metadata={"help": "sign flips for the paired tests"})
    traj_episode: int = field(default=0, metadata={"help": "episode whose trajectories are plotted"})
    workers: int = field(default=1, metadata={"help": "processes over (env id, policy) jobs"})
    ray_address: str | None = field(
        default=None,
        metadata={
            "help": "run the episode chunks (--batch episodes each) as Ray tasks: local (start Ray here), auto "
            "(this host's cluster), <head>:6379 or ray://<head>:10001; same results as a local run. Needs the "
            'extra: pip install -e ".[ray]"'
        },
    )
    ray_cpus: int | None = field(
        default=None, metadata={"help": "CPUs of the Ray instance --ray-address local starts; None: all of them"}
    )
    env_kwargs: dict[str, Any] = field(default_factory=dict, metadata={"help": "env overrides for every env id"})
    append_results: str | None = field(
        default=None,
        metadata={
            "help": "a results folder (the repository's: results): append one row per policy to "
            "<folder>/<env_id>.csv (registered envs and held-out seeds only)"
        },
    )
    results_note: str = field(default="", metadata={"help": "the note column of the appended results rows"})

    def seeds(self) -> list[int]:
        """The episodes' seeds: ``seed_base + i``, or the split's ``i``-th seed."""
        if self.seed_base is not None:
            return [self.seed_base + i for i in range(self.episodes)]
        return split_seeds(self.split, self.episodes)

    def validate(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"episodes = {self.episodes} must be >= 1")
        if self.split not in SPLITS:
            raise ValueError(f"split = {self.split!r} must be one of {tuple(SPLITS)}")
        if self.seed_base is not None and (isinstance(self.seed_base, bool) or self.seed_base < 0):
            raise ValueError(f"seed_base = {self.seed_base!r} must be a non-negative integer")
        seeds = self.seeds()
        if self.select:
            check_selection(seeds, "--select")
        if self.batch < 1:
            raise ValueError(f"batch = {self.batch} must be >= 1")
        if self.n_boot < 2 or self.n_perm < 1:  # checked before any episode runs (the statistics come last)
            raise ValueError(f"n_boot = {self.n_boot} must be >= 2 and n_perm = {self.n_perm} >= 1")
        if self.format not in TABLE_FORMATS:
            raise ValueError(f"format = {self.format!r} must be one of {TABLE_FORMATS}")
        if self.backend not in ("auto", "vector", "single"):
            raise ValueError(f"backend = {self.backend!r} must be one of auto, vector, single")
        if self.workers < 1:
            raise ValueError(f"workers = {self.workers} must be >= 1")
        if self.ray_address is not None and self.workers > 1:
            raise ValueError(
                f"workers = {self.workers} and ray_address = {self.ray_address!r}: choose one (Ray schedules chunks)"
            )
        if self.ray_address is not None and not self.ray_address.strip():
            raise ValueError("ray_address is empty: give local, auto, <head>:6379 or ray://<head>:10001")
        if self.ray_address is not None:
            require_ray("--ray-address")  # MissingExtraError: one line with the install command
        if self.ray_cpus is not None and (self.ray_cpus < 1 or self.ray_address != "local"):
            raise ValueError(f"ray_cpus = {self.ray_cpus}: must be >= 1, and only with ray_address local")
        if not 0 <= self.traj_episode < self.episodes:
            raise ValueError(f"traj_episode = {self.traj_episode} must be in [0, episodes = {self.episodes})")
        if self.append_results is not None:
            check_comparable(self.env_kwargs, seeds[0])


def _jobs(opts: BenchmarkOptions, env_ids: list[str]) -> list[tuple[str, str, str]]:
    """``(env_id, label, target)`` per policy and env id; agent files are checked now, naming the path."""
    jobs = []
    for env_id in env_ids:
        specs = list(opts.policies) or default_policies(env_id, opts.env_kwargs)
        if not specs:
            raise ValueError(f"no policies to run on {env_id}: give policies (baselines by name, agents by path)")
        labels = set()
        for spec in specs:
            label, target = parse_spec(spec)
            if label in labels:
                raise ValueError(f"two policies named {label!r}: label them with label=path")
            labels.add(label)
            if is_import_spec(target):
                resolve_import_spec(target)  # fail early, naming the module or attribute
            elif not is_registered(target):
                from ..files.agentfiles import resolve_agent_files  # lazy: agentfiles imports SB3 and torch

                loader = loader_for(target)
                if loader:
                    loader.check(target)  # e.g. an RLlib run: its safe export, naming the path
                else:
                    resolve_agent_files(target)  # fail early, naming the path
            jobs.append((env_id, label, target))
    return jobs


def _run_jobs(jobs, seeds: list[int], opts: BenchmarkOptions) -> dict[tuple[str, str], tuple[list[dict], dict]]:
    """``{(env_id, label): run_episodes(...)}``, in ``opts.workers`` processes if more than one.

    Progress (``opts.progress_bar``, :class:`agents.harness.progress.BenchmarkProgress`): on a terminal a bar
    whose ETA weighs each job by its expected frames; through a pipe one line per finished job."""
    progress = None
    if opts.progress_bar:
        limits = {e: env_config(e, opts.env_kwargs).frame_steps for e in dict.fromkeys(e for e, _, _ in jobs)}
        progress = BenchmarkProgress([(e, lab) for e, lab, _ in jobs], len(seeds), limits)
    index = {(e, lab): i for i, (e, lab, _) in enumerate(jobs)}
    kw: dict[str, Any] = dict(
        batch=opts.batch, env_kwargs=opts.env_kwargs, backend=opts.backend, traj_episodes=(opts.traj_episode,)
    )
    results: dict[tuple[str, str], tuple[list[dict], dict[str, Any]]] = {}
    try:
        if opts.ray_address is not None:  # episode chunks as Ray tasks (agents.harness.rayeval), same results
            results = run_jobs_on_ray(jobs, seeds, opts, progress)
        elif opts.workers > 1 and len(jobs) > 1:
            # one process per (env id, policy) job; each job is deterministic, so results do not depend on workers
            with ProcessPoolExecutor(opts.workers, mp_context=mp.get_context("spawn")) as pool:
                futs = {pool.submit(run_episodes, t, e, seeds, **kw): (e, lab) for e, lab, t in jobs}
                for fut in as_completed(futs):
                    key = futs[fut]
                    results[key] = fut.result()
                    if progress is not None:
                        progress.advance(index[key], results[key][1]["frames"], len(seeds))
                        progress.finish(index[key])
        else:
            cache: dict = {}  # loaded agents, shared by the jobs
            for i, (env_id, label, target) in enumerate(jobs):
                step: Callable[[int, int], None] | None = None
                if progress is not None:
                    progress.start(i)
                    step = lambda frames, episodes, i=i: progress.advance(i, frames, episodes)  # noqa: E731
                results[(env_id, label)] = run_episodes(target, env_id, seeds, cache=cache, progress=step, **kw)
                if progress is not None:
                    progress.finish(i)
    finally:
        if progress is not None:
            progress.close()
    return results


def paired_comparisons(
    episodes: dict, n_boot: int = 10_000, n_perm: int = 10_000, kinds: dict | None = None, roles: dict | None = None
) -> dict:
    """``{env_id: {"agent - baseline": {metric: paired(...)}}}`` for every agent x baseline label
    on the env kind's paired metrics (:func:`agents.harness.metrics.paired_metrics`; ``kinds`` default
    pursuit). ``roles`` ``{label: role}`` (default :func:`agents.harness.episodes.policy_role` of the
    label): privileged references are neither agents nor baselines, so never paired."""
    out = {}
    for env_id, per in episodes.items():
        role = {p: (roles or {}).get(p) or policy_role(p) for p in per}
        metrics = paired_metrics((kinds or {}).get(env_id, "pursuit"))
        agents = [p for p in per if role[p] == "agent"]
        bases = [p for p in per if role[p] == "baseline"]
        out[env_id] = {
            f"{a} - {b}": {m: paired(per[a], per[b], m, n_boot, n_perm) for m in metrics} for a in agents for b in bases
        }
    return out


def run_benchmark(opts: BenchmarkOptions) -> dict[str, Any]:
    """Run the benchmark; write CSV/JSON/table/plots into ``opts.out``; return results.

    Returns ``{"episodes": {env_id: {policy: [metrics]}}, "summary": ..., "paired": ...,
    "table": str (markdown, table.md's), "text": str (the tables in ``opts.format``, what the commands
    print), "out": folder, "plots": [paths], "series": {env_id: {policy: series}},
    "wall_time_s": float, "provenance": {...}, "results_files": [paths], "roles": {label: role}}``; the files are
    documented in ``docs/results_schema.md``.
    """
    opts.validate()
    env_ids = list(opts.env_ids) or sorted(pretrained_agents()) or ["UAVTrack-v0"]
    out = opts.out
    if out is None:  # a fresh default folder (a second run within the same second gets a suffix)
        base = out = os.path.join("runs", "benchmark", time.strftime("%Y%m%d-%H%M%S"))
        k = 1
        while os.path.exists(out):
            k += 1
            out = f"{base}-{k}"
    if os.path.isdir(out) and os.listdir(out) and not opts.overwrite:
        raise ValueError(f"--out {out} is not empty: refused (earlier results would be overwritten); pass --overwrite")
    os.makedirs(out, exist_ok=True)
    seeds = opts.seeds()
    jobs = _jobs(opts, env_ids)
    t0 = time.perf_counter()
    results = _run_jobs(jobs, seeds, opts)
    episodes: dict[str, dict[str, list[dict]]] = {}
    series: dict[str, dict[str, dict[str, Any]]] = {}
    configs = {e: env_config(e, opts.env_kwargs) for e in env_ids}
    frame_dt = {e: c.camera.dt for e, c in configs.items()}
    kinds = {e: env_kind(c) for e, c in configs.items()}
    roles = {label: policy_role(target) for _, label, target in jobs}
    for env_id, label, _ in jobs:
        m, s = results[(env_id, label)]
        s["dt"] = frame_dt[env_id]
        episodes.setdefault(env_id, {})[label] = m
        series.setdefault(env_id, {})[label] = s
    wall = time.perf_counter() - t0

    summary = {e: {p: summarize(eps, opts.n_boot) for p, eps in per.items()} for e, per in episodes.items()}
    paired_results = paired_comparisons(episodes, opts.n_boot, opts.n_perm, kinds, roles)
    alignment = {e: reward_alignment(per, SCORE[kinds[e]]) for e, per in episodes.items()}
    notes = "\n\n" + "\n".join(
        f"Reward alignment on {e}: Spearman(return, {SCORE[kinds[e]]}) = {a_['spearman']:+.3f} "
        f"({a_['n']} policy-episodes)"
        for e, a_ in alignment.items()
    )
    table = format_table(summary, paired_results, kinds, roles) + notes
    text = table if opts.format == "markdown" else format_table(summary, paired_results, kinds, roles, opts.format)
    if opts.format == "compact":
        text += notes
    prov = provenance(jobs, env_ids, opts.env_kwargs)
    run_info = {
        "options": {f.name: getattr(opts, f.name) for f in fields(opts)},
        "env_kinds": kinds,
        "roles": roles,
        "seeds": [seeds[0], seeds[-1]],
        "split": split_of(seeds[0]),
        "reward_alignment": alignment,
        "wall_time_s": wall,
        "provenance": prov,
    }
    write_results(out, episodes, summary, paired_results, table, run_info)
    plots = make_plots(out, episodes, series, opts.traj_episode, kinds, roles) if opts.plots else []
    selected = select_best(summary, kinds) if opts.select else None
    if selected is not None:
        write_json(os.path.join(out, "selected.json"), {"split": split_of(seeds[0]), "selected": selected})
    results_files = []
    if opts.append_results is not None:
        results_files = append_results(
            opts.append_results, summary, kinds, roles, prov, opts.seeds()[0], opts.results_note
        )
    return {
        "episodes": episodes,
        "summary": summary,
        "paired": paired_results,
        "table": table,
        "text": text,
        "out": out,
        "plots": plots,
        "series": series,
        "wall_time_s": wall,
        "provenance": prov,
        "results_files": results_files,
        "selected": selected,
        "reward_alignment": alignment,
        "roles": roles,
    }


def select_best(summary: dict, kinds: dict) -> dict:
    """``{env_id: {"policy", "score", "metric"}}``: per env id, the policy with the highest mean score
    (:data:`agents.harness.metrics.SCORE` of the env's kind). The caller checks the seeds
    (:func:`agents.harness.splits.check_selection`)."""
    out = {}
    for env_id, per in summary.items():
        metric = SCORE[kinds[env_id]]
        best = max(per, key=lambda p: per[p][metric]["mean"])
        out[env_id] = {"policy": best, "score": per[best][metric]["mean"], "metric": metric}
    return out


if __name__ == "__main__":  # python -m agents.harness.benchmark: say what to run (the commands import this module)
    import sys

    print(
        "agents.harness.benchmark is the harness library; run `uavtrack-evaluate` or `python evaluate.py` "
        "(same options)"
    )
    sys.exit(2)
