"""The uavtrack envs in RLlib: registration, a PPO config per env id, a trainer, and a policy adapter.

- :func:`register_envs`: every uavtrack gymnasium id registered with ``ray.tune.registry.register_env``
  under the same id (the list comes from the gymnasium registry).
- :func:`load_rllib_hyperparams`: ``agents/hyperparams/rllib_ppo.yml``, keyed by env id; :func:`build_config`:
  the :class:`~ray.rllib.algorithms.ppo.PPOConfig` (new API stack: RLModule + Learner, torch, seeded).
- :func:`train_rllib` (options :class:`RLlibTrainOptions`; the command ``python -m agents.rllib_train``,
  :func:`main`): a run folder with ``run.json`` (options, hyper-parameters, provenance, fps, per-iteration
  returns), ``checkpoint/`` (RLlib's ``Algorithm.save_to_path``) and ``policy/`` (our safe export:
  ``policy.json`` + ``weights.pt``, a plain tensor state dict).
- :func:`load_rllib_policy` -> :class:`RLlibPolicy`: SB3's ``predict`` protocol on raw observations with
  physical-unit actions, so ``evaluate.py --policies rllib=<run>`` benchmarks an RLlib agent like any other.

What is safe to load
--------------------
An RLlib checkpoint is a tree of pickles (``class_and_ctor_args.pkl``, ``*_state.pkl``): loading one can run
any code. The export in ``policy/`` is data only: ``policy.json`` names the RLModule class (one of
:data:`MODULE_CLASSES`, RLlib's own), the spaces and the model config, from which the RLModule is rebuilt;
``weights.pt`` is read with ``torch.load(weights_only=True)``. A checkpoint without that export is refused
with :class:`~agents.agentfiles.UntrustedFileError` unless ``trust=True`` (which warns, and uses
``RLModule.from_checkpoint``).

Ray is an optional extra (:mod:`agents.rayutil`): this module imports without it, and every function that
needs it raises :class:`~agents.rayutil.MissingExtraError` (one line: how to install it).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .agentfiles import UntrustedFileError
from .rayutil import require_module

HYPERPARAMS_FILE = os.path.join(os.path.dirname(__file__), "hyperparams", "rllib_ppo.yml")
"""The RLlib PPO settings, keyed by env id."""
DEFAULT_ENV_ID = "UAVTrack-Persistent-v0"
WHAT = "uavtrack-rllib"
"""How the missing-extra errors name this feature."""

POLICY_DIR = "policy"
CHECKPOINT_DIR = "checkpoint"
POLICY_FILE = "policy.json"
WEIGHTS_FILE = "weights.pt"
RUN_FILE = "run.json"
RLLIB_CHECKPOINT_FILE = "rllib_checkpoint.json"
POLICY_FORMAT = "uavtrack-rllib-policy/1"
MODULE_SUBDIR = os.path.join("learner_group", "learner", "rl_module", "default_policy")
"""Where an Algorithm checkpoint keeps the RLModule (``RLModule.from_checkpoint`` reads it)."""

MODULE_CLASSES = {
    "ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module.DefaultPPOTorchRLModule": (
        "ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module",
        "DefaultPPOTorchRLModule",
    ),
}
"""The RLModule classes a ``policy.json`` may name (RLlib's own; no other class is imported from a file)."""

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
"""Keys whose value may be given as a Python-literal string (read by :func:`agents.hparams.parse_literal`)."""


# --------------------------------------------------------------------------- envs
def uavtrack_env_ids() -> list[str]:
    """The uavtrack ids of the gymnasium registry (entry point in ``uavtrack_env``), sorted.

    Returns
    -------
    list of str
    """
    import gymnasium as gym

    import uavtrack_env  # noqa: F401  (registers the ids)

    return sorted(k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("uavtrack_env"))


def _check_env_id(env_id: str, who: str = "env_id") -> None:
    ids = uavtrack_env_ids()
    if env_id not in ids:
        raise ValueError(f"{who} = {env_id!r}: not a uavtrack env (one of {ids})")


def make_env(env_id: str, env_config: dict | None = None):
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
    import gymnasium as gym

    import uavtrack_env  # noqa: F401  (a Ray worker process imports the package here)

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
    import functools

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
    from .hparams import load_hyperparams, parse_literal

    path = path or HYPERPARAMS_FILE
    hp = load_hyperparams(env_id, path=path)
    out = {}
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


def build_config(env_id: str, hp: dict[str, Any], num_env_runners: int | None = None, seed: int = 0):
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
    """Options of ``python -m agents.rllib_train`` (every field a flag, its help in ``metadata``)."""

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
    from .runfolder import clear, contents

    out = opts.out or os.path.join("runs", "rllib", f"{opts.env_id}-s{opts.seed}-{time.strftime('%Y%m%d-%H%M%S')}")
    held = contents(out)
    if held and not opts.overwrite:
        shown = ", ".join(held[:5]) + (", ..." if len(held) > 5 else "")
        raise ValueError(f"--out {out} is not empty ({shown}): refused; pass --overwrite to replace it")
    os.makedirs(out, exist_ok=True)
    clear(out)
    return out


def train_rllib(opts: RLlibTrainOptions) -> dict[str, Any]:
    """Train RLlib PPO on ``opts.env_id`` into a run folder (the command ``python -m agents.rllib_train``).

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
    from .rayutil import init_ray
    from .runfolder import replace_dir
    from .saving import _write_json, git_commit, package_versions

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
    _write_json(os.path.join(out, RUN_FILE), record)
    return {**record, "run_dir": out}


def _space_json(space) -> dict:
    return {
        "shape": [int(n) for n in space.shape],
        "dtype": str(space.dtype),
        "low": [float(v) for v in np.ravel(space.low)],
        "high": [float(v) for v in np.ravel(space.high)],
    }


def _space_from_json(d: dict, where: str):
    import gymnasium as gym

    try:
        shape = tuple(int(n) for n in d["shape"])
        dtype = np.dtype(d["dtype"])
        low = np.asarray(d["low"], dtype=dtype).reshape(shape)
        high = np.asarray(d["high"], dtype=dtype).reshape(shape)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: not a Box description (shape, dtype, low, high): {e}") from None
    if dtype.kind != "f":
        raise ValueError(f"{where}: dtype {dtype} must be a float type")
    return gym.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)


def export_policy(
    module,
    folder: str,
    env_id: str,
    normalize_actions: bool,
    clip_actions: bool = False,
    env_kwargs: dict | None = None,
    extra: dict | None = None,
) -> str:
    """Write ``module`` (a trained PPO RLModule) as ``policy.json`` + ``weights.pt`` into ``folder``, atomically.

    ``policy.json`` holds what rebuilds the module with RLlib's own classes (its class, one of
    :data:`MODULE_CLASSES`, ``inference_only``, the model config, the observation and action spaces) and the
    action post-processing of RLlib's env runner (``normalize_actions``, ``clip_actions``); ``weights.pt``
    is ``torch.save(module.state_dict())``, plain tensors. Both go into a temporary folder beside
    ``folder`` which then replaces it (:func:`agents.runfolder.replace_dir`).

    Parameters
    ----------
    module : ray.rllib.core.rl_module.RLModule
        E.g. ``algo.get_module()``.
    folder : str
        The export folder (``<run>/policy``).
    env_id : str
        The id the module acts on.
    normalize_actions, clip_actions : bool
        The Algorithm config's values (``config.normalize_actions``, ``config.clip_actions``).
    env_kwargs : dict, optional
        The training env's overrides (recorded, not applied when loading).
    extra : dict, optional
        More JSON-able entries for ``policy.json``.

    Returns
    -------
    str
        ``folder``.
    """
    import torch

    from .runfolder import replace_dir
    from .saving import _jsonable

    cls = f"{type(module).__module__}.{type(module).__qualname__}"
    if cls not in MODULE_CLASSES:
        raise ValueError(f"export_policy: a {cls} cannot be exported (supported: {', '.join(MODULE_CLASSES)})")
    model_config = module.model_config
    if dataclasses.is_dataclass(model_config):
        model_config = dataclasses.asdict(model_config)
    meta = {
        "format": POLICY_FORMAT,
        "env_id": env_id,
        "env_kwargs": _jsonable(dict(env_kwargs or {})),
        "algo": "PPO",
        "framework": "torch",
        "module_class": cls,
        "inference_only": bool(module.inference_only),
        "model_config": _jsonable(dict(model_config or {})),
        "observation_space": _space_json(module.observation_space),
        "action_space": _space_json(module.action_space),
        "normalize_actions": bool(normalize_actions),
        "clip_actions": bool(clip_actions),
        "ray_version": require_module("ray", WHAT).__version__,
        **_jsonable(dict(extra or {})),
    }
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
    parent, name = os.path.split(os.path.abspath(folder))
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{name}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    try:
        torch.save(state, os.path.join(tmp, WEIGHTS_FILE))
        with open(os.path.join(tmp, POLICY_FILE), "w") as f:
            json.dump(meta, f, indent=2)
        replace_dir(tmp, os.path.join(parent, name))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


# --------------------------------------------------------------------------- the policy adapter
def _resolve(path: str) -> tuple[str | None, str | None]:
    """(our export folder or None, RLlib checkpoint folder or None) for a run, policy or checkpoint folder."""
    path = os.path.abspath(os.fspath(path))
    if not os.path.isdir(path):
        return None, None
    if os.path.isfile(os.path.join(path, POLICY_FILE)):
        return path, None
    ckpt = None
    if os.path.isfile(os.path.join(path, CHECKPOINT_DIR, RLLIB_CHECKPOINT_FILE)):
        ckpt = os.path.join(path, CHECKPOINT_DIR)
    elif os.path.isfile(os.path.join(path, RLLIB_CHECKPOINT_FILE)):
        ckpt = path
    for cand in (os.path.join(path, POLICY_DIR), os.path.join(os.path.dirname(path), POLICY_DIR)):
        if os.path.isfile(os.path.join(cand, POLICY_FILE)) and (cand.startswith(path) or ckpt == path):
            return cand, ckpt
    return None, ckpt


def is_rllib_target(path) -> bool:
    """Whether ``path`` is an RLlib run folder, its ``policy/`` export or an RLlib checkpoint folder
    (``policy/policy.json``, ``policy.json`` or ``rllib_checkpoint.json``); needs no Ray.

    Parameters
    ----------
    path : str

    Returns
    -------
    bool
    """
    if not isinstance(path, str | os.PathLike):
        return False
    export, ckpt = _resolve(path)
    return export is not None or ckpt is not None


class RLlibPolicy:
    """An RLlib PPO RLModule as a policy: SB3's ``predict`` on raw observations, physical-unit actions.

    Attributes ``module`` (the torch RLModule), ``observation_space``, ``action_space`` (the env's box),
    ``normalize_actions``, ``clip_actions``, ``env_id``, ``path``, ``meta``.
    """

    def __init__(self, module, normalize_actions: bool, clip_actions: bool = False, meta=None, path=None):
        self.module = module
        self.module.eval()
        self.observation_space = module.observation_space
        self.action_space = module.action_space
        self.normalize_actions = bool(normalize_actions)
        self.clip_actions = bool(clip_actions)
        self.meta = dict(meta or {})
        self.env_id = self.meta.get("env_id")
        self.path = path

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's predict protocol: ``observation`` (dim,) or (B, dim) raw -> (actions in physical units, state).

        Deterministic: the mean of the Gaussian of ``forward_inference``'s ``action_dist_inputs`` (RLlib's
        ``to_deterministic().sample()``); stochastic: a sample of ``forward_exploration``'s distribution. Then
        the env runner's post-processing (``NormalizeAndClipActions``): with ``normalize_actions``, RLlib's
        ``unsquash_action`` (from [-1, 1] to the box, clipped), else with ``clip_actions`` its
        ``clip_action``. Runs under ``torch.no_grad``.

        Parameters
        ----------
        observation : array_like
        state, episode_start :
            Unused (a feed-forward module); ``state`` is returned unchanged.
        deterministic : bool

        Returns
        -------
        (numpy.ndarray, state)
            float32 actions of shape (2,) or (B, 2).

        Raises
        ------
        ValueError
            A wrong shape or a non-finite observation.
        """
        import torch
        from ray.rllib.core.columns import Columns
        from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action

        obs = np.asarray(observation, dtype=np.float32)
        dim = self.observation_space.shape[0]
        if obs.shape[-1:] != (dim,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape ({dim},) or (batch, {dim}), got {obs.shape}")
        if not np.all(np.isfinite(obs)):
            raise ValueError(f"observation must be finite, got {obs.tolist()}")
        batch = {Columns.OBS: torch.from_numpy(np.ascontiguousarray(obs.reshape(-1, dim)))}
        with torch.no_grad():
            if deterministic:
                out = self.module.forward_inference(batch)
                dist = self.module.get_inference_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
                actions = dist.to_deterministic().sample()
            else:
                out = self.module.forward_exploration(batch)
                dist = self.module.get_exploration_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
                actions = dist.sample()
        a = actions.cpu().numpy()
        if self.normalize_actions:
            a = unsquash_action(a, self.action_space)
        elif self.clip_actions:
            a = clip_action(a, self.action_space)
        return np.asarray(a, dtype=np.float32).reshape(obs.shape[:-1] + (2,)), state

    def __repr__(self):
        return f"RLlibPolicy({type(self.module).__name__}, env_id={self.env_id!r}, path={self.path!r})"


def read_policy_json(folder: str) -> dict:
    """``<folder>/policy.json``, validated (format, module class, spaces); needs no Ray.

    Parameters
    ----------
    folder : str
        A ``policy/`` export.

    Returns
    -------
    dict

    Raises
    ------
    FileNotFoundError, ValueError
        Missing files, or a file that is not our export (naming the path and the entry).
    """
    path = os.path.join(folder, POLICY_FILE)
    for p in (path, os.path.join(folder, WEIGHTS_FILE)):
        if not os.path.isfile(p):
            raise FileNotFoundError(f"RLlib policy {folder}: no {os.path.basename(p)}")
    try:
        with open(path) as f:
            meta = json.load(f)
    except (OSError, ValueError) as e:
        raise ValueError(f"RLlib policy {path}: cannot read it ({e})") from None
    if not isinstance(meta, dict) or meta.get("format") != POLICY_FORMAT:
        raise ValueError(f"RLlib policy {path}: format must be {POLICY_FORMAT!r}, got {meta.get('format')!r}")
    if meta.get("module_class") not in MODULE_CLASSES:
        raise ValueError(
            f"RLlib policy {path}: module_class {meta.get('module_class')!r} is not one of {', '.join(MODULE_CLASSES)}"
        )
    for key in ("observation_space", "action_space", "model_config", "normalize_actions"):
        if key not in meta:
            raise ValueError(f"RLlib policy {path}: no {key!r}")
    if not isinstance(meta["model_config"], dict):
        raise ValueError(f"RLlib policy {path}: model_config must be a JSON object")
    for key in ("observation_space", "action_space"):
        _space_from_json(meta[key], f"RLlib policy {path}: {key}")
    return meta


def _load_export(folder: str) -> RLlibPolicy:
    import importlib

    import torch

    require_module("ray.rllib", WHAT)
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    meta = read_policy_json(folder)
    mod_name, cls_name = MODULE_CLASSES[meta["module_class"]]
    cls = getattr(importlib.import_module(mod_name), cls_name)
    where = f"RLlib policy {folder}"
    spec = RLModuleSpec(
        module_class=cls,
        observation_space=_space_from_json(meta["observation_space"], where),
        action_space=_space_from_json(meta["action_space"], where),
        inference_only=bool(meta.get("inference_only", False)),
        model_config=dict(meta["model_config"]),
    )
    module = spec.build()
    weights = os.path.join(folder, WEIGHTS_FILE)
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001  (torch raises many types on a bad or non-weights file)
        raise ValueError(f"{where}: {WEIGHTS_FILE} is not a tensor state dict ({type(e).__name__}: {e})") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{where}: {WEIGHTS_FILE} is not a state dict of tensors")
    try:
        module.load_state_dict(state, strict=True)
    except RuntimeError as e:
        raise ValueError(f"{where}: the weights do not fit the module policy.json describes ({e})") from None
    return RLlibPolicy(module, meta["normalize_actions"], meta.get("clip_actions", False), meta, folder)


def _checkpoint_action_settings(ckpt: str) -> tuple[bool, bool]:
    """(normalize_actions, clip_actions) of the Algorithm config pickled in a checkpoint (trusted only)."""
    import pickle

    path = os.path.join(ckpt, "class_and_ctor_args.pkl")
    try:
        with open(path, "rb") as f:
            ctor = pickle.load(f)  # noqa: S301  (trust=True: the caller vouched for the checkpoint)
        args, kwargs = ctor["ctor_args_and_kwargs"]
        config = kwargs.get("config", args[0] if args else None)  # an AlgorithmConfig's to_dict()
        get = config.get if isinstance(config, dict) else lambda k: getattr(config, k)
        return bool(get("normalize_actions")), bool(get("clip_actions"))
    except Exception as e:  # noqa: BLE001
        raise ValueError(f"RLlib checkpoint {ckpt}: cannot read the Algorithm config from {path} ({e})") from None


def load_rllib_policy(path: str, trust: bool = False) -> RLlibPolicy:
    """An RLlib policy from a run folder of :func:`train_rllib`, its ``policy/`` export or its ``checkpoint/``.

    Safe by default: the RLModule is rebuilt from ``policy.json`` with RLlib's class and catalog and the
    weights are read with ``torch.load(weights_only=True)``; nothing is unpickled. A checkpoint without our
    export (RLlib's pickles can run code) is refused unless ``trust=True``, which warns and loads the
    module with ``RLModule.from_checkpoint`` (and the action settings from the pickled Algorithm config).

    Parameters
    ----------
    path : str
    trust : bool

    Returns
    -------
    RLlibPolicy

    Raises
    ------
    UntrustedFileError
        A bare RLlib checkpoint without ``trust``.
    FileNotFoundError, ValueError
        No RLlib run, export or checkpoint at ``path``, or a corrupt one (naming the path).
    MissingExtraError
        Ray is not installed.
    """
    export, ckpt = _resolve(path)
    if export is not None:
        return _load_export(export)
    if ckpt is None:
        raise FileNotFoundError(
            f"no RLlib policy at {path}: expected a run folder of uavtrack-rllib ({POLICY_DIR}/{POLICY_FILE}), "
            f"its {POLICY_DIR}/ or an RLlib checkpoint ({RLLIB_CHECKPOINT_FILE})"
        )
    if not trust:
        raise UntrustedFileError(
            f"RLlib checkpoint {ckpt} has no {POLICY_DIR}/{POLICY_FILE} export and its pickles can run code when "
            "loaded: refused; load it with trust=True only if you made it or trust its origin"
        )
    rl_module = require_module("ray.rllib.core.rl_module.rl_module", WHAT)
    module_dir = os.path.join(ckpt, MODULE_SUBDIR)
    if not os.path.isdir(module_dir):
        raise FileNotFoundError(f"RLlib checkpoint {ckpt}: no RLModule at {MODULE_SUBDIR}")
    warnings.warn(f"loading the RLlib checkpoint {ckpt} (trust=True): its pickles can run code", stacklevel=2)
    module = rl_module.RLModule.from_checkpoint(module_dir)
    normalize, clip = _checkpoint_action_settings(ckpt)
    return RLlibPolicy(module, normalize, clip, {"checkpoint": ckpt}, ckpt)


def check_rllib_target(path: str) -> None:
    """What the harness checks before a run: an RLlib target with a readable export (needs no Ray).

    Parameters
    ----------
    path : str

    Raises
    ------
    UntrustedFileError, FileNotFoundError, ValueError
        As :func:`load_rllib_policy` would, naming the path.
    """
    export, ckpt = _resolve(path)
    if export is not None:
        read_policy_json(export)
        return
    if ckpt is not None:
        raise UntrustedFileError(
            f"RLlib checkpoint {ckpt} has no {POLICY_DIR}/{POLICY_FILE} export and its pickles can run code when "
            "loaded: refused (the harness loads only the safe export; re-export it from a run you trust)"
        )
    raise FileNotFoundError(f"no RLlib policy at {path}")


def rllib_origin(path: str) -> dict[str, Any]:
    """Where an RLlib policy came from, for the benchmark's provenance (``summary.json``); needs no Ray.

    Parameters
    ----------
    path : str
        An RLlib run, policy export or checkpoint folder (:func:`is_rllib_target`).

    Returns
    -------
    dict
        ``kind`` ``"rllib-agent"``, ``path``, ``policy`` (policy.json), ``files`` (sha256 of policy.json and
        weights.pt) and ``run`` (git commit, seed, hyper-parameters, env steps, packages of its run.json).
    """
    from .results import sha256

    export, ckpt = _resolve(path)
    if export is None:
        return {"kind": "rllib-checkpoint", "path": os.path.abspath(ckpt or path)}
    meta = read_policy_json(export)
    out: dict[str, Any] = {
        "kind": "rllib-agent",
        "path": os.path.abspath(path),
        "policy": meta,
        "files": {f: sha256(os.path.join(export, f)) for f in (POLICY_FILE, WEIGHTS_FILE)},
    }
    run_json = os.path.join(os.path.dirname(export), RUN_FILE)
    if os.path.isfile(run_json):
        with open(run_json) as f:
            run = json.load(f)
        out["run"] = {k: run[k] for k in ("git_commit", "hyperparams", "env_steps", "packages") if k in run}
        out["run"]["seed"] = (run.get("options") or {}).get("seed")
        out["run"]["path"] = os.path.abspath(run_json)
    return out


# --------------------------------------------------------------------------- the command
DOC = "Train RLlib PPO on a uavtrack env (Ray: local, or a cluster with --address); writes a run folder."


def main(argv=None, prog: str = WHAT) -> int:
    """``uavtrack-rllib`` / ``python -m agents.rllib_train``: options :class:`RLlibTrainOptions`.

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
    from .cli import parse_options, run_main, set_torch_threads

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
        print(f"benchmark it: python evaluate.py --policies rllib={summary['run_dir']} --env-ids {opts.env_id}")
        return 0

    return run_main(prog, run)
