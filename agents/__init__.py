"""Learned agents for uavtrack: PPO training, loading (PPO and SAC agents), and the benchmark harness.

- :mod:`agents.training.trainer`: ``train(TrainOptions(...))``, the loop behind ``python train.py`` (its options:
  :mod:`agents.training.options`).
- :mod:`agents.files.loading`: ``load_agent(path)``, a saved agent as a policy with the
  baselines' ``predict`` protocol (raw observations in, physical-unit actions out).
- :mod:`agents.harness.benchmark`: ``run_benchmark(BenchmarkOptions(...))``, behind ``python evaluate.py``.
- :mod:`agents.commands`: the command-line programs (console scripts ``uavtrack-train``,
  ``uavtrack-evaluate``, ``uavtrack-paper``).
- :mod:`agents.files.zoo`: export to rl-zoo3's layout; run rl-zoo3's modules with the ids registered.
- :mod:`agents.wrappers`: unit-action wrappers; VecNormalize statistics file name.
- ``agents/hyperparams/*.yml``: per-env-id hyper-parameters (rl-zoo3 format).
- ``agents/pretrained/<env-id>/``: committed agents with their model cards.
"""

from typing import Any

__all__ = ["LoadedAgent", "load_agent"]


def __getattr__(name: str) -> Any:
    # the documented front door (agents.load_agent); lazy, so that importing any room of agents skips torch
    if name in __all__:
        from .files import loading  # lazy: loading imports SB3 and torch

        return getattr(loading, name)
    raise AttributeError(name)
