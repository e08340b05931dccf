"""Hyper-parameters: rl-zoo3's yaml files keyed by env id, parsed without ``eval``.

``agents/hyperparams/<algo>.yml`` holds one entry per env id (rl-zoo3's format, so
``python -m rl_zoo3.train --conf-file`` reads the same file). Strings that rl-zoo3 would
``eval`` (``normalize``, ``policy_kwargs``) go through :func:`parse_literal`, which accepts
literals, ``dict(...)`` and a few ``nn.`` activation names only.
"""

from __future__ import annotations

import ast
import inspect
import math
import os
from typing import Any

import yaml
from stable_baselines3 import PPO, SAC
from torch import nn

from ..interface.asymmetric import ASYMMETRIC_OF, N_TRUTH, policy_class
from ..interface.decision import check_decision
from ..interface.residual import check_spec
from .agentfiles import (
    NN_NAMES,  # the nn.<name> values a yaml string may name, as agent.json may
    POLICIES_OF,
    algo_class,
)
from .safeio import read_bytes

HYPERPARAMS_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)), "hyperparams")
ALGOS = ("ppo", "ppo_lstm")
"""The algorithms ``train.py --algo`` trains: those with a tuned yaml shipped in ``agents/hyperparams``
(``ppo_lstm``: sb3-contrib's RecurrentPPO, rl-zoo3's name). No SAC settings were ever tuned for these
ids (``--algo sac`` used to fail on the missing sac.yml); loading still reads SAC agents
(:data:`agents.files.agentfiles.ALGOS`)."""


def load_hyperparams(env_id: str, algo: str = "ppo", path: str | None = None) -> dict[str, Any]:
    """The rl-zoo style hyper-parameters of ``env_id`` from ``agents/hyperparams/<algo>.yml``."""
    table, path = load_table(algo, path)
    if env_id not in table:
        raise ValueError(f"no hyper-parameters for env id {env_id!r} in {path} (has {sorted(map(str, table))})")
    if not isinstance(table[env_id], dict):
        raise ValueError(f"{path}: {env_id}: not a mapping of hyper-parameters, got {table[env_id]!r}")
    return dict(table[env_id])


