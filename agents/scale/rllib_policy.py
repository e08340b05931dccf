"""RLlib policies in the harness: the safe export of a trained RLModule and the adapter that loads it.

:func:`export_policy` writes ``policy.json`` (the RLModule's class, one of :data:`MODULE_CLASSES`, its model
config and spaces, RLlib's action post-processing) and ``weights.pt`` (a plain tensor state dict).
:func:`load_rllib_policy` -> :class:`RLlibPolicy`, SB3's ``predict`` protocol on raw observations with
physical-unit actions, from a run folder of :func:`agents.scale.rllib.train_rllib`, its ``policy/`` or its
``checkpoint/``; :func:`is_rllib_target` and :func:`check_rllib_target` let the harness recognise and check
such folders up front without Ray. The harness reaches them through the loader registry
(:mod:`agents.files.loaders`; this module registers the ``rllib`` loader when imported).

What is safe to load
--------------------
An RLlib checkpoint is a tree of pickles (``class_and_ctor_args.pkl``, ``*_state.pkl``): loading one can run
any code. The export is data only: the RLModule is rebuilt from ``policy.json`` with RLlib's own class and
catalog, and ``weights.pt`` is read with ``torch.load(weights_only=True)``. A checkpoint without that export
is refused with :class:`~agents.files.agentfiles.UntrustedFileError` unless ``trust=True`` (which warns, and uses
``RLModule.from_checkpoint``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import os
import pickle
import warnings
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt
import torch

from ..files.agentfiles import UntrustedFileError, box_json, check_observation
from ..files.loaders import Loader, register_loader
from ..files.safeio import MAX_ZIP_ENTRY_BYTES, check_env_id, check_regular, check_shape, read_json, write_folder
from ..files.saving import jsonable
from ..rayutil import require_module

if TYPE_CHECKING:
    from ray.rllib.core.rl_module import RLModule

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


def _space_from_json(d: dict, where: str):
    try:
        shape = check_shape(d["shape"], where)  # bounded before anything of that shape is allocated
        dtype = np.dtype(d["dtype"])
        low = np.asarray(d["low"], dtype=dtype).reshape(shape)
        high = np.asarray(d["high"], dtype=dtype).reshape(shape)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: not a Box description (shape, dtype, low, high): {e}") from None
    if dtype.kind != "f":
        raise ValueError(f"{where}: dtype {dtype} must be a float type")
    return gym.spaces.Box(low=low, high=high, shape=shape, dtype=dtype)


def export_policy(
    module: RLModule,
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
    ``folder`` which then replaces it (:func:`agents.files.safeio.write_folder`).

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

    cls = f"{type(module).__module__}.{type(module).__qualname__}"
    if cls not in MODULE_CLASSES:
        raise ValueError(f"export_policy: a {cls} cannot be exported (supported: {', '.join(MODULE_CLASSES)})")
    model_config = module.model_config
    if dataclasses.is_dataclass(model_config) and not isinstance(model_config, type):  # (an instance)
        model_config = dataclasses.asdict(model_config)
    meta = {
        "format": POLICY_FORMAT,
        "env_id": env_id,
        "env_kwargs": jsonable(dict(env_kwargs or {})),
        "algo": "PPO",
        "framework": "torch",
        "module_class": cls,
        "inference_only": bool(module.inference_only),
        "model_config": jsonable(dict(model_config or {})),
        "observation_space": box_json(module.observation_space),
        "action_space": box_json(module.action_space),
        "normalize_actions": bool(normalize_actions),
        "clip_actions": bool(clip_actions),
        "ray_version": require_module("ray", WHAT).__version__,
        **jsonable(dict(extra or {})),
    }
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}

    def write(tmp: str) -> None:
        torch.save(state, os.path.join(tmp, WEIGHTS_FILE))
        with open(os.path.join(tmp, POLICY_FILE), "w") as f:
            json.dump(meta, f, indent=2)

    return write_folder(folder, write)


# --------------------------------------------------------------------------- the policy adapter
def _resolve(path: str | os.PathLike[str]) -> tuple[str | None, str | None]:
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


def is_rllib_target(path: object) -> bool:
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

    def __init__(
        self,
        module: RLModule,
        normalize_actions: bool,
        clip_actions: bool = False,
        meta: dict[str, Any] | None = None,
        path: str | None = None,
    ) -> None:
        self.module = module
        self.module.eval()
        self.observation_space = module.observation_space
        self.action_space = module.action_space
        self.normalize_actions = bool(normalize_actions)
        self.clip_actions = bool(clip_actions)
        self.meta = dict(meta or {})
        self.env_id = self.meta.get("env_id")
        self.path = path

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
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
        from ray.rllib.core.columns import Columns  # lazy: ray is an optional extra
        from ray.rllib.utils.spaces.space_utils import clip_action, unsquash_action  # lazy: ray is an optional extra

        dim = self.observation_space.shape[0]
        obs = check_observation(observation, dim)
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

    def __repr__(self) -> str:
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
        if not os.path.lexists(p):
            raise FileNotFoundError(f"RLlib policy {folder}: no {os.path.basename(p)}")

    for p in (path, os.path.join(folder, WEIGHTS_FILE)):  # regular files inside the folder (no device, no link out)
        check_regular(p, folder, "RLlib policy file")
    meta = read_json(path, "RLlib policy")
    if meta.get("env_id") is not None:
        check_env_id(meta["env_id"], f"RLlib policy {path}")
    if meta.get("format") != POLICY_FORMAT:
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
    require_module("ray.rllib", f"the RLlib policy {folder}")
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec  # lazy: ray is an optional extra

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

    if os.path.getsize(weights) > MAX_ZIP_ENTRY_BYTES:
        raise ValueError(f"{where}: {weights} is larger than {MAX_ZIP_ENTRY_BYTES:,} bytes; refused")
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
            "loaded: refused; in Python, agents.scale.rllib_policy.load_rllib_policy(path, trust=True) loads it, "
            "only if you made "
            "it or trust its origin"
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


def _sha256(path: str) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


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
    export, ckpt = _resolve(path)
    if export is None:
        return {"kind": "rllib-checkpoint", "path": os.path.abspath(ckpt or path)}
    meta = read_policy_json(export)
    out: dict[str, Any] = {
        "kind": "rllib-agent",
        "path": os.path.abspath(path),
        "policy": meta,
        "files": {f: _sha256(os.path.join(export, f)) for f in (POLICY_FILE, WEIGHTS_FILE)},
    }
    run_json = os.path.join(os.path.dirname(export), RUN_FILE)
    if os.path.isfile(run_json):
        run = read_json(run_json, "RLlib run")
        out["run"] = {k: run[k] for k in ("git_commit", "hyperparams", "env_steps", "packages") if k in run}
        out["run"]["seed"] = (run.get("options") or {}).get("seed")
        out["run"]["path"] = os.path.abspath(run_json)
    return out


register_loader(
    Loader(kind="rllib", claims=is_rllib_target, load=load_rllib_policy, check=check_rllib_target, origin=rllib_origin)
)
