"""The supervised law with an onboard clock and a turn-back rule for the end of the horizon.

``supervised_gl_sliding`` (:mod:`baselines.supervised`) flies a racetrack with no notion of the
episode's horizon: on the persistent ids 1.1 % (Persistent-v0) to 2.4 % (Maneuver) of the 300 s
are still out of view when the episode ends, the last repositioning leg flown for nothing
(``experiments/persistent_headroom.py``). :class:`SupervisedGLSlidingClock` switches on the supervisor's horizon
rule (:class:`~baselines.supervisor.SupervisorParams` ``clock``): an onboard clock (frames since the
episode start, reset by SB3's ``episode_start``: onboard information, not ground truth) and one
rule: REPOSITION ends (turn back toward the predicted target, REACQUIRE) as soon as

.. math::
    T - t < a + b \\, \\hat r / V_g,

``T - t`` the time left [s], ``r_hat`` the supervisor's slant range to its tracked target [m],
``V_g`` the airspeed: turn back when what is left is about one approach long. Everything else is
the supervisor, unchanged; with ``a = -inf`` the actions are ``supervised_gl_sliding``'s, bitwise.

The policy also takes the law's setpoints (``eta_ref``, ``xi_ref``: GL_sliding as a deviated
pursuit in TRACK, :func:`~baselines.sliding_mode.sliding_mode_command`, ``docs/errata.md``
"Beyond the paper") and any other supervisor parameter (``standoff=...``): the space
``agents.search.policysearch`` searches.

One class, named presets (:data:`PRESETS`): ``supervised_gl_sliding_clock`` (in
:data:`baselines.POLICIES`) is the rule set by hand, ``a = 0, b = 1``: the fair classical baseline for a
policy with a clock. ``supervised_gl_sliding_deviated`` adds a hand-set deviated pursuit, ``eta_ref`` =
the privileged planner's ``offset_deg`` (20 deg): the fair classical baseline for a policy that may hold
the target off the image centre. ``supervised_gl_sliding_tuned`` (:mod:`agents.files.tuned_law`) is the same
class with all its parameters learned by policy search (it was called ``turnback``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from .policy import EnvSource
from .privileged import RacetrackParams
from .supervised import SupervisedGLSliding
from .supervisor import SupervisorParams

HAND_A, HAND_B = 0.0, 1.0
"""The hand-set turn-back rule: turn back when the time left is one approach at ``V_g`` (``a = 0``, ``b = 1``)."""
DEVIATED_ETA_REF_DEG = RacetrackParams().offset_deg
"""[deg] The hand-set deviated pursuit's azimuth setpoint: the privileged planner's ``offset_deg``."""


class SupervisedGLSlidingClock(SupervisedGLSliding):
    """``supervised_gl_sliding`` with the onboard clock's turn-back rule (module docstring): the supervisor's
    horizon rule (:class:`~baselines.supervisor.SupervisorParams` ``clock``, ``turn_back_a``, ``turn_back_b``).
    The defaults are the hand-set baseline ``supervised_gl_sliding_clock``; :data:`PRESETS` names the others.

    Parameters
    ----------
    env : gymnasium Env, VectorEnv or EnvConfig
        Where the constants come from (a persistent id).
    a : float
        [s] the rule's constant (``-inf``: never; the plain supervised law). Default 0.
    b : float
        The rule's weight on the approach time ``r_hat / V_g`` (>= 0). Default 1.
    eta_ref, xi_ref : float
        [rad] GL_sliding's setpoints in TRACK (default 0: the paper's law; :class:`SlidingModePolicy`).
    **supervisor
        Other :class:`~baselines.supervisor.SupervisorParams` fields (default: the tuned ones), e.g.
        ``standoff=650.0``; ``clock``, ``turn_back_a`` and ``turn_back_b`` come from ``a`` and ``b``.
    """

    def __init__(
        self,
        env: EnvSource,
        a: float = HAND_A,
        b: float = HAND_B,
        eta_ref: float = 0.0,
        xi_ref: float = 0.0,
        **supervisor: Any,
    ) -> None:
        if not (math.isfinite(a) or a == -math.inf) or not (math.isfinite(b) and b >= 0):
            raise ValueError(f"turn-back rule: a = {a!r} must be finite (or -inf: never), b = {b!r} finite and >= 0")
        clash = {"clock", "turn_back_a", "turn_back_b"} & set(supervisor)
        if clash:
            raise ValueError(f"SupervisedGLSlidingClock: {sorted(clash)} come from a and b, not from keyword arguments")
        self.a, self.b = float(a), float(b)
        on = math.isfinite(self.a)
        params = replace(
            SupervisorParams(), **supervisor, clock=on, turn_back_a=self.a if on else 0.0, turn_back_b=self.b
        )
        super().__init__(env, params=params, eta_ref=eta_ref, xi_ref=xi_ref)

    @property
    def t(self) -> np.ndarray:
        """(n,) the clock: frames since each row's episode start (the supervisor's)."""
        return self.supervisor.frames


GUST_MARGIN = 10.0
"""[m] The wind-aware presets' extra guard margin against the sink of vertical gusts (ERRATA 18)."""
WIND_AWARE = {"air_data": True, "gust_margin": GUST_MARGIN}
"""The supervisor parameters that make a preset wind-aware (ERRATA 18)."""

PRESETS = {
    "supervised_gl_sliding_clock": {},
    "supervised_gl_sliding_deviated": {"eta_ref": math.radians(DEVIATED_ETA_REF_DEG)},
    "supervised_gl_sliding_wind": {"a": -math.inf, **WIND_AWARE},
    "supervised_gl_sliding_deviated_wind": {"eta_ref": math.radians(DEVIATED_ETA_REF_DEG), **WIND_AWARE},
}
"""The hand-set baselines of :class:`SupervisedGLSlidingClock`, by registered name: its defaults (the rule
``a = 0, b = 1``), and the same with GL_sliding as a deviated pursuit in TRACK, the target held the
privileged planner's ``offset_deg`` (20 deg) right of the course."""


def preset(name: str) -> Callable[[EnvSource], SupervisedGLSlidingClock]:
    """The factory ``env -> SupervisedGLSlidingClock(env, **PRESETS[name])`` (``baselines.POLICIES``' entry)."""
    kwargs = PRESETS[name]

    def build(env: EnvSource) -> SupervisedGLSlidingClock:
        return SupervisedGLSlidingClock(env, **kwargs)

    build.__name__ = build.__qualname__ = name
    build.__doc__ = f"{name}: :class:`SupervisedGLSlidingClock` with {kwargs or 'its defaults'}."
    return build
