"""The training env stacks: the batched SB3 VecEnv (or DummyVecEnv / SubprocVecEnv) with unit actions."""

from __future__ import annotations

import multiprocessing
import signal

import gymnasium as gym
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

import uavtrack_env  # noqa: F401  (registers the ids)
from uavtrack_env.sb3 import make_sb3_vec_env

from ..interface.decision import DEFAULT, DecisionVecWrapper, check_decision
from ..interface.residual import ResidualVecWrapper
from ..wrappers import UnitActionVecWrapper, UnitActionWrapper


def resolve_vec_env_kind(kind: str) -> str:
    """``"auto"`` -> ``"fast"`` (the batched vector env of :mod:`uavtrack_env.sb3`); others unchanged."""
    return "fast" if kind == "auto" else kind


def make_train_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    kind: str = "auto",
    env_kwargs: dict | None = None,
    residual: dict | None = None,
    decision: dict | None = None,
) -> VecEnv:
    """An SB3 VecEnv of ``n_envs`` envs with unit actions (not yet normalised).

    ``residual`` (a spec of :mod:`agents.interface.residual`): the unit actions are residuals on that
    baseline's command (the batched env only). ``decision`` (:func:`agents.interface.decision.check_decision`):
    act every ``frames`` frames on a stack of ``stack`` observations
    (:class:`~agents.interface.decision.DecisionVecWrapper`).

    ``kind``: ``"fast"`` (or ``"auto"``) the batched vector env of :mod:`uavtrack_env.sb3`,
    ``"dummy"``/``"subproc"`` SB3's wrappers of single envs (the subproc workers import
    :mod:`uavtrack_env` themselves and ignore SIGINT: Ctrl-C is the main process's to handle).
    """

    decision = check_decision(decision)
    if decision != DEFAULT:
        if residual is not None:
            raise ValueError("decision: a residual agent with a decision interval or stack is not supported")
        return DecisionVecWrapper(make_train_vec_env(env_id, n_envs, seed, kind, env_kwargs), **decision)
    env_kwargs = dict(env_kwargs or {})
    kind = resolve_vec_env_kind(kind)
    if residual is not None and kind != "fast":
        raise ValueError(f"vec_env = {kind!r}: a residual agent trains on the batched env only (--vec-env fast)")
    if kind == "fast":
        venv = make_sb3_vec_env(env_id, n_envs, seed, monitor=True, **env_kwargs)
        if residual is not None:
            return ResidualVecWrapper(venv, residual)
        return UnitActionVecWrapper(venv)
    if kind == "subproc":
        return make_vec_env(
            _make_env,
            n_envs,
            seed,
            wrapper_class=_worker_wrapper,
            vec_env_cls=SubprocVecEnv,
            env_kwargs=dict(env_id=env_id, **env_kwargs),
        )
    return make_vec_env(
        env_id,
        n_envs=n_envs,
        seed=seed,
        wrapper_class=UnitActionWrapper,
        vec_env_cls=DummyVecEnv,
        env_kwargs=env_kwargs,
    )


def _make_env(env_id: str, **env_kwargs):
    """``gym.make`` after registering the uavtrack ids (module level: a subproc worker imports it)."""

    return gym.make(env_id, **env_kwargs)


def _worker_wrapper(env):
    """:class:`UnitActionWrapper`; in a worker process also ignore SIGINT (the main process stops the run)."""

    if multiprocessing.parent_process() is not None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return UnitActionWrapper(env)


# --------------------------------------------------------------------------- saving
