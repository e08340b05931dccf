"""Throughput benchmark: ``python -m agents.bench [--quick] [--json out.json]``.

Every figure is printed as a ratio against a reference measured in the same run, on
the same machine, the same way (these machines are noisy; absolute rates are not
comparable across runs):

* single env steps/s through ``gymnasium.make`` (random actions pre-generated, reset
  at episode end) vs Gymnasium's ``Pendulum-v1`` measured the same way;
* vector env env-steps/s at N = 1, 16, 256, 4096 (``gymnasium.make_vec``, our
  :class:`~uavtrack_env.vector_env.UAVTrackVectorEnv`) vs Gymnasium's native
  ``CartPole-v1`` vector env at the same N;
* PPO (default hyper-parameters, n_envs = 64, one torch thread: :func:`main` sets it) training
  fps on :class:`~uavtrack_env.sb3.UAVTrackSB3VecEnv` vs on SB3's ``DummyVecEnv`` of
  single envs; also the rollout (collection) fps alone;
* the PPO recipe of the v1 persistent ids (their yaml entry: decision interval, stack, tracker) training
  fps vs the same recipe on a do-nothing VecEnv with the same spaces (:func:`recipe_fps`);
* the baselines' ``predict`` cost per env-step, single (one observation) and batched
  (64 observations per call).

Each rate is the best of ``--repeats`` interleaved runs (ours, reference, ours, ...).
The JSON file holds every figure and the machine description.

It lives in :mod:`agents` because it times the baselines and SB3 too (``uavtrack_env``
imports neither).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

import uavtrack_env  # noqa: F401  (registers the ids)
from baselines import BacksteppingPolicy, SlidingModePolicy
from uavtrack_env.core import backend

if TYPE_CHECKING:
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnv
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

ENV_ID = "UAVTrack-v0"
RECIPES = (
    ("UAVTrack-Persistent-v1", "ppo", None),
    ("UAVTrack-Persistent-v1", "ppo", "ppo_tracker.yml"),
    ("UAVTrack-Persistent-v1", "ppo_lstm", None),
)
"""The PPO study's recipes :func:`recipe_fps` times against the do-nothing VecEnv: (env id, algorithm, yaml file in
``agents/hyperparams``, None: the algorithm's own); the Maneuver id shares each. The last is the best so far."""


def _machine():
    # stable-baselines3's get_system_info plus the other versions
    from .files.saving import package_versions  # lazy: saving imports SB3 and torch

    info: dict[str, Any] = {
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "UAVTRACK_NO_NUMBA": os.environ.get("UAVTRACK_NO_NUMBA", ""),
        "UAVTRACK_THREADS": os.environ.get("UAVTRACK_THREADS", ""),
        **package_versions(),
    }
    info.setdefault("numba", None)  # the optional ``fast`` extra
    try:
        with open("/proc/cpuinfo") as fh:
            names = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        info["cpu_model"] = names[0] if names else ""
        info["loadavg_at_start"] = os.getloadavg()
    except OSError:
        pass

    info["uavtrack_backend"] = backend().name
    return info


def _best(fns: Sequence[Callable[[], float]], repeats: int) -> list[float]:
    """Interleave the callables ``repeats`` times; the best (max) rate of each."""
    best = [0.0] * len(fns)
    for _ in range(repeats):
        for j, f in enumerate(fns):
            best[j] = max(best[j], f())
    return best


# ---------------------------------------------------------------------- single env
def single_env_rate(env_id: str, steps: int, seed: int = 0) -> float:
    """Steps/s of ``gymnasium.make(env_id)`` with pre-generated random actions."""

    env = gym.make(env_id)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    for a in actions[:10]:  # warm-up (first-step checks, compiled-code load)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    env.reset(seed=seed)
    step, reset = env.step, env.reset
    t0 = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


# ---------------------------------------------------------------------- vector env
def vector_env_rate(env_id: str, n: int, steps: int, seed: int = 0) -> float:
    """Env-steps/s of ``gymnasium.make_vec(env_id, n, vectorization_mode="vector_entry_point")``."""

    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    env.reset(seed=seed)
    for a in actions[:3]:
        env.step(a)
    step = env.step
    t0 = time.perf_counter()
    for a in actions:
        step(a)
    rate = n * steps / (time.perf_counter() - t0)
    env.close()
    return rate


