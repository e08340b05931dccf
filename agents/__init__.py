"""Learned agents for uavtrack: PPO (and SAC) training, loading, and the benchmark harness.

- :mod:`agents.training`: ``train(TrainOptions(...))``, the loop behind ``python train.py``.
- :mod:`agents.loading`: ``load_agent(path)``, a saved agent as a policy with the
  baselines' ``predict`` protocol (raw observations in, physical-unit actions out).
- :mod:`agents.benchmark`: ``run_benchmark(BenchmarkOptions(...))``, behind ``python evaluate.py``.
- :mod:`agents.wrappers`: unit-action wrappers; VecNormalize statistics file name.
- ``agents/hyperparams/*.yml``: per-env-id hyper-parameters (rl-zoo3 format).
- ``agents/pretrained/<env-id>/``: committed agents with their model cards.
"""

from .loading import LoadedAgent, load_agent

__all__ = ["LoadedAgent", "load_agent"]
