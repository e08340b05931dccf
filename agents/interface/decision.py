"""The decision interval and the observation stack of a learned agent: the same rule in training and evaluation.

An agent with ``decision = {"frames": k, "stack": m}`` (agent.json; the yaml key ``decision``):

- **acts every k frames**: its action is held for k frames (the env's frame rate is unchanged: the
  physics, the camera and the score still run at 20 Hz); in training the k frames' rewards are summed
  into one transition, so the discount ``gamma`` is per decision (``1 / (1 - gamma)`` decisions = ``k /
  (frame_rate (1 - gamma))`` seconds of horizon);
- **sees a stack of its last m decision-time observations**, newest first, ``(o_t, o_{t-k}, ...,
  o_{t-(m-1)k})`` flattened to ``m * obs_dim`` entries; at an episode's first decision the stack is that
  first observation repeated (no zeros: every entry is an observation the env could give).

With ``"tracker": True`` each observation first gets the onboard tracker's entries appended
(:mod:`agents.interface.onboard`: the predicted target from the camera's fixes, updated every frame, also while
an action is held), and the stack holds those longer observations.

With ``"critic_truth": True`` (:mod:`agents.interface.asymmetric`) the network's input gets the true state's
entries appended after the stack, for the critic only: in training they are the truth of the decision's frame
(of the frame before the last for a ``terminal_observation``, as the tracker's), at evaluation zeros; the
actor's network never reads them.

``k = m = 1`` without the tracker is the plain agent (no wrapper, bitwise). Training: :class:`DecisionVecWrapper` on the
unit-action VecEnv (below ``VecNormalize``, which then normalises the stacked observation entrywise).
Evaluation: :class:`DecisionMemory`, carried by :meth:`agents.files.loading.LoadedAgent.predict` as its
``state`` (SB3's predict protocol), so that every front end (the harness, rl-zoo's ``enjoy``, a user's
loop) flies the agent exactly as it was trained.

One approximation, in training only: a VecEnv steps all its envs together, so when an episode ends
inside a held action (a band exit; the time limit falls on a decision when k divides the horizon's
frames) SB3's same-step reset has already started the next episode, which flies the rest of the held
action before its first decision; those frames' rewards are credited to no transition. Evaluation has
no such frames (each episode's first decision is at its first frame).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from baselines.policy import resolve_config
from uavtrack_env.params import EnvConfig

from ..wrappers import find_wrapper
from .asymmetric import N_TRUTH, truth_features, truth_space
from .onboard import N_TRACKER, OnboardTracker, tracker_space

if TYPE_CHECKING:
    from uavtrack_env.sb3 import UAVTrackSB3VecEnv

MAX_FRAMES = 100
"""Largest decision interval (5 s at 20 Hz)."""
MAX_STACK = 32
"""Largest observation stack."""
DEFAULT = {"frames": 1, "stack": 1}
"""The plain agent's spec; ``"tracker": True`` and ``"critic_truth": True`` are optional (recorded only when on)."""
SWITCHES = ("tracker", "critic_truth")
"""The spec's optional true/false keys."""
KEYS = (*DEFAULT, *SWITCHES)


