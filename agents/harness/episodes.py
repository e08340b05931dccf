"""Policies on batches of seeded episodes: policy resolution, env batches, the episode loop.

Policies are given as strings: a registered policy by name (any key of
:data:`baselines.POLICIES`), a saved agent by path (an SB3 agent folder, or a folder that a registered loader
claims, :mod:`agents.files.loaders`: an RLlib run folder of :mod:`agents.scale.rllib`), or your own policy as
``package.module:factory`` (:func:`is_import_spec`), each optionally labelled ``label=...``
(:func:`parse_spec`). A factory (a class works) is called with a gymnasium env of the
episodes' id and env kwargs, ``factory(env)``, and returns the policy; the module is imported
with the working directory on ``sys.path`` (as ``python -m`` would). Each must follow SB3's
predict protocol on a batch of raw observations, returning physical-unit actions (see
:mod:`baselines.policy`). A batch of episodes runs at once: through the batched vector env when it exists
(``uavtrack_env.vector_env``), else through a list of single envs; the policy always
receives the whole batch (finished episodes keep their last observation and their actions
are ignored), so per-episode filters stay aligned.

Roles (:func:`policy_role`): a registered policy is a ``"baseline"`` unless its class sets
``privileged = True``: then it is a ``"privileged"`` reference (it reads the ground truth; an
upper reference, the tables' ceiling row, never paired against the baselines); anything else
is an ``"agent"``.

PRIVILEGED POLICIES get the truth: before EVERY ``predict`` the loop calls
``policy.observe_truth(truth)`` with the truth of the frame the observation shows, a dict of
arrays with a leading batch axis keyed by :data:`uavtrack_env.state.TRUTH_KEYS` (the env's
``info`` schema: ``uav_ned``, ``uav_attitude``, ``target_ned``, ``range``, ``time`` ...);
finished rows keep their last truth, as they keep their last observation. No other policy
sees it.

OBSERVERS: :func:`run_episodes` is the project's one rollout loop; what a study records per frame beyond the
metrics (an estimator's range, the truth, a mode) it records through ``observe``, a callable the loop calls after
every ``predict`` and once after the last step (:data:`Observer`). Observing changes no output.

Per-episode metrics: :mod:`agents.harness.metrics` (:data:`METRICS`, declared once in
:data:`~agents.harness.metrics.METRIC_TABLE`), from the frames of the loop, plus ``end_reason`` (one of
:data:`END_REASONS`).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any, TypeGuard

import gymnasium as gym
import numpy as np

import uavtrack_env  # noqa: F401
from baselines import POLICIES
from baselines.policy import PolicyFactory
from uavtrack_env import config_of, state, task

from ..files.loaders import loader_for
from ..files.safeio import read_json
from ..files.tuned_law import pretrained_env_ids
from .metrics import Tally, is_persistent

if TYPE_CHECKING:
    from baselines.policy import Policy
    from uavtrack_env.params import EnvConfig

Observer = Callable[[int, np.ndarray, "np.ndarray | None", dict[str, np.ndarray], np.ndarray], None]
"""``observe(frame, obs, action, truth, active)``, called by the loop of :func:`run_episodes` for each batch
(chunk) of episodes, row ``i`` the chunk's episode ``i``:

- after every ``predict``, before the step: ``frame`` the index of the frame the batch's observation shows
  (0: the reset), ``obs`` the observation the policy saw (n, obs_dim), ``action`` its action (n, 2) as
  float64 (before the clip), ``truth`` the truth of that frame (:data:`uavtrack_env.state.TRUTH_KEYS`, a
  leading batch axis), ``active`` the rows whose episode runs at that frame (a finished row keeps its last
  observation and truth: the frame it ended on);
- once after the batch's last step, with ``action=None`` and no row active: the frame the last episodes
  ended on (their ``obs`` and ``truth``), which no ``predict`` saw.

So the frames of row ``i`` are the calls while it is active, and the first call after, its last frame.
The arguments are copies; what the observer does with the policy (read its diagnostics, run more of it) is
its own affair."""
END_REASONS = tuple(r for r in task.END_REASONS if r)
"""The ways an episode ends (:data:`uavtrack_env.task.END_REASONS` without the running code)."""
PRETRAINED_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)), "pretrained")
_Step = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray], list[str]]
"""What a batch's ``step`` returns: observations, rewards, terminated, truncated, truth, end reasons."""


