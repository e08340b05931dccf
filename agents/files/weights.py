"""The network of a saved agent, rebuilt without unpickling: weights only from the zip, the
architecture from ``agent.json`` (or the zip's plain-JSON entries).
"""

from __future__ import annotations

import json
import math
import zipfile
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.save_util import load_from_zip_file, recursive_getattr
from stable_baselines3.sac.policies import SACPolicy
from torch import nn

from ..interface.asymmetric import ASYMMETRIC_OF, N_TRUTH, policy_class
from ..interface.decision import check_decision
from .agentfiles import AGENT_FILE, ALGOS, NN_NAMES, POLICIES_OF, algo_class, box_from_json, is_number
from .safeio import MAX_JSON_DEPTH, MAX_SPACE_SIZE, MAX_ZIP_ENTRY_BYTES, check_shape, json_depth


def check_zip(model_zip: str) -> None:
    """ValueError naming ``model_zip`` unless every entry is at most :data:`~agents.files.safeio.MAX_ZIP_ENTRY_BYTES`
    once decompressed (a zip bomb is refused before anything is inflated)."""
    try:
        with zipfile.ZipFile(model_zip) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError) as e:
        raise ValueError(f"corrupt model file {model_zip}: {type(e).__name__}: {e}") from None
    if len(infos) > 64:
        raise ValueError(f"corrupt model file {model_zip}: {len(infos)} entries; an SB3 zip has a handful")
    for info in infos:
        if info.file_size > MAX_ZIP_ENTRY_BYTES:
            raise ValueError(
                f"corrupt model file {model_zip}: entry {info.filename!r} inflates to {info.file_size:,} bytes "
                f"(at most {MAX_ZIP_ENTRY_BYTES:,}); refused"
            )


def zip_data(model_zip: str) -> dict[str, Any]:
    """The plain-JSON entries of an SB3 zip's ``data`` (cloudpickled entries are dropped, never decoded)."""
    check_zip(model_zip)
    try:
        with zipfile.ZipFile(model_zip) as z:
            if "data" not in z.namelist():
                return {}
            text = z.read("data")
            if json_depth(text) > MAX_JSON_DEPTH:
                raise ValueError(f"its data entry is nested deeper than {MAX_JSON_DEPTH} levels")
            raw = json.loads(text.decode())
    except (zipfile.BadZipFile, OSError, ValueError, UnicodeDecodeError, KeyError, RecursionError) as e:
        raise ValueError(f"corrupt model file {model_zip}: {type(e).__name__}: {e}") from None
    if not isinstance(raw, dict):
        raise ValueError(f"corrupt model file {model_zip}: its data entry is not a JSON object")
    return raw


def _plain(v):
    """``v`` unless it is (or holds) an SB3-serialised object."""
    if isinstance(v, dict):
        return None if ":serialized:" in v else v
    return v


def policy_kwargs_to_json(kwargs: dict | None) -> dict[str, Any]:
    """``policy_kwargs`` as JSON data: torch activation classes as ``"nn.<Name>"`` (ValueError on others)."""
    out: dict[str, Any] = {}
    for k, v in (kwargs or {}).items():
        if isinstance(v, type):
            if v.__module__.startswith("torch.nn") and v.__name__ in NN_NAMES:
                out[k] = f"nn.{v.__name__}"
                continue
            raise ValueError(f"policy_kwargs[{k!r}] = {v!r}: only torch activations can be recorded in {AGENT_FILE}")
        out[k] = v
    try:
        json.dumps(out)
    except (TypeError, ValueError) as e:
        raise ValueError(f"policy_kwargs {kwargs!r} cannot be recorded in {AGENT_FILE}: {e}") from None
    return out


def _policy_kwargs_from_json(kwargs, where: str) -> dict:
    if kwargs is None:
        return {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}: policy_kwargs is not a JSON object")
    out = {}
    for k, v in kwargs.items():
        if isinstance(v, str) and v.startswith("nn."):
            if v[3:] not in NN_NAMES:
                raise ValueError(f"{where}: policy_kwargs[{k!r}] = {v!r} is not one of nn.{sorted(NN_NAMES)}")

            v = getattr(nn, v[3:])
        out[k] = v
    return out


