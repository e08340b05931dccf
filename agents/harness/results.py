"""Provenance of a benchmark run and the shared results files (``results/<env_id>.csv``).

:func:`provenance` is what ``summary.json`` records beside the numbers: package versions and system
(:func:`agents.files.saving.package_versions`), the git commit of the checkout the code ran from (None from
an installed wheel), the command line, each env id's spec and full configuration, and each policy's
origin (registered class, ``module:factory``, or agent folder with its ``agent.json``, the ``run.json``
facts of its training run and the SHA-256 of its files).

:func:`append_results` adds one row per policy to ``<folder>/<env_id>.csv`` (``evaluate.py
--append-results results``): a file per env id that anyone can add comparable rows to, because every
row is measured the same way (the registered env, no env overrides, the held-out seeds from
:data:`agents.harness.episodes.HELDOUT_SEED_BASE`). The columns: :func:`results_columns`;
``docs/results_schema.md`` documents them and every other output file.
"""

from __future__ import annotations

import csv
import hashlib
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym

from uavtrack_env import config_of

from ..files.loaders import loader_for
from ..files.safeio import read_json
from .episodes import END_REASONS, PRETRAINED_DIR, is_import_spec, is_registered, policy_registry, resolve_import_spec
from .metrics import COUNT_METRICS, table_metrics
from .splits import LEGACY_HELDOUT, SPLITS

SUMMARY_SCHEMA = "uavtrack-benchmark-summary-1"
"""``summary.json``'s ``provenance.schema`` (docs/results_schema.md)."""
RESULTS_SCHEMA = "uavtrack-results-1"
"""The ``schema`` column of every row of ``results/<env_id>.csv``."""


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _agent_origin(target: str) -> dict[str, Any]:
    from ..files.agentfiles import resolve_agent_files, run_of_checkpoint  # lazy: agentfiles imports SB3 and torch

    model_zip, stats, meta = resolve_agent_files(target, trust=True)  # names only: nothing is loaded here
    files = [model_zip] + ([stats] if stats else [])
    folder = os.path.dirname(os.path.abspath(model_zip))
    meta_path = os.path.join(folder, "agent.json")
    if os.path.isfile(meta_path):
        files.append(meta_path)
    out: dict[str, Any] = {
        "kind": "agent",
        "path": os.path.abspath(model_zip if not os.path.isdir(target) else target),
        "agent": meta,
        "files": {os.path.relpath(f, folder): sha256(f) for f in files},
    }
    for d in (folder, run_of_checkpoint(folder)):
        run_json = os.path.join(d, "run.json") if d else None
        if run_json and os.path.isfile(run_json):
            run = read_json(run_json, "agent run record")  # bounded: the folder may come from someone else
            keep = ("git_commit", "seed", "n_envs", "total_timesteps", "final_timesteps", "hyperparams", "packages")
            out["run"] = {k: run[k] for k in keep if k in run}
            out["run"]["path"] = os.path.abspath(run_json)
            break
    return out


def policy_origin(target: object) -> dict[str, Any]:
    """Where a policy came from (see the module docstring), as JSON data."""

    def qualname(obj: object) -> str:
        return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', type(obj).__qualname__)}"

    if is_registered(target):
        return {"kind": "registered", "name": target, "class": qualname(policy_registry()[target])}
    if is_import_spec(target):
        return {"kind": "factory", "spec": target, "factory": qualname(resolve_import_spec(target))}
    if isinstance(target, str):
        loader = loader_for(target)
        return loader.origin(target) if loader else _agent_origin(target)
    return {"kind": "object", "class": qualname(target if isinstance(target, type) else type(target))}


def env_origin(env_id: str, env_kwargs: dict) -> dict[str, Any]:
    """An env id's registered spec (entry point, max_episode_steps, kwargs), the overrides and the full config."""

    from ..files.saving import jsonable  # lazy: saving imports SB3 and torch

    spec = gym.spec(env_id)
    cfg = config_of(env_id, **env_kwargs)
    return {
        "spec": {
            "entry_point": str(spec.entry_point),
            "vector_entry_point": str(spec.vector_entry_point),
            "max_episode_steps": spec.max_episode_steps,
            "kwargs": jsonable(spec.kwargs),
        },
        "env_kwargs": jsonable(dict(env_kwargs)),
        "frame_steps": cfg.frame_steps,
        "config": jsonable(cfg),
    }


def provenance(jobs: Sequence[tuple[str, str, Any]], env_ids: Sequence[str], env_kwargs: dict) -> dict[str, Any]:
    """``summary.json``'s ``provenance``: ``jobs`` are ``(env_id, label, target)``."""
    from ..files import saving  # lazy: saving imports SB3 and torch

    packages = saving.package_versions()
    return {
        "schema": SUMMARY_SCHEMA,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": list(sys.argv),
        "cwd": os.getcwd(),
        "uavtrack": packages.get("uavtrack"),
        "git_commit": saving.git_commit(),
        "packages": packages,
        "envs": {e: env_origin(e, env_kwargs) for e in env_ids},
        "policies": {e: {label: policy_origin(t) for e2, label, t in jobs if e2 == e} for e in env_ids},
    }