# ---------------------------------------------------------------------- PPO
def ppo_fps(
    vectorized: bool, n_envs: int, total_timesteps: int, ppo_kwargs: dict[str, Any], seed: int = 0
) -> tuple[float, float]:
    """(training fps, rollout fps) of SB3 PPO on ``n_envs`` envs of UAVTrack-v0."""
    from stable_baselines3 import PPO  # lazy: SB3 imports torch
    from stable_baselines3.common.callbacks import BaseCallback  # lazy: SB3 imports torch

    from uavtrack_env.sb3 import make_sb3_vec_env  # lazy: the SB3 adapter imports torch

    class RolloutClock(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.collect, self.steps = 0.0, 0

        def _on_rollout_start(self):
            self._t, self._n = time.perf_counter(), self.model.num_timesteps

        def _on_rollout_end(self):
            self.collect += time.perf_counter() - self._t
            self.steps += self.model.num_timesteps - self._n

        def _on_step(self):
            return True

    venv = make_sb3_vec_env(ENV_ID, n_envs, seed=seed, vectorized=vectorized)
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **ppo_kwargs)
    clock = RolloutClock()
    t0 = time.perf_counter()
    model.learn(total_timesteps, callback=clock)
    total = time.perf_counter() - t0
    venv.close()
    return model.num_timesteps / total, clock.steps / clock.collect


def _learn_fps(model, n_envs: int, rollouts: int) -> float:
    """Timesteps/s of ``model.learn`` over ``rollouts`` rollouts of ``n_envs`` envs, after one warm-up rollout
    (compilation, first allocations)."""
    per = n_envs * model.n_steps
    model.learn(per)
    t0 = time.perf_counter()
    model.learn(per * rollouts, reset_num_timesteps=False)
    return per * rollouts / (time.perf_counter() - t0)


