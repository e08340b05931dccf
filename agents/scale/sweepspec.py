"""The sweep spec of ``uavtrack-sweep`` (:mod:`agents.scale.sweep`): a yaml file, read safely and validated key by key.

::

    env_ids: [UAVTrack-Persistent-v0]     # registered uavtrack ids with a yaml entry (agents/hyperparams/ppo.yml)
    seeds: [0, 1, 2]                       # run seeds in [0, 1000)
    timesteps: 200000                      # per trial; null: the yaml's n_timesteps
    hyperparams:                           # a grid: every combination, each value a --hp override
      learning_rate: [3.0e-4, 1.0e-4]
    train: {eval_episodes: 4, task_episodes: 8, bench_episodes: 20}   # other TrainOptions fields
    metric: frac_horizon_detectable       # an agents.harness.metrics METRIC_TABLE name, measured on every env id
    mode: max                              # max | min (required when metric is given)

The file is read with ``yaml.safe_load`` (no tags, no code); hyper-parameter values go
through the same checks as the yaml entries (:func:`agents.files.hparams.apply_overrides`, whose
strings are read by the literal parser). Every error names the file, the key and what is allowed.
Needs no Ray: the spec is checked before Ray starts or any folder is created.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from ..harness.episodes import env_config
from ..harness.metrics import BY_NAME, METRICS, env_kind

TRIAL_METRIC_PREFIX = "benchmark/"
"""Prefix of the trial's final-benchmark means in its last Tune report (``benchmark/frac_horizon_detectable``)."""
SWEEP_SETS = ("env_id", "seed", "timesteps", "hp", "out", "resume", "overwrite", "progress_bar")
"""The TrainOptions fields the sweep sets itself (not allowed under ``train:``)."""
KEYS = ("env_ids", "seeds", "timesteps", "hyperparams", "train", "metric", "mode")
DEFAULT_METRIC, DEFAULT_MODE = "frac_horizon_detectable", "max"


@dataclass
class SweepSpec:
    """A validated sweep spec (see the module docstring); ``source`` is the file it came from."""

    env_ids: list[str]
    seeds: list[int]
    timesteps: int | None = None
    hyperparams: dict[str, list] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    metric: str = DEFAULT_METRIC
    mode: str = DEFAULT_MODE
    source: str = ""

    def as_dict(self) -> dict[str, Any]:
        """The spec's keys as plain JSON values (what ``spec.json`` holds)."""
        from ..files.saving import jsonable  # lazy: saving imports SB3 and torch

        return jsonable({k: getattr(self, k) for k in KEYS})

    @property
    def task_episodes(self) -> int:
        """The evaluation episodes the metric is measured on (``train.task_episodes`` or its default)."""
        from ..training.options import TrainOptions  # lazy: options imports gymnasium and the harness

        return int(self.train.get("task_episodes", TrainOptions.task_episodes))

    @property
    def n_trials(self) -> int:
        return len(self.env_ids) * len(self.seeds) * len(settings(self))


def settings(spec: SweepSpec) -> list[dict[str, Any]]:
    """The grid of hyper-parameter settings: ``[{"tag": short name, "hp": {name: value}}, ...]``.

    The tag joins each swept name's initials and value (``learning_rate`` 1e-4 -> ``lr0.0001``);
    if two settings would share a tag, the tags are ``h0``, ``h1``, ... (the grid order).
    ``{"tag": "base", "hp": {}}`` when nothing is swept."""
    names = sorted(spec.hyperparams)
    combos = [
        dict(zip(names, values, strict=True)) for values in itertools.product(*(spec.hyperparams[n] for n in names))
    ]
    if not names:
        return [{"tag": "base", "hp": {}}]
    tags = ["-".join(_initials(n) + _value_tag(hp[n]) for n in names) for hp in combos]
    if len(set(tags)) < len(tags) or any(len(t) > 60 for t in tags):
        tags = [f"h{i}" for i in range(len(combos))]
    return [{"tag": t, "hp": hp} for t, hp in zip(tags, combos, strict=True)]


def _initials(name: str) -> str:
    return "".join(part[:1] for part in name.split("_") if part) or name


def _value_tag(v) -> str:
    text = f"{v:g}" if isinstance(v, float) else str(v)
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", text).strip("_")[:24]


def trial_name(config: dict) -> str:
    """``<env_id>-s<seed>-<tag>``: a trial's run folder under ``<sweep>/trials`` (and its Tune name)."""
    return f"{config['env_id']}-s{config['seed']}-{config['setting']['tag']}"


def _err(path: str, key: str, msg: str) -> ValueError:
    return ValueError(f"{path}: {key}: {msg}")


def _nonempty_list(path: str, key: str, value) -> list:
    if not isinstance(value, list) or not value:
        raise _err(path, key, f"{value!r} must be a non-empty list")
    if len({repr(v) for v in value}) < len(value):
        raise _err(path, key, f"{value!r} repeats a value")
    return value


