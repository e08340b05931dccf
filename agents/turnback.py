"""A learned horizon rule on the supervised law: when to turn back for the last approach.

``supervised_gl_sliding`` flies a racetrack (approach in view, break off, reposition out of view,
come back) with no notion of the 300 s horizon, so 1.1 % (Persistent-v0) to 2.4 % (Maneuver) of the
horizon is still out of view when an episode ends (``examples/persistent_headroom.py``). This
policy adds an onboard clock (frames since the episode start, reset by SB3's ``episode_start``)
and one rule: REPOSITION ends (turn back toward the predicted target, REACQUIRE) as soon as

.. math::
    T - t < a + b \\, \\hat r / V_g,

``T - t`` the time left [s], ``r_hat`` the supervisor's slant range to its tracked target [m],
``V_g`` the airspeed: turn back when what is left is about one approach long. ``theta = (a, b)``
is learned by policy search on training episodes (:mod:`agents.policysearch`, the cross-entropy
method on the benchmark's own metric); the learned values are in :data:`PRETRAINED`
(``agents/pretrained/turnback.json``, keyed by env id). Everything else is the supervisor,
unchanged: with ``a = -inf`` the actions are ``supervised_gl_sliding``'s, bitwise.

Run it in the harness as a factory (an agent, paired against the baselines)::

    python evaluate.py --policies turnback=agents.turnback:pretrained supervised_gl_sliding \\
        --env-ids UAVTrack-Persistent-Maneuver-v0
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

PRETRAINED = os.path.join(os.path.dirname(__file__), "pretrained", "turnback.json")
"""The learned ``theta`` per env id, with how it was found (:mod:`agents.policysearch`)."""


class TurnBackPolicy:
    """``supervised_gl_sliding`` with the clock's turn-back rule (module docstring).

    Parameters
    ----------
    env : gymnasium Env, VectorEnv or EnvConfig
        Where the constants come from (a persistent id).
    a : float
        [s] the rule's constant (``-inf``: never; the plain supervised law).
    b : float
        The rule's weight on the approach time ``r_hat / V_g`` (>= 0).
    """

    def __init__(self, env, a: float, b: float):
        from baselines.supervised import SupervisedGLSliding

        if math.isnan(a) or not (math.isfinite(b) and b >= 0):
            raise ValueError(f"turn-back rule: a = {a!r} must be a number (or -inf), b = {b!r} finite and >= 0")
        self.law = SupervisedGLSliding(env)
        cfg = self.law.config
        self.a, self.b = float(a), float(b)
        self.V, self.dt, self.T = cfg.aircraft.V_g, cfg.camera.dt, cfg.task.time_limit_s
        self.t = None  # (n,) frames since each row's episode start

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        """SB3's protocol on (11,) or (n, 11) raw observations; physical actions (the supervised law's)."""
        obs = np.asarray(observation)
        n = 1 if obs.ndim == 1 else obs.shape[0]
        if self.t is None or len(self.t) != n:
            self.t = np.zeros(n, dtype=np.int64)
        if episode_start is not None:
            self.t[np.asarray(episode_start, dtype=bool).reshape(n)] = 0
        sup = self.law.supervisor
        if sup.n == n:  # the track of the last frame: T - t < a + b r_hat / V_g
            left = self.T - self.t * self.dt
            r_hat = np.nan_to_num(sup.track_range(), nan=0.0)
            sup.turn_back = left < self.a + self.b * r_hat / self.V
        action, state = self.law.predict(observation, state, episode_start, deterministic)
        self.t += 1
        return action, state

    def diagnostics(self):
        """The supervisor's (:meth:`baselines.supervised.SupervisedPolicy.diagnostics`)."""
        return self.law.diagnostics()


def load_theta(env_id: str, path: str = PRETRAINED) -> dict:
    """The learned ``{"a", "b", ...}`` of ``env_id`` in ``path`` (ValueError naming the file if absent)."""
    with open(path) as f:
        table = json.load(f)
    if env_id not in table:
        raise ValueError(f"{path} has no turn-back rule for {env_id} (it has {sorted(table)})")
    return table[env_id]


def pretrained_env_ids(path: str = PRETRAINED) -> list[str]:
    """The env ids with a learned rule in ``path`` (none if the file is absent)."""
    if not os.path.isfile(path):
        return []
    with open(path) as f:
        return sorted(json.load(f))


def pretrained(env) -> TurnBackPolicy:
    """The harness factory: the learned rule of ``env``'s id (``agents/pretrained/turnback.json``)."""
    env_id = env.spec.id if getattr(env, "spec", None) is not None else None
    theta = load_theta(env_id)
    return TurnBackPolicy(env, theta["a"], theta["b"])


HAND_SET = {"a": 0.0, "b": 1.0}
"""The rule by hand, for comparison: turn back when the time left is one approach at ``V_g``."""


def hand_set(env) -> TurnBackPolicy:
    """The harness factory of :data:`HAND_SET` (the ablation of the learned values)."""
    return TurnBackPolicy(env, HAND_SET["a"], HAND_SET["b"])
