"""An agent folder's files: names, ``agent.json`` validation, which files make an agent, Box <-> JSON.

See :mod:`agents.files.loading` for what is safe to load.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any, TypeGuard

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from stable_baselines3 import PPO, SAC

from ..interface.decision import check_decision
from ..wrappers import VECNORMALIZE_FILE, VECNORMALIZE_PICKLE
from .safeio import check_env_id, check_regular, check_shape, read_json

if TYPE_CHECKING:
    from sb3_contrib import RecurrentPPO

AGENT_FILE = "agent.json"
MODEL_FILE = "model.zip"
STATS_FORMAT = "uavtrack-vecnormalize-1"
"""The ``format`` tag of a ``vecnormalize.json`` file."""
ALGOS = ("ppo", "sac", "ppo_lstm")
"""The algorithms an agent folder may hold (``ppo_lstm``: sb3-contrib's RecurrentPPO, rl-zoo3's name)."""
POLICIES_OF = {"ppo": ("MlpPolicy",), "sac": ("MlpPolicy",), "ppo_lstm": ("MlpLstmPolicy",)}
"""The networks each algorithm's agents load without trust (rebuilt from agent.json)."""


def algo_class(name: str) -> type[PPO] | type[SAC] | type[RecurrentPPO]:
    """The SB3 (or sb3-contrib) class of algorithm ``name`` (:data:`ALGOS`), imported now."""
    if name == "ppo_lstm":
        from sb3_contrib import RecurrentPPO  # lazy: sb3-contrib, for recurrent agents only

        return RecurrentPPO

    if name not in ("ppo", "sac"):
        raise ValueError(f"algo = {name!r} must be one of {ALGOS}")
    classes: dict[str, type[PPO] | type[SAC]] = {"ppo": PPO, "sac": SAC}
    return classes[name]


NN_NAMES = frozenset({"ReLU", "Tanh", "ELU", "GELU", "LeakyReLU", "SiLU", "Sigmoid"})
"""``"nn.<name>"`` values ``policy_kwargs`` in agent.json may hold (torch activation classes)."""


class UntrustedFileError(ValueError):
    """An agent file that could run code when loaded (a pickle), refused without ``trust=True``."""


def pickle_refusal(path: str) -> UntrustedFileError:
    return UntrustedFileError(
        f"{path} is a pickle, which can run arbitrary code when loaded; refused. If you made it or trust "
        f"its origin, convert it once with `python -m agents.files.loading convert {os.path.dirname(path) or '.'}` "
        f"(writes {VECNORMALIZE_FILE}) or pass trust=True to load_agent"
    )


# --------------------------------------------------------------------------- agent.json
def _check_meta(meta, meta_path: str) -> dict:
    """Validate the fields of agent.json that loading relies on; ValueError naming the file."""
    if not isinstance(meta, dict):
        raise ValueError(f"corrupt agent metadata {meta_path}: not a JSON object")

    def bad(what: str) -> ValueError:
        return ValueError(f"corrupt agent metadata {meta_path}: {what}")

    if "env_id" in meta:  # before anything is made: gym.make imports the module an id names ("pkg.mod:Id")
        check_env_id(meta["env_id"], f"corrupt agent metadata {meta_path}")
    if "algo" in meta and meta["algo"] not in ALGOS:
        raise bad(f"algo = {meta['algo']!r} is not one of {ALGOS}")
    if "vecnormalize" in meta and not isinstance(meta["vecnormalize"], bool):
        raise bad(f"vecnormalize = {meta['vecnormalize']!r} is not true/false")
    if "env_kwargs" in meta and not isinstance(meta["env_kwargs"], dict):
        raise bad("env_kwargs is not a JSON object")
    if ("action_low" in meta) != ("action_high" in meta):
        raise bad("action_low and action_high must be given together")
    if "action_low" in meta:
        lo, hi = meta["action_low"], meta["action_high"]
        for name, v in (("action_low", lo), ("action_high", hi)):
            if not isinstance(v, list) or not all(is_number(x) and math.isfinite(x) for x in v):
                raise bad(f"{name} = {v!r} is not a list of finite numbers")
        if len(lo) != len(hi) or len(lo) != 2:
            raise bad(f"action_low/action_high have lengths {len(lo)}/{len(hi)}; the action has 2 entries")
        if not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise bad(f"action_low {lo} must lie below action_high {hi}")
    if "decision" in meta:
        try:
            meta["decision"] = check_decision(meta["decision"], "decision")
        except ValueError as e:
            raise bad(str(e)) from None
    if "num_timesteps" in meta and not (isinstance(meta["num_timesteps"], int) and meta["num_timesteps"] >= 0):
        raise bad(f"num_timesteps = {meta['num_timesteps']!r} is not a non-negative integer")
    return meta


def is_number(x: object) -> TypeGuard[int | float]:
    return isinstance(x, int | float) and not isinstance(x, bool)


