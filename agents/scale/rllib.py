"""The uavtrack envs in RLlib: registration, a PPO config per env id, a trainer, and a policy adapter.

- :func:`register_envs`: every uavtrack gymnasium id registered with ``ray.tune.registry.register_env``
  under the same id (the list comes from the gymnasium registry).
- :func:`load_rllib_hyperparams`: ``agents/hyperparams/rllib_ppo.yml``, keyed by env id; :func:`build_config`:
  the :class:`~ray.rllib.algorithms.ppo.PPOConfig` (new API stack: RLModule + Learner, torch, seeded).
- :func:`train_rllib` (options :class:`RLlibTrainOptions`; the command ``python -m agents.scale.rllib_train``,
  :func:`main`): a run folder with ``run.json`` (options, hyper-parameters, provenance, fps, per-iteration
  returns), ``checkpoint/`` (RLlib's ``Algorithm.save_to_path``) and ``policy/`` (our safe export:
  ``policy.json`` + ``weights.pt``, a plain tensor state dict).
- :func:`load_rllib_policy` -> :class:`RLlibPolicy` (in :mod:`agents.scale.rllib_policy`, re-exported here): SB3's
  ``predict`` protocol on raw observations with physical-unit actions, so ``evaluate.py --policies
  rllib=<run>`` benchmarks an RLlib agent like any other. ``policy/`` is safe to load (data and plain
  tensors); ``checkpoint/`` is RLlib's pickles, loaded only with ``trust=True`` (see that module).

Ray is an optional extra (:mod:`agents.rayutil`): this module imports without it, and every function that
needs it raises :class:`~agents.rayutil.MissingExtraError` (one line: how to install it).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import shutil
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

import uavtrack_env  # noqa: F401  (registers the ids)

from ..cli import parse_options, run_main, set_torch_threads
from ..files.hparams import load_hyperparams, parse_literal
from ..files.safeio import replace_dir
from ..files.saving import git_commit, package_versions, write_record
from ..rayutil import init_ray, require_module
from ..training.runfolder import clear, contents
from .rllib_policy import (
    CHECKPOINT_DIR,
    POLICY_DIR,
    RUN_FILE,
    WHAT,
    export_policy,
)

if TYPE_CHECKING:
    from ray.rllib.algorithms.ppo import PPOConfig

HYPERPARAMS_FILE = os.path.join(os.path.dirname(os.path.dirname(__file__)), "hyperparams", "rllib_ppo.yml")
"""The RLlib PPO settings, keyed by env id."""
DEFAULT_ENV_ID = "UAVTrack-Persistent-v0"

VECTORIZE_MODES = ("sync", "async", "vector_entry_point")

_HP_TYPES: dict[str, tuple[type, ...]] = {
    "lr": (float, int),
    "gamma": (float, int),
    "lambda": (float, int),
    "clip_param": (float, int),
    "entropy_coeff": (float, int),
    "vf_loss_coeff": (float, int),
    "grad_clip": (float, int, type(None)),
    "train_batch_size": (int,),
    "minibatch_size": (int,),
    "num_epochs": (int,),
    "fcnet_hiddens": (list, tuple),
    "fcnet_activation": (str,),
    "num_env_runners": (int,),
    "num_envs_per_env_runner": (int,),
    "vectorize_mode": (str,),
    "env_kwargs": (dict, type(None)),
    "iterations": (int,),
}
"""The keys of an entry of ``rllib_ppo.yml`` and their types."""
_HP_STRUCTURED = ("fcnet_hiddens", "env_kwargs", "grad_clip")
"""Keys whose value may be given as a Python-literal string (read by :func:`agents.files.hparams.parse_literal`)."""


# --------------------------------------------------------------------------- envs
def uavtrack_env_ids() -> list[str]:
    """The uavtrack ids of the gymnasium registry (entry point in ``uavtrack_env``), sorted.

    Returns
    -------
    list of str
    """

    return sorted(k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("uavtrack_env"))


def _check_env_id(env_id: str, who: str = "env_id") -> None:
    ids = uavtrack_env_ids()
    if env_id not in ids:
        raise ValueError(f"{who} = {env_id!r}: not a uavtrack env (one of {ids})")


def make_env(env_id: str, env_config: dict | None = None) -> gym.Env | gym.vector.VectorEnv:
    """RLlib's env creator for ``env_id``: ``gymnasium.make(env_id, **env_config)``.

    When RLlib asks for a vector env (``env_config["num_envs"]``, ``gym_env_vectorize_mode``
    ``vector_entry_point``), the batched :class:`uavtrack_env.vector_env.UAVTrackVectorEnv` of that many envs.

    Parameters
    ----------
    env_id : str
        A uavtrack id.
    env_config : dict or EnvContext, optional
        The env's keyword arguments (RLlib's ``env_config``).

    Returns
    -------
    gymnasium.Env or gymnasium.vector.VectorEnv
    """

    kwargs = dict(env_config or {})
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is not None:
        return gym.make_vec(env_id, num_envs=int(num_envs), vectorization_mode="vector_entry_point", **kwargs)
    return gym.make(env_id, **kwargs)


def register_envs() -> list[str]:
    """Register every uavtrack id (:func:`uavtrack_env_ids`) with RLlib, under the same id.

    Returns
    -------
    list of str
        The registered ids.

    Raises
    ------
    MissingExtraError
        Ray is not installed.
    """

    registry = require_module("ray.tune.registry", WHAT)
    ids = uavtrack_env_ids()
    for env_id in ids:
        registry.register_env(env_id, functools.partial(make_env, env_id))
    return ids


# --------------------------------------------------------------------------- hyper-parameters
def load_rllib_hyperparams(env_id: str, path: str | None = None) -> dict[str, Any]:
    """The RLlib PPO settings of ``env_id`` from ``path`` (default :data:`HYPERPARAMS_FILE`), validated.

    Parameters
    ----------
    env_id : str
        The entry's key.
    path : str, optional
        A yaml file in the format of ``agents/hyperparams/rllib_ppo.yml``.

    Returns
    -------
    dict
        The entry, with ``fcnet_hiddens`` a list and ``env_kwargs`` a dict.

    Raises
    ------
    FileNotFoundError, ValueError
        No such file, not YAML, no entry for ``env_id``, an unknown key or a bad value (naming the file
        and the key, and the allowed keys or values).
    """

    path = path or HYPERPARAMS_FILE
    hp = load_hyperparams(env_id, path=path)
    out: dict[str, Any] = {}
    for key, value in hp.items():
        where = f"{path}: {env_id}: {key}"
        if key not in _HP_TYPES:
            raise ValueError(f"{path}: {env_id}: unknown key {key!r} (allowed: {', '.join(_HP_TYPES)})")
        if key in _HP_STRUCTURED and isinstance(value, str):
            value = parse_literal(value, where)
        types = _HP_TYPES[key]
        if isinstance(value, bool) or not isinstance(value, types):
            names = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise ValueError(f"{where} = {value!r}: must be {names}")
        out[key] = value
    if "iterations" not in out:
        raise ValueError(f"{path}: {env_id}: missing key 'iterations'")
    for key in ("train_batch_size", "minibatch_size", "num_epochs", "num_envs_per_env_runner", "iterations"):
        if key in out and out[key] < 1:
            raise ValueError(f"{path}: {env_id}: {key} = {out[key]} must be >= 1")
    if out.get("num_env_runners", 0) < 0:
        raise ValueError(f"{path}: {env_id}: num_env_runners = {out['num_env_runners']} must be >= 0")
    for key in ("lr", "gamma", "lambda"):
        if key in out and not 0 < out[key] <= 1:
            raise ValueError(f"{path}: {env_id}: {key} = {out[key]} must be in (0, 1]")
    if out.get("minibatch_size", 0) > out.get("train_batch_size", 4000):
        raise ValueError(f"{path}: {env_id}: minibatch_size {out['minibatch_size']} > train_batch_size")
    if "fcnet_hiddens" in out:
        h = list(out["fcnet_hiddens"])
        if not h or any(isinstance(n, bool) or not isinstance(n, int) or n < 1 for n in h):
            raise ValueError(f"{path}: {env_id}: fcnet_hiddens = {h!r} must be a list of positive integers")
        out["fcnet_hiddens"] = h
    if out.get("vectorize_mode", "sync") not in VECTORIZE_MODES:
        raise ValueError(
            f"{path}: {env_id}: vectorize_mode = {out['vectorize_mode']!r} must be one of {', '.join(VECTORIZE_MODES)}"
        )
    out["env_kwargs"] = dict(out.get("env_kwargs") or {})
    return out


def build_config(env_id: str, hp: dict[str, Any], num_env_runners: int | None = None, seed: int = 0) -> PPOConfig:
    """RLlib's PPO config for ``env_id`` with the settings ``hp`` (:func:`load_rllib_hyperparams`).

    The new API stack (RLModule + Learner, torch; one local learner), the env by its registered id
    (:func:`register_envs` must have run in this process), seeded with ``seed``
    (``config.debugging(seed=...)``: env runners, envs and the learner's torch draws).

    Parameters
    ----------
    env_id : str
        A uavtrack id.
    hp : dict
        The entry of ``rllib_ppo.yml`` (keys missing from it keep RLlib's defaults).
    num_env_runners : int, optional
        Overrides ``hp["num_env_runners"]`` (0: sample in this process).
    seed : int
        The seed.

    Returns
    -------
    ray.rllib.algorithms.ppo.PPOConfig
    """
    ppo = require_module("ray.rllib.algorithms.ppo", WHAT)
    _check_env_id(env_id)
    runners = hp.get("num_env_runners", 0) if num_env_runners is None else int(num_env_runners)
    if runners < 0:
        raise ValueError(f"num_env_runners = {runners} must be >= 0")
    training = {
        name: hp[key]
        for key, name in (
            ("lr", "lr"),
            ("gamma", "gamma"),
            ("lambda", "lambda_"),
            ("clip_param", "clip_param"),
            ("entropy_coeff", "entropy_coeff"),
            ("vf_loss_coeff", "vf_loss_coeff"),
            ("grad_clip", "grad_clip"),
            ("train_batch_size", "train_batch_size_per_learner"),
            ("minibatch_size", "minibatch_size"),
            ("num_epochs", "num_epochs"),
        )
        if key in hp
    }
    model = {k: hp[k] for k in ("fcnet_hiddens", "fcnet_activation") if k in hp}
    return (
        ppo.PPOConfig()
        .api_stack(enable_rl_module_and_learner=True, enable_env_runner_and_connector_v2=True)
        .framework("torch")
        .environment(env_id, env_config=dict(hp.get("env_kwargs") or {}))
        .env_runners(
            num_env_runners=runners,
            num_envs_per_env_runner=int(hp.get("num_envs_per_env_runner", 1)),
            gym_env_vectorize_mode=hp.get("vectorize_mode", "sync"),
        )
        .learners(num_learners=0)
        .training(**training)
        .rl_module(model_config=model)
        .debugging(seed=int(seed), log_level="WARN")
        .reporting(log_gradients=False)
    )


# --------------------------------------------------------------------------- training
@dataclass
class RLlibTrainOptions:
    """Options of ``python -m agents.scale.rllib_train`` (every field a flag, its help in ``metadata``)."""

    env_id: str = field(default=DEFAULT_ENV_ID, metadata={"help": "the uavtrack env id (an entry of the yaml)"})
    iterations: int | None = field(
        default=None, metadata={"help": "training iterations; None: the yaml's `iterations`"}
    )
    seed: int = field(default=0, metadata={"help": "seed of RLlib (env runners, envs, learner)"})
    out: str | None = field(default=None, metadata={"help": "run folder; None: runs/rllib/<env>-s<seed>-<time>"})
    overwrite: bool = field(default=False, metadata={"help": "replace a non-empty --out (otherwise refused)"})
    num_env_runners: int | None = field(
        default=None, metadata={"help": "sampling processes (Ray actors; 0: in the driver); None: the yaml's"}
    )
    address: str | None = field(
        default=None,
        metadata={"help": "Ray address: None starts a local Ray, auto joins this host's cluster, ray://host:10001"},
    )
    num_cpus: int | None = field(default=None, metadata={"help": "CPUs of a local Ray (None: all of this machine)"})
    hyperparams: str | None = field(
        default=None, metadata={"help": "yaml file of RLlib PPO settings keyed by env id; None: rllib_ppo.yml"}
    )
    progress: bool = field(default=True, metadata={"help": "print one line per iteration"})

    def validate(self) -> None:
        """ValueError naming the option when one is out of range (or the env id unknown)."""
        _check_env_id(self.env_id, "--env-id")
        if self.iterations is not None and self.iterations < 1:
            raise ValueError(f"--iterations {self.iterations} must be >= 1")
        if self.seed < 0:
            raise ValueError(f"--seed {self.seed} must be >= 0")
        if self.num_env_runners is not None and self.num_env_runners < 0:
            raise ValueError(f"--num-env-runners {self.num_env_runners} must be >= 0")
        if self.num_cpus is not None and self.num_cpus < 1:
            raise ValueError(f"--num-cpus {self.num_cpus} must be >= 1")


def _metric(d: dict, key: str):
    v = d.get(key)
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None


def _prepare_out(opts: RLlibTrainOptions) -> str:
    out = opts.out or os.path.join("runs", "rllib", f"{opts.env_id}-s{opts.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    held = contents(out)
    if held and not opts.overwrite:
        shown = ", ".join(held[:5]) + (", ..." if len(held) > 5 else "")
        raise ValueError(f"--out {out} is not empty ({shown}): refused; pass --overwrite to replace it")
    os.makedirs(out, exist_ok=True)
    clear(out)
    return out


def _remove_empty_logdir(logdir) -> None:
    """Remove the ``~/ray_results/<time>`` folder an Algorithm outside Tune creates for itself (Ray's
    ``Trainable`` log dir; our run folder holds everything), if it stayed empty."""
    if logdir and os.path.isdir(logdir) and not os.listdir(logdir):
        os.rmdir(logdir)


def train_rllib(opts: RLlibTrainOptions) -> dict[str, Any]:
    """Train RLlib PPO on ``opts.env_id`` into a run folder (the command ``python -m agents.scale.rllib_train``).

    Connects to Ray through :func:`agents.rayutil.init_ray` (``opts.address``; a no-op when this process
    is already connected), registers the envs, builds :func:`build_config` from the yaml entry, runs the
    iterations and writes, in ``opts.out``:

    - ``checkpoint/``: RLlib's ``Algorithm.save_to_path`` (pickles: :func:`load_rllib_policy` reads it only
      with ``trust=True``);
    - ``policy/``: :func:`export_policy` (``policy.json`` + ``weights.pt``, safe to load);
    - ``run.json``: options, hyper-parameters, git commit, package versions, wall time, fps (env steps
      sampled / training wall time) and per iteration the env steps, mean episode return and length (None
      when no episode ended in it).

    Parameters
    ----------
    opts : RLlibTrainOptions

    Returns
    -------
    dict
        ``run.json``'s contents plus ``run_dir``.

    Raises
    ------
    ValueError
        A bad option or yaml entry, or a non-empty ``out`` without ``overwrite`` (naming the folder).
    MissingExtraError
        Ray is not installed.
    """

    require_module("ray.rllib", WHAT)
    opts.validate()
    hp = load_rllib_hyperparams(opts.env_id, opts.hyperparams)
    iterations = int(opts.iterations or hp["iterations"])
    out = _prepare_out(opts)
    ray = init_ray(opts.address, opts.num_cpus, what=WHAT)
    register_envs()
    config = build_config(opts.env_id, hp, opts.num_env_runners, opts.seed)
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    t_build = time.perf_counter()
    algo = config.build_algo()
    build_s = time.perf_counter() - t_build
    history = []
    try:
        t0 = time.perf_counter()
        for _ in range(iterations):
            r = algo.train()
            runners = r.get("env_runners", {})
            row = {
                "iteration": int(r["training_iteration"]),
                "env_steps": int(runners.get("num_env_steps_sampled", 0) or 0),
                "env_steps_total": int(r.get("num_env_steps_sampled_lifetime", 0) or 0),
                "episodes": int(runners.get("num_episodes", 0) or 0),
                "episode_return_mean": _metric(runners, "episode_return_mean"),
                "episode_len_mean": _metric(runners, "episode_len_mean"),
                "time_s": float(r.get("time_this_iter_s", 0.0)),
            }
            history.append(row)
            if opts.progress:
                ret = row["episode_return_mean"]
                print(
                    f"iteration {row['iteration']}/{iterations}: {row['env_steps_total']} env steps, "
                    f"return {'-' if ret is None else f'{ret:.2f}'}, {row['time_s']:.1f} s",
                    flush=True,
                )
        wall = time.perf_counter() - t0
        ckpt_tmp = os.path.join(out, f".{CHECKPOINT_DIR}.tmp-{os.getpid()}")
        shutil.rmtree(ckpt_tmp, ignore_errors=True)
        algo.save_to_path(os.path.abspath(ckpt_tmp))
        replace_dir(ckpt_tmp, os.path.join(out, CHECKPOINT_DIR))
        export_policy(
            algo.get_module(),
            os.path.join(out, POLICY_DIR),
            opts.env_id,
            normalize_actions=bool(config.normalize_actions),
            clip_actions=bool(config.clip_actions),
            env_kwargs=hp["env_kwargs"],
            extra={"iterations": len(history), "env_steps": history[-1]["env_steps_total"] if history else 0},
        )
    finally:
        algo.stop()
        _remove_empty_logdir(getattr(algo, "logdir", None))
    steps = sum(h["env_steps"] for h in history)
    packages = package_versions()
    packages["ray"] = ray.__version__
    record = {
        "kind": "rllib-ppo",
        "env_id": opts.env_id,
        "options": dataclasses.asdict(opts),
        "hyperparams": hp,
        "hyperparams_file": os.path.abspath(opts.hyperparams or HYPERPARAMS_FILE),
        "iterations": history,
        "env_steps": steps,
        "started": started,
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "build_time_s": build_s,
        "wall_time_s": wall,
        "fps": steps / wall if wall > 0 else None,
        "num_env_runners": int(config.num_env_runners),
        "num_envs_per_env_runner": int(config.num_envs_per_env_runner),
        "git_commit": git_commit(),
        "packages": packages,
        "checkpoint": CHECKPOINT_DIR,
        "policy": POLICY_DIR,
    }
    write_record(os.path.join(out, RUN_FILE), record)
    return {**record, "run_dir": out}


# --------------------------------------------------------------------------- the command
DOC = "Train RLlib PPO on a uavtrack env (Ray: local, or a cluster with --address); writes a run folder."


def main(argv: list[str] | None = None, prog: str = WHAT) -> int:
    """``uavtrack-rllib`` / ``python -m agents.scale.rllib_train``: options :class:`RLlibTrainOptions`.

    Parameters
    ----------
    argv : list of str, optional
        The flags (default ``sys.argv[1:]``).
    prog : str
        The program name in usage and errors.

    Returns
    -------
    int
        0, or 2 for bad input or a missing Ray (one line on stderr).
    """

    opts = parse_options(RLlibTrainOptions, DOC, argv, prog)

    def run() -> int:
        require_module("ray.rllib", prog)
        set_torch_threads()
        summary = train_rllib(opts)
        print(f"run folder: {summary['run_dir']}")
        fps = summary["fps"]
        print(
            f"{summary['env_steps']} env steps in {summary['wall_time_s']:.1f} s"
            + (f" ({fps:.0f} env steps/s)" if fps else "")
        )
        print(f"benchmark it: uavtrack-evaluate --policies rllib={summary['run_dir']} --env-ids {opts.env_id}")
        return 0

    return run_main(prog, run)