# --------------------------------------------------------------------------- results/<env_id>.csv
def results_columns(kind: str) -> list[str]:
    """The columns of a results file of an env id of ``kind`` (``"pursuit"`` or ``"persistent"``)."""

    cols = ["schema", "date_utc", "env_id", "policy", "role", "source", "episodes", "seed_base"]
    for m in table_metrics(kind):
        cols += [f"{m}_mean", f"{m}_lo", f"{m}_hi", f"{m}_iqm", f"{m}_iqm_lo", f"{m}_iqm_hi"]
    cols += [f"{m}_count" for m in table_metrics(kind, counts=True)]
    cols += [f"end_{r}" for r in END_REASONS]
    cols += ["uavtrack", "git_commit", "agent_sha256", "note"]
    return cols


def check_comparable(env_kwargs: dict, seed_base: int) -> None:
    """ValueError unless the run is comparable with the results files' rows: the registered env, and the
    episodes from the first test seed (:data:`agents.harness.splits.SPLITS`) or, for the v0 tables, the first
    seed of :data:`agents.harness.splits.LEGACY_HELDOUT`."""

    if env_kwargs:
        raise ValueError(f"--append-results: rows are measured on the registered envs; drop --env-kwargs {env_kwargs}")
    starts = (SPLITS["test"][0], LEGACY_HELDOUT[0])
    if seed_base not in starts:
        raise ValueError(
            f"--append-results: rows start at the first test seed (--split test: {starts[0]}) or at the v0 "
            f"tables' first held-out seed (--seed-base {starts[1]}), not {seed_base}"
        )


def _source(origin: dict) -> str:
    if origin["kind"] == "registered":
        return origin["class"]
    if origin["kind"] == "factory":
        return origin["spec"]
    if origin["kind"] == "agent":  # the packaged agents by their place in the package, others relative to cwd
        path = origin["path"]
        if os.path.commonpath([os.path.realpath(path), os.path.realpath(PRETRAINED_DIR)]) == os.path.realpath(
            PRETRAINED_DIR
        ):
            return "uavtrack:agents/pretrained/" + os.path.relpath(path, PRETRAINED_DIR).replace(os.sep, "/")
        rel = os.path.relpath(path)
        return path if rel.startswith("..") else rel.replace(os.sep, "/")
    return origin.get("class", "")


def append_results(
    folder: str, summary: dict, kinds: dict, roles: dict, prov: dict, seed_base: int, note: str = ""
) -> list[str]:
    """Append one row per (env id, policy) of ``summary`` to ``<folder>/<env_id>.csv``; return the files.

    ``seed_base``: the seed of the benchmark's episode 0 (each row's ``seed_base``). A new file gets the header
    of :func:`results_columns`; an existing file must have that header (ValueError otherwise, naming the file).
    Privileged references are not appended (they read the truth).
    """
    os.makedirs(folder, exist_ok=True)
    written = []
    for env_id, per_policy in summary.items():
        cols = results_columns(kinds[env_id])
        path = os.path.join(folder, f"{env_id}.csv")
        exists = os.path.isfile(path) and os.path.getsize(path) > 0
        if exists:
            with open(path, newline="") as f:
                header = next(csv.reader(f), [])
            if header != cols:
                raise ValueError(f"{path} has other columns than this version writes ({RESULTS_SCHEMA}): use a new one")
        rows = []
        for label, s in per_policy.items():
            if roles.get(label) == "privileged":
                continue
            origin = prov["policies"][env_id][label]
            row = {
                "schema": RESULTS_SCHEMA,
                "date_utc": prov["created_utc"],
                "env_id": env_id,
                "policy": label,
                "role": roles.get(label, ""),
                "source": _source(origin),
                "episodes": s["n"],
                "seed_base": seed_base,
                "uavtrack": prov.get("uavtrack") or "",
                "git_commit": prov.get("git_commit") or "",
                "agent_sha256": "",
                "note": note,
            }
            if origin["kind"] == "agent":
                model = next((k for k in origin["files"] if k.endswith(".zip")), None)
                row["agent_sha256"] = origin["files"].get(model, "")
            for m in table_metrics(kinds[env_id]):
                v = s[m]
                row.update({f"{m}_mean": v["mean"], f"{m}_lo": v["lo"], f"{m}_hi": v["hi"]})
                row.update({f"{m}_iqm": v.get("iqm"), f"{m}_iqm_lo": v.get("iqm_lo"), f"{m}_iqm_hi": v.get("iqm_hi")})
            for m in table_metrics(kinds[env_id], counts=True):
                row[f"{m}_count"] = s[m]["sum"] if m in COUNT_METRICS else ""
            for r, n in s["end_reasons"].items():
                if f"end_{r}" in cols:
                    row[f"end_{r}"] = n
            rows.append({k: _cell(row.get(k, "")) for k in cols})
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=cols)
            if not exists:
                w.writeheader()
            w.writerows(rows)
        written.append(path)
    return written


def _cell(v):
    if isinstance(v, float):
        return "" if v != v else f"{v:.6g}"  # NaN: empty
    return "" if v is None else v
