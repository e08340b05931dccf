"""The supervised law with an onboard clock and a turn-back rule for the end of the horizon.

``supervised_gl_sliding`` (:mod:`baselines.supervised`) flies a racetrack with no notion of the
episode's horizon: on the persistent ids 1.1 % (Persistent-v0) to 2.4 % (Maneuver) of the 300 s
are still out of view when the episode ends, the last repositioning leg flown for nothing
(``examples/persistent_headroom.py``). :class:`TurnBackPolicy` adds a clock (frames since the
episode start, reset by SB3's ``episode_start``: onboard information, not ground truth) and one
rule: REPOSITION ends (turn back toward the predicted target, REACQUIRE) as soon as

.. math::
    T - t < a + b \\, \\hat r / V_g,

``T - t`` the time left [s], ``r_hat`` the supervisor's slant range to its tracked target [m],
``V_g`` the airspeed: turn back when what is left is about one approach long. Everything else is
the supervisor, unchanged; with ``a = -inf`` the actions are ``supervised_gl_sliding``'s, bitwise.

:class:`SupervisedGLSlidingClock` (``supervised_gl_sliding_clock`` in :data:`baselines.POLICIES`) is
the rule set by hand, ``a = 0, b = 1``: the fair classical baseline for a policy with a clock.
``agents.turnback`` holds values of ``(a, b)`` learned by policy search.
"""

from __future__ import annotations

import math

import numpy as np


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


class SupervisedGLSlidingClock(TurnBackPolicy):
    """``supervised_gl_sliding`` with the clock and the hand-set turn-back rule ``a = 0, b = 1``
    ("turn back when the time left is one approach at ``V_g``")."""

    A, B = 0.0, 1.0

    def __init__(self, env):
        super().__init__(env, self.A, self.B)
