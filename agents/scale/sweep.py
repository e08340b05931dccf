"""Sweeps and seeds on Ray Tune: the project's own training (:func:`agents.training.trainer.train`) as Tune trials.

::

    python -m agents.scale.sweep --config agents/hyperparams/sweep_persistent.yml --out runs/sweep-lr
    python -m agents.scale.sweep --config my_sweep.yml --address auto      # on a running Ray cluster

A sweep spec (yaml, :func:`load_spec`) names env ids, seeds, a budget and a grid of
hyper-parameters; every combination env id x seed x setting is one trial, which runs
``train()`` exactly as ``train.py`` does (same run folder, run.json, agents and final
benchmark) with the setting as ``--hp`` overrides of the yaml entry. Tune only schedules the
trials (``tune.Tuner`` with a grid, ``tune.with_resources``): no scheduler of our own.

The output folder (``--out``, default ``runs/sweep-<time>``)::

    spec.json                  the validated spec (what ``--resume`` continues)
    trials/<env_id>-s<seed>-<tag>/   one train.py run folder per trial (tag: the setting, e.g. lr0.0001)
    tune/sweep/                Tune's own experiment state (``RunConfig(storage_path=<out>/tune)``)
    best/<env_id>/             a copy of the best trial's final agent (loadable by ``load_agent``)
    benchmark/<env_id>/        the best agent against the default policies on held-out episodes
    sweep.json                 spec, every trial (config, status, metrics, run folder, error), the best
                               per env id, the spread of the metric over seeds per setting
    summary.md                 the trial table, the seed spread and the benchmark tables

The best trial of an env id is chosen on ``metric`` / ``mode`` measured on the final agent's
task-metric evaluation episodes (seeds ``EVAL_SEED_BASE + 100 seed + i``, ``train.task_episodes``
of them), never on the held-out benchmark episodes, so the final table is not biased by the choice.

Where it runs: locally by default (``ray.init()`` on this machine, ``--num-cpus`` of it); on a
cluster with ``--address``: ``ray start --head`` on one host, ``ray start --address=<head>:6379``
on the others, then ``--address auto`` on the head (:func:`agents.rayutil.init_ray`). On a
cluster ``--out`` must be a shared filesystem mounted at the same path on every node (the
trials write their run folders there). Needs the Ray extra (``pip install -e ".[ray]"``);
without it the command says so in one line and exits 2.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..cli import parse_options, run_main, set_torch_threads
from ..files.safeio import read_json, replace_dir
from ..harness.benchmark import BenchmarkOptions, run_benchmark
from ..harness.episodes import default_policies
from ..rayutil import init_ray, require_module
from ..training.runfolder import RunFolderError, RunLock, clear, contents
from .sweepspec import TRIAL_METRIC_PREFIX, SweepSpec, load_spec, settings, trial_name

SWEEP_DOC = "Run seeds x hyper-parameters x env ids of the project's training as Ray Tune trials; benchmark the best."
TUNE_NAME = "sweep"
"""The experiment name under ``<out>/tune/``."""
BEST_LABEL = "sweep_best"
"""The best agent's label in the final benchmark."""


@dataclass
class SweepOptions:
    """Options of ``uavtrack-sweep`` / ``python -m agents.scale.sweep`` (every field is a flag, its help in
    ``metadata``)."""

    config: str | None = field(default=None, metadata={"help": "the sweep spec (yaml); optional with --resume"})
    out: str | None = field(default=None, metadata={"help": "sweep folder; None: runs/sweep-<time>"})
    overwrite: bool = field(default=False, metadata={"help": "replace the contents of a non-empty --out"})
    resume: bool = field(
        default=False,
        metadata={"help": "continue the interrupted sweep in --out (unfinished and failed trials run again)"},
    )
    address: str | None = field(
        default=None,
        metadata={"help": "Ray cluster: None starts Ray on this machine; auto or <host>:6379 joins a cluster"},
    )
    num_cpus: int | None = field(default=None, metadata={"help": "CPUs of the local Ray (without --address)"})
    cpus_per_trial: float = field(default=1.0, metadata={"help": "CPUs Tune reserves per trial"})
    max_concurrent: int | None = field(
        default=None, metadata={"help": "trials running at once; None: as many as the CPUs allow"}
    )
    bench_episodes: int = field(
        default=100, metadata={"help": "held-out episodes of the final benchmark of the best agents; 0: none"}
    )
    progress: bool = field(default=True, metadata={"help": "show Tune's progress and the benchmark's bar"})

    def validate(self) -> None:
        """ValueError naming the flag and its allowed values."""
        if self.config is None and not self.resume:
            raise ValueError("--config <sweep.yml> is required (optional only with --resume)")
        if self.resume and self.overwrite:
            raise ValueError("--resume and --overwrite exclude each other (one continues --out, one replaces it)")
        if self.resume and not self.out:
            raise ValueError("--resume needs --out <the sweep folder to continue>")
        if self.num_cpus is not None and (self.num_cpus < 1 or self.address is not None):
            raise ValueError(f"--num-cpus {self.num_cpus}: must be >= 1, and only without --address (a local Ray)")
        if not self.cpus_per_trial > 0:
            raise ValueError(f"--cpus-per-trial {self.cpus_per_trial} must be > 0")
        if self.max_concurrent is not None and self.max_concurrent < 1:
            raise ValueError(f"--max-concurrent {self.max_concurrent} must be >= 1 (or None)")
        if self.bench_episodes < 0:
            raise ValueError(f"--bench-episodes {self.bench_episodes} must be >= 0")


