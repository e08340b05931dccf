"""VecNormalize statistics as data: ``vecnormalize.json`` written and read without pickle.

Old ``vecnormalize.pkl`` files load only with ``trust=True`` (see :mod:`agents.files.loading`);
:func:`convert_stats` turns one into JSON once.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import pickle
import warnings
from typing import Any

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from ..wrappers import VECNORMALIZE_FILE, VECNORMALIZE_PICKLE
from .agentfiles import STATS_FORMAT, box_from_json, box_json, is_number, pickle_refusal
from .safeio import read_json

MAX_ABS_MEAN = 1e9
"""Largest magnitude of a mean in ``vecnormalize.json`` (observations and returns are below 1e6)."""
MAX_VAR = 1e18
"""Largest variance in ``vecnormalize.json``."""
MAX_CLIP = 1e6
"""Largest ``clip_obs`` / ``clip_reward`` (SB3's default is 10)."""
MAX_COUNT = 1e15
"""Largest sample count of the statistics (a billion env-steps is 1e9)."""


def save_vec_normalize(vec_normalize: VecNormalize, path: str) -> str:
    """Write VecNormalize's statistics and settings to ``path`` as JSON (exact: floats round-trip)."""
    obs_rms, ret_rms = vec_normalize.obs_rms, vec_normalize.ret_rms
    if isinstance(obs_rms, dict):
        raise ValueError("save_vec_normalize: dict observation spaces are not supported")
    data = {
        "format": STATS_FORMAT,
        "norm_obs": bool(vec_normalize.norm_obs),
        "norm_reward": bool(vec_normalize.norm_reward),
        "clip_obs": float(vec_normalize.clip_obs),
        "clip_reward": float(vec_normalize.clip_reward),
        "gamma": float(vec_normalize.gamma),
        "epsilon": float(vec_normalize.epsilon),
        "obs_rms": {
            "mean": [float(v) for v in np.ravel(obs_rms.mean)],
            "var": [float(v) for v in np.ravel(obs_rms.var)],
            "count": float(obs_rms.count),
        },
        "ret_rms": {"mean": float(ret_rms.mean), "var": float(ret_rms.var), "count": float(ret_rms.count)},
        "observation_space": box_json(vec_normalize.observation_space),
    }
    with open(path, "w") as f:
        json.dump(data, f, indent=1)
    return path


def read_vec_normalize(path: str) -> dict[str, Any]:
    """The validated contents of a ``vecnormalize.json`` file (ValueError naming ``path`` otherwise)."""
    d = read_json(path, "corrupt normalisation statistics")

    def bad(what: str) -> ValueError:
        return ValueError(f"corrupt normalisation statistics {path}: {what}")

    if not isinstance(d, dict) or d.get("format") != STATS_FORMAT:
        raise bad(f"not a {STATS_FORMAT} JSON object")
    for k in ("norm_obs", "norm_reward"):
        if not isinstance(d.get(k), bool):
            raise bad(f"{k} must be true/false")
    for k, lo in (("clip_obs", 0.0), ("clip_reward", 0.0), ("epsilon", 0.0)):
        if not is_number(d.get(k)) or not d[k] > lo:
            raise bad(f"{k} = {d.get(k)!r} must be a number > {lo}")
    if not is_number(d.get("gamma")) or not 0.0 <= d["gamma"] <= 1.0:
        raise bad(f"gamma = {d.get('gamma')!r} must be in [0, 1]")
    space = box_from_json(d.get("observation_space") or {}, f"corrupt normalisation statistics {path}")
    n = int(np.prod(space.shape))
    o, r = d.get("obs_rms"), d.get("ret_rms")
    if not isinstance(o, dict) or not isinstance(r, dict):
        raise bad("obs_rms and ret_rms must be JSON objects")
    for name, v in (("obs_rms.mean", o.get("mean")), ("obs_rms.var", o.get("var"))):
        if not isinstance(v, list) or len(v) != n or not all(is_number(x) and math.isfinite(x) for x in v):
            raise bad(f"{name} must be a list of {n} finite numbers")
    if any(x < 0 for x in o["var"]) or not is_number(r.get("var")) or r["var"] < 0:
        raise bad("variances must be >= 0")
    for name, v in (("obs_rms.count", o.get("count")), ("ret_rms.count", r.get("count"))):
        if not is_number(v) or not v > 0:
            raise bad(f"{name} = {v!r} must be a number > 0")
    if not is_number(r.get("mean")) or not all(math.isfinite(x) for x in (r["mean"], r["var"])):
        raise bad("ret_rms.mean and ret_rms.var must be finite numbers")
    # sane magnitudes (finite is not enough: 1e300 overflows float32 in the network's input)
    for name, v, lo, hi in (
        ("obs_rms.mean", max(map(abs, o["mean"]), default=0.0), 0.0, MAX_ABS_MEAN),
        ("obs_rms.var", max(o["var"], default=1.0), 0.0, MAX_VAR),
        ("ret_rms.mean", abs(r["mean"]), 0.0, MAX_ABS_MEAN),
        ("ret_rms.var", r["var"], 0.0, MAX_VAR),
        ("clip_obs", d["clip_obs"], 0.0, MAX_CLIP),
        ("clip_reward", d["clip_reward"], 0.0, MAX_CLIP),
        ("epsilon", d["epsilon"], 0.0, 1.0),
        ("obs_rms.count", o["count"], 0.0, MAX_COUNT),
        ("ret_rms.count", r["count"], 0.0, MAX_COUNT),
    ):
        if not lo <= v <= hi:
            raise bad(f"{name} = {v!r} is outside the sane range [{lo}, {hi:g}]")
    if not all(x > 0 for x in o["var"]):
        raise bad("obs_rms.var must be > 0 for every entry")
    d["observation_space"] = space
    return d


def load_vec_normalize(path: str, venv: VecEnv | None = None, trust: bool = False) -> VecNormalize:
    """A VecNormalize with the statistics of ``path`` (``vecnormalize.json``; a pickle only with ``trust``).

    ``venv``: the vector env to wrap (None: a detached wrapper, enough for ``normalize_obs``;
    ``set_venv`` attaches one later, as after ``VecNormalize.load``). ``training`` is False.
    """

    if path.endswith(".pkl") or not path.endswith(".json"):
        if not trust:
            raise pickle_refusal(path)
        warnings.warn(f"unpickling {path} (trust=True): it can run code", stacklevel=2)
        try:
            with open(path, "rb") as f:
                vn = pickle.load(f)
        except Exception as e:  # noqa: BLE001  (unpickling raises anything)
            raise ValueError(f"corrupt normalisation statistics {path}: {type(e).__name__}: {e}") from e
        if not isinstance(vn, VecNormalize):
            raise ValueError(f"corrupt normalisation statistics {path}: not a VecNormalize object")
        vn.training = False
        if venv is not None:
            vn.set_venv(venv)
        return vn
    d = read_vec_normalize(path)
    space = d["observation_space"]
    obs_rms = RunningMeanStd(shape=space.shape)
    obs_rms.mean = np.asarray(d["obs_rms"]["mean"], dtype=np.float64).reshape(space.shape)
    obs_rms.var = np.asarray(d["obs_rms"]["var"], dtype=np.float64).reshape(space.shape)
    obs_rms.count = float(d["obs_rms"]["count"])
    ret_rms = RunningMeanStd(shape=())
    ret_rms.mean = np.asarray(d["ret_rms"]["mean"], dtype=np.float64)  # 0-d, as RunningMeanStd(shape=()) holds it
    ret_rms.var = np.asarray(d["ret_rms"]["var"], dtype=np.float64)
    ret_rms.count = float(d["ret_rms"]["count"])
    vn = VecNormalize.__new__(VecNormalize)
    # the attributes VecNormalize.load restores from its pickle (VecNormalize.__getstate__), as data
    vn.__setstate__(
        {
            "num_envs": 1,
            "observation_space": space,
            "action_space": None,
            "render_mode": None,
            "metadata": {},
            "norm_obs": d["norm_obs"],
            "norm_obs_keys": None,
            "obs_rms": obs_rms,
            "ret_rms": ret_rms,
            "clip_obs": float(d["clip_obs"]),
            "clip_reward": float(d["clip_reward"]),
            "gamma": float(d["gamma"]),
            "epsilon": float(d["epsilon"]),
            "training": False,
            "norm_reward": d["norm_reward"],
            "old_reward": np.array([]),
        }
    )
    if venv is not None:
        vn.action_space = venv.action_space
        vn.set_venv(venv)
    else:  # what set_venv derives, so that the detached wrapper also saves (VecNormalize.save) as SB3's does
        vn.class_attributes = dict(inspect.getmembers(VecNormalize))
        vn.returns = np.zeros(1)
    return vn


def convert_stats(folder: str, remove_pickle: bool = False) -> str:
    """Convert a folder's ``vecnormalize.pkl`` to ``vecnormalize.json`` (unpickles it: trusted input only).

    Returns the path written. The actions of the agent are unchanged (the JSON holds the
    same float64 statistics). ``remove_pickle`` deletes the pickle afterwards.
    """
    src = os.path.join(folder, VECNORMALIZE_PICKLE)
    if not os.path.isfile(src):
        raise FileNotFoundError(f"no {VECNORMALIZE_PICKLE} in {folder}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        vn = load_vec_normalize(src, trust=True)
    dest = save_vec_normalize(vn, os.path.join(folder, VECNORMALIZE_FILE))
    if remove_pickle:
        os.remove(src)
    return dest