# --------------------------------------------------------------------------- policies
def policy_registry() -> dict[str, PolicyFactory]:
    return POLICIES


HELDOUT_SEED_BASE = 1_000_000
"""Seed of held-out episode 0 (training uses seeds < 1000, periodic evaluation 500,000 + ...)."""


def is_registered(name: object) -> TypeGuard[str]:
    """Whether ``name`` is a key of :data:`baselines.POLICIES` (read now, so registrations count)."""
    return isinstance(name, str) and name in policy_registry()


def is_privileged(target: object) -> bool:
    """Whether ``target`` (a registered name, a ``module:factory``, a policy class or object) reads the
    ground truth (``privileged = True``; see the module docstring)."""
    if is_registered(target):
        target = policy_registry()[target]
    elif is_import_spec(target):
        target = resolve_import_spec(target)
    return bool(getattr(target, "privileged", False)) if not isinstance(target, str) else False


def is_baseline(name: object) -> bool:
    """Whether ``name`` is a registered policy that is not privileged (a baseline to compare against)."""
    return is_registered(name) and not is_privileged(name)


def policy_role(target: object) -> str:
    """``"privileged"``, ``"baseline"`` (a registered, unprivileged name) or ``"agent"``."""
    return "privileged" if is_privileged(target) else "baseline" if is_baseline(target) else "agent"


def available_baselines() -> list[str]:
    """The baseline names, in :data:`baselines.POLICIES` order (privileged references left out)."""
    return [name for name in policy_registry() if is_baseline(name)]


def privileged_references() -> list[str]:
    """The privileged reference names in :data:`baselines.POLICIES` (upper references, not baselines)."""
    return [name for name in policy_registry() if is_privileged(name)]


def pretrained_agents(root: str = PRETRAINED_DIR) -> dict[str, str]:
    """``{env_id: folder}`` of the committed agents (folders holding an ``agent.json``)."""
    out: dict[str, str] = {}
    if not os.path.isdir(root):
        return out
    for name in sorted(os.listdir(root)):
        folder = os.path.join(root, name)
        meta = os.path.join(folder, "agent.json")
        if os.path.isfile(meta):
            out[read_json(meta, "pretrained agent").get("env_id", name)] = folder
    return out


TUNED_LAW = "supervised_gl_sliding_tuned"
"""The label of the tuned supervised law (:mod:`agents.files.tuned_law`), flown by :data:`TUNED_LAW_FACTORY`."""
TUNED_LAW_FACTORY = "agents.files.tuned_law:pretrained"
RENAMED = {
    "turnback": TUNED_LAW,
    "agents.turnback:pretrained": TUNED_LAW_FACTORY,
    "agents.tuned_law:pretrained": TUNED_LAW_FACTORY,  # before agents/ had rooms (files/)
}
"""Old policy labels and factory specs -> today's (``--policies`` and results files written before the
rename still name them); :func:`parse_spec` accepts them with a note."""


def default_policies(env_id: str, env_kwargs: dict | None = None) -> list[str]:
    """The committed agent of ``env_id`` (labelled ``ppo_pretrained``), if any, the tuned supervised law
    of ``env_id`` (:data:`TUNED_LAW`, :mod:`agents.files.tuned_law`), if any, every baseline and, on the
    persistent ids (:func:`agents.harness.metrics.is_persistent`), the privileged references."""

    agents = pretrained_agents()
    specs = [f"ppo_pretrained={agents[env_id]}"] if env_id in agents else []
    if env_id in pretrained_env_ids():
        specs.append(f"{TUNED_LAW}={TUNED_LAW_FACTORY}")
    refs = privileged_references() if is_persistent(env_config(env_id, env_kwargs or {})) else []
    return specs + available_baselines() + refs


_IMPORT_SPEC = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


def is_import_spec(target: object) -> TypeGuard[str]:
    """Whether ``target`` is ``package.module:attribute`` (a policy factory to import) rather than a
    registered name or a path (an existing file or folder of that name is a path)."""
    return (
        isinstance(target, str)
        and not is_registered(target)
        and bool(_IMPORT_SPEC.match(target))
        and not os.path.exists(target)
    )