def load_spec(path: str) -> SweepSpec:
    """Read and validate a sweep spec (yaml, or a sweep's ``spec.json``); ValueError naming ``path``, the key
    and the allowed values; FileNotFoundError if there is no such file."""

    if not os.path.isfile(path):
        raise FileNotFoundError(f"no sweep spec {path}")
    try:
        with open(path) as f:
            raw = json.load(f) if path.endswith(".json") else yaml.safe_load(f)
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not valid JSON: {e}") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path} is not valid YAML: {' '.join(str(e).split())}") from None
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a sweep spec is a mapping with keys {list(KEYS)}, got {raw!r}")
    return check_spec(raw, path)


def check_spec(raw: dict, path: str = "<spec>") -> SweepSpec:
    """A :class:`SweepSpec` from a mapping, every key checked (see :func:`load_spec`)."""
    from ..files.hparams import (  # lazy: hparams imports SB3 and torch
        apply_overrides,
        hyperparams_path,
        load_hyperparams,
    )
    from ..training.options import TrainOptions, check_train_env_id  # lazy: options imports gymnasium and the harness

    unknown = sorted(set(map(str, raw)) - set(KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} (allowed: {list(KEYS)})")
    for key in ("env_ids", "seeds"):
        if key not in raw:
            raise _err(path, key, "missing (a non-empty list)")
    env_ids = _nonempty_list(path, "env_ids", raw["env_ids"])
    for e in env_ids:
        try:
            check_train_env_id(str(e))
        except ValueError as err:
            raise _err(path, "env_ids", str(err)) from None
    seeds = _nonempty_list(path, "seeds", raw["seeds"])
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 1000:
            raise _err(path, "seeds", f"{s!r} must be an integer in [0, 1000) (below the held-out benchmark seeds)")
    timesteps = raw.get("timesteps")
    if timesteps is not None and (isinstance(timesteps, bool) or not isinstance(timesteps, int | float)):
        raise _err(path, "timesteps", f"{timesteps!r} must be an integer >= 1 or null (the yaml's n_timesteps)")
    if timesteps is not None:
        if timesteps != int(timesteps) or timesteps < 1:
            raise _err(path, "timesteps", f"{timesteps!r} must be an integer >= 1 or null (the yaml's n_timesteps)")
        timesteps = int(timesteps)

    train = raw.get("train") or {}
    if not isinstance(train, dict):
        raise _err(path, "train", f"{train!r} must be a mapping of TrainOptions fields")
    allowed = [f.name for f in dataclasses.fields(TrainOptions) if f.name not in SWEEP_SETS]
    bad = sorted(set(map(str, train)) - set(allowed))
    if bad:
        raise _err(path, "train", f"{bad} not allowed (TrainOptions fields the sweep does not set: {allowed})")

    grid = raw.get("hyperparams") or {}
    if not isinstance(grid, dict):
        raise _err(path, "hyperparams", f"{grid!r} must be a mapping of hyper-parameter names to lists of values")
    for name, values in grid.items():
        _nonempty_list(path, f"hyperparams: {name}", values)
        for v in values:
            if isinstance(v, str) and re.fullmatch(r"[-+]?\d*\.?\d+[eE][-+]?\d+", v.strip()):
                raise _err(path, f"hyperparams: {name}", f"{v!r} is a string to YAML; write it with a dot: 1.0e-4")

    metric = raw.get("metric", DEFAULT_METRIC)
    if metric not in METRICS:
        raise _err(path, "metric", f"{metric!r} is not a metric (one of {list(METRICS)})")
    if "metric" in raw and "mode" not in raw:
        raise _err(path, "mode", "missing: say whether a larger metric is better (max) or a smaller one (min)")
    mode = raw.get("mode", DEFAULT_MODE)
    if mode not in ("max", "min"):
        raise _err(path, "mode", f"{mode!r} must be max or min")

    spec = SweepSpec(list(env_ids), list(seeds), timesteps, {k: list(v) for k, v in grid.items()}, dict(train),
                     metric, mode, path)  # fmt: skip
    algo = train.get("algo", "ppo")
    for env_id in env_ids:
        kind = env_kind(env_config(env_id, dict(train.get("env_kwargs") or {})))
        if BY_NAME[metric].tables and kind not in BY_NAME[metric].tables:
            fits = [m for m in METRICS if not BY_NAME[m].tables or kind in BY_NAME[m].tables]
            raise _err(path, "metric", f"{metric!r} is not measured on {env_id} ({kind} task; there: {fits})")
        try:
            hp = load_hyperparams(env_id, algo, train.get("hyperparams"))
        except ValueError as err:
            raise _err(path, "env_ids", f"{env_id}: {err}") from None
        for setting in settings(spec):
            try:
                apply_overrides(hp, setting["hp"], algo, f"{hyperparams_path(algo, train.get('hyperparams'))}")
            except ValueError as err:
                raise _err(path, "hyperparams", str(err)) from None
        for seed in seeds:
            try:
                TrainOptions(**train, env_id=env_id, seed=seed, timesteps=timesteps).validate()
            except (TypeError, ValueError) as err:
                raise _err(path, "train", str(err)) from None
    if spec.task_episodes < 1 or train.get("eval_freq") == 0:
        raise _err(path, "train", "task_episodes must be >= 1 and eval_freq not 0: the metric is measured there")
    return spec
