"""The options of a training run (``python train.py``): :class:`TrainOptions`, every field a command-line flag.

Its own module, light to import (no SB3, no torch), so that the trainer's helpers (callbacks, the run folder) and
the sweep's spec can name the options without importing the trainer.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

import uavtrack_env  # noqa: F401  (registers the ids)

from ..files.hparams import ALGOS
from ..harness.episodes import HELDOUT_SEED_BASE


@dataclass
class TrainOptions:
    """Options of ``python train.py`` (every field is a command-line flag, its help in ``metadata``).

    ``timesteps`` is the total budget of the run: a resumed run trains until the
    model's timestep count reaches it. ``None`` takes ``n_timesteps`` from the yaml.
    """

    env_id: str = field(default="UAVTrack-v0", metadata={"help": "registered env id to train on"})
    algo: str = field(
        default="ppo",
        metadata={"help": "algorithm: ppo, the one with tuned hyper-parameters shipped (agents/hyperparams/ppo.yml)"},
    )
    timesteps: int | None = field(
        default=None, metadata={"help": "total timesteps of the run; None: the yaml's n_timesteps"}
    )
    n_envs: int | None = field(default=None, metadata={"help": "parallel training envs; None: the yaml's n_envs"})
    seed: int = field(default=0, metadata={"help": "run seed in [0, 1000): training envs use seed..seed+n_envs-1"})
    out: str | None = field(default=None, metadata={"help": "run folder; None: runs/<env>-<algo>-s<seed>-<time>"})
    resume: str | None = field(
        default=None, metadata={"help": "checkpoint folder to resume from (model + normalisation stats)"}
    )
    eval_episodes: int = field(
        default=8, metadata={"help": "episodes per periodic evaluation (keeps the best model); 0: none"}
    )
    eval_freq: int | None = field(
        default=None,
        metadata={"help": "timesteps between periodic evaluations; None: max(50,000, budget / 20); 0: none"},
    )
    checkpoint_freq: int | None = field(
        default=None, metadata={"help": "timesteps between checkpoints; None: max(100,000, budget / 10); 0: none"}
    )
    task_episodes: int = field(
        default=16,
        metadata={"help": "episodes of the task-metric evaluation (TensorBoard task/*) at each periodic evaluation"},
    )
    bench_episodes: int = field(
        default=20, metadata={"help": "episodes of the final benchmark against both baselines; 0: skip"}
    )
    vec_env: str = field(default="auto", metadata={"help": "auto | fast (native vector env) | dummy | subproc"})
    progress_bar: bool = field(default=True, metadata={"help": "show a progress bar"})
    hyperparams: str | None = field(
        default=None, metadata={"help": "a yaml file to read instead of agents/hyperparams/<algo>.yml"}
    )
    verbose: int = field(default=0, metadata={"help": "SB3 verbosity"})
    overwrite: bool = field(
        default=False, metadata={"help": "replace the contents of a non-empty --out (otherwise refused)"}
    )
    env_kwargs: dict[str, Any] = field(
        default_factory=dict, metadata={"help": "env overrides for training, on top of the yaml's env_kwargs"}
    )
    hp: dict[str, Any] = field(
        default_factory=dict,
        metadata={
            "help": "hyper-parameter overrides on top of the yaml entry, e.g. '{\"learning_rate\": 1e-4}' "
            "(same names and rules as the yaml; recorded in run.json)"
        },
    )

    def validate(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo = {self.algo!r} must be one of {ALGOS}")
        if self.timesteps is not None and self.timesteps < 1:
            raise ValueError(f"timesteps = {self.timesteps} must be >= 1")
        if self.n_envs is not None and self.n_envs < 1:
            raise ValueError(f"n_envs = {self.n_envs} must be >= 1")
        if not 0 <= self.seed < 1000:
            raise ValueError(
                f"seed = {self.seed} must be in [0, 1000) (keeps training and evaluation seeds below "
                f"the held-out benchmark seeds starting at {HELDOUT_SEED_BASE})"
            )
        if self.eval_episodes < 0 or self.bench_episodes < 0:
            raise ValueError("eval_episodes and bench_episodes must be >= 0")
        if self.vec_env not in ("auto", "fast", "dummy", "subproc"):
            raise ValueError(f"vec_env = {self.vec_env!r} must be one of auto, fast, dummy, subproc")
        if (self.eval_freq or 0) < 0 or (self.checkpoint_freq or 0) < 0 or self.task_episodes < 0:
            raise ValueError("eval_freq, checkpoint_freq and task_episodes must be >= 0")
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs = {self.env_kwargs!r} must be a dict (a JSON object)")
        if not isinstance(self.hp, dict):
            raise ValueError(f"hp = {self.hp!r} must be a dict (a JSON object) of hyper-parameters")
        check_train_env_id(self.env_id)


def check_train_env_id(env_id: str) -> None:
    """ValueError unless ``env_id`` is a registered uavtrack env."""

    ours = sorted(k for k, spec in gym.registry.items() if str(spec.entry_point).startswith("uavtrack_env"))
    if env_id.removeprefix("uavtrack_env:") not in ours:
        raise ValueError(f"env_id = {env_id!r} is not a uavtrack env (one of {ours})")
