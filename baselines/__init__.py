"""Analytic baselines of Sun & Pack: GL_range (backstepping + range EKF) and GL_sliding.

Beside the paper's EKF, two range estimators for a moving target with its interface
(:class:`TargetEKF`, :class:`GeoRange`; ``BacksteppingPolicy(env, estimator=...)``) and GL_excite
(:class:`ExcitationPolicy`), GL_range with an uncertainty-switched weave (``docs/estimation.md``).

Both are policies with stable-baselines3's ``predict`` protocol, built from an env
(``BacksteppingPolicy(env)``), so one harness runs them and learned agents alike.
"""

from __future__ import annotations

from .backstepping import BacksteppingPolicy, backstepping_command
from .ekf import RangeEKF
from .excitation import ExcitationPolicy
from .geo_range import GeoRange
from .policy import GuidancePolicy, PolicyFactory
from .privileged import RacetrackPlanner
from .privileged_weave import WeavePlanner
from .sliding_mode import SlidingModePolicy, gl_sliding_wind, sliding_mode_command
from .supervised import SupervisedGLRange, SupervisedGLSliding
from .supervised_clock import SupervisedGLSlidingClock, preset
from .target_ekf import TargetEKF

POLICIES: dict[str, PolicyFactory] = {
    "gl_range": BacksteppingPolicy,
    "gl_sliding": SlidingModePolicy,
    "gl_sliding_wind": gl_sliding_wind,  # GL_sliding, wind-aware (ERRATA 19)
    "gl_excite": ExcitationPolicy,
    "supervised_gl_sliding": SupervisedGLSliding,
    "supervised_gl_range": SupervisedGLRange,
    "supervised_gl_sliding_clock": preset("supervised_gl_sliding_clock"),  # + an onboard clock, the hand-set turn-back
    "supervised_gl_sliding_deviated": preset("supervised_gl_sliding_deviated"),  # + a hand-set deviated pursuit
    "supervised_gl_sliding_wind": preset("supervised_gl_sliding_wind"),  # supervised_gl_sliding, wind-aware (ERRATA 18)
    "supervised_gl_sliding_deviated_wind": preset("supervised_gl_sliding_deviated_wind"),  # the deviated, wind-aware
    "privileged_racetrack": RacetrackPlanner,  # PRIVILEGED (reads the truth): a ceiling, never a baseline
    "privileged_weave": WeavePlanner,  # PRIVILEGED: the racetrack weaving behind the target, the v1 ceiling row
}
"""Policy name -> class (constructed as ``POLICIES[name](env)``); a class with ``privileged = True``
is a reference, not a baseline (the harness tells them apart)."""

__all__ = [
    "POLICIES",
    "BacksteppingPolicy",
    "ExcitationPolicy",
    "GeoRange",
    "GuidancePolicy",
    "RacetrackPlanner",
    "RangeEKF",
    "SlidingModePolicy",
    "SupervisedGLRange",
    "SupervisedGLSliding",
    "SupervisedGLSlidingClock",
    "TargetEKF",
    "WeavePlanner",
    "backstepping_command",
    "sliding_mode_command",
]
