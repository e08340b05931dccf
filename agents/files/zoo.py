"""rl-zoo3's folder layout for our agents: ``python -m agents.files.zoo export <agent folder> <zoo folder>``.

rl-zoo3 (``python -m rl_zoo3.enjoy`` / ``record_video``) reads a run as::

    <zoo folder>/<algo>/<env_id>_<exp id>/
        <env_id>.zip                  the SB3 model (re-saved from our model.zip's weights)
        <env_id>/config.yml           the hyper-parameters, as rl-zoo3 writes them (env_wrapper, normalize ...)
        <env_id>/vecnormalize.pkl     the VecNormalize statistics, PICKLED (rl-zoo3's format)

:func:`export` writes that from any agent folder of ours (``model.zip`` + ``vecnormalize.json`` +
``agent.json``), loading it as data first (:func:`agents.files.loading.load_agent`): paths stay inside the zoo
folder, ``config.yml`` holds validated literals only and the zip is re-saved from the weights.
The pickle is rl-zoo3's format, not ours: :func:`agents.files.loading.load_agent` refuses
it without ``trust=True`` (a pickle runs code when loaded), and so rl-zoo3's own loaders should only
be pointed at zoo folders you made or trust. Then, for example::

    python -m rl_zoo3.enjoy --algo ppo --env UAVTrack-v0 --gym-packages uavtrack_env -f <zoo folder> \\
        --no-render -n 500
    python -m agents.files.zoo record_video --algo ppo --env UAVTrack-v0 -f <zoo folder> -n 500 -o videos

``rl_zoo3.record_video`` has no ``--gym-packages`` and looks the id up in Gymnasium's registry
before it imports anything of ours (so neither the ``uavtrack_env:UAVTrack-v0`` form nor the
config's ``env_wrapper`` registers it in time): ``python -m agents.files.zoo <train | enjoy | record_video>
<its arguments>`` imports ``uavtrack_env`` (registering the ids) and runs that rl-zoo3 module
unchanged. ``config.yml``'s ``env_wrapper`` (:class:`agents.wrappers.UnitActionWrapper`) gives the
env the unit action box the model was trained on. Video needs moviepy (the ``zoo`` extra has it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import runpy
import sys
import tempfile
import zipfile
from typing import Any

import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from torch import nn

import uavtrack_env  # noqa: F401  (registers the ids, what --gym-packages would do)

from ..cli import run_main
from .agentfiles import NN_NAMES, resolve_agent_files, run_of_checkpoint
from .hparams import UAVTRACK_KEYS, hyperparam_names, load_hyperparams, load_table, split_hyperparams
from .loading import load_agent
from .safeio import check_env_id, child, read_json, write_folder

ZOO_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)), "pretrained", "zoo")
"""The committed agents in rl-zoo3's layout (``python -m agents.files.zoo export`` of ``agents/pretrained/<id>``)."""


def _hyperparams(folder: str, meta: dict) -> dict:
    """The agent's hyper-parameters: its run's ``run.json`` (beside it or in the run folder above; read
    bounded), else the shipped yaml's entry for its env id; with the training ``env_kwargs`` of ``agent.json``."""

    hp = None
    for d in (folder, run_of_checkpoint(folder)):
        path = os.path.join(d, "run.json") if d else None
        if path and os.path.isfile(path):
            hp = read_json(path, "run record").get("hyperparams")
            if hp is not None and not isinstance(hp, dict):
                raise ValueError(f"run record {path}: hyperparams is not a JSON object")
            if hp:
                hp = dict(hp, _source=path)
                break
    hp = dict(hp or load_hyperparams(meta["env_id"], meta.get("algo") or "ppo"))
    if meta.get("env_kwargs"):
        hp["env_kwargs"] = dict(meta["env_kwargs"])
    return hp


ZOO_ENV_WRAPPER = ["agents.wrappers.UnitActionWrapper"]
"""``config.yml``'s ``env_wrapper``: always this (rl-zoo3 imports the module a wrapper names)."""
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
"""The VecNormalize settings ``config.yml``'s ``normalize`` may hold."""


def _scalar(v) -> bool:
    return v is None or isinstance(v, bool | int | float) and (not isinstance(v, float) or math.isfinite(v))