# --------------------------------------------------------------------------- the trial
def _restart_point(run_dir: str) -> tuple[str | None, bool]:
    """How a trial restarted by Tune (``--resume``) continues its run folder: ``(checkpoint, overwrite)``.

    The latest agent saved during training (``interrupted/`` or ``checkpoints/step_<n>``) is resumed
    into the run; a folder without one (killed before its first checkpoint) is started again.
    """

    if not contents(run_dir):
        return None, False
    checkpoints = os.path.join(run_dir, "checkpoints")
    folders = [os.path.join(run_dir, "interrupted")]
    folders += [os.path.join(checkpoints, d) for d in os.listdir(checkpoints)] if os.path.isdir(checkpoints) else []
    found = []
    for folder in folders:
        meta = os.path.join(folder, "agent.json")
        if os.path.isfile(meta):
            with open(meta) as f:
                found.append((int(json.load(f).get("num_timesteps") or 0), folder))
    return (max(found)[1], False) if found else (None, True)


def run_trial(config: dict, spec: dict, trials_dir: str) -> None:
    """One Tune trial (a function trainable): :func:`agents.training.trainer.train` of ``config``'s env id,
    seed and setting into ``<trials_dir>/<trial name>``, each task-metric evaluation reported to
    Tune (``ray.tune.report``); the last report carries the final agent's metrics, its benchmark
    means (``benchmark/<metric>``), ``run_dir`` and ``final``. A trial is an entry point: it sets
    its process's torch threads (:func:`agents.cli.set_torch_threads`)."""
    from ..training.options import TrainOptions  # lazy: as the trainer below
    from ..training.trainer import train  # lazy: trainer imports SB3 and torch

    tune = require_module("ray.tune", "uavtrack-sweep")
    set_torch_threads()
    run_dir = os.path.join(trials_dir, trial_name(config))
    resume, overwrite = _restart_point(run_dir)
    opts = TrainOptions(
        **spec["train"],
        env_id=config["env_id"],
        seed=int(config["seed"]),
        timesteps=spec["timesteps"],
        hp=dict(config["setting"]["hp"]),
        out=run_dir,
        resume=resume,
        overwrite=overwrite,
        progress_bar=False,
    )

    def report(metrics: dict) -> None:
        flat = {k: v for k, v in metrics.items() if k != "benchmark"}
        flat.update({f"{TRIAL_METRIC_PREFIX}{k}": v for k, v in (metrics.get("benchmark") or {}).items()})
        tune.report(flat)

    train(opts, report=report)


# --------------------------------------------------------------------------- the sweep
def _prepare_out(opts: SweepOptions, spec: SweepSpec, out: str, locked: bool = False) -> None:
    """Check the sweep folder ``out``: a non-empty one only with --overwrite (cleared once ``locked``) or
    --resume (its spec.json must equal the spec)."""

    held = contents(out)
    if opts.resume:
        saved = os.path.join(out, "spec.json")
        if not os.path.isfile(saved):
            raise RunFolderError(f"--resume: {out} holds no sweep (no spec.json); start it without --resume")
        if read_json(saved, "--resume") != spec.as_dict():
            raise RunFolderError(f"--resume: --config differs from the spec the sweep in {out} was started with")
        return
    if held and not opts.overwrite:
        shown = ", ".join(held[:5]) + (", ..." if len(held) > 5 else "")
        raise RunFolderError(
            f"--out {out} is not empty ({shown}); pass --resume to continue that sweep, --overwrite to replace it, "
            "or choose another --out"
        )
    if held and locked:
        clear(out)


