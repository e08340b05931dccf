"""Saving agents and run records: agent.json metadata, atomic agent folders, provenance (git, versions)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
from importlib import metadata
from typing import Any

import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.utils import get_system_info
from stable_baselines3.common.vec_env import VecNormalize

from uavtrack_env import config_of
from uavtrack_env.frontend import action_space

from ..interface.decision import find_decision
from ..interface.residual import find_spec
from ..wrappers import VECNORMALIZE_FILE
from .agentfiles import AGENT_FILE, MODEL_FILE, box_of
from .normstats import save_vec_normalize
from .safeio import write_folder, write_json
from .weights import policy_kwargs_to_json

_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def agent_metadata(
    model: BaseAlgorithm,
    env_id: str,
    algo: str,
    vec_normalize: VecNormalize | None,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """What :func:`agents.files.loading.load_agent` needs beside the zip (agent.json).

    The action bounds are those of ``env_id`` built with ``env_kwargs``, the env the model
    was trained on (a non-default ``phi_max_deg`` changes them).
    """

    box = action_space(config_of(env_id, **(env_kwargs or {})))
    meta = {
        "algo": algo,
        "env_id": env_id,
        "num_timesteps": int(model.num_timesteps),
        "action_space": "unit",
        "action_low": [float(v) for v in box.low],
        "action_high": [float(v) for v in box.high],
        "vecnormalize": vec_normalize is not None,
        "env_kwargs": jsonable(dict(env_kwargs or {})),
    }

    venv = vec_normalize if vec_normalize is not None else getattr(model, "get_env", lambda: None)()
    spec = find_spec(venv)
    if spec is not None:
        meta["residual"] = spec
    decision = find_decision(venv)
    if decision is not None:
        meta["decision"] = decision
    policy = getattr(model, "policy", None)
    if policy is not None:  # the architecture, so that load_agent rebuilds the network from data alone
        aliases = getattr(model, "policy_aliases", {})
        meta["policy"] = next((k for k, v in aliases.items() if v is type(policy)), type(policy).__name__)
        meta["policy_kwargs"] = policy_kwargs_to_json(getattr(model, "policy_kwargs", {}))
        meta["use_sde"] = bool(getattr(model, "use_sde", False))
        obs = box_of(model.observation_space, "agent_metadata: the model's observation space")
        meta["observation_space"] = {
            "shape": [int(n) for n in obs.shape],
            "dtype": str(obs.dtype),
            "low": [float(v) for v in np.ravel(obs.low)],
            "high": [float(v) for v in np.ravel(obs.high)],
        }
    return meta


def save_agent(
    folder: str,
    model: BaseAlgorithm,
    env_id: str,
    algo: str,
    vec_normalize: VecNormalize | None = None,
    env_kwargs: dict[str, Any] | None = None,
) -> str:
    """Save ``model.zip``, ``vecnormalize.json`` (if any) and ``agent.json`` into ``folder``, atomically.

    The three files are written into a temporary folder beside ``folder``, which then
    replaces it (:func:`agents.files.safeio.write_folder`): a reader never sees a half-written agent.
    ``env_kwargs``: the training env's overrides of ``env_id`` (they set the saved action bounds).
    """

    def write(tmp: str) -> None:
        model.save(os.path.join(tmp, MODEL_FILE))
        if vec_normalize is not None:
            save_vec_normalize(vec_normalize, os.path.join(tmp, VECNORMALIZE_FILE))
        meta = agent_metadata(model, env_id, algo, vec_normalize, env_kwargs)
        with open(os.path.join(tmp, AGENT_FILE), "w") as f:
            json.dump(meta, f, indent=2)

    return write_folder(folder, write)


def git_commit(repo: str = _REPO) -> str | None:
    """The commit of the uavtrack checkout ``repo`` (``-dirty`` with uncommitted changes), or None when
    the package is not run from a checkout (an installed wheel: ``repo`` is then site-packages, which
    is not the top of a git work tree even when a venv lies inside some repository)."""
    try:
        top = subprocess.run(
            ["git", "-C", repo, "rev-parse", "--show-toplevel"], capture_output=True, text=True, timeout=10, check=True
        )
        if os.path.realpath(top.stdout.strip()) != os.path.realpath(repo):
            return None
        out = subprocess.run(
            ["git", "-C", repo, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, check=True
        )
        dirty = subprocess.run(
            ["git", "-C", repo, "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


_SYSTEM_KEYS = {
    "OS": "platform",
    "Python": "python",
    "Stable-Baselines3": "stable_baselines3",
    "PyTorch": "torch",
    "GPU Enabled": "gpu_enabled",
    "Numpy": "numpy",
    "Cloudpickle": "cloudpickle",
    "Gymnasium": "gymnasium",
}
"""stable-baselines3's ``get_system_info`` keys -> ours (run.json and summary.json ``packages``)."""


def package_versions() -> dict[str, str]:
    """Python, OS and package versions: stable-baselines3's ``get_system_info`` (OS, Python, SB3, PyTorch,
    GPU, numpy, cloudpickle, Gymnasium) plus the installed versions of the distributions it does not list."""

    info, _ = get_system_info(print_info=False)
    out = {_SYSTEM_KEYS.get(k, k): str(v) for k, v in info.items()}
    for n in ("uavtrack", "scipy", "numba", "rl_zoo3", "sb3_contrib", "pyyaml", "matplotlib"):
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            pass
    return out


def jsonable(x: Any) -> Any:
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: jsonable(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    return repr(x)


# --------------------------------------------------------------------------- callbacks


def write_record(path: str, obj: Any) -> None:
    write_json(path, jsonable(obj))  # atomic: a temporary file beside it, then os.replace
