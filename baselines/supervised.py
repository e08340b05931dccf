"""Supervised laws: GL_sliding and GL_range inside a state machine that keeps the target coming back.

For the persistent ids (``UAVTrack-Persistent-v0``, ``-Maneuver-v0``): the episode lasts
300 s and ends only when the aircraft leaves the altitude band, while a forward camera
sees the target only when flying toward it. The paper's laws, which fly the target to
the image centre, dive after it into the floor; here they run unchanged in TRACK, and a
supervisor (:mod:`baselines.supervisor`) flies a racetrack around them: break off before
the target passes under the image, go back to a point behind it (along its motion, from
the onboard geolocation fixes), turn back until it is in the image, hand back to the law.

::

            episode start: detected -> TRACK, not detected -> REACQUIRE

     +-----------------+  no detection for lost_after_s  +-------------------+
  +->|      TRACK      |-------------------------------->|     REACQUIRE     |
  |  | the paper's law |<--------------------------------|   course to the   |
  |  +-----------------+         fresh detection         | predicted target  |
  |           |                                          +-------------------+
  |           | steep (*)                                   |    ^    ^    |
  |           v                                             |    |    |    | the track in the cone
  |  +-----------------+  steep (*): over the predicted     |    |    |    | and detection range
  |  |    BREAK-OFF    |<-- target and still unseen --------+    |    |    | for confirm_s, unseen
  |  |  climb, turn to |                                         |    |    v
  |  |  standoff point |                                         |  +-------------------+
  |  +-----------------+                                         |  |      SEARCH       |
  |           | h >= cruise_altitude - 5 m                       |  |  turn at phi_max; |
  |           v                                                  |  |  search_turns     |
  |  +-----------------+  standoff metres behind the target,     |  |  turns unseen:    |
  |  |   REPOSITION    |  or within waypoint_radius of the       |  |  up to REACQUIRE  |
  |  | to the standoff |--- standoff point (or no track) --------+  +-------------------+
  |  |  point, cruise  |                                                |
  |  +-----------------+                                                |
  +------------------------- detection (a new track) ------------------+

  (*) steep: the track's depression atan(h / d) > hold(h) - break_margin
  every mode: gamma_dot through the altitude guard (the band is never left)

Conditions (per env, every frame, at most one transition, from observations and env
constants only): ``hold(h) = min(-gamma_lo(h), gamma_max) + FOV/2`` is the deepest
depression the camera can hold at altitude ``h`` (``gamma_lo`` the altitude guard's
steepest admissible dive there, :func:`baselines.supervisor.altitude_guard`); the track's
depression is ``atan(h / d)``, ``d`` the horizontal distance from the dead-reckoned
aircraft to the tracker's target. The standoff point is ``standoff`` metres from the
target on the side it comes from (against its estimated velocity), or, for a target
slower than ``slow_speed``, back along the last approach; its direction is frozen at
break-off.

Commands: TRACK the law's (outside TRACK the law is held at its restart, ``episode_start``
raised every frame, so GL_range's EKF never runs blind; on entry it restarts on the fresh
measurement, its range from the track); BREAK-OFF climbs at
``climb_deg`` toward ``cruise_altitude`` while turning toward the standoff point;
REPOSITION holds ``cruise_altitude`` and steers to the standoff point (it moves with the
target); REACQUIRE steers the course toward the predicted target and holds the cruise
altitude as far as the predicted target stays ``view_margin_deg`` inside the vertical
field of view; SEARCH (the track was in the camera cone within the detection range for
``confirm_s`` without a detection: it is wrong) banks at phi_max for ``search_turns``
full turns, which sweeps the camera over every bearing, holding the cruise altitude; its
first detection starts a new track. The altitude guard bounds every mode's ``gamma_dot``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .backstepping import BacksteppingPolicy
from .policy import (
    EnvSource,
    GuidancePolicy,
    RecurrentState,
    batch_observations,
    episode_starts,
    has_navigation,
    resolve_config,
)
from .sliding_mode import SlidingModePolicy
from .supervisor import MODE_NAMES, TRACK, Supervisor, SupervisorParams


class SupervisedPolicy:
    """A paper law (``law_class``) inside the supervisor's state machine (module docstring).

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
        Where the constants come from; the state machine needs a persistent id's observation
        (with the navigation entries), see :meth:`predict` for the others.
    params : SupervisorParams, optional
        The supervisor's parameters (default: the tuned values, ``docs/supervised.md``).
    **law_kwargs
        Passed to the law's policy class.

    Attributes
    ----------
    law : GuidancePolicy
        The paper law, run every frame (its command is used in TRACK).
    supervisor : Supervisor
        Modes (``supervisor.mode``), navigation (``supervisor.nav``), counters.
    """

    law_class: type[GuidancePolicy] | None = None
    law: GuidancePolicy

    def __init__(self, env: EnvSource, params: SupervisorParams | None = None, **law_kwargs: Any) -> None:
        self.config = resolve_config(env)
        if self.law_class is None:
            raise TypeError(f"{type(self).__name__} has no law_class (SupervisedGLSliding, SupervisedGLRange have one)")
        self.law = self.law_class(self.config, **law_kwargs)
        self.supervisor = Supervisor(self.config, params)
        self.n: int | None = None

    @property
    def params(self) -> SupervisorParams:
        return self.supervisor.p

    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, RecurrentState]:
        """SB3 protocol on (11,) or (n, 11) raw observations; physical (phi_c, gamma_dot), clipped to the bounds.

        ``episode_start`` (n,) flags new episodes (all rows on the first call and when the
        batch size changes); ``state`` is returned unchanged; the policy is deterministic.
        Observations of the classic ids (8 entries, no navigation) get the law with the
        altitude guard only (mode TRACK throughout: without fixes there is no track to
        reposition on). Raises ValueError on a wrong shape or a non-finite entry.
        """
        obs, single = batch_observations(observation)
        n = obs.shape[0]
        starts = episode_starts(self.n, n, episode_start)
        self.n = n
        if has_navigation(obs):
            entering = self.supervisor.step(obs, starts)
            idle = self.supervisor.mode != TRACK  # the law is held at its restart outside TRACK (no blind EKF)
            cmd = self.supervisor.command(obs, self._law(obs, starts | entering | idle, entering))
        else:  # no navigation entries (the classic ids): no fixes, no track; the law in TRACK, guarded
            cmd = self.supervisor.guarded_law(obs, starts, self._law(obs, starts, np.zeros(n, dtype=bool)))
        k = self.law.k
        action = np.clip(cmd, k.action_low, k.action_high).astype(np.float32)
        return (action[0] if single else action), state

    def _law(self, obs, restart, entering):
        """The law's (n, 2) command, its internal state restarted in the rows ``restart``."""
        action, _ = self.law.predict(obs, episode_start=restart)
        return np.asarray(action, dtype=np.float64)

    def diagnostics(self) -> dict[str, np.ndarray]:
        """Per row (n,) at the last :meth:`predict`: ``"range_hat"`` the supervisor's range estimate
        [m] (slant range to the tracked target, NaN without a track), ``"eta"``, ``"xi"`` the law's
        angles, ``"mode"`` (int, :data:`~baselines.supervisor.MODE_NAMES`), ``"law_range_hat"``
        the law's own range estimate in TRACK (NaN elsewhere, and for GL_sliding), ``"reacquisitions"``
        (REACQUIRE or SEARCH -> TRACK), ``"breakoffs"`` and ``"searches"`` the episode's counts so far."""
        if self.n is None:
            raise RuntimeError(f"{type(self).__name__}.diagnostics() before the first predict()")
        sup = self.supervisor
        law = self.law.diagnostics()
        return {
            "range_hat": sup.track_range(),
            "eta": law["eta"],
            "xi": law["xi"],
            "mode": sup.mode.copy(),
            "law_range_hat": np.where(sup.mode == TRACK, law["range_hat"], np.nan),
            "reacquisitions": sup.reacquisitions.copy(),
            "breakoffs": sup.breakoffs.copy(),
            "searches": sup.searches.copy(),
        }

    mode_names = MODE_NAMES


class SupervisedGLSliding(SupervisedPolicy):
    """GL_sliding (:class:`~baselines.sliding_mode.SlidingModePolicy`) in TRACK of the supervisor."""

    law_class = SlidingModePolicy


class SupervisedGLRange(SupervisedPolicy):
    """GL_range (:class:`~baselines.backstepping.BacksteppingPolicy`) in TRACK of the supervisor.

    On entering TRACK the law's EKF restarts on the fresh measurement (as at an episode
    start) with ``rho_hat = V_g / r`` from the tracked slant range ``r``.
    """

    law_class = BacksteppingPolicy
    law: BacksteppingPolicy

    def _law(self, obs, restart, entering):
        action, _ = self.law.predict(obs, episode_start=restart)
        if entering.any():  # the restarted rows' EKF starts from the track's range instead of the law's guess
            r = self.supervisor.track_range()
            seed = entering & np.isfinite(r)
            # the default RangeEKF's safeguard bounds (TargetEKF has them too; not part of the RangeEstimator protocol)
            lo, hi = self.law.ekf.rho_bounds  # type: ignore[attr-defined]
            self.law.ekf.x[seed, 0] = np.clip(self.law.k.V_g / r[seed], lo, hi)
        return np.asarray(action, dtype=np.float64)