def _literal(v, depth: int = 0) -> bool:
    """Whether ``v`` is plain data: finite numbers, bools, None, lists and str-keyed dicts of them."""
    if depth > 8:
        return False
    if isinstance(v, list | tuple):
        return all(_literal(x, depth + 1) for x in v)
    if isinstance(v, dict):
        return all(isinstance(k, str) and _literal(x, depth + 1) for k, x in v.items())
    return _scalar(v)


def zoo_config(hp: dict, meta: dict, where: str) -> dict:
    """``config.yml``'s contents from the hyper-parameters ``hp`` (untrusted: a run.json), as validated literals.

    Nothing rl-zoo3 would ``eval`` or import comes from ``hp``: ``env_wrapper`` is
    :data:`ZOO_ENV_WRAPPER`, ``normalize`` a dict of :data:`NORMALIZE_KEYS` with bool/number values
    (never rl-zoo's string form), ``policy_kwargs`` is rebuilt from checked values (numbers, lists of
    ints, ``nn.<activation>``), ``policy`` must be ``MlpPolicy``, every other value a number, bool or
    None, and every name one of :func:`agents.files.hparams.hyperparam_names`. ValueError naming ``where``.
    """

    hp = {k: v for k, v in hp.items() if k != "_source"}
    algo = meta.get("algo") or "ppo"
    allowed = set(hyperparam_names(algo))
    unknown = sorted(str(k)[:50] for k in hp if k not in allowed)
    if unknown:
        raise ValueError(f"{where}: unknown hyper-parameter(s) {unknown} for {algo}; refused")
    if "residual" in hp or meta.get("residual") is not None:
        raise ValueError(f"{where}: a residual agent has no rl-zoo3 form (its baseline is not an rl-zoo3 wrapper)")
    algo_kw, setup = split_hyperparams(hp, where)
    out: dict[str, Any] = {}
    norm = setup.get("normalize")
    if norm is False or norm is None:
        out["normalize"] = False
    else:
        if not isinstance(norm, dict) or not set(norm) <= set(NORMALIZE_KEYS):
            raise ValueError(f"{where}: normalize = {str(norm)[:100]} must be true/false or a dict of {NORMALIZE_KEYS}")
        if not all(_scalar(v) and v is not None for v in norm.values()):
            raise ValueError(f"{where}: normalize = {str(norm)[:100]} must hold bools and numbers only")
        out["normalize"] = dict(norm)
    env_kwargs = setup.get("env_kwargs") or {}
    if not _literal(env_kwargs):
        raise ValueError(f"{where}: env_kwargs must be plain numbers, bools and lists")
    out["env_kwargs"] = dict(env_kwargs)
    out["env_wrapper"] = list(ZOO_ENV_WRAPPER)
    for k in ("n_envs", "n_timesteps"):
        if k in setup:
            if not (_scalar(setup[k]) and setup[k] is not None and not isinstance(setup[k], bool)):
                raise ValueError(f"{where}: {k} = {str(setup[k])[:50]!r} must be a number")
            out[k] = setup[k]
    policy = setup.get("policy", "MlpPolicy")
    if policy != "MlpPolicy":
        raise ValueError(f"{where}: policy = {str(policy)[:50]!r}: only MlpPolicy agents export")
    out["policy"] = policy
    for k, v in algo_kw.items():
        if k == "policy_kwargs":
            if not isinstance(v, dict):
                raise ValueError(f"{where}: policy_kwargs must be a dict")
            parts = []
            for name, x in v.items():
                if not (isinstance(name, str) and name.isidentifier()):
                    raise ValueError(f"{where}: policy_kwargs key {str(name)[:50]!r} is not a name")
                if isinstance(x, type) and issubclass(x, nn.Module) and x.__name__ in NN_NAMES:
                    parts.append(f"{name}=nn.{x.__name__}")
                elif _literal(x) and not isinstance(x, dict):
                    parts.append(f"{name}={list(x) if isinstance(x, tuple) else x!r}")
                else:
                    raise ValueError(f"{where}: policy_kwargs[{name!r}] = {str(x)[:50]} is not a plain value")
            out[k] = f"dict({', '.join(parts)})"  # rl-zoo3's form, written by us from checked values only
        elif _scalar(v):
            out[k] = v
        else:
            raise ValueError(f"{where}: {k} = {str(v)[:50]!r} must be a number, bool or null")
    return out