def _tuner(opts: SweepOptions, spec: SweepSpec, out: str):
    """A ``tune.Tuner`` over the grid (or the restored one with ``--resume``)."""

    tune = require_module("ray.tune", "uavtrack-sweep")
    trainable = tune.with_parameters(run_trial, spec=spec.as_dict(), trials_dir=os.path.join(out, "trials"))
    trainable = tune.with_resources(trainable, {"cpu": opts.cpus_per_trial})
    path = os.path.join(out, "tune", TUNE_NAME)
    if opts.resume:
        if not tune.Tuner.can_restore(path):
            raise ValueError(f"--resume: no Tune experiment state in {path} to continue; start again with --overwrite")
        return tune.Tuner.restore(path, trainable, resume_unfinished=True, resume_errored=True)
    param_space = {
        "env_id": tune.grid_search(list(spec.env_ids)),
        "seed": tune.grid_search(list(spec.seeds)),
        "setting": tune.grid_search(settings(spec)),
    }
    return tune.Tuner(
        trainable,
        param_space=param_space,
        tune_config=tune.TuneConfig(
            max_concurrent_trials=opts.max_concurrent,
            trial_name_creator=lambda t: trial_name(t.config),
            trial_dirname_creator=lambda t: trial_name(t.config),
        ),
        run_config=tune.RunConfig(
            name=TUNE_NAME,
            storage_path=os.path.join(out, "tune"),
            verbose=1 if opts.progress else 0,
            log_to_file=True,
        ),
    )


def _trial_records(grid, spec: SweepSpec, out: str) -> list[dict]:
    """One record per trial of a ``ResultGrid``: config, status, metrics, run folder, error."""
    rows = []
    for result in grid:
        config = result.config or {}
        metrics = {k: v for k, v in (result.metrics or {}).items() if not isinstance(v, dict)}
        done = bool(metrics.get("done")) and result.error is None
        rows.append(
            {
                "trial": trial_name(config),
                "env_id": config.get("env_id"),
                "seed": config.get("seed"),
                "setting": config.get("setting", {}).get("tag"),
                "hp": config.get("setting", {}).get("hp"),
                "status": "ok" if done else "error" if result.error is not None else "incomplete",
                "error": None if result.error is None else _error_line(result.error),
                "metric": _number(metrics.get(spec.metric)),
                "metrics": metrics,
                "run_dir": os.path.join(out, "trials", trial_name(config)) if config else None,
                "tune_dir": str(result.path),
                "final": metrics.get("final"),
            }
        )
    return sorted(rows, key=lambda r: r["trial"])


def _error_line(error) -> str:
    """A trial's error as one line: the exception's own line (the last of Ray's traceback), at most 500 chars."""
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return (lines[-1] if lines else type(error).__name__)[:500]


def _number(x) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) else None


def best_trials(rows: list[dict], spec: SweepSpec) -> dict[str, dict | None]:
    """Per env id, the finished trial with the best ``spec.metric`` (``spec.mode``); None if none finished."""
    best = {}
    for env_id in spec.env_ids:
        ok = [r for r in rows if r["env_id"] == env_id and r["status"] == "ok" and r["metric"] is not None]
        pick = max if spec.mode == "max" else min
        best[env_id] = pick(ok, key=lambda r: r["metric"]) if ok else None
    return best


def seed_spread(rows: list[dict], spec: SweepSpec) -> list[dict]:
    """Per env id and setting: mean and standard deviation (ddof 1) of the metric over the finished seeds."""

    out = []
    for (env_id, tag), members in itertools.groupby(
        sorted(rows, key=lambda r: (r["env_id"], r["setting"])), key=lambda r: (r["env_id"], r["setting"])
    ):
        group = list(members)
        vals = [r["metric"] for r in group if r["status"] == "ok" and r["metric"] is not None]
        out.append(
            {
                "env_id": env_id,
                "setting": tag,
                "hp": group[0]["hp"],
                "n_seeds": len(vals),
                "of_seeds": len(group),
                "mean": float(np.mean(vals)) if vals else None,
                "std": float(np.std(vals, ddof=1)) if len(vals) > 1 else None,
            }
        )
    return out


