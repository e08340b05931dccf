"""Training loop for the learned agents: PPO from stable-baselines3 (the algorithm with shipped hyper-parameters).

A run folder holds::

    run.json                 options, hyper-parameters, env config, seed, git commit, package versions, wall
                             time; ``segments``: one entry per train.py invocation (start, end, status)
    tb/                      TensorBoard logs
    eval/evaluations.npz     the periodic evaluations (SB3's EvalCallback format), across resumes
    checkpoints/step_<n>/    model.zip + vecnormalize.json + agent.json, every ``checkpoint_freq`` steps
    best/                    the best model by periodic evaluation (same three files)
    final/                   the model at the end of training (same three files)
    interrupted/             the model when training was stopped by Ctrl-C (SIGINT)
    benchmark/               the benchmark against the baselines run at the end

Every saved agent is a folder readable by :func:`agents.files.loading.load_agent`, written
atomically (into a temporary folder beside it, then renamed). A run holds an exclusive
lock (``.train.lock``, ``fcntl.flock``, :mod:`agents.training.runfolder`) while ``train`` runs; a non-empty ``out`` is
refused unless resuming into it or with ``overwrite``.

Resuming (``resume=<run>/checkpoints/step_<n>``, ``<run>/interrupted`` ...) continues the
timestep count and the normalisation statistics. Without ``out`` it continues the run
the checkpoint belongs to: the evaluations are appended, ``best/`` is kept unless beaten,
checkpoints stay on the multiples of ``checkpoint_freq``, and run.json gains a segment.
A checkpoint of another env id or algorithm, or one that already reached ``timesteps``,
is refused.

The yaml entry's ``env_kwargs`` (rl-zoo3's key) apply to the training and evaluation
envs only: reward weights chosen for learning. The benchmark at the end runs the
registered env, with only the command line's ``env_kwargs``, like ``evaluate.py``.

Seeds: training envs use ``seed .. seed + n_envs - 1``, the evaluation env
``EVAL_SEED_BASE + seed * 100 + i``; the benchmark's held-out episodes start at
:data:`agents.harness.episodes.HELDOUT_SEED_BASE`, which training seeds must stay below.

:func:`train` leaves process-wide state alone: the torch thread count is the entry
point's choice (``train.py`` sets it, see :func:`agents.cli.set_torch_threads`).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecNormalize

import uavtrack_env  # noqa: F401  (registers the ids)

from ..files.agentfiles import AGENT_FILE, MODEL_FILE, algo_class, resolve_agent_files, run_of_checkpoint
from ..files.hparams import (
    apply_overrides,
    hyperparams_path,
    load_hyperparams,
    policy_network,
    split_hyperparams,
)
from ..files.loading import load_agent
from ..files.normstats import load_vec_normalize
from ..files.safeio import read_json
from ..files.saving import git_commit, jsonable, package_versions, save_agent, write_record
from ..files.weights import load_weights, zip_data
from ..harness import benchmark
from ..harness.episodes import available_baselines, env_config
from ..harness.metrics import METRICS
from ..wrappers import VECNORMALIZE_FILE
from .callbacks import TaskMetricsCallback, make_callbacks
from .options import TrainOptions
from .runfolder import (
    RunFolderError,
    RunLock,
    StopRequest,
    check_out,
    eval_history,
    resume_command,
    segment_of,
    write_eval_history,
)
from .runfolder import clear as clear_run_dir
from .vecenvs import make_train_vec_env, resolve_vec_env_kind


def default_run_dir(opts: TrainOptions) -> str:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return os.path.join("runs", f"{opts.env_id}-{opts.algo}-s{opts.seed}-{stamp}")


def _resume_point(opts: TrainOptions, checkpoint: str, total: int) -> dict:
    """The checkpoint to resume from (``opts.resume``), checked against the options (ValueError, FileNotFoundError)."""
    model_zip, stats, meta = resolve_agent_files(checkpoint)

    load_agent(checkpoint)  # the whole checkpoint validated as data (env id, weights only, spaces, statistics)
    if meta.get("env_id") not in (None, opts.env_id):
        raise ValueError(
            f"resume: {checkpoint} is an agent of {meta['env_id']}, not --env-id {opts.env_id}; "
            f"pass --env-id {meta['env_id']} to continue it"
        )
    if meta.get("algo") not in (None, opts.algo):
        raise ValueError(f"resume: {checkpoint} was trained with {meta['algo']}, not --algo {opts.algo}")
    start = meta.get("num_timesteps")
    if start is None:
        start = zip_data(model_zip).get("num_timesteps", 0)
    start = int(start) if isinstance(start, int) else 0
    if start >= total:
        raise ValueError(
            f"resume: {checkpoint} has {start} timesteps, already at the run's budget --timesteps {total}: "
            "nothing to train; give a larger --timesteps"
        )
    return {
        "model_zip": model_zip,
        "stats": stats,
        "meta": meta,
        "start": start,
        "run": run_of_checkpoint(checkpoint),
    }


def train(opts: TrainOptions, report: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Train an agent as ``opts`` says; return a summary (run folder, timesteps, fps, benchmark).

    ``report`` (optional, e.g. a Ray Tune reporter) is called with a dict of the task metrics
    (:data:`agents.harness.metrics.METRIC_TABLE` names, the evaluation episodes' means) and
    ``timesteps`` after each periodic task-metric evaluation; and once at the end of a
    finished run with the final agent's task metrics (evaluated now unless the last
    evaluation was at the final step), ``"benchmark"``: the final agent's benchmark means
    ``{metric: mean}`` (if ``bench_episodes`` > 0), ``"fps"`` (of this segment), ``"run_dir"``,
    ``"final"`` (the agent folder) and ``"done": True``.

    Everything is validated before the run folder is created: ValueError on bad options,
    hyper-parameters, env kwargs or a resume checkpoint that does not fit; FileNotFoundError
    on a missing resume path; :class:`RunFolderError` on a non-empty ``out`` (unless
    resuming into it or ``overwrite``) or one another run holds. SIGINT (Ctrl-C) while
    learning saves ``<run>/interrupted`` and returns a summary with ``interrupted=True``
    and the ``resume_command``. Leaves the torch thread count as the caller set it.
    """

    opts.validate()
    algo_cls = algo_class(opts.algo)
    hp_source = f"{hyperparams_path(opts.algo, opts.hyperparams)}: {opts.env_id}"
    hp = load_hyperparams(opts.env_id, opts.algo, opts.hyperparams)
    if opts.hp:
        hp_source += f" with --hp {json.dumps(jsonable(opts.hp))}"
        hp = apply_overrides(hp, opts.hp, opts.algo, hp_source)
    algo_kwargs, setup = split_hyperparams(hp, hp_source)
    policy = policy_network(opts.algo, setup, algo_kwargs, hp_source)
    try:
        n_envs = int(opts.n_envs or setup.get("n_envs", 1))
        total = int(opts.timesteps if opts.timesteps is not None else setup.get("n_timesteps", 100_000))
    except (TypeError, ValueError):
        raise ValueError(f"{hp_source}: n_envs and n_timesteps must be numbers") from None
    if n_envs < 1 or total < 1:
        raise ValueError(f"{hp_source}: n_envs = {n_envs} and n_timesteps = {total} must be >= 1")
    opts = replace(
        opts,
        eval_freq=max(50_000, total // 20) if opts.eval_freq is None else opts.eval_freq,
        checkpoint_freq=max(100_000, total // 10) if opts.checkpoint_freq is None else opts.checkpoint_freq,
    )
    # training envs: the yaml's env_kwargs (reward weights for training), then the command line's
    train_kwargs = {**setup["env_kwargs"], **opts.env_kwargs}
    env_config(opts.env_id, train_kwargs)  # ValueError naming a bad or unknown env parameter

    resume = _resume_point(opts, opts.resume, total) if opts.resume else None
    run_dir = opts.out or (resume["run"] if resume and resume["run"] else default_run_dir(opts))
    into = bool(resume and resume["run"] and os.path.realpath(resume["run"]) == os.path.realpath(run_dir))
    check_out(run_dir, opts.overwrite, opts.resume, into)
    history = eval_history(run_dir, opts.eval_episodes, upto=resume["start"]) if into and resume else None

    norm = setup["normalize"]
    norm_kwargs = dict(norm) if norm is not False else None
    if norm_kwargs is not None and "gamma" in algo_kwargs:
        norm_kwargs.setdefault("gamma", algo_kwargs["gamma"])
    venv = make_train_vec_env(
        opts.env_id, n_envs, opts.seed, opts.vec_env, train_kwargs, setup.get("residual"), setup.get("decision")
    )
    lock = None
    try:
        if norm_kwargs is not None:
            if resume is None:
                venv = VecNormalize(venv, **norm_kwargs)
            elif resume["stats"] is None:
                raise FileNotFoundError(f"resume: no {VECNORMALIZE_FILE} beside {resume['model_zip']}")
            else:
                venv = load_vec_normalize(resume["stats"], venv)
                venv.training, venv.norm_reward = True, norm_kwargs.get("norm_reward", True)
        try:
            model = algo_cls(
                policy,
                venv,
                seed=opts.seed,
                device="cpu",
                verbose=opts.verbose,
                tensorboard_log=os.path.join(run_dir, "tb"),
                **algo_kwargs,
            )
        except (TypeError, ValueError, AssertionError) as e:
            raise ValueError(f"{hp_source}: {opts.algo} refused the hyper-parameters: {e}") from None
        resumed_from = None
        if resume is not None:
            load_weights(model, resume["model_zip"])  # the weights only: nothing in the checkpoint is unpickled
            model.num_timesteps = resume["start"]
            model.set_random_seed(opts.seed + 1 + model.num_timesteps)
            resumed_from = os.path.abspath(resume["model_zip"])

        # validated: now the run folder, locked for the rest of the run
        os.makedirs(run_dir, exist_ok=True)
        lock = RunLock(run_dir)
        lock.acquire()  # RunFolderError if another run holds it (then nothing here is ours to touch)
        try:
            check_out(run_dir, opts.overwrite, opts.resume, into, locked=True)  # again, now no other run can start
        except RunFolderError:
            lock.release()
            lock = None
            raise
        if opts.overwrite and not into:
            clear_run_dir(run_dir)
        if into and resume:
            history = _keep_one_history(run_dir, history, resume["start"])
        args = (model, venv, run_dir, into, history, resumed_from, hp, n_envs, total, train_kwargs, norm_kwargs)
        return _train_locked(opts, *args, report)
    finally:
        if lock is not None:
            lock.release()
        venv.close()


def _keep_one_history(run_dir: str, history: dict | None, start: int) -> dict | None:
    """A resumed run continues ONE history, the one up to its checkpoint (``start`` timesteps): the
    evaluations after it (a segment killed after its last checkpoint) are dropped from the evaluation
    file (rewritten atomically), and a ``best/`` saved after it is removed, so that ``best/`` always comes
    from a kept segment; then the next evaluation writes ``best/`` again (best mean: -inf)."""
    best = os.path.join(run_dir, "best")
    if os.path.isdir(best):
        meta_path = os.path.join(best, "agent.json")
        steps = read_json(meta_path, "resume").get("num_timesteps") if os.path.isfile(meta_path) else None
        if not isinstance(steps, int) or steps > start:
            shutil.rmtree(best)
            if history is not None:
                history = {**history, "best_mean_reward": -np.inf}
    if history is not None and history.get("dropped"):
        write_eval_history(run_dir, history)
    return history


def _train_locked(
    opts, model, venv, run_dir, into, history, resumed_from, hp, n_envs, total, train_kwargs, norm_kwargs, report=None
):
    """The part of :func:`train` that runs with the run folder locked."""
    start_steps = int(model.num_timesteps)
    previous = read_json(os.path.join(run_dir, "run.json")) if into else {}
    segments = list(previous.get("segments") or ([segment_of(previous)] if previous else []))
    for seg in segments:  # a segment still "running" ended without recording it (killed)
        if seg.get("status") == "running":
            seg["status"] = "ended unrecorded (process killed?)"
    segment = {
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "status": "running",
        "resumed_from": resumed_from,
        "start_timesteps": start_steps,
        "total_timesteps": total,
        "git_commit": git_commit(),
    }
    segments.append(segment)
    record = {
        "options": jsonable(opts),
        "hyperparams": jsonable(hp),
        "hp_overrides": jsonable(opts.hp),
        "n_envs": n_envs,
        "total_timesteps": total,
        "seed": opts.seed,
        "resumed_from": resumed_from,
        "start_timesteps": start_steps,
        "git_commit": segment["git_commit"],
        "packages": package_versions(),
        "train_env_kwargs": train_kwargs,
        "env_config": jsonable(env_config(opts.env_id, train_kwargs)),
        "vec_env": resolve_vec_env_kind(opts.vec_env),
        "started": segment["started"],
        "segments": segments,
    }
    if previous.get("started"):
        record["run_started"] = previous.get("run_started", previous["started"])
    write_record(os.path.join(run_dir, "run.json"), record)

    print(f"run folder: {run_dir}", flush=True)  # first, so that a redirected run says where it writes
    stop = StopRequest()
    callback = None
    t0 = time.perf_counter()
    remaining = total - start_steps
    status = "finished"
    try:
        callback = make_callbacks(
            opts, run_dir, opts.env_id, n_envs, norm_kwargs or {}, venv, train_kwargs, history, stop, report
        )
        with stop:
            model.learn(
                remaining,
                callback=callback,
                progress_bar=opts.progress_bar,
                reset_num_timesteps=resumed_from is None,
                tb_log_name=opts.algo,
            )
        if stop.requested:
            status = "interrupted"
    except KeyboardInterrupt:
        status = "interrupted"
    except BaseException as e:
        segment.update(status="failed", error=f"{type(e).__name__}: {e}", end_timesteps=int(model.num_timesteps))
        segment["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
        write_record(os.path.join(run_dir, "run.json"), record)
        raise
    finally:
        for cb in callback.callbacks if callback is not None else []:
            if hasattr(cb, "eval_env"):
                cb.eval_env.close()
    wall = time.perf_counter() - t0
    task_cb = next((cb for cb in (callback.callbacks if callback else []) if isinstance(cb, TaskMetricsCallback)), None)
    which = "final" if status == "finished" else "interrupted"
    saved = save_agent(
        os.path.join(run_dir, which), model, opts.env_id, opts.algo, model.get_vec_normalize_env(), train_kwargs
    )
    trained = int(model.num_timesteps) - start_steps
    fps = trained / wall if wall > 0 else None
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    segment.update(status=status, end_timesteps=int(model.num_timesteps), wall_time_s=wall, fps=fps, finished=now)
    record.update(wall_time_s=wall, fps=fps, final_timesteps=int(model.num_timesteps), finished=now, status=status)
    summary = {"run_dir": run_dir, "timesteps": int(model.num_timesteps), "fps": fps}
    if status == "interrupted":
        summary.update(interrupted=True, checkpoint=saved, resume_command=resume_command(opts, saved, run_dir))
        record["resume_command"] = summary["resume_command"]
        write_record(os.path.join(run_dir, "run.json"), record)
        return summary
    record.pop("resume_command", None)
    write_record(os.path.join(run_dir, "run.json"), record)
    summary["final"] = saved
    final_metrics = {}
    if report is not None and task_cb is not None:  # the final agent's task metrics on the evaluation episodes
        last = task_cb.history[-1] if task_cb.history else {}
        final_metrics = last if last.get("timesteps") == model.num_timesteps else task_cb.evaluate()
    if opts.bench_episodes > 0:
        summary["benchmark"] = _final_benchmark(opts, run_dir, saved)
    if report is not None:
        message = {**final_metrics, "timesteps": int(model.num_timesteps), "fps": fps, "run_dir": run_dir}
        message["final"] = saved
        if "benchmark" in summary:
            agent = summary["benchmark"][opts.env_id][final_label(opts.algo)]
            message["benchmark"] = {m: agent[m]["mean"] for m in METRICS if m in agent}
        report({**message, "done": True})
    return summary


def final_label(algo: str) -> str:
    """The final agent's label in the run's benchmark (``ppo_final``)."""
    return f"{algo}_final"


def _same_point(a: str, b: str) -> bool:
    """Whether the agent folders ``a`` and ``b`` were saved at the same timestep of one run (the same weights)."""

    def steps(folder: str) -> int | None:
        meta = os.path.join(folder, AGENT_FILE)
        return read_json(meta, "agent").get("num_timesteps") if os.path.isfile(meta) else None

    return steps(a) is not None and steps(a) == steps(b)


def _final_benchmark(opts: TrainOptions, run_dir: str, final_dir: str):
    agents = {final_label(opts.algo): final_dir}
    best = os.path.join(run_dir, "best")
    if os.path.exists(os.path.join(best, MODEL_FILE)) and not _same_point(best, final_dir):
        agents[f"{opts.algo}_best"] = best  # (the same point as final: the table would repeat its rows)
    specs = [f"{k}={v}" for k, v in agents.items()] + available_baselines()
    cfg = benchmark.BenchmarkOptions(
        policies=specs,
        env_ids=[opts.env_id],
        episodes=opts.bench_episodes,
        out=os.path.join(run_dir, "benchmark"),
        overwrite=True,  # the run's own benchmark, rerun at the end of every segment (the run folder is locked)
        plots=False,
        progress_bar=opts.progress_bar,
        env_kwargs=opts.env_kwargs,
    )
    result = benchmark.run_benchmark(cfg)
    print(result["text"])
    return result["summary"]