_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_PLAIN_DATA_KEEP = ("observation_space", "action_space", "policy_class", "policy_kwargs")
"""The serialised ``data`` entries an exported zip keeps: SB3's ``load`` (what rl-zoo3 calls) needs them;
they are serialised by SB3 from the objects :func:`export` rebuilt, never copied from the agent's zip."""


def resave_model(model: BaseAlgorithm, dest: str) -> str:
    """Write ``model`` (rebuilt weights-only) as an SB3 zip at ``dest``, deterministically (fixed entry
    times, no system info): ``data`` holds its plain entries and only :data:`_PLAIN_DATA_KEEP` serialised."""

    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "model.zip")
        model.save(src)
        with zipfile.ZipFile(src) as z:
            entries = {name: z.read(name) for name in z.namelist()}
    data = json.loads(entries["data"])
    data = {k: v for k, v in data.items() if not (isinstance(v, dict) and ":serialized:" in v) or k in _PLAIN_DATA_KEEP}
    for v in data.values():  # the readable fields beside a serialised entry: no memory addresses
        if isinstance(v, dict) and ":serialized:" in v:
            for k in [k for k, x in v.items() if isinstance(x, str) and " at 0x" in x]:
                del v[k]
    data.pop("start_time", None)  # the save's clock: an export is a function of the agent alone
    entries["data"] = json.dumps(data, indent=4, sort_keys=True).encode()
    entries.pop("system_info.txt", None)
    tmp_dest = f"{dest}.tmp-{os.getpid()}"
    with zipfile.ZipFile(tmp_dest, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name in sorted(entries):
            z.writestr(zipfile.ZipInfo(name, date_time=_ZIP_TIME), entries[name], compress_type=zipfile.ZIP_DEFLATED)
    os.replace(tmp_dest, dest)
    return dest


def export(agent: str, zoo_folder: str, exp_id: int = 1, overwrite: bool = False) -> str:
    """Write the agent folder ``agent`` into ``zoo_folder`` in rl-zoo3's layout; return the run folder.

    Nothing is copied from the agent folder as it is: the agent is loaded as data
    (:func:`agents.files.loading.load_agent`: env id one of the uavtrack ids, weights only, JSON
    statistics), the model re-saved from those weights (:func:`resave_model`), the statistics
    saved as rl-zoo3's ``vecnormalize.pkl`` (``VecNormalize.save`` of the validated numbers) and
    ``config.yml`` written from validated literals (:func:`zoo_config`). Every path stays inside
    ``zoo_folder``; ``overwrite`` replaces only ``<zoo>/<algo>/<env_id>_<exp_id>``, a real folder in it.

    Raises
    ------
    FileExistsError
        The run folder ``<zoo>/<algo>/<env_id>_<exp_id>`` exists and ``overwrite`` is False.
    ValueError
        The agent has no ``agent.json`` naming its env id and algorithm, or a file of it is not valid.
    """

    model_zip, stats, meta = resolve_agent_files(agent)
    if not meta.get("env_id") or not meta.get("algo"):
        raise ValueError(f"{agent}: export needs an agent.json naming env_id and algo")
    if isinstance(exp_id, bool) or not isinstance(exp_id, int) or exp_id < 1:
        raise ValueError(f"exp_id = {exp_id!r} must be an integer >= 1 (rl-zoo3's <env_id>_<exp id> folders)")
    env_id = check_env_id(meta["env_id"], f"agent metadata of {agent}")
    algo = meta["algo"]
    loaded = load_agent(agent)  # everything validated as data, before anything is written
    hp = _hyperparams(os.path.dirname(os.path.abspath(model_zip)), meta)
    where = hp.get("_source", f"hyper-parameters of {agent}")
    config = zoo_config(hp, meta, where)
    if stats is None:
        config["normalize"] = False
    os.makedirs(zoo_folder, exist_ok=True)
    run = child(zoo_folder, algo, f"{env_id}_{exp_id}", where="zoo run folder")
    if os.path.lexists(run):
        if not overwrite:
            raise FileExistsError(f"{run} exists; pass --overwrite to replace it")
        if os.path.islink(run) or not os.path.isdir(run):
            raise ValueError(f"{run} is not a folder of the zoo (a link or a file); refused to replace it")

    def write(tmp: str) -> None:
        params = child(tmp, env_id, where="zoo run folder")
        os.makedirs(params)
        resave_model(loaded.model, child(tmp, f"{env_id}.zip", where="zoo run folder"))
        if loaded.vec_normalize is not None:
            vn = loaded.vec_normalize
            vn.action_space = loaded.model.action_space  # what rl-zoo3 checks against the model
            vn.save(os.path.join(params, "vecnormalize.pkl"))
        with open(os.path.join(params, "config.yml"), "w") as f:
            yaml.safe_dump({k: config[k] for k in sorted(config)}, f)

    os.makedirs(os.path.dirname(run), exist_ok=True)
    return write_folder(run, write)


def __getattr__(name: str) -> dict[str, dict[str, Any]]:
    """``agents.files.zoo.hyperparams``: rl-zoo3's python-module form of ``--conf-file`` (its exp_manager imports a
    ``--conf-file`` that ends in neither .yml nor .py and reads the module's ``hyperparams``)::

        python -m rl_zoo3.train --algo ppo --env UAVTrack-v0 --gym-packages uavtrack_env --conf-file agents.files.zoo

    The entries of the shipped ``agents/hyperparams/ppo.yml`` that rl-zoo3 can run: those without our
    own keys (:data:`agents.files.hparams.UAVTRACK_KEYS`, the residual and decision agents of train.py), so
    rl-zoo3 says "Hyperparameters not found" for those ids rather than failing inside PPO. Read when
    asked for, not at import."""
    if name == "hyperparams":
        table, _ = load_table("ppo")
        return {k: dict(v) for k, v in table.items() if isinstance(v, dict) and not set(v) & set(UAVTRACK_KEYS)}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


ZOO_MODULES = ("train", "enjoy", "record_video")
"""The rl-zoo3 modules ``python -m agents.files.zoo <module> ...`` runs with the uavtrack ids registered."""


def run_zoo_module(name: str, args: list[str]) -> int:
    """Run ``python -m rl_zoo3.<name> <args>`` in this process after registering the uavtrack ids."""

    if name not in ZOO_MODULES:
        raise ValueError(f"{name!r} is not one of {ZOO_MODULES}")
    for i, a in enumerate(args):  # a missing -f folder: one line, not rl-zoo3's traceback
        folder = args[i + 1] if a in ("-f", "--folder") and i + 1 < len(args) else None
        folder = a.split("=", 1)[1] if a.startswith("--folder=") else folder
        if folder is not None and name != "train" and not os.path.isdir(folder):
            print(f"python -m agents.files.zoo {name}: error: -f {folder}: no such folder", file=sys.stderr)
            return 2
    sys.argv = [f"rl_zoo3.{name}", *args]
    try:
        runpy.run_module(f"rl_zoo3.{name}", run_name="__main__", alter_sys=True)
    except SystemExit as e:  # argparse's --help / errors
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ZOO_MODULES:
        return run_zoo_module(argv[0], argv[1:])

    p = argparse.ArgumentParser(
        prog="python -m agents.files.zoo",
        description=__doc__.splitlines()[0],
        epilog=f"python -m agents.files.zoo {{{','.join(ZOO_MODULES)}}} ARGS...: that rl_zoo3 module, "
        "the ids registered",
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export", help="write an agent folder in rl-zoo3's layout")
    e.add_argument("agent", help="agent folder (model.zip, vecnormalize.json, agent.json)")
    e.add_argument("zoo", help="rl-zoo3 log folder (-f of rl_zoo3.enjoy)")
    e.add_argument("--exp-id", type=int, default=1, help="experiment id: <zoo>/<algo>/<env_id>_<exp id>")
    e.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    args = p.parse_args(argv)

    def run() -> int:
        out = export(args.agent, args.zoo, args.exp_id, args.overwrite)
        print(f"wrote {out}")
        return 0

    return run_main("python -m agents.files.zoo", run)


if __name__ == "__main__":
    sys.exit(main())