def _copy_best(best: dict, out: str) -> dict[str, str]:
    """Copy each best trial's final agent into ``<out>/best/<env_id>`` (a temporary copy beside it, renamed)."""

    copied = {}
    for env_id, row in best.items():
        if row is None:
            continue
        src = row["final"]
        if not src or not os.path.isdir(src):
            raise OSError(
                f"the best trial's agent {src} of {env_id} is not on this machine: on a cluster, --out must be a "
                "shared filesystem mounted at the same path on every node"
            )
        target = os.path.join(out, "best", env_id)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        tmp = f"{target}.tmp-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, tmp)
        replace_dir(tmp, target)
        copied[env_id] = target
    return copied


def _benchmark(copied: dict[str, str], spec: SweepSpec, opts: SweepOptions, out: str) -> dict[str, dict]:
    """The best agent of each env id against that id's default policies, on held-out episodes."""

    results = {}
    env_kwargs = dict(spec.train.get("env_kwargs") or {})
    for env_id, agent in copied.items():
        cfg = BenchmarkOptions(
            policies=[f"{BEST_LABEL}={agent}", *default_policies(env_id, env_kwargs)],
            env_ids=[env_id],
            episodes=opts.bench_episodes,
            out=os.path.join(out, "benchmark", env_id),
            overwrite=True,  # inside the sweep folder, checked (and locked) above
            plots=False,
            progress_bar=opts.progress,
            env_kwargs=env_kwargs,
        )
        results[env_id] = run_benchmark(cfg)
    return results