def resolve_agent_files(path: str, trust: bool = False) -> tuple[str, str | None, dict]:
    """(model zip, statistics file or None, agent.json contents) for a saved agent.

    Raises FileNotFoundError naming ``path`` when there is no model there (or the
    statistics agent.json promises are missing), ValueError for a corrupt agent.json and
    :class:`UntrustedFileError` when the only statistics are a pickle and ``trust`` is False.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        folder = path
        zips = [f for f in sorted(os.listdir(path)) if f.endswith(".zip")]
        if MODEL_FILE in zips:
            model_zip = os.path.join(path, MODEL_FILE)
        elif len(zips) == 1:
            model_zip = os.path.join(path, zips[0])
        elif "best_model.zip" in zips:
            model_zip = os.path.join(path, "best_model.zip")
        else:
            raise FileNotFoundError(
                f"no agent at {path}: expected {MODEL_FILE} in the folder (found {zips or 'none'}), "
                "or an RLlib run folder of uavtrack-rllib (policy/policy.json)"
            )
    else:
        if not os.path.exists(path) and os.path.exists(path + ".zip"):
            path = path + ".zip"
        if not os.path.exists(path):
            raise FileNotFoundError(f"no agent at {path}: the file or folder does not exist")
        model_zip, folder = path, os.path.dirname(os.path.abspath(path))
    # every file of the agent: a regular file inside its folder (no device, no link out), bounded reads
    check_regular(model_zip, folder, "model file")
    meta = {}
    meta_path = os.path.join(folder, AGENT_FILE)
    if os.path.lexists(meta_path):
        check_regular(meta_path, folder, "agent metadata")
        meta = read_json(meta_path, "corrupt agent metadata")
        _check_meta(meta, meta_path)
    stem = os.path.splitext(os.path.basename(model_zip))[0]
    dirs = [folder, os.path.join(folder, stem)]  # the rl-zoo3 layout: <stem>/vecnormalize.pkl
    if meta.get("env_id"):
        dirs.append(os.path.join(folder, meta["env_id"]))
    stats = next(
        (os.path.join(d, VECNORMALIZE_FILE) for d in dirs if os.path.isfile(os.path.join(d, VECNORMALIZE_FILE))), None
    )
    if stats is None:
        pickled = next(
            (
                os.path.join(d, VECNORMALIZE_PICKLE)
                for d in dirs
                if os.path.isfile(os.path.join(d, VECNORMALIZE_PICKLE))
            ),
            None,
        )
        if pickled is not None:
            if not trust:
                raise pickle_refusal(pickled)
            stats = pickled
    if stats is not None:
        check_regular(stats, folder, "normalisation statistics")
    if meta.get("vecnormalize") and stats is None:
        raise FileNotFoundError(
            f"agent {model_zip} was trained with VecNormalize but {os.path.join(folder, VECNORMALIZE_FILE)} is missing"
        )
    return model_zip, stats, meta


def check_observation(observation: npt.ArrayLike, dim: int) -> np.ndarray:
    """``observation`` (dim,) or (batch, dim) as float32, for a saved agent's ``predict``; ValueError on
    another shape or a NaN/inf entry."""
    raw = np.asarray(observation)
    if raw.dtype.kind not in "iuf":  # no strings (numpy would parse "1.5"), bools, objects or complex numbers
        raise ValueError(f"observation must be real numbers, got dtype {raw.dtype}")
    with np.errstate(over="ignore"):
        obs = raw.astype(np.float32)  # finite float64 entries beyond float32's range become inf: refused below
    if obs.shape[-1:] != (dim,) or obs.ndim not in (1, 2):
        raise ValueError(f"observation must have shape ({dim},) or (batch, {dim}), got {obs.shape}")
    if not np.all(np.isfinite(obs)):
        bad = np.argwhere(~np.isfinite(obs))[:3].tolist()
        raise ValueError(f"observation must be finite (and within float32's range), non-finite at {bad}")
    return obs


def box_of(space: spaces.Space, where: str) -> spaces.Box:
    """``space`` if it is a Box (every uavtrack agent observes and acts on Boxes); ValueError naming ``where``."""
    if not isinstance(space, spaces.Box):
        raise ValueError(f"{where}: a {type(space).__name__} space, not a Box")
    return space


def box_json(box: spaces.Box) -> dict[str, Any]:
    return {
        "shape": [int(n) for n in box.shape],
        "dtype": str(box.dtype),
        "low": [float(v) for v in np.ravel(box.low)],
        "high": [float(v) for v in np.ravel(box.high)],
    }


def box_from_json(d: Any, where: str) -> spaces.Box:
    try:
        shape = check_shape(d["shape"], where)
        dtype = np.dtype(d.get("dtype", "float32"))
        if dtype.kind != "f":
            raise ValueError(f"dtype {dtype} is not a float type")
        low = np.asarray(d["low"], dtype=np.float64).reshape(shape)
        high = np.asarray(d["high"], dtype=np.float64).reshape(shape)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: not a Box description ({type(e).__name__}: {e})") from None
    return spaces.Box(low.astype(dtype), high.astype(dtype), shape=shape, dtype=dtype)


def run_of_checkpoint(path: str) -> str | None:
    """The run folder an agent folder (``<run>/final``, ``<run>/checkpoints/step_<n>``, ...) belongs
    to: the folder above it holding a ``run.json``, or None."""
    folder = path if os.path.isdir(path) else os.path.dirname(os.path.abspath(path))
    up = os.path.dirname(os.path.abspath(folder))
    if os.path.basename(up) == "checkpoints":
        up = os.path.dirname(up)
    return up if os.path.isfile(os.path.join(up, "run.json")) else None