def check_decision(spec: object, where: str = "decision") -> dict:
    """``spec`` (a dict with ``frames``, ``stack``, ``tracker`` and/or ``critic_truth``, or None) as a validated
    ``{"frames", "stack"}`` (plus each of :data:`SWITCHES` that is on, as True); ValueError naming ``where``,
    the field and its range."""
    if spec is None:
        return dict(DEFAULT)
    if not isinstance(spec, dict):
        raise ValueError(
            f"{where} must be a dict {{'frames': k, 'stack': m, 'tracker': bool, 'critic_truth': bool}}, got {spec!r}"
        )
    unknown = sorted(set(map(str, spec)) - set(KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown} (allowed: {list(KEYS)})")
    out = dict(DEFAULT)
    for key, hi in (("frames", MAX_FRAMES), ("stack", MAX_STACK)):
        if key in spec:
            v = spec[key]
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 1 <= int(v) <= hi:
                raise ValueError(f"{where}.{key} = {v!r} must be an integer in [1, {hi}]")
            out[key] = int(v)
    for key in SWITCHES:
        if key in spec:
            if not isinstance(spec[key], (bool, np.bool_)):
                raise ValueError(f"{where}.{key} = {spec[key]!r} must be true or false")
            if spec[key]:
                out[key] = True
    return out


def agent_space(box: spaces.Box, spec: dict) -> spaces.Box:
    """The network's observation space for the raw observation ``box`` under the decision ``spec``: the
    tracker's entries appended (if on), then stacked, then the critic's truth entries (if on)."""
    if spec.get("tracker"):
        box = tracker_space(box)
    box = stacked_space(box, spec["stack"])
    return truth_space(box) if spec.get("critic_truth") else box


def raw_dim(spec: dict, network_dim: int, where: str) -> int:
    """The raw observation's length behind a network input of ``network_dim`` entries (ValueError naming
    ``where`` if the stack and the tracker cannot make it)."""

    m, extra = spec["stack"], N_TRACKER if spec.get("tracker") else 0
    network_dim -= N_TRUTH if spec.get("critic_truth") else 0
    if network_dim < 1 or network_dim % m or network_dim // m <= extra:
        raise ValueError(f"{where}: a stack of {m} observations cannot make the model's {network_dim} entries")
    return network_dim // m - extra


def stacked_space(box: spaces.Box, stack: int) -> spaces.Box:
    """The observation space of a stack of ``stack`` observations of ``box`` (bounds tiled)."""
    if stack == 1:
        return box
    # gymnasium 1.2's stub types Box(dtype=) as a scalar type, 1.4's as a dtype: the ignore serves the older one
    return spaces.Box(np.tile(box.low, stack), np.tile(box.high, stack), dtype=box.dtype)  # type: ignore[arg-type, unused-ignore]


def find_decision(venv: VecEnv | None) -> dict | None:
    """The decision spec of the first :class:`DecisionVecWrapper` in an SB3 wrapper stack (None: none)."""
    found = find_wrapper(venv, DecisionVecWrapper)
    return None if found is None else dict(found.spec)


class DecisionVecWrapper(VecEnvWrapper):
    """Hold each action for ``frames`` frames (rewards summed) and stack ``stack`` decision-time observations.

    Wraps an SB3 VecEnv with SB3's same-step reset (the module docstring's approximation applies to an
    episode that ends inside a held action). The info of a transition is that of its last frame, or of
    the frame its episode ended on (with ``terminal_observation`` stacked like the observations).
    """

    def __init__(
        self, venv: VecEnv, frames: int = 1, stack: int = 1, tracker: bool = False, critic_truth: bool = False
    ) -> None:
        self.spec = check_decision({"frames": frames, "stack": stack, "tracker": tracker, "critic_truth": critic_truth})
        self.k, self.m = self.spec["frames"], self.spec["stack"]
        space = agent_space(cast(spaces.Box, venv.observation_space), self.spec)  # raw observations: a Box
        super().__init__(venv, observation_space=space)
        self._dim = (int(space.shape[0]) - (N_TRUTH if critic_truth else 0)) // self.m
        self.sparse_infos = True  # False: every frame's infos built (the reference the fast path is tested against)
        self.tracker: OnboardTracker | None = None
        if tracker:
            self.tracker = OnboardTracker(resolve_config(venv))
        self.core: Any = None  # the batched core whose truth the critic gets (critic_truth)
        if critic_truth:
            self.core = getattr(venv.unwrapped, "core", None)
            if self.core is None:
                raise ValueError(
                    "decision.critic_truth: the critic's truth is read from the batched env's state "
                    "(uavtrack_env.sb3, train.py --vec-env fast)"
                )
        self._stack: np.ndarray | None = None
        self._actions: np.ndarray | None = None

    def _truth(self) -> np.ndarray | None:
        """The critic's truth entries of every env now (None without ``critic_truth``)."""
        return None if self.core is None else truth_features(self.core.sT, self.core.fsT)

    def _snapshot(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The core's state arrays now (copies; None without ``critic_truth``): the truth of a frame is computed
        from them only if an episode ends on the next one (the copies cost a tenth of the features)."""
        return None if self.core is None else (self.core.sT.copy(), self.core.fsT.copy())

    def _with_truth(self, stack: np.ndarray, truth: np.ndarray | None) -> np.ndarray:
        """The network's input: ``stack`` with the truth entries appended (if on)."""
        return stack.copy() if truth is None else np.concatenate([stack, truth.astype(stack.dtype)], axis=1)

    def _fresh(self, obs):
        """Stacks of one observation repeated: ``(n, m * dim)``."""
        return np.tile(obs, (1, self.m))

    def _observe(self, obs, starts):
        """The frame's raw ``obs`` with the tracker's entries (if on; ``starts`` the rows it restarts)."""
        if self.tracker is None:
            return obs
        return np.concatenate([obs, self.tracker.features(obs, starts).astype(obs.dtype)], axis=1)

    def reset(self) -> np.ndarray:
        raw = cast(np.ndarray, self.venv.reset())  # a Box env's observations
        obs = self._observe(raw, np.ones(self.num_envs, bool))
        self._stack = self._fresh(obs)
        return self._with_truth(self._stack, self._truth())

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        assert self._actions is not None  # step_async() first
        n, d = self.num_envs, self._dim
        total = np.zeros(n)
        ended = np.zeros(n, bool)
        out_infos: list = [None] * n
        terminal = {}
        base = self.venv.unwrapped  # the batched adapter can skip the infos of frames nobody reads
        sparse = None  # the env whose info_rows switch is used (uavtrack_env.sb3's adapter has one)
        if self.sparse_infos and getattr(base, "info_rows", None) == "all":
            sparse = cast("UAVTrackSB3VecEnv", base)
        try:
            for j in range(self.k):
                if sparse is not None:  # before the last frame only the ended rows' infos are read
                    sparse.info_rows = "ended" if j < self.k - 1 else "all"
                snapshot = self._snapshot()  # the truth of a terminal observation is that of the frame before
                self.venv.step_async(self._actions)
                last = None if self.tracker is None else self.tracker.last
                step_obs, rew, dones, infos = self.venv.step_wait()
                obs = cast(np.ndarray, step_obs)  # a Box env's observations
                live = ~ended
                total += np.where(live, rew, 0.0)
                before = None if snapshot is None or not dones.any() else truth_features(*snapshot)
                for i in np.flatnonzero(dones & live):
                    out_infos[i] = infos[i]
                    if "terminal_observation" in infos[i]:
                        t = infos[i]["terminal_observation"]
                        if last is not None:  # the episode's last frame with the tracker's entries one frame old
                            t = np.concatenate([t, last[i].astype(t.dtype)])
                        terminal[i] = (t, None if before is None else before[i])
                obs = self._observe(obs, dones)
                ended |= dones
                if j == self.k - 1:
                    for i in np.flatnonzero(~ended):
                        out_infos[i] = infos[i]
        finally:
            if sparse is not None:  # SB3's protocol again for anyone else stepping the adapter
                sparse.info_rows = "all"
        prev = self._stack
        if self.m > 1:
            assert prev is not None  # reset() first
            stack = np.concatenate([obs, prev[:, : (self.m - 1) * d]], axis=1)  # newest first
        else:
            stack = obs.copy()
        for i, (t, truth) in terminal.items():
            assert prev is not None  # reset() first
            info = dict(out_infos[i])
            t = np.concatenate([t, prev[i, : (self.m - 1) * d]])
            info["terminal_observation"] = t if truth is None else np.concatenate([t, truth.astype(t.dtype)])
            out_infos[i] = info
        if ended.any():
            stack[ended] = self._fresh(obs[ended])
        self._stack = stack
        return self._with_truth(stack, self._truth()), total.astype(np.float32), ended, out_infos


class DecisionMemory:
    """The evaluation side of the rule: per row, the held action, the frames since the last decision and
    the observation stack. A :class:`~agents.files.loading.LoadedAgent` returns it as its predict ``state``."""

    def __init__(self, spec: dict, n: int, dim: int, config: EnvConfig | None = None) -> None:
        self.k, self.m = spec["frames"], spec["stack"]
        self.n, self.dim = n, dim
        self.count = np.zeros(n, np.int64)
        self.tracker: OnboardTracker | None = None
        width = dim
        if spec.get("tracker"):
            if config is None:
                raise ValueError("decision.tracker: the memory needs the env's config")
            self.tracker, width = OnboardTracker(config), dim + N_TRACKER
        self.stack = np.zeros((n, self.m * width), np.float64)
        self.pad = N_TRUTH if spec.get("critic_truth") else 0  # the critic's truth entries: zeros here
        self.held: np.ndarray | None = None  # the actions being held (LoadedAgent's)
        self.started = False
        self.recurrent: tuple[np.ndarray, ...] | None = (
            None  # a recurrent network's hidden state, per row (LoadedAgent's)
        )

    def begin(self, obs: np.ndarray, episode_start: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Take the frame's raw observations ``(n, dim)``; return the rows that decide now and the rows
        that start afresh (``episode_start``, or all on the first call), as bool masks; the deciding rows'
        stacks then hold this observation first."""
        start = np.ones(self.n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(self.n)
        if not self.started:
            start, self.started = np.ones(self.n, bool), True
        decide = start | (self.count % self.k == 0)
        push = decide & ~start
        if self.tracker is not None:  # every frame, also on held ones
            obs = np.concatenate([obs, self.tracker.features(obs, start)], axis=1)
        if push.any():
            d = obs.shape[1]
            self.stack[push] = np.concatenate([obs[push], self.stack[push, : (self.m - 1) * d]], axis=1)
        if start.any():
            self.stack[start] = np.tile(obs[start], (1, self.m))
            self.count[start] = 0
        self.count += 1
        return decide, start

    def inputs(self, rows: np.ndarray) -> np.ndarray:
        """The network's input of ``rows`` (indices): their stacks, then zeros for the critic's truth entries
        (if the agent has them; its actor does not read them)."""
        x = self.stack[rows]
        return x if not self.pad else np.concatenate([x, np.zeros((len(x), self.pad))], axis=1)
