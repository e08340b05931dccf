"""Residual agents: a learned correction on top of a baseline's command.

The agent's action ``u`` in [-1, 1]^2 is added, scaled, to the command ``a_b`` of a baseline
(e.g. ``supervised_gl_sliding``) that runs on the same raw observations::

    a = clip(a_b + scale * (high - low) / 2 * u, low, high)

and the network sees the observation with the baseline's command (over the bounds) and its
mode (``diagnostics()["mode"]``, one-hot) appended. The baseline carries the memory (its
target tracker, from the geolocation fixes) and the structure (the state machine); learning
shapes when and how hard to turn, dive and break off. With ``u = 0`` the agent is the
baseline. Residual policy learning: Silver et al., "Residual Policy Learning", 2018;
Johannink et al., "Residual Reinforcement Learning for Robot Control", ICRA 2019.

It is part of the agent: training wraps the physical-action env with
:class:`ResidualVecWrapper` (yaml key ``residual``); ``agent.json`` records the spec and a
loaded agent rebuilds the baseline and runs the same :class:`Residual` inside ``predict``,
with SB3's ``episode_start`` restarting the baseline, so the harness hands it raw
observations like any other policy.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from baselines import POLICIES
from baselines.policy import EnvSource, episode_starts, resolve_config
from uavtrack_env.frontend import action_space

from ..wrappers import find_wrapper

N_MODES = 5
"""One-hot width of the baseline's mode (:mod:`baselines.supervised`: track, break-off,
reposition, reacquire, search)."""


def check_spec(spec: object) -> dict:
    """``{"base": <baseline name>, "scale": <float in (0, 2]>}`` and optionally ``"clock": True``,
    validated (ValueError naming the key). ``clock``: the network also sees the elapsed share of the
    episode, ``t / T`` (frames since the episode start over the id's frame limit): an onboard clock,
    not ground truth; the spec carries it only when on (agents saved without it are unchanged). With the
    clock, training treats the time limit as the task's end (SB3 bootstraps no value past it)."""

    if not isinstance(spec, dict) or not {"base", "scale"} <= set(spec) <= {"base", "scale", "clock"}:
        raise ValueError(f"residual = {spec!r} must be a dict with keys 'base' and 'scale' (and optionally 'clock')")
    if "clock" in spec and not isinstance(spec["clock"], bool):
        raise ValueError(f"residual clock = {spec['clock']!r} must be true or false")
    if spec["base"] not in POLICIES or getattr(POLICIES[spec["base"]], "privileged", False):
        raise ValueError(f"residual base = {spec['base']!r} must be a baseline of baselines.POLICIES")
    scale = spec["scale"]
    if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0 < scale <= 2:
        raise ValueError(f"residual scale = {scale!r} must be a number in (0, 2]")
    out = {"base": spec["base"], "scale": float(scale)}
    if spec.get("clock"):
        out["clock"] = True
    return out


class Residual:
    """Batched: the baseline ``spec["base"]`` built on ``env`` and the residual combination."""

    def __init__(self, env: EnvSource, spec: dict) -> None:
        self.spec = check_spec(spec)

        self.base = POLICIES[self.spec["base"]](env)
        config = resolve_config(env)
        box = action_space(config)
        self.clock = bool(self.spec.get("clock"))
        self.T = int(config.frame_steps)  # the episode's frame limit: the clock feature is t / T
        self.t: np.ndarray | None = None  # (n,) frames since each row's episode start
        self.low, self.high = box.low.astype(np.float64), box.high.astype(np.float64)
        self.half = 0.5 * (self.high - self.low)

    def features(self, obs: npt.ArrayLike, episode_start: npt.ArrayLike | None) -> tuple[np.ndarray, np.ndarray]:
        """(network input (n, d + 2 + N_MODES [+ 1 with the clock]) float32, the baseline's command (n, 2)).

        Each call is one frame: the clock's rows restart at 0 where ``episode_start`` is set (all
        rows on the first call, or when the batch size changes) and advance by one frame after."""
        obs = np.asarray(obs, dtype=np.float32)
        n = len(obs)
        starts = None if episode_start is None else np.asarray(episode_start, dtype=bool)
        a_b, _ = self.base.predict(obs, episode_start=starts)  # None: the baseline's own convention
        a_b = np.asarray(a_b, dtype=np.float64).reshape(n, 2)
        sup = getattr(self.base, "supervisor", None)  # a supervised baseline: its mode without the other diagnostics
        # every baseline of POLICIES has diagnostics() (the policy protocol's optional part: not in Policy)
        m = sup.mode if sup is not None else self.base.diagnostics().get("mode", np.zeros(n))  # type: ignore[attr-defined]
        m = np.clip(np.asarray(m, dtype=np.int64), 0, N_MODES - 1)
        mode = (m[:, None] == np.arange(N_MODES)).astype(np.float32)  # one-hot
        parts = [obs, (a_b / self.half).astype(np.float32), mode]
        if self.clock:
            if self.t is None or len(self.t) != n:
                self.t = np.zeros(n, dtype=np.int64)
            self.t[episode_starts(len(self.t), n, starts)] = 0  # the protocol's one episode-start rule
            parts.append(self.clock_feature()[:, None])
            self.t += 1
        return np.concatenate(parts, axis=1), a_b

    def clock_feature(self, rows: list[int] | np.ndarray | None = None) -> np.ndarray:
        """``t / T`` of the frame the last :meth:`features` call showed (rows ``rows``), clipped to [0, 1]."""
        assert self.t is not None, "Residual.clock_feature() before features()"
        t = self.t if rows is None else self.t[rows]
        return np.clip(t / self.T, 0.0, 1.0).astype(np.float32)

    def terminal_features(self, obs: np.ndarray, a_b: np.ndarray, row: int) -> np.ndarray:
        """The features of row ``row``'s last observation ``obs`` (d,), without advancing the baseline:
        its last command ``a_b``, no mode, the clock at that frame (called before the row restarts)."""
        extra = [np.zeros(N_MODES, np.float32)] + ([self.clock_feature([row])] if self.clock else [])
        return np.concatenate([obs, (a_b / self.half).astype(np.float32), *extra])

    def combine(self, a_b: np.ndarray, u: npt.ArrayLike) -> np.ndarray:
        """The physical action: ``clip(a_b + scale * half_range * clip(u, -1, 1), low, high)``."""
        u = np.clip(np.asarray(u, dtype=np.float64).reshape(-1, 2), -1.0, 1.0)
        return np.clip(a_b + self.spec["scale"] * self.half * u, self.low, self.high)


def residual_space(space: spaces.Box, spec: dict | None = None) -> spaces.Box:
    """The network's observation Box: ``space`` + the command over the bounds + the mode one-hot
    (+ the clock ``t / T`` in [0, 1] if ``spec`` has it)."""
    clock = bool((spec or {}).get("clock"))
    low = np.concatenate([space.low, [-1.0, -1.0], np.zeros(N_MODES), [0.0] * clock]).astype(np.float32)
    high = np.concatenate([space.high, [1.0, 1.0], np.ones(N_MODES), [1.0] * clock]).astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


class ResidualVecWrapper(VecEnvWrapper):
    """SB3 VecEnv wrapper (training): unit actions as residuals on the baseline; SB3's
    same-step resets restart the baseline's rows (its ``episode_start``)."""

    def __init__(self, venv: VecEnv, spec: dict) -> None:
        super().__init__(
            venv,
            observation_space=residual_space(cast(spaces.Box, venv.observation_space), check_spec(spec)),
            action_space=spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
        )
        self.residual = Residual(venv, spec)
        self.spec = self.residual.spec
        self._a_b: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        obs = cast(np.ndarray, self.venv.reset())  # a Box env's observations
        feats, self._a_b = self.residual.features(obs, np.ones(self.num_envs, dtype=bool))
        return feats

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64)
        if np.all(np.isfinite(a)):  # NaN/inf reach the env, which raises
            assert self._a_b is not None  # reset() first
            a = self.residual.combine(self._a_b, a)
        self.venv.step_async(a.astype(np.float32))

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        step_obs, rewards, dones, infos = self.venv.step_wait()
        obs = cast(np.ndarray, step_obs)  # a Box env's observations
        dones = np.asarray(dones, dtype=bool)
        for i in np.flatnonzero(dones):  # the last frame's features, without advancing the baseline
            assert self._a_b is not None  # reset() first
            infos[i]["terminal_observation"] = self.residual.terminal_features(
                infos[i]["terminal_observation"], self._a_b[i], int(i)
            )
            if self.residual.clock:
                # with the clock in the state, the horizon is part of the task: its end is a true end
                # (no value bootstrapped past it; Pardo et al., "Time Limits in Reinforcement Learning", 2018)
                infos[i]["TimeLimit.truncated"] = False
        feats, self._a_b = self.residual.features(obs, dones)
        return feats, rewards, dones, infos


def find_spec(venv: VecEnv | None) -> dict | None:
    """The residual spec of an SB3 wrapper stack (None if it has no :class:`ResidualVecWrapper`)."""
    found = find_wrapper(venv, ResidualVecWrapper)
    return None if found is None else dict(found.spec)
