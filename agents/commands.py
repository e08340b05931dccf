"""The command-line programs, as functions: the console scripts of the installed package.

=====================  ============================================  ===================================================
console script         in the repository                             function
=====================  ============================================  ===================================================
``uavtrack-train``     ``python train.py``                           :func:`train_main`
``uavtrack-evaluate``  ``python evaluate.py``                        :func:`evaluate_main`
``uavtrack-paper``     ``python -m experiments.paper_reproduction``  :func:`paper_main`
``uavtrack-sweep``     ``python -m agents.scale.sweep``              :func:`agents.scale.sweep.main` (the ``ray`` extra)
``uavtrack-rllib``     ``python -m agents.scale.rllib_train``        :func:`agents.scale.rllib.main` (the ``ray`` extra)
=====================  ============================================  ===================================================

Every output goes under the working directory unless a flag says otherwise: training runs
into ``runs/<env>-<algo>-s<seed>-<time>/``, benchmarks into ``runs/benchmark/<time>/``,
the paper's figures into ``figures/`` (``uavtrack-paper``; ``python -m experiments.paper_reproduction``
run from a checkout keeps writing ``docs/figures``). Nothing is written into the installed package.

Each ``*_main(argv=None, prog=...)`` returns the exit status: 0, 2 for bad input (one line on
stderr, :func:`agents.cli.run_main`), 130 for an interrupted training.
"""

from __future__ import annotations

import difflib
import importlib
import os
import sys
from collections.abc import Sequence
from types import ModuleType

import gymnasium as gym

import uavtrack_env  # noqa: F401  (registers the ids)
from baselines import POLICIES
from uavtrack_env import config_of

from .cli import parse_options, run_main, set_torch_threads
from .files.loaders import loader_for
from .harness import benchmark
from .harness.episodes import (
    default_policies,
    is_import_spec,
    is_registered,
    parse_spec,
    pretrained_agents,
    resolve_import_spec,
)

TRAIN_DOC = "Train a learned agent (PPO) on a uavtrack env, then benchmark it against the baselines."
EVALUATE_DOC = "Benchmark policies on identical seeded episodes: baselines by name, agents by path, module:factory."
PAPER_DOC = "Reproduce Sec VI of Sun & Pack (Figs 4-10) on UAVTrack-Paper-v0."
PAPER_OUT = "figures"
"""``uavtrack-paper``'s default output folder, relative to the working directory."""
PAPER_MODULES = ("experiments.paper_reproduction", "uavtrack_experiments.paper_reproduction")
"""Where ``uavtrack-paper``'s script lives: ``experiments/`` of a checkout (run from its root), else the
installed copy of that folder (pyproject.toml ships ``experiments/`` as ``uavtrack_experiments``)."""


# --------------------------------------------------------------------------- train
def train_main(argv: Sequence[str] | None = None, prog: str = "uavtrack-train") -> int:
    """``uavtrack-train`` / ``python train.py``: options :class:`agents.training.options.TrainOptions`."""
    from .training.options import TrainOptions  # lazy: as the trainer below
    from .training.trainer import train  # lazy: trainer imports SB3 and torch

    opts = parse_options(TrainOptions, TRAIN_DOC, argv, prog)

    def line(out: dict) -> None:  # one line per periodic evaluation (the progress bar is off through a pipe)
        if out.get("done") or "timesteps" not in out:
            return
        keys = ("frac_horizon_detectable", "time_in_view_s", "left_band", "return")
        vals = ", ".join(f"{k} {out[k]:.3f}" for k in keys if isinstance(out.get(k), float))
        print(f"evaluation at {out['timesteps']:,} timesteps (validation episodes): {vals}", flush=True)

    def run() -> int:
        set_torch_threads()
        summary = train(opts, report=None if sys.stdout.isatty() else line)
        if summary.get("interrupted"):
            print(f"training interrupted at {summary['timesteps']} timesteps; saved {summary['checkpoint']}")
            print(f"resume with: {summary['resume_command']}", flush=True)
            return 130
        fps = summary["fps"]
        print(f"run folder: {summary['run_dir']}")
        print(f"final agent: {summary['final']} ({summary['timesteps']} timesteps, {fps:.0f} fps)" if fps else "")
        return 0

    return run_main(prog, run)