def zero_vec_env(n_envs: int, observation_space: spaces.Box, action_space: spaces.Space) -> VecEnv:
    """The do-nothing reference of :func:`recipe_fps`: an SB3 ``VecEnv`` of ``n_envs`` envs with these spaces that
    returns zero observations and rewards and never ends an episode, so that training on it times the learner and
    the policy's inference alone (SB3 imported here, when it is used)."""
    from stable_baselines3.common.vec_env import VecEnv  # lazy: SB3 imports torch

    class _Zero(VecEnv):
        def __init__(self) -> None:
            VecEnv.__init__(self, n_envs, observation_space, action_space)
            self._obs = np.zeros((n_envs, *observation_space.shape), observation_space.dtype)
            self._rew, self._done = np.zeros(n_envs, np.float32), np.zeros(n_envs, bool)

        def reset(self) -> VecEnvObs:
            return self._obs.copy()

        def step_async(self, actions: np.ndarray) -> None:
            pass

        def step_wait(self) -> VecEnvStepReturn:
            return self._obs.copy(), self._rew.copy(), self._done.copy(), [{} for _ in range(self.num_envs)]

        def close(self) -> None:
            pass

        def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
            return [None] * self.num_envs

        def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
            pass

        def env_method(self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list[Any]:
            return [None] * self.num_envs

        def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
            return [False] * self.num_envs

    return _Zero()


def recipe_fps(
    env_id: str,
    rollouts: int,
    overrides: dict[str, Any] | None = None,
    seed: int = 0,
    repeats: int = 2,
    algo: str = "ppo",
    hyperparams: str | None = None,
) -> dict[str, Any]:
    """Training fps of ``env_id``'s recipe for ``algo`` (its entry in the yaml file ``hyperparams``, a name in
    ``agents/hyperparams`` or a path, None: ``<algo>.yml``; ``overrides`` on top: decision interval, stack,
    tracker, normalisation, network) on the training env stack of ``train.py`` against the same
    recipe on a :func:`zero_vec_env` with the same spaces and number of envs, interleaved ``repeats``
    times (best of each), ``rollouts`` rollouts each after one warm-up rollout. fps counts the learner's
    timesteps (decisions, when the recipe holds actions for k frames). The ratio says whether the env and
    its adapter limit training (1: the learner is the limit)."""
    from stable_baselines3.common.vec_env import VecNormalize  # lazy: SB3 imports torch

    from .files.agentfiles import algo_class, box_of  # lazy: agentfiles imports SB3 and torch
    from .files.hparams import (  # lazy: hparams imports SB3 and torch
        HYPERPARAMS_DIR,
        apply_overrides,
        load_hyperparams,
        policy_network,
        split_hyperparams,
    )
    from .training.vecenvs import make_train_vec_env  # lazy: vecenvs imports SB3 and torch

    if hyperparams is not None and os.sep not in hyperparams:
        hyperparams = os.path.join(HYPERPARAMS_DIR, hyperparams)
    hp = load_hyperparams(env_id, algo, hyperparams)
    if overrides:
        hp = apply_overrides(hp, overrides, algo, f"recipe overrides of {env_id}")
    algo_kwargs, setup = split_hyperparams(hp, env_id)
    policy = policy_network(algo, setup, algo_kwargs, env_id)
    n_envs = int(setup["n_envs"])

    def one(null: bool) -> float:
        venv = make_train_vec_env(env_id, n_envs, seed, "fast", setup["env_kwargs"], None, setup.get("decision"))
        if null:
            spaces = box_of(venv.observation_space, "recipe_fps"), venv.action_space
            venv.close()
            venv = zero_vec_env(n_envs, *spaces)
        norm = setup.get("normalize")
        if norm:
            venv = VecNormalize(venv, gamma=algo_kwargs.get("gamma", 0.99), **(norm if isinstance(norm, dict) else {}))
        model = algo_class(algo)(policy, venv, seed=seed, device="cpu", verbose=0, **algo_kwargs)
        shapes[null] = (model.observation_space.shape, model.action_space.shape)
        fps = _learn_fps(model, n_envs, rollouts)
        venv.close()
        return fps

    shapes: dict[bool, tuple[Any, Any]] = {}  # do-nothing? -> (observation, action) shapes
    ours, ref = _best([lambda: one(False), lambda: one(True)], repeats)
    name = os.path.basename(hyperparams or f"{algo}.yml")
    return {"env_id": env_id, "algo": algo, "hyperparams": name, "overrides": overrides or {}, "n_envs": n_envs,
            "decision": setup.get("decision"),
            "fps": ours, "do_nothing_fps": ref, "ratio": ours / ref,
            "spaces": shapes[False], "do_nothing_spaces": shapes[True]}  # fmt: skip


def ppo_yaml_fps(env_id: str, rollouts: int, seed: int = 0) -> dict[str, Any]:
    """Training fps of PPO with ``env_id``'s own hyper-parameters (``agents/hyperparams/ppo.yml``:
    n_envs, n_steps, batch, epochs, network; the training env stack of ``train.py``), over
    ``rollouts`` rollouts after one warm-up rollout."""
    from stable_baselines3 import PPO  # lazy: SB3 imports torch
    from stable_baselines3.common.vec_env import VecNormalize  # lazy: SB3 imports torch

    from .files.hparams import load_hyperparams, split_hyperparams  # lazy: hparams imports SB3 and torch
    from .training.vecenvs import make_train_vec_env  # lazy: vecenvs imports SB3 and torch

    algo_kwargs, setup = split_hyperparams(load_hyperparams(env_id))
    n_envs = int(setup["n_envs"])
    venv = make_train_vec_env(env_id, n_envs, seed, "fast", setup["env_kwargs"], setup.get("residual"))
    norm = setup.get("normalize")
    if norm:
        venv = VecNormalize(venv, gamma=algo_kwargs.get("gamma", 0.99), **(norm if isinstance(norm, dict) else {}))
    model = PPO(setup.get("policy", "MlpPolicy"), venv, seed=seed, device="cpu", verbose=0, **algo_kwargs)
    fps = _learn_fps(model, n_envs, rollouts)
    venv.close()
    return {"env_id": env_id, "n_envs": n_envs, "n_steps": model.n_steps, "batch_size": model.batch_size,
            "n_epochs": model.n_epochs, "timesteps": n_envs * model.n_steps * rollouts, "fps": fps}  # fmt: skip


# ---------------------------------------------------------------------- baselines
def baseline_predict_cost(steps: int, n_batch: int = 64, seed: int = 0) -> dict[str, dict[str, float]]:
    """Seconds per env-step of each baseline's predict, single and batched."""

    out = {}
    for cls in (BacksteppingPolicy, SlidingModePolicy):
        env = gym.make(ENV_ID)
        pol = cls(env)
        obs, _ = env.reset(seed=seed)
        start, spent = True, 0.0
        for _ in range(steps):
            t0 = time.perf_counter()
            a, _ = pol.predict(obs, episode_start=np.array([start]))
            spent += time.perf_counter() - t0
            obs, _, term, trunc, _ = env.step(a)
            start = term or trunc
            if start:
                obs, _ = env.reset()
        venv = gym.make_vec(ENV_ID, num_envs=n_batch, vectorization_mode="vector_entry_point")
        pol_b = cls(venv)
        obs, _ = venv.reset(seed=seed)
        starts, spent_b, calls = np.ones(n_batch, dtype=bool), 0.0, max(10, steps // n_batch)
        for _ in range(calls):
            t0 = time.perf_counter()
            a, _ = pol_b.predict(obs, episode_start=starts)
            spent_b += time.perf_counter() - t0
            obs, _, term, trunc, _ = venv.step(a)
            starts = term | trunc
        out[cls.__name__] = {"single_s_per_step": spent / steps, "batched_s_per_env_step": spent_b / (calls * n_batch)}
    return out


# ---------------------------------------------------------------------- main
def run(
    quick: bool = False, repeats: int | None = None, ppo: bool = True, sizes: Sequence[int] = (1, 16, 256, 4096)
) -> dict[str, Any]:
    """Run every section; returns the results dict (also printed)."""
    repeats = repeats or (2 if quick else 3)
    res: dict[str, Any] = {"machine": _machine(), "quick": quick, "repeats": repeats}
    print(f"agents.bench ({'quick' if quick else 'full'}), backend {res['machine']['uavtrack_backend']}")
    print(f"machine: {res['machine'].get('cpu_model', '')}, {res['machine']['cpu_count']} cpus, {platform.platform()}")

    t0 = time.perf_counter()
    # compile / load compiled code outside the timings
    single_env_rate(ENV_ID, 20)
    vector_env_rate(ENV_ID, 4, 5)
    res["warmup_s"] = time.perf_counter() - t0

    steps = 5_000 if quick else 50_000
    ours, ref = _best([lambda: single_env_rate(ENV_ID, steps), lambda: single_env_rate("Pendulum-v1", steps)], repeats)
    res["single"] = {"env_id": ENV_ID, "steps": steps, "uavtrack": ours, "pendulum": ref, "ratio": ours / ref}
    print(f"\nsingle env (gymnasium.make, {steps} steps)")
    print(f"  {ENV_ID:>20s} {ours:12,.0f} steps/s   Pendulum-v1 {ref:12,.0f} steps/s   ratio {ours / ref:5.2f}x")

    budget = 200_000 if quick else 2_000_000
    res["vector"] = []
    print("\nvector env (gymnasium.make_vec, vector_entry_point), env-steps/s")
    print(f"  {'N':>5s} {'UAVTrack-v0':>14s} {'CartPole-v1':>14s} {'ratio':>7s}")
    for n in sizes:
        T = int(max(20, min(20_000, budget // n)))
        ours, ref = _best(
            [lambda n=n, T=T: vector_env_rate(ENV_ID, n, T), lambda n=n, T=T: vector_env_rate("CartPole-v1", n, T)],
            repeats,
        )
        res["vector"].append({"n": n, "steps": T, "uavtrack": ours, "cartpole": ref, "ratio": ours / ref})
        print(f"  {n:5d} {ours:14,.0f} {ref:14,.0f} {ours / ref:6.2f}x")
    v = {r["n"]: r["uavtrack"] for r in res["vector"]}
    if 16 in v and 4096 in v:
        res["vector_scaling_16_to_4096"] = v[4096] / v[16]
        print(f"  scaling N=16 -> 4096: env-steps/s x{v[4096] / v[16]:.1f} (256x more envs)")

    if ppo:
        n_envs = 64
        if quick:
            kw, total = {"n_steps": 128, "batch_size": 512, "n_epochs": 2}, 64 * 128 * 2
            label = "quick: n_steps=128, batch_size=512, n_epochs=2"
        else:
            kw, total = {}, 64 * 2048  # SB3 defaults: one rollout of n_steps=2048 per env, 10 epochs
            label = "SB3 default hyper-parameters"
        (ours, ours_roll), (ref, ref_roll) = ppo_fps(True, n_envs, total, kw), ppo_fps(False, n_envs, total, kw)
        res["ppo"] = {
            "n_envs": n_envs,
            "total_timesteps": total,
            "hyperparameters": label,
            "vector_fps": ours,
            "dummy_fps": ref,
            "ratio": ours / ref,
            "vector_rollout_fps": ours_roll,
            "dummy_rollout_fps": ref_roll,
            "rollout_ratio": ours_roll / ref_roll,
        }
        import torch  # lazy: torch is slow to import

        print(f"\nPPO, n_envs={n_envs}, {total} timesteps ({label}), torch threads {torch.get_num_threads()}")
        print(f"  training fps: UAVTrackSB3VecEnv {ours:9,.0f}   DummyVecEnv {ref:9,.0f}   ratio {ours / ref:5.2f}x")
        print(
            f"  rollout fps:  UAVTrackSB3VecEnv {ours_roll:9,.0f}   DummyVecEnv {ref_roll:9,.0f}"
            f"   ratio {ours_roll / ref_roll:5.2f}x"
        )

    if ppo:
        pursuit = ppo_yaml_fps("UAVTrack-v0", 2 if quick else 6)
        persistent = ppo_yaml_fps("UAVTrack-Persistent-v0", 2 if quick else 6)
        res["ppo_yaml"] = {"pursuit": pursuit, "persistent": persistent, "ratio": persistent["fps"] / pursuit["fps"]}
        print("\nPPO with each id's own yaml (agents/hyperparams/ppo.yml), training fps")
        for r in (pursuit, persistent):
            print(
                f"  {r['env_id']:>24s}  {r['n_envs']:4d} envs x {r['n_steps']:5d} steps, batch {r['batch_size']:5d}, "
                f"{r['n_epochs']:2d} epochs: {r['fps']:9,.0f} fps"
            )
        print(f"  ratio persistent / pursuit: {persistent['fps'] / pursuit['fps']:.1f}x")

    if ppo:
        res["ppo_recipe"] = []
        print("\nPPO recipes of the v1 persistent ids against a do-nothing VecEnv (same spaces, envs, learner)")
        for env_id, algo, yml in RECIPES:
            r = recipe_fps(env_id, 1 if quick else 4, repeats=repeats, algo=algo, hyperparams=yml)
            res["ppo_recipe"].append(r)
            print(
                f"  {env_id} {r['hyperparams']:>16s} {r['n_envs']:4d} envs, decision {r['decision']}: "
                f"{r['fps']:9,.0f} fps, do-nothing {r['do_nothing_fps']:9,.0f} fps, ratio {r['ratio']:5.2f}"
            )

    b = baseline_predict_cost(500 if quick else 3000)
    res["baselines"] = b
    print("\nbaselines predict cost")
    for name, r in b.items():
        print(
            f"  {name:>20s} single {r['single_s_per_step'] * 1e6:8.1f} us/step   "
            f"batched (64) {r['batched_s_per_env_step'] * 1e6:8.1f} us/env-step"
        )
    return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(prog="python -m agents.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    p.add_argument("--json", metavar="PATH", help="write the results (and machine description) here")
    p.add_argument("--repeats", type=int, default=None, help="interleaved repeats per figure (best kept)")
    p.add_argument("--no-ppo", action="store_true", help="skip the PPO section")
    a = p.parse_args(argv)
    import torch  # lazy: torch is slow to import

    torch.set_num_threads(1)  # the measurement protocol: PPO figures at one torch thread
    res = run(quick=a.quick, repeats=a.repeats, ppo=not a.no_ppo)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(res, fh, indent=2, default=str)
        print(f"\nwrote {a.json}")
    return res


if __name__ == "__main__":
    main()