def resolve_import_spec(spec: str) -> Callable[[Any], Policy]:
    """The factory named by ``"package.module:attribute"`` (the attribute may be dotted: ``mod:Class.make``).

    The module is imported with the working directory on ``sys.path`` (appended, so it never shadows
    an installed package), as ``python -m`` or ``python evaluate.py`` from that folder would find it.

    Raises
    ------
    ValueError
        The module cannot be imported, has no such attribute, or the attribute is not callable.
    """

    spec = _renamed(spec)  # an old factory name (RENAMED) still resolves

    module_name, _, attr = spec.partition(":")
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.append(cwd)
    try:
        obj = importlib.import_module(module_name)
    except ImportError as e:
        raise ValueError(f"policy {spec!r}: cannot import {module_name!r} ({e})") from None
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ValueError(f"policy {spec!r}: {module_name} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"policy {spec!r}: {attr} is a {type(obj).__name__}, not a factory (callable env -> policy)")
    return obj


def _renamed(name: str) -> str:
    """``name``, or today's name for an old one (:data:`RENAMED`, with a FutureWarning saying so)."""
    if name not in RENAMED:
        return name

    warnings.warn(f"policy {name!r} is now called {RENAMED[name]!r} (the old name still works)", FutureWarning, 3)
    return RENAMED[name]


def parse_spec(spec: str) -> tuple[str, str]:
    """``"gl_range"`` -> (gl_range, gl_range); ``"label=target"`` -> (label, target); ``"path"`` -> (stem, path);
    ``"package.module:factory"`` -> (factory, package.module:factory); :data:`TUNED_LAW` -> (it, its factory).
    Old names (:data:`RENAMED`) are read as today's, with a FutureWarning."""
    if "=" in spec:
        label, target = spec.split("=", 1)
        if not label.strip() or not target.strip():
            raise ValueError(f"policy {spec!r}: label=target needs a label and a target (e.g. mine=runs/<run>/best)")
        return label, _renamed(target)
    if RENAMED.get(spec) == TUNED_LAW:  # the old bare label
        spec = _renamed(spec)
    if spec == TUNED_LAW:
        return TUNED_LAW, TUNED_LAW_FACTORY
    if is_registered(spec):
        return spec, spec
    if is_import_spec(spec):
        return spec.rsplit(":", 1)[1].rsplit(".", 1)[-1], spec
    stem = os.path.basename(os.path.normpath(spec))
    if stem in ("model.zip", "final", "best"):
        stem = os.path.basename(os.path.dirname(os.path.normpath(spec))) + "/" + stem.removesuffix(".zip")
    return stem.removesuffix(".zip"), spec


def make_policy(
    target: str | Policy | Callable[[Any], Policy], env: gym.Env | None, cache: dict | None = None
) -> Policy:
    """A registered policy (by name, built from ``env``), a factory named ``package.module:factory``
    (imported once per ``cache``, called ``factory(env)``), a saved agent (by path, cached; a folder that a
    registered loader claims, :func:`agents.files.loaders.loader_for`, an RLlib run say, loads through it), or
    ``target`` itself if it already has a ``predict`` method (or is a callable ``env -> policy``).

    ``env``: what the policy is built from; :func:`run_episodes` passes a gymnasium env of the
    episodes' id and kwargs (the baselines read its config: :func:`baselines.policy.resolve_config`).

    Raises
    ------
    ValueError
        A factory that returned an object without ``predict``.
    """
    if hasattr(target, "predict") and not isinstance(target, type):
        return target
    if is_import_spec(target):
        key = ("factory", target)
        if cache is not None and key in cache:
            factory = cache[key]
        else:
            factory = resolve_import_spec(target)
            if cache is not None:
                cache[key] = factory
        policy = factory(env)
        if not hasattr(policy, "predict"):
            raise ValueError(f"policy {target!r} returned a {type(policy).__name__} without a predict method")
        return policy
    if callable(target):
        return target(env)
    if is_registered(target):
        if env is None:
            raise ValueError(f"the baseline {target!r} is built from an env's config: pass the env")
        return policy_registry()[target](env)
    from ..files.loading import load_agent  # lazy: loading imports SB3 and torch

    if cache is not None and target in cache:
        return cache[target]
    loader = loader_for(target)
    agent = loader.load(target) if loader else load_agent(target)
    if cache is not None:
        cache[target] = agent
    return agent


def env_config(env_id: str, env_kwargs: dict) -> EnvConfig:
    """The :class:`~uavtrack_env.params.EnvConfig` of ``env_id`` with ``env_kwargs`` applied
    (:func:`uavtrack_env.config_of`: no env built)."""
    return config_of(env_id, **env_kwargs)


# --------------------------------------------------------------------------- env batches
_TRUTH_KEYS = state.TRUTH_KEYS  # every info key of the env's schema (privileged policies get them all)


def _stack_truth(infos) -> dict[str, np.ndarray]:
    return {k: np.array([info[k] for info in infos]) for k in _TRUTH_KEYS}


def _copy(truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in truth.items()}


def _vector_truth(info) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for k in _TRUTH_KEYS:
        if k not in info:
            raise KeyError(f"the vector env's info lacks {k!r} (has {sorted(info)})")
        out[k] = np.array(info[k])
    return out


class _SingleBatch:
    """B single envs stepped in a loop (the fallback backend)."""

    steps_every_row = False  # only the running episodes' envs are stepped

    def __init__(self, env_id: str, n: int, env_kwargs: dict) -> None:
        self.envs = [gym.make(env_id, **env_kwargs) for _ in range(n)]
        self.n = n
        self.unwrapped: Any = self.envs[0].unwrapped  # the id's env class (uavtrack_env's: it has .config)

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        obs, infos = zip(*(e.reset(seed=int(s)) for e, s in zip(self.envs, seeds, strict=True)), strict=True)
        self.obs = np.array(obs)
        return self.obs.copy(), _stack_truth(infos)

    def step(self, actions: np.ndarray, active: np.ndarray) -> _Step:
        n = self.n
        rew = np.zeros(n)
        term, trunc = np.zeros(n, bool), np.zeros(n, bool)
        reasons = [""] * n
        infos: list[dict[str, Any] | None] = [None] * n
        for i in np.flatnonzero(active):
            o, r, te, tr, info = self.envs[i].step(actions[i])
            self.obs[i], rew[i], term[i], trunc[i], infos[i] = o, r, te, tr, info
            reasons[i] = info.get("end_reason", "")
        filler = next(x for x in infos if x is not None)
        truth = _stack_truth([x if x is not None else filler for x in infos])
        return self.obs.copy(), rew, term, trunc, truth, reasons

    def close(self) -> None:
        for e in self.envs:
            e.close()


class _VectorBatch:
    """The batched vector env (``uavtrack_env.vector_env.UAVTrackVectorEnv``)."""

    steps_every_row = True  # finished rows are stepped too (autoreset), until the batch's last episode ends

    def __init__(self, env_id: str, n: int, env_kwargs: dict) -> None:
        self.env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **env_kwargs)
        self.n = n
        self.unwrapped: Any = self.env  # the id's vector env class (uavtrack_env's: it has .config)
        mode = self.env.metadata.get("autoreset_mode")
        self.same_step = getattr(mode, "name", str(mode)).upper().endswith("SAME_STEP")

    def reset(self, seeds: Sequence[int]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        # the uavtrack vector env takes a list of seeds (as gymnasium's Sync/AsyncVectorEnv do); the VectorEnv
        # base class declares an int only
        obs, info = self.env.reset(seed=[int(s) for s in seeds])  # type: ignore[arg-type]
        self.obs = np.array(obs)
        return self.obs.copy(), _vector_truth(info)

    def step(self, actions: np.ndarray, active: np.ndarray) -> _Step:
        obs, rew, term, trunc, info = self.env.step(np.asarray(actions, dtype=np.float32))
        done = np.asarray(term) | np.asarray(trunc)
        truth = _vector_truth(info)
        reasons = [""] * self.n
        er = info.get("end_reason")
        if er is not None:
            mask = info.get("_end_reason", done)
            for i in np.flatnonzero(mask & done):
                reasons[i] = str(er[i])
        if self.same_step and np.any(done) and "final_info" in info:
            fin = _vector_truth(info["final_info"])
            for k in truth:
                truth[k][done] = fin[k][done]
            if "final_obs" in info:
                obs = np.array(obs)
                for i in np.flatnonzero(done):
                    obs[i] = info["final_obs"][i]
        self.obs = np.where(active[:, None], np.asarray(obs), self.obs)
        return self.obs.copy(), np.asarray(rew, float), np.asarray(term), np.asarray(trunc), truth, reasons

    def close(self) -> None:
        self.env.close()


def vector_backend_available() -> bool:
    try:
        from uavtrack_env.vector_env import UAVTrackVectorEnv  # noqa: F401  (lazy: a probe, it needs Gymnasium >= 1.1)
    except ImportError:
        return False
    return True


def make_batch(env_id: str, n: int, env_kwargs: dict, backend: str = "auto") -> _SingleBatch | _VectorBatch:
    """``n`` envs of ``env_id`` behind one ``reset(seeds)`` / ``step(actions, active)`` interface."""
    if backend == "auto":
        backend = "vector" if vector_backend_available() else "single"
    return (_VectorBatch if backend == "vector" else _SingleBatch)(env_id, n, env_kwargs)


# --------------------------------------------------------------------------- episodes
def run_episodes(
    target: str | Policy | Callable[[Any], Policy],
    env_id: str,
    seeds: Iterable[int],
    batch: int = 100,
    env_kwargs: dict | None = None,
    backend: str = "auto",
    traj_episodes: Iterable[int] = (0,),
    cache: dict | None = None,
    progress: Callable[[int, int], object] | None = None,
    first: int = 0,
    observe: Observer | None = None,
) -> tuple[list[dict], dict[str, Any]]:
    """Run policy ``target`` on the episodes ``seeds`` of ``env_id``.

    ``target``: a baseline name, an agent path, ``package.module:factory``, a policy object or a
    factory ``env -> policy`` (see :func:`make_policy`; a factory or name builds a fresh policy per
    batch, from a gymnasium env of ``env_id`` with ``env_kwargs``, closed once the policy is built).
    ``backend``: ``auto``, ``vector`` or ``single`` (:func:`make_batch`); ``cache``: loaded
    agents by path, shared between calls; ``progress``: called ``progress(frames, episodes)`` after every
    step with the frames the batch stepped and the episodes that ended (:mod:`agents.harness.progress`);
    ``first``: the episode index of ``seeds[0]`` (a slice of a longer run: its rows' ``episode``
    and the keys of ``traj`` count from there, ``traj_episodes`` are indices of the whole run);
    ``observe``: called with every frame of every batch (:data:`Observer`; None: no call).

    A privileged policy (:func:`is_privileged`) gets ``observe_truth(truth)`` before every
    ``predict`` (module docstring).

    Returns ``(metrics, series)``: ``metrics`` a list of per-episode dicts
    (:data:`METRICS` + ``end_reason``, ``episode``, ``seed``), ``series`` a dict with
    ``pixel_err`` (list of per-frame true pixel distances, NaN out of view) for every
    episode and ``traj`` ``{episode: {"uav": (T, 3), "target": (T, 3)}}`` for the
    episodes in ``traj_episodes``.
    """
    env_kwargs = dict(env_kwargs or {})
    seeds = [int(s) for s in seeds]
    traj_episodes = set(traj_episodes)
    metrics, pixel_err, trajs, frames = [], [], {}, 0
    for start in range(0, len(seeds), batch):
        chunk = seeds[start : start + batch]
        m, px, tr, fr = _run_chunk(
            target, env_id, chunk, first + start, env_kwargs, backend, traj_episodes, cache, progress, observe
        )
        metrics += m
        pixel_err += px
        trajs.update(tr)
        frames += fr
    return metrics, {"pixel_err": pixel_err, "traj": trajs, "frames": frames}


def _build_policy(target, env_id: str, env_kwargs: dict, cache: dict | None):
    """:func:`make_policy` with a gymnasium env of ``env_id`` (closed afterwards) for the names and factories."""
    if isinstance(target, str) and not (is_registered(target) or is_import_spec(target)):
        return make_policy(target, None, cache)  # an agent path: needs no env
    if hasattr(target, "predict") and not isinstance(target, type):
        return target

    env = gym.make(env_id, **env_kwargs)
    try:
        return make_policy(target, env, cache)
    finally:
        env.close()


def _run_chunk(target, env_id, seeds, first, env_kwargs, backend, traj_episodes, cache, progress, observe):
    n = len(seeds)
    envs = make_batch(env_id, n, env_kwargs, backend)
    try:
        cfg = envs.unwrapped.config
        policy = _build_policy(target, env_id, env_kwargs, cache)
        diagnostics = getattr(policy, "diagnostics", None)  # the optional part of the policy protocol
        privileged = is_privileged(policy)  # reads the truth: observe_truth() before every predict()
        high = np.array([cfg.aircraft.phi_max, cfg.aircraft.gamma_dot_max])
        obs, truth = envs.reset(seeds)
        active = np.ones(n, bool)
        episode_start = np.ones(n, bool)
        state = None
        tally = Tally(n)
        seen_truth = {k: np.array(v, copy=True) for k, v in truth.items()}  # finished rows keep their last truth
        # per frame, for every row: the pixel error (NaN out of view) and the positions of the rows in traj_episodes;
        # a row is active for its first steps[i] frames, so its series is the first steps[i] entries
        tw = np.array([i for i in range(n) if first + i in traj_episodes], dtype=np.int64)
        px_hist, uav_hist, tgt_hist = [], [truth["uav_ned"][tw]], [truth["target_ned"][tw]]
        reasons = [""] * n
        frames = 0  # rows stepped (agents.harness.progress)
        frame = 0  # the frame the observation shows (the observer's index)
        while active.any():
            if privileged:
                policy.observe_truth({k: v.copy() for k, v in seen_truth.items()})
            action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
            action = np.asarray(action, dtype=np.float64).reshape(n, 2)
            if diagnostics is not None:
                range_hat = np.asarray(diagnostics()["range_hat"], dtype=np.float64).reshape(n)
                tally.range_estimate(range_hat, truth["range"], active)
            episode_start = np.zeros(n, bool)
            if not np.all(np.isfinite(action[active])):
                raise ValueError(f"policy {target!r} returned a non-finite action on {env_id}")
            if observe is not None:
                observe(frame, obs.copy(), action.copy(), _copy(seen_truth), active.copy())
            a = np.clip(action, -high, high)
            # finished episodes: any valid action, ignored
            obs, rew, term, trunc, truth, why = envs.step(np.where(active[:, None], a, 0.0), active)
            vis = truth["visible"].astype(bool)
            e = np.hypot(truth["pixel_true"][:, 0], truth["pixel_true"][:, 1])
            tally.frame(
                active, rew, a / high, active & vis, e, truth["range"], active & truth["detectable"].astype(bool)
            )
            for k, v in truth.items():
                seen_truth[k][active] = v[active]
            px_hist.append(np.where(vis, e, np.nan))
            if tw.size:
                uav_hist.append(truth["uav_ned"][tw])
                tgt_hist.append(truth["target_ned"][tw])
            done = active & (np.asarray(term) | np.asarray(trunc))
            for i in np.flatnonzero(done):
                reasons[i] = why[i] or ("time_limit" if trunc[i] else "terminated")
            stepped = n if envs.steps_every_row else int(active.sum())
            frames += stepped
            if progress is not None:
                progress(stepped, int(done.sum()))
            active &= ~done
            frame += 1
        if observe is not None:  # the frame the last episodes ended on
            observe(frame, obs.copy(), None, _copy(seen_truth), active.copy())
        steps = tally.steps
        px = np.array(px_hist)  # (frames, n)
        px_series = [px[: steps[i], i].tolist() for i in range(n)]
        uav, tgt = np.array(uav_hist), np.array(tgt_hist)  # (frames + 1, len(tw), 3)
        trajs = {
            first + int(i): {"uav": uav[: steps[i] + 1, j].copy(), "target": tgt[: steps[i] + 1, j].copy()}
            for j, i in enumerate(tw)
        }
        return tally.rows(first, seeds, cfg, reasons), px_series, trajs, frames
    finally:
        envs.close()
