"""Training callbacks: the task's own metrics in TensorBoard.

SB3 logs returns and episode lengths; what the benchmark scores is different (fraction of
the horizon in view, crashes, reacquisitions, pixel error). :class:`TaskMetricsCallback`
runs the current policy, deterministic, on a fixed set of evaluation episodes through the
benchmark's own episode loop (:func:`agents.harness.episodes.run_episodes`, so the numbers are the
harness's) and records the means under ``task/`` in the training logger (TensorBoard when
``tensorboard_log`` is set), e.g. ``task/frac_horizon_detectable``, ``task/left_band``,
``task/reacquisitions``, ``task/rms_px``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from uavtrack_env.frontend import action_space

from ..files.loading import LoadedAgent
from ..files.saving import save_agent
from ..harness.episodes import env_config, run_episodes
from ..harness.metrics import METRIC_TABLE
from ..interface.decision import find_decision
from ..interface.residual import find_spec
from ..wrappers import find_wrapper
from .vecenvs import make_train_vec_env, resolve_vec_env_kind

if TYPE_CHECKING:
    from .options import TrainOptions
    from .runfolder import StopRequest

EVAL_SEED_BASE = 500_000
"""First seed of the periodic-evaluation episodes (disjoint from training and held-out seeds)."""


def _training_vec_normalize(venv):
    """The VecNormalize in an SB3 wrapper stack (or None)."""

    return find_wrapper(venv, VecNormalize)


class TaskMetricsCallback(BaseCallback):
    """Every ``every`` timesteps, the benchmark metrics of ``episodes`` evaluation episodes.

    Parameters
    ----------
    env_id : str
        The env id trained on; ``env_kwargs`` its training overrides.
    seeds : sequence of int
        The evaluation episodes' seeds (fixed: every evaluation sees the same episodes).
    every : int
        Timesteps between evaluations (checked at rollout ends).
    action_low, action_high : arrays
        The physical action bounds (the learner acts in [-1, 1]).
    env_kwargs : dict, optional
        The env overrides of the evaluation episodes (the training ones).
    report : callable, optional
        Called with a copy of each periodic evaluation's dict (``timesteps`` and the metric
        means, :data:`agents.harness.metrics.METRIC_TABLE` names), e.g. to report to a tuner.
    """

    def __init__(
        self,
        env_id: str,
        seeds: Iterable[int],
        every: int,
        action_low: npt.ArrayLike,
        action_high: npt.ArrayLike,
        env_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        report: Callable[[dict[str, float]], object] | None = None,
        algo: str = "ppo",
    ) -> None:
        super().__init__(verbose)
        self.algo = algo
        self.report = report
        self.env_id, self.seeds, self.every = env_id, [int(s) for s in seeds], int(every)
        self.env_kwargs = dict(env_kwargs or {})
        self.low, self.high = np.asarray(action_low), np.asarray(action_high)
        self._next = self.every
        self.history: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        if self.num_timesteps >= self._next:
            self._next = self.num_timesteps + self.every
            out = self.evaluate()
            if self.report is not None:
                self.report(dict(out))

    def evaluate(self) -> dict[str, float]:
        """Run the evaluation episodes now; record and return the metric means."""
        norm = _training_vec_normalize(self.training_env)
        meta = {"env_id": self.env_id, "algo": self.algo, "env_kwargs": self.env_kwargs}
        spec = find_spec(self.training_env)
        if spec is not None:
            meta["residual"] = spec
        decision = find_decision(self.training_env)
        if decision is not None:
            meta["decision"] = decision
        policy = LoadedAgent(self.model, norm, self.low, self.high, meta, path="<training>")
        was_training = norm.training if norm is not None else None
        if norm is not None:
            norm.training = False  # frozen statistics while evaluating
        try:
            rows, _ = run_episodes(policy, self.env_id, self.seeds, batch=len(self.seeds), env_kwargs=self.env_kwargs)
        finally:
            if norm is not None:
                norm.training = was_training
        out: dict[str, float] = {"timesteps": self.num_timesteps}
        for m in METRIC_TABLE:
            vals = [r[m.name] for r in rows if isinstance(r.get(m.name), (int, float, np.floating, np.integer))]
            vals = [float(v) for v in vals if not math.isnan(float(v))]
            if vals:
                out[m.name] = float(np.mean(vals))
                self.logger.record(f"task/{m.name}", out[m.name])
        self.history.append(out)
        return out


def make_callbacks(
    opts: TrainOptions,
    run_dir: str,
    env_id: str,
    n_envs: int,
    norm_kwargs: dict[str, Any],
    train_env: VecEnv,
    train_kwargs: dict[str, Any],
    history: dict | None = None,
    stop: StopRequest | None = None,
    report: Callable[[dict[str, float]], object] | None = None,
) -> CallbackList:
    """The run's callbacks. ``history``: the evaluations to continue (:func:`_eval_history`);
    ``stop``: a :class:`~agents.training.runfolder.StopRequest` whose request ends training at the next env step;
    ``report``: called with each task-metric evaluation (:class:`TaskMetricsCallback`)."""

    class SaveAgentCallback(BaseCallback):
        """Save model + statistics + agent.json into ``folder`` (``{step}`` is formatted).

        ``every`` > 0: whenever the timestep count passes a multiple of ``every`` (so a
        resumed run keeps the schedule of an uninterrupted one); 0: at every call (new best).
        """

        def __init__(self, folder: str, every: int = 0) -> None:
            super().__init__()
            self.folder, self.every, self._last = folder, every, 0

        def _on_training_start(self) -> None:
            self._last = self.model.num_timesteps

        def _save(self):
            folder = self.folder.format(step=f"{self.model.num_timesteps:09d}")
            save_agent(folder, self.model, env_id, opts.algo, self.model.get_vec_normalize_env(), train_kwargs)

        def _on_step(self) -> bool:
            if self.every == 0:  # called by EvalCallback on a new best
                self._save()
            elif self.model.num_timesteps // self.every > self._last // self.every:
                self._last = self.model.num_timesteps
                self._save()
            return True

    class StopCallback(BaseCallback):
        """Ends training at the next env step once ``stop`` was requested (SIGINT)."""

        def _on_step(self) -> bool:
            return stop is None or not stop.requested  # (made only with a stop request)

    checkpoint_freq, eval_freq = opts.checkpoint_freq, opts.eval_freq
    if checkpoint_freq is None or eval_freq is None:  # (train resolves their defaults before)
        raise ValueError("make_callbacks: opts.checkpoint_freq and opts.eval_freq must be set")
    cbs: list[BaseCallback] = []
    if stop is not None:
        cbs.append(StopCallback())
    if checkpoint_freq > 0:
        cbs.append(SaveAgentCallback(os.path.join(run_dir, "checkpoints", "step_{step}"), checkpoint_freq))
    if opts.eval_episodes > 0 and eval_freq > 0:
        n_eval = min(opts.eval_episodes, 8)
        # the same kind of env as training: EvalCallback syncs VecNormalize statistics through equal wrapper stacks
        kind = resolve_vec_env_kind(opts.vec_env)
        seed = EVAL_SEED_BASE + 100 * opts.seed
        eval_env = make_train_vec_env(
            env_id, n_eval, seed, kind, train_kwargs, find_spec(train_env), find_decision(train_env)
        )
        if isinstance(train_env, VecNormalize):
            # frozen statistics: EvalCallback copies the training env's into it before every evaluation
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False, **_eval_norm(norm_kwargs))

        class AtomicEvalCallback(EvalCallback):
            """SB3's EvalCallback, whose log appears complete or not at all: SB3 writes it beside the
            target (``eval/.evaluations.tmp.npz``), then it replaces ``eval/evaluations.npz`` (``os.replace``)."""

            def _on_step(self) -> bool:
                go_on = super()._on_step()
                tmp = os.path.join(run_dir, "eval", ".evaluations.tmp.npz")
                if os.path.isfile(tmp):
                    os.replace(tmp, os.path.join(run_dir, "eval", "evaluations.npz"))
                return go_on

        evaluate = AtomicEvalCallback(
            eval_env,
            n_eval_episodes=opts.eval_episodes,
            eval_freq=max(eval_freq // n_envs, 1),
            callback_on_new_best=SaveAgentCallback(os.path.join(run_dir, "best")),
            log_path=os.path.join(run_dir, "eval"),
            deterministic=True,
            verbose=opts.verbose,
        )
        evaluate.log_path = os.path.join(run_dir, "eval", ".evaluations.tmp")  # np.savez adds .npz
        if history:  # continue the run's evaluations; best/ is replaced only by a better one
            evaluate.evaluations_timesteps = list(history["timesteps"])
            evaluate.evaluations_results = [list(r) for r in history["results"]]
            evaluate.evaluations_length = [list(r) for r in history["ep_lengths"]]
            evaluate.best_mean_reward = float(history["best_mean_reward"])
        cbs.append(evaluate)
    if opts.task_episodes > 0 and eval_freq > 0:
        box = action_space(env_config(env_id, train_kwargs))
        seeds = [EVAL_SEED_BASE + 100 * opts.seed + i for i in range(opts.task_episodes)]
        cbs.append(
            TaskMetricsCallback(
                env_id, seeds, eval_freq, box.low, box.high, train_kwargs, report=report, algo=opts.algo
            )
        )
    return CallbackList(cbs)


def _eval_norm(norm_kwargs):
    return {k: v for k, v in norm_kwargs.items() if k not in ("training", "norm_reward")}


# --------------------------------------------------------------------------- main entry