def _summary_md(spec: SweepSpec, rows, spread, best, bench, wall: float) -> str:
    """``summary.md``: the trials, the spread over seeds, the best per env id, the benchmark tables."""
    fmt = lambda x: "" if x is None else f"{x:.4g}"  # noqa: E731
    lines = [
        f"# Sweep: {len(rows)} trials, {wall / 60:.1f} min",
        "",
        f"metric `{spec.metric}` ({spec.mode}) of each trial's final agent on its {spec.task_episodes} "
        f"evaluation episodes; budget {spec.timesteps or 'the yaml n_timesteps'} timesteps per trial (rounded up "
        "to whole rollouts of n_envs x n_steps: the trials' timesteps column is what each trained).",
        "",
        f"| trial | env id | seed | setting | status | {spec.metric} | timesteps | fps |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m = r["metrics"]
        status = r["status"] if r["error"] is None else f"{r['status']}: {r['error'][:120]}"
        lines.append(
            f"| {r['trial']} | {r['env_id']} | {r['seed']} | {r['setting']} | {status} | {fmt(r['metric'])} | "
            f"{m.get('timesteps', '')} | {fmt(_number(m.get('fps')))} |"
        )
    lines += [
        "",
        f"## {spec.metric} over seeds",
        "",
        "| env id | setting | seeds | mean | std |",
        "|---|---|---|---|---|",
    ]
    for s in spread:
        lines.append(
            f"| {s['env_id']} | {s['setting']} | {s['n_seeds']}/{s['of_seeds']} | {fmt(s['mean'])} | {fmt(s['std'])} |"
        )
    lines += ["", "## Best trial per env id", ""]
    for env_id, r in best.items():
        lines.append(
            f"- {env_id}: " + (f"{r['trial']} ({spec.metric} {fmt(r['metric'])})" if r else "no trial finished")
        )
    for env_id, res in bench.items():
        lines += ["", f"## Benchmark on {env_id} ({res['out']})", "", "```", res["table"], "```"]
    return "\n".join(lines) + "\n"


def _previous_segments(out: str) -> list[float]:
    """The wall times of the earlier invocations of the sweep in ``out`` (from its sweep.json; none if absent)."""
    path = os.path.join(out, "sweep.json")
    if not os.path.isfile(path):
        return []
    old = read_json(path, "--resume")
    return [float(x) for x in old.get("wall_time_segments_s", [old.get("wall_time_s", 0.0)])]


def run_sweep(opts: SweepOptions, spec: SweepSpec) -> dict[str, Any]:
    """Run the sweep ``spec`` as ``opts`` says; write the sweep folder; return what sweep.json holds.

    Starts (and then shuts down) a local Ray unless this process is connected already or
    ``opts.address`` names a cluster. Raises :class:`agents.training.runfolder.RunFolderError` on a
    non-empty ``--out`` without ``--overwrite`` / ``--resume``.
    """
    from ..files.saving import write_record  # lazy: saving imports SB3 and torch

    ray = require_module("ray", "uavtrack-sweep")
    require_module("ray.tune", "uavtrack-sweep")
    out = os.path.abspath(opts.out or os.path.join("runs", f"sweep-{time.strftime('%Y%m%d-%H%M%S')}"))
    _prepare_out(opts, spec, out)
    os.makedirs(out, exist_ok=True)
    lock = RunLock(out)
    lock.acquire()  # RunFolderError if another sweep or run holds the folder
    started = False
    t0 = time.perf_counter()
    try:
        _prepare_out(opts, spec, out, locked=True)  # again, now that no other process can start in it
        started = not ray.is_initialized()
        init_ray(opts.address, opts.num_cpus, what="uavtrack-sweep")
        if not opts.resume:
            write_record(os.path.join(out, "spec.json"), spec.as_dict())
        grid = _tuner(opts, spec, out).fit()
        rows = _trial_records(grid, spec, out)
        best = best_trials(rows, spec)
        spread = seed_spread(rows, spec)
        copied = _copy_best(best, out)
        bench = _benchmark(copied, spec, opts, out) if opts.bench_episodes > 0 else {}
        segment = time.perf_counter() - t0
        previous = _previous_segments(out) if opts.resume else []
        segments = [*previous, segment]  # one wall time per invocation (a resumed sweep keeps the earlier ones)
        wall = float(sum(segments))
        record = {
            "spec": spec.as_dict(),
            "options": dataclasses.asdict(opts),
            "out": out,
            "wall_time_s": wall,
            "wall_time_segments_s": segments,
            "trials": rows,
            "best": {
                e: None if r is None else {**r, "agent": copied.get(e), "benchmark": bench.get(e, {}).get("out")}
                for e, r in best.items()
            },
            "seed_spread": spread,
            "benchmark_summary": {e: res["summary"] for e, res in bench.items()},
        }
        write_record(os.path.join(out, "sweep.json"), record)
        with open(os.path.join(out, "summary.md.tmp"), "w") as f:
            f.write(_summary_md(spec, rows, spread, best, bench, wall))
        os.replace(os.path.join(out, "summary.md.tmp"), os.path.join(out, "summary.md"))
        record["tables"] = {e: res["table"] for e, res in bench.items()}
        return record
    finally:
        lock.release()
        if started:
            ray.shutdown()


def main(argv: Sequence[str] | None = None, prog: str = "uavtrack-sweep") -> int:
    """``uavtrack-sweep`` / ``python -m agents.scale.sweep``: options :class:`SweepOptions`; the exit status.

    0 when every env id has a finished trial; 1 (one line on stderr) when all trials of an env id
    failed (the sweep folder still records them); 2 for bad input or a missing Ray extra.
    """

    opts = parse_options(SweepOptions, SWEEP_DOC, argv, prog)

    def run() -> int:
        opts.validate()
        if opts.config:
            config = opts.config
        elif opts.out:  # --resume (validate: it needs --out): the sweep folder's own spec
            config = os.path.join(opts.out, "spec.json")
        else:  # (an empty --config without --resume)
            raise ValueError("--config <sweep.yml> is required (optional only with --resume)")
        spec = load_spec(config)  # validated before Ray starts or any folder is made

        require_module("ray.tune", prog)
        set_torch_threads()
        record = run_sweep(opts, spec)
        for table in record["tables"].values():
            print(table)
        print(f"sweep folder: {record['out']} ({record['wall_time_s'] / 60:.1f} min); summary.md, sweep.json")
        failed = [e for e, r in record["best"].items() if r is None]
        if failed:
            n = {e: sum(t["env_id"] == e for t in record["trials"]) for e in failed}
            first = next((t["error"] for t in record["trials"] if t["env_id"] in failed and t["error"]), "no metric")
            print(
                f"{prog}: error: no trial of {', '.join(f'{e} ({n[e]} trials)' for e in failed)} finished; "
                f"first error: {first[:300]}; see {record['out']}/sweep.json",
                file=sys.stderr,
            )
            return 1
        return 0

    return run_main(prog, run)


if __name__ == "__main__":
    sys.exit(main(prog="python -m agents.scale.sweep"))