def load_table(algo: str = "ppo", path: str | None = None) -> tuple[dict, str]:
    """``(table, path)``: the whole yaml of ``algo`` (``{env_id: hyper-parameters}``), read bounded and checked."""
    path = hyperparams_path(algo, path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no hyper-parameter file {path}")

    try:
        table = yaml.safe_load(read_bytes(path, MAX_YAML_BYTES, what="hyper-parameter file"))
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(table, dict):
        raise ValueError(f"{path} is empty or not a mapping of env ids to hyper-parameters")
    check_size(table, path)  # yaml aliases share objects: an alias bomb is small here and huge once written
    return table, path


MAX_YAML_BYTES = 2**20
"""Largest hyper-parameter yaml read (the shipped ppo.yml is ~5 kB)."""
MAX_NODES = 100_000
"""Most values a hyper-parameter table may hold once its yaml aliases are expanded (what json.dump writes)."""


def check_size(value: object, where: str, limit: int = MAX_NODES) -> None:
    """ValueError naming ``where`` if ``value`` holds more than ``limit`` values counting every alias
    expansion (a 617-byte alias bomb expands to billions), or nests deeper than 64 levels. Stops counting
    at the limit: bounded time and memory whatever the input."""
    count = 0
    stack = [(value, 0)]
    while stack:
        v, depth = stack.pop()
        count += 1
        if count > limit or depth > 64:
            raise ValueError(
                f"{where}: more than {limit:,} values once yaml aliases are expanded, or nested deeper than 64 "
                "(an alias bomb?); refused"
            )
        if isinstance(v, dict):
            stack.extend((x, depth + 1) for kv in v.items() for x in kv)
        elif isinstance(v, list | tuple):
            stack.extend((x, depth + 1) for x in v)


def hyperparams_path(algo: str = "ppo", path: str | None = None) -> str:
    """The yaml file :func:`load_hyperparams` reads: ``path``, or ``agents/hyperparams/<algo>.yml``."""
    return path or os.path.join(HYPERPARAMS_DIR, f"{algo}.yml")


def parse_literal(text: str, where: str = "hyper-parameter") -> Any:
    """The value of an rl-zoo style Python-literal string, without evaluating any code.

    Accepts numbers, strings, ``True``/``False``/``None``, lists, tuples and dicts of these,
    ``dict(key=value, ...)`` calls, and ``nn.<activation>`` (``nn.ReLU``, ``nn.Tanh``, ...:
    the torch classes). Anything else (other names, attributes, calls, operators) raises
    ValueError naming ``where`` (e.g. ``"agents/hyperparams/ppo.yml: UAVTrack-v0: policy_kwargs"``).
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ValueError(f"{where} = {text!r}: not a Python literal ({e.msg})") from None

    def bad(what: str) -> ValueError:
        return ValueError(
            f"{where} = {text!r}: {what} is not allowed (only literals, lists/tuples/dicts of them, "
            f"dict(key=value, ...) and nn.<activation> with activation in {sorted(NN_NAMES)})"
        )

    def walk(n: ast.expr) -> Any:
        if isinstance(n, ast.Constant):
            if isinstance(n.value, bool | int | float | str) or n.value is None:
                return n.value
            raise bad(f"the constant {n.value!r}")
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub | ast.UAdd):
            v = walk(n.operand)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise bad("a sign before a non-number")
            return -v if isinstance(n.op, ast.USub) else v
        if isinstance(n, ast.List):
            return [walk(e) for e in n.elts]
        if isinstance(n, ast.Tuple):
            return tuple(walk(e) for e in n.elts)
        if isinstance(n, ast.Dict):
            keys = [k for k in n.keys if k is not None]  # None: a ** entry
            if len(keys) != len(n.keys):
                raise bad("** unpacking")
            try:
                return {walk(k): walk(v) for k, v in zip(keys, n.values, strict=True)}
            except TypeError:
                raise bad("an unhashable dict key") from None
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "dict":
            if n.args or any(k.arg is None for k in n.keywords):
                raise bad("dict() with positional or ** arguments")
            return {k.arg: walk(k.value) for k in n.keywords}
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "nn" and n.attr in NN_NAMES:
            return getattr(nn, n.attr)
        if isinstance(n, ast.Call):
            raise bad(f"the call {ast.unparse(n.func)}(...)")
        if isinstance(n, ast.Name | ast.Attribute):
            raise bad(f"the name {ast.unparse(n)}")
        raise bad(f"the expression {ast.unparse(n)!r}")

    return walk(tree.body)


UAVTRACK_KEYS = ("residual", "decision")
"""The setup keys of ours that rl-zoo3 does not know (an entry with one trains with train.py only)."""
SETUP_KEYS = ("n_envs", "n_timesteps", "env_wrapper", "normalize", "policy", "env_kwargs", *UAVTRACK_KEYS)
"""The keys of a yaml entry that set up the run rather than the algorithm (:func:`split_hyperparams`)."""


def hyperparam_names(algo: str = "ppo") -> list[str]:
    """The names a yaml entry or ``--hp`` may set for ``algo``: the algorithm's constructor
    arguments (those ``train`` does not set itself) and the setup keys (:data:`SETUP_KEYS`)."""

    cls = algo_class(algo)
    own = {"self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"}
    return sorted({*inspect.signature(cls.__init__).parameters} - own | set(SETUP_KEYS))


def apply_overrides(hp: dict[str, Any], overrides: dict[str, Any], algo: str, source: str) -> dict[str, Any]:
    """The yaml entry ``hp`` with ``overrides`` on top (each replaces the entry's value), checked
    like the yaml: unknown names raise ValueError naming ``source`` and the allowed names, and the
    result goes through :func:`split_hyperparams` (ValueError on a bad value)."""
    allowed = hyperparam_names(algo)
    unknown = sorted(set(map(str, overrides)) - set(allowed))
    if unknown:
        raise ValueError(f"{source}: unknown hyper-parameter(s) {unknown} for {algo} (allowed: {allowed})")
    merged = {**hp, **overrides}
    split_hyperparams(merged, source)
    return merged


def _checked_literal(value, check, source: str, key: str):
    """``check(value)``, a string read first as a Python literal (rl-zoo's convention); ValueError naming
    ``source`` (and ``key`` when the literal does not parse)."""
    value = parse_literal(value, f"{source}: {key}") if isinstance(value, str) else value
    try:
        return check(value)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


def split_hyperparams(hp: dict[str, Any], source: str = "hyper-parameters") -> tuple[dict[str, Any], dict[str, Any]]:
    """Split a zoo entry into (algorithm kwargs, setup) the way rl-zoo3 does.

    ``normalize`` and ``policy_kwargs`` given as strings (rl-zoo's convention) are read by
    :func:`parse_literal`; ``source`` (e.g. ``"agents/hyperparams/ppo.yml: UAVTrack-v0"``)
    names the entry in its errors.
    """
    hp = dict(hp)
    setup = {k: hp.pop(k) for k in SETUP_KEYS if k in hp}
    setup["env_kwargs"] = dict(setup.get("env_kwargs") or {})
    norm = setup.get("normalize", False)
    if isinstance(norm, str):
        norm = parse_literal(norm, f"{source}: normalize")
    if norm is True:
        norm = {}
    setup["normalize"] = norm
    if "residual" in setup:  # a residual agent on a baseline (agents.interface.residual): uavtrack's key, not rl-zoo's
        setup["residual"] = _checked_literal(setup["residual"], check_spec, source, "residual")
    if "decision" in setup:  # the decision interval and observation stack (agents.interface.decision): uavtrack's key
        setup["decision"] = _checked_literal(setup["decision"], check_decision, source, "decision")
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = parse_literal(hp["policy_kwargs"], f"{source}: policy_kwargs")
    for key in ("learning_rate", "clip_range"):
        if isinstance(hp.get(key), str):
            hp[key] = LinearSchedule.parse(hp[key], f"{source}: {key}")
    check_values(hp, setup, source)
    return hp, setup


class LinearSchedule:
    """rl-zoo3's ``lin_<x>``: a value that falls linearly from ``x`` at the start of training to 0 at the
    end (SB3 calls it with the remaining progress, 1 -> 0). A class, not a lambda: its ``repr`` is the
    yaml's string, so run records stay readable."""

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)

    @classmethod
    def parse(cls, text: str, where: str) -> LinearSchedule:
        """``"lin_3e-4"`` -> ``LinearSchedule(3e-4)``; ValueError naming ``where`` for anything else."""

        try:
            value = float(text[4:]) if text.startswith("lin_") else math.nan
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{where} = {text!r} must be a number or 'lin_<x>' with x > 0 (a linear decay to 0)")
        return cls(value)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial

    def __repr__(self) -> str:
        return f"lin_{self.initial:g}"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LinearSchedule) and other.initial == self.initial


def _is_num(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


NORMALIZE_TYPES = {
    "norm_obs": bool,
    "norm_reward": bool,
    "clip_obs": float,
    "clip_reward": float,
    "gamma": float,
    "epsilon": float,
}
"""The VecNormalize settings ``normalize`` may give, and their types (float: any finite number)."""


def check_values(algo_kwargs: dict, setup: dict, source: str, algo: str | None = None) -> None:
    """ValueError naming ``source`` and the key unless every value has the type its use needs.

    ``normalize``: false/true or a dict of :data:`NORMALIZE_TYPES`; ``n_envs``/``n_timesteps``: numbers;
    ``policy``: the algorithm's network (:data:`agents.files.agentfiles.POLICIES_OF`); ``env_wrapper``: names
    (strings); ``env_kwargs``: a dict; each algorithm
    argument: the type of its default in the constructor (PPO's or SAC's: a float default takes any
    finite number, an int one an integer, a bool one true/false, ``None`` a number or, for ``*_kwargs``,
    a dict; ``policy_kwargs`` a dict).
    """

    check_size({**algo_kwargs, **setup}, source)

    def bad(key: str, value: object, want: str) -> ValueError:
        return ValueError(f"{source}: {key} = {str(value)[:80]!r} must be {want}")

    norm = setup.get("normalize", False)
    if not isinstance(norm, bool | dict):
        raise bad("normalize", norm, f"true/false or a dict of {sorted(NORMALIZE_TYPES)}")
    if isinstance(norm, dict):
        for k, v in norm.items():
            if k not in NORMALIZE_TYPES:
                raise ValueError(f"{source}: normalize key {str(k)[:50]!r} is not one of {sorted(NORMALIZE_TYPES)}")
            ok = isinstance(v, bool) if NORMALIZE_TYPES[k] is bool else _is_num(v) and v >= 0
            if not ok:
                raise bad(f"normalize[{k!r}]", v, "true/false" if NORMALIZE_TYPES[k] is bool else "a number >= 0")
    for k in ("n_envs", "n_timesteps"):
        if k in setup and not _is_num(setup[k]):
            raise bad(k, setup[k], "a number")

    policies = POLICIES_OF[algo] if algo in POLICIES_OF else sorted({p for v in POLICIES_OF.values() for p in v})
    if setup.get("policy", policies[0]) not in policies:
        raise bad("policy", setup["policy"], f"one of {list(policies)}")
    wrapper = setup.get("env_wrapper")
    if wrapper is not None and not (
        isinstance(wrapper, str) or isinstance(wrapper, list) and all(isinstance(w, str | dict) for w in wrapper)
    ):
        raise bad("env_wrapper", wrapper, "a wrapper name or a list of them")
    if not isinstance(setup.get("env_kwargs", {}), dict):
        raise bad("env_kwargs", setup["env_kwargs"], "a dict")
    params: dict[str, list[Any]] = {}
    for cls in (PPO, SAC) if algo is None else (algo_class(algo),):
        for name, p in inspect.signature(cls.__init__).parameters.items():
            params.setdefault(name, []).append(p.default)
    for k, v in algo_kwargs.items():
        defaults = params.get(k)
        if not defaults:
            continue  # apply_overrides refuses unknown names; the constructor refuses the rest
        ok = False
        for d in defaults:
            if k == "policy_kwargs" or (d is None and k.endswith("_kwargs")):
                ok = ok or v is None or isinstance(v, dict)
            elif isinstance(d, bool):
                ok = ok or isinstance(v, bool)
            elif isinstance(d, int):
                ok = ok or isinstance(v, int) and not isinstance(v, bool)
            elif isinstance(d, float) or d is None:
                ok = ok or _is_num(v) or (d is None and v is None) or isinstance(v, LinearSchedule)
            elif isinstance(d, str):  # SAC's "auto" settings
                ok = ok or isinstance(v, str) or _is_num(v)
            elif isinstance(d, tuple):
                ok = ok or isinstance(v, list | tuple | int) and not isinstance(v, bool)
            else:
                ok = True
        if not ok:
            want = {bool: "true/false", int: "an integer"}.get(type(defaults[0]), "a number")
            if k.endswith("_kwargs"):
                want = "a dict"
            raise bad(k, v, want)


# --------------------------------------------------------------------------- networks


def policy_network(algo: str, setup: dict[str, Any], algo_kwargs: dict[str, Any], hp_source: str) -> Any:
    """The policy network to build: the yaml's ``policy`` name, or, for an agent whose critic sees the truth
    (``decision.critic_truth``), the algorithm's asymmetric class (:mod:`agents.interface.asymmetric`), its
    ``n_truth`` added to ``algo_kwargs["policy_kwargs"]``."""
    name = setup.get("policy", POLICIES_OF[algo][0])
    if not check_decision(setup.get("decision")).get("critic_truth"):
        return name
    if algo not in ASYMMETRIC_OF or name != POLICIES_OF[algo][0]:
        raise ValueError(
            f"{hp_source}: decision.critic_truth needs algo in {list(ASYMMETRIC_OF)} with their default "
            f"network (got algo {algo!r}, policy {name!r})"
        )
    algo_kwargs["policy_kwargs"] = {**(algo_kwargs.get("policy_kwargs") or {}), "n_truth": N_TRUTH}
    return policy_class(ASYMMETRIC_OF[algo])