# --------------------------------------------------------------------------- evaluate
def check_inputs(opts: benchmark.BenchmarkOptions) -> None:
    """What ``run_benchmark`` would reject once started, checked before it creates any folder:
    the options, the env ids (uavtrack envs), the env kwargs on each id, and the policies (each
    agent loaded once, safely: nothing is unpickled; each ``module:factory`` imported)."""

    from .files.agentfiles import resolve_agent_files  # lazy: agentfiles imports SB3 and torch
    from .files.loading import load_agent  # lazy: loading imports SB3 and torch

    opts.validate()
    loaded = set()
    ours = sorted(k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("uavtrack_env"))
    env_ids = list(opts.env_ids) or sorted(pretrained_agents()) or ["UAVTrack-v0"]  # run_benchmark's default
    for env_id in env_ids:
        if env_id not in ours:
            raise ValueError(f"--env-ids {env_id}: not a uavtrack env (one of {ours})")
        config_of(env_id, **opts.env_kwargs)  # ValueError naming a bad or unknown parameter
        for spec in list(opts.policies) or default_policies(env_id):
            _, target = parse_spec(spec)
            if is_registered(target) or target in loaded:  # baselines and privileged references by name
                continue
            if is_import_spec(target):
                resolve_import_spec(target)  # ValueError naming the module or attribute
            elif loader := loader_for(target):
                loader.load(target)  # e.g. an RLlib run: its safe export (needs Ray), naming the path
            else:
                if not os.path.exists(target) and not os.path.exists(target + ".zip") and os.sep not in target:
                    names = list(POLICIES)
                    near = difflib.get_close_matches(target, names, n=1)
                    hint = f"did you mean {near[0]!r}? " if near else ""
                    raise FileNotFoundError(
                        f"--policies {spec}: {target!r} is neither a registered policy nor an agent folder; {hint}"
                        f"registered: {', '.join(names)} (or an agent folder path, or package.module:factory)"
                    )
                resolve_agent_files(target)  # FileNotFoundError / ValueError naming the path; pickles are refused
                load_agent(target)  # a corrupt model or statistics file, or spaces that do not fit
            loaded.add(target)


def _remove_new_empty_dirs(before: dict[str, bool], watched: list[str]) -> None:
    """Remove the folders under ``watched`` that did not exist in ``before`` and are empty (deepest first)."""
    for root in watched:
        if not os.path.isdir(root):
            continue
        for name in sorted(os.listdir(root)):
            path = os.path.join(root, name)
            if path not in before and os.path.isdir(path) and not os.listdir(path):
                os.rmdir(path)
    for path in reversed(watched):
        if not before.get(path) and os.path.isdir(path) and not os.listdir(path):
            os.rmdir(path)


def evaluate_main(argv: Sequence[str] | None = None, prog: str = "uavtrack-evaluate") -> int:
    """``uavtrack-evaluate`` / ``python evaluate.py``: options :class:`agents.harness.benchmark.BenchmarkOptions`."""

    opts = parse_options(benchmark.BenchmarkOptions, EVALUATE_DOC, argv, prog)

    def run() -> int:
        set_torch_threads()
        check_inputs(opts)
        # a failed run leaves no empty output folder behind (the default one is created at once)
        watched = [opts.out] if opts.out else ["runs", os.path.join("runs", "benchmark")]
        before = {p: os.path.exists(p) for p in watched}
        before.update({os.path.join(w, n): True for w in watched if os.path.isdir(w) for n in os.listdir(w)})
        try:
            result = benchmark.run_benchmark(opts)  # looked up now (tests replace it)
        except KeyboardInterrupt:
            # Ctrl-C: one line, exit 130. The result files are written only once every episode ran, so an
            # interrupted benchmark leaves none (nothing appended to --append-results); its empty folder goes
            _remove_new_empty_dirs(before, watched)
            print(
                f"{prog}: interrupted; no results written (they are written after every episode ran; an interrupt "
                "while writing them can leave an incomplete --out, never a partial --append-results row)",
                file=sys.stderr,
            )
            return 130
        except BaseException:
            _remove_new_empty_dirs(before, watched)
            raise
        print(result["text"])
        print(f"results in {result['out']} ({result['wall_time_s']:.1f} s)")
        for path in result.get("results_files", []):
            print(f"appended to {path}")
        return 0

    return run_main(prog, run)


# --------------------------------------------------------------------------- paper
def paper_main(argv: Sequence[str] | None = None, prog: str = "uavtrack-paper") -> int:
    """``uavtrack-paper``: :func:`experiments.paper_reproduction.main` with the figures in ``./figures`` (or
    ``--out``).

    Every other flag is passed to the script unchanged (``--seed``, ``--no-figures`` ...).
    """

    argv = list(sys.argv[1:] if argv is None else argv)
    if any(a in ("-h", "--help") for a in argv):
        print(
            f"{prog}: {PAPER_DOC}\nThe figures go to ./{PAPER_OUT}/ under the working directory unless --out is "
            f"given (the --out default shown below is that of python -m experiments.paper_reproduction run from a "
            f"checkout).\n"
        )
    if not any(a == "--out" or a.startswith("--out=") for a in argv):
        argv = ["--out", PAPER_OUT, *argv]

    def run() -> int:
        paper_reproduction().main(argv)  # returns the table's rows, not a status
        return 0

    return run_main(prog, run)


def paper_reproduction() -> ModuleType:
    """The paper reproduction's module, the first of :data:`PAPER_MODULES` that imports.

    Imported when called, by name: the experiment scripts sit above ``agents/`` (they import the harness),
    and the one program that runs one finds it where the checkout or the wheel put it.
    """
    for name in PAPER_MODULES:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name is None or not name.startswith(e.name):  # a missing dependency of the script: say so
                raise
    raise ModuleNotFoundError(f"the paper reproduction: none of {', '.join(PAPER_MODULES)} imports")