def _plain_box(entry, where: str):
    """A Box from the readable fields SB3 writes beside a serialised space (``_shape``, ``low``/``high`` text)."""

    entry = entry if isinstance(entry, dict) else {}
    try:
        shape = check_shape(entry["_shape"], where)
        dtype = np.dtype(entry.get("dtype", "float32"))
        if dtype.kind != "f":
            raise ValueError(f"dtype {dtype} is not a float type")

        def parse(text: object) -> np.ndarray:
            if len(str(text)) > 64 * (MAX_SPACE_SIZE + 1):
                raise ValueError(f"bounds text of {len(str(text)):,} characters for shape {shape}")
            vals = np.array(str(text).replace("[", " ").replace("]", " ").split(), dtype=np.float64)
            return np.broadcast_to(vals if vals.size > 1 else vals.reshape(()), shape)

        low, high = parse(entry["low"]), parse(entry["high"])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{where}: no readable space ({type(e).__name__}: {e})") from None
    return spaces.Box(low.astype(dtype), high.astype(dtype), shape=shape, dtype=dtype)


def load_model_weights_only(
    model_zip: str, meta: dict[str, Any], observation_space: spaces.Box | None = None
) -> tuple[BaseAlgorithm, str]:
    """The SB3 model in ``model_zip`` rebuilt without unpickling anything (see the module docstring).

    The algorithm and architecture come from ``meta`` (agent.json: ``algo``, ``policy``,
    ``policy_kwargs``, ``use_sde``, ``observation_space``), else from the zip's plain-JSON
    entries; ``observation_space`` (the env's) is used when neither records one. Only
    ``MlpPolicy`` networks are supported. Raises ValueError naming the file.
    """
    data = zip_data(model_zip)
    algo = meta.get("algo") or ("sac" if "buffer_size" in data else "ppo" if "n_epochs" in data else None)
    if algo not in ALGOS:
        raise ValueError(f"corrupt model file {model_zip}: cannot tell its algorithm (give {AGENT_FILE} an algo)")
    cls = algo_class(algo)
    policy = meta.get("policy", POLICIES_OF[algo][0])
    allowed = (*POLICIES_OF[algo], *([ASYMMETRIC_OF[algo]] if algo in ASYMMETRIC_OF else []))
    if policy not in allowed:
        raise ValueError(f"{model_zip}: policy {policy!r}: only {allowed} networks of {algo} load without trust=True")
    asymmetric = policy == ASYMMETRIC_OF.get(algo)
    if asymmetric != bool(check_decision(meta.get("decision"), f"{AGENT_FILE} decision").get("critic_truth")):
        raise ValueError(
            f"{AGENT_FILE}: policy {policy!r} with decision.critic_truth = {not asymmetric}: "
            f"an agent whose critic sees the truth has the {ASYMMETRIC_OF.get(algo)!r} network, and only it"
        )
    if "policy_kwargs" in meta:
        pk = _policy_kwargs_from_json(meta["policy_kwargs"], AGENT_FILE)
    else:
        pk = _plain(data.get("policy_kwargs", {}))
        if pk is None:
            raise ValueError(
                f"{model_zip}: its policy_kwargs are stored only as a pickled object; record them in "
                f"{AGENT_FILE} (policy_kwargs) or load with trust=True"
            )
        pk = _policy_kwargs_from_json(pk, model_zip)
    pk = {k: v for k, v in pk.items() if k != "device"}
    if asymmetric and pk.get("n_truth") != N_TRUTH:
        raise ValueError(f"{AGENT_FILE}: policy_kwargs n_truth = {pk.get('n_truth')!r} must be {N_TRUTH}")
    if "observation_space" in meta:
        obs_space = box_from_json(meta["observation_space"], f"{AGENT_FILE} observation_space")
    elif observation_space is not None:
        obs_space = observation_space
        entry = data.get("observation_space")
        shape = entry.get("_shape") if isinstance(entry, dict) else None  # the readable field beside the pickle
        if shape is not None and check_shape(shape, model_zip) != tuple(obs_space.shape):
            raise ValueError(
                f"{model_zip}: the model observes shape {tuple(shape)}, the env gives {tuple(obs_space.shape)}"
            )
    else:
        obs_space = _plain_box(data.get("observation_space"), model_zip)
    if meta.get("action_space") == "unit" and "action_low" in meta:
        act_space = spaces.Box(-1.0, 1.0, shape=(len(meta["action_low"]),), dtype=np.float32)
    else:
        act_space = _plain_box(data.get("action_space"), model_zip)
    use_sde = meta.get("use_sde", data.get("use_sde", False))
    if not isinstance(use_sde, bool):
        raise ValueError(f"{model_zip}: use_sde = {use_sde!r} is not true/false")

    extra = _sac_kwargs(data, act_space) if algo == "sac" else {}
    try:
        # env=None as SB3's own load builds the model (the spaces are set below); the signatures omit None
        model = cls(policy=policy_class(policy), env=None, device="cpu", _init_setup_model=False, **extra)  # type: ignore[arg-type]
        model.observation_space, model.action_space = obs_space, act_space
        model.n_envs, model.policy_kwargs, model.use_sde = 1, pk, use_sde
        model._setup_model()
    except Exception as e:  # noqa: BLE001  (agent.json is untrusted data: any failure means it is corrupt)
        raise ValueError(f"{model_zip}: cannot build the recorded network ({type(e).__name__}: {e})") from None
    load_weights(model, model_zip)
    steps = meta.get("num_timesteps", data.get("num_timesteps", 0))
    model.num_timesteps = int(steps) if isinstance(steps, int) else 0
    return model, algo


def _sac_kwargs(data: dict[str, Any], act_space: spaces.Box) -> dict[str, Any]:
    """SAC's constructor arguments that its network setup reads: a one-entry buffer, and the entropy coefficient and
    target of the zip's plain-JSON entries. SB3's ``target_entropy="auto"`` reads ``env.action_space`` in
    ``_setup_model``, and there is no env here: it is computed from the action space instead (SB3's formula,
    ``-prod(action shape)``)."""
    ent_coef = data.get("ent_coef", "auto")
    if not (isinstance(ent_coef, str) and ent_coef.startswith("auto") and len(ent_coef) <= 64) and not (
        is_number(ent_coef) and math.isfinite(ent_coef)
    ):
        ent_coef = "auto"  # SB3 writes "auto", "auto_<init>" or a number; anything else: the default
    target = data.get("target_entropy", "auto")
    if not (is_number(target) and math.isfinite(target)):
        target = float(-np.prod(act_space.shape).astype(np.float32))
    return {"buffer_size": 1, "learning_starts": 0, "ent_coef": ent_coef, "target_entropy": float(target)}


def load_weights(model: BaseAlgorithm, model_zip: str) -> None:
    """Put the weights (and optimiser states, SAC's entropy coefficient) of ``model_zip`` into ``model``.

    Reads only the zip's ``.pth`` entries, with ``torch.load(weights_only=True)``; nothing
    is unpickled. Raises ValueError naming the file when they do not fit ``model``'s network.
    """

    check_zip(model_zip)
    try:
        _, params, tensors = load_from_zip_file(model_zip, load_data=False, device="cpu")
    except Exception as e:  # noqa: BLE001  (torch and zipfile raise many types on a bad archive)
        raise ValueError(f"corrupt model file {model_zip}: {type(e).__name__}: {e}") from None
    wanted, variables = model._get_torch_save_params()
    if set(params) != set(wanted):  # (names are attribute paths: never look up unexpected ones)
        raise ValueError(
            f"{model_zip}: holds the state of {sorted(params)}, "
            f"the {type(model).__name__} network needs {sorted(wanted)}"
        )
    try:
        model.set_parameters(params, exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as e:
        raise ValueError(
            f"{model_zip}: its weights do not fit the network recorded for it ({str(e).splitlines()[0]})"
        ) from None
    for name in variables:
        if tensors and tensors.get(name) is not None:
            recursive_getattr(model, name).data = tensors[name].data
    policy = model.policy
    if getattr(model, "use_sde", False) and isinstance(policy, ActorCriticPolicy | SACPolicy):  # gSDE's policies
        policy.reset_noise()
