"""PRIVILEGED weaving racetrack: the ceiling row of the persistent v1 tables (issue 19, "a real reference ceiling").

**This policy reads the ground truth**, as :class:`~baselines.privileged.RacetrackPlanner` (the truth
protocol of :mod:`baselines.privileged`: ``privileged = True``, :meth:`observe_truth` before every
``predict``). It is an upper reference, never a baseline.

It is the racetrack (approach by deviated pursuit, break off, depart against the target's motion,
return) with five changes, each a hook of :class:`~baselines.privileged.RacetrackPlanner` (which stays
bitwise what it was):

WEAVE     the approach holds the target ``offset`` to the right OR to the left of the nose (``side``
          +1 / -1 per row). Seen from the target, the UAV's bearing off the target's backward track
          is ``psi``; once ``|psi|`` exceeds ``weave_deg`` (and the UAV is ``weave_min_m`` off the track)
          the side flips to the one whose pursuit turns ``psi`` back toward 0. A one-sided pursuit of a
          moving target drifts around it (its lateral speed V sin(offset) swings the line of sight)
          and closes ever faster; the weave stays in the cone behind the target, where the line of
          sight closes at about ``V cos(offset) - v_t``. A target at rest (``v_moving``) has no track:
          the side stays +1 (the racetrack's spiral).
EDGE      the offset grows with the target's speed, from ``offset_deg`` at ``v_slow`` to ``offset_fast_deg``
          (near the image's half-width, 30 deg) at ``v_fast``: a fast target closes at ``V cos(offset) -
          v_t``, a few m/s, so one approach lasts most of the horizon.
RANGE     a departure turns back early enough that the return turn ends inside the detection range
          (:data:`uavtrack_env.presets.DETECTION_RANGE` via the env's config): the horizontal leg is
          at most ``sqrt((R_det - range_margin)^2 - h^2) - R_turn - v_t t_turn`` (the turn radius and
          the target's run during a half turn), so the frames in view are frames a detector reports.
FEED-FWD  on approach the course-rate command adds ``k_ff`` times the line of sight's turn rate (from the
          truth), so the held offset does not lag a turning bearing (``_course_rate``).
HORIZON   the last approach starts when ``d / (V cos(offset) - v_t + close_extra)`` would outlast the episode
          (``_closing``; the racetrack's ``V - v_t`` overstates the weave's closing speed).

For the constant-velocity id the target's speed estimate is exact after one frame (its
differenced truth), so the offset schedule is a choice made per episode from the truth.

How the defaults were found (train-seed CEM, validation-seed choice): :class:`WeaveParams`; the search:
:mod:`agents.search.weave_search`; the validation figures and the kinematic bound beside them: ``docs/ceiling.md``.
The search settled on a nearly flat offset (25.1 deg): larger ones lost the target over the image's side
edge more often than their slower closing gained.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavtrack_env.dynamics import wrap_angle

from .policy import EnvSource
from .privileged import RacetrackParams, RacetrackPlanner


@dataclass(frozen=True)
class WeaveParams(RacetrackParams):
    """Tuning of :class:`WeavePlanner`: :class:`~baselines.privileged.RacetrackParams` plus the weave, the
    speed-scheduled offset, the range margin, the horizon rule's closing speed and the course feed-forward
    (SI, angles in degrees where named ``*_deg``).

    The defaults (one set for both persistent ids) were found by :mod:`agents.search.weave_search`, on the v1
    metric (the fraction of the horizon detectable), 2 CPU-bound runs of the noisy CEM and one choice:

    1. ``python -m agents.search.weave_search search --out search1.json --episodes 40 --population 12 --elites 4
       --generations 6 --seed 0``: all 12 fields of ``agents.search.weave_search.SPACE`` from its means, train
       seeds 0-39 of ``UAVTrack-Persistent-v0`` and ``-Maneuver-v0`` (74 candidates); its best 4 flown on
       validation seeds 500000-500099 (``validate --result search1.json --top 4``), the best of them
       (validation mean 0.6762) the start of
    2. ``search --out search_cv.json --ids UAVTrack-Persistent-v0 --episodes 48 --population 12 --elites 4
       --generations 5 --seed 1 --std-scale 0.6 --start <that candidate>``: train seeds 0-47 of the
       constant-velocity id only (62 candidates);
    3. ``validate --result search_cv.json --top 3 --episodes 100``: validation seeds 500000-500099 of both
       ids; the chosen candidate had the best mean over the two ids (0.6774), rounded to 2 decimals here.

    The fields the search left alone keep the racetrack's values. ``docs/ceiling.md`` has the validation
    figures; the test seeds were never flown.
    """

    h_ref: float = 150.33
    leg: float = 683.96
    offset_deg: float = 25.07
    view_margin_deg: float = 6.74
    k_ff: float = 0.73
    """Fraction of the line of sight's turn rate fed forward into the approach's course rate (no lag)."""
    weave_deg: float = 4.97
    """The side flips once the UAV is this far off the target's backward track, seen from the target [deg]."""
    weave_min_m: float = 12.65
    """... and at least this far off it laterally [m] (no chattering near the target)."""
    offset_fast_deg: float = 25.11
    """The offset at and above ``v_fast`` [deg] (the image's half-width is 30 deg)."""
    v_slow: float = 6.06
    """Up to this target speed the offset is ``offset_deg`` [m/s]; linear in between."""
    v_fast: float = 7.21
    """From this target speed on the offset is ``offset_fast_deg`` [m/s]."""
    close_extra: float = 0.47
    """The horizon rule assumes the approach closes this much faster than ``V cos(offset) - v_t`` [m/s] (the flips)."""
    range_margin: float = 6.2
    """The return turn ends this far inside the detection range [m]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.v_fast < self.v_slow:
            raise ValueError(f"WeaveParams.v_fast = {self.v_fast} must be >= v_slow = {self.v_slow}")


class WeavePlanner(RacetrackPlanner):
    """PRIVILEGED truth-based weaving racetrack (module docstring): an upper reference, not a baseline.

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
    params : WeaveParams, optional
    **overrides
        Fields of :class:`WeaveParams`.

    Attributes
    ----------
    side : float array (n,)
        +1: the approach holds the target right of the nose, -1: left (after the last call).
    """

    privileged = True
    params: WeaveParams  # checked in __init__

    def __init__(self, env: EnvSource, params: WeaveParams | None = None, **overrides: float) -> None:
        super().__init__(env, params if params is not None else WeaveParams(), **overrides)
        p = self.params
        if not isinstance(p, WeaveParams):
            raise TypeError(f"params must be WeaveParams, got {type(p).__name__}")
        ac = self.config.aircraft
        self.r_turn = ac.V_g**2 / (ac.g * math.tan(ac.phi_max))  # turn radius at full bank [m]
        self.r_det = self.config.sensor.detection_range
        self.side: np.ndarray | None = None

    # ------------------------------------------------------------------ per-row state
    def _reset_rows(self, n, starts, truth):
        fresh = self.mode is None or self.mode.shape[0] != n
        super()._reset_rows(n, starts, truth)
        if fresh or self.side is None or self.side.shape[0] != n:
            self.side = np.ones(n)
        else:
            self.side[starts] = 1.0

    # ------------------------------------------------------------------ the hooks
    def offset_for(self, speed: float | np.ndarray) -> np.ndarray:
        """The approach offset [rad] for target speeds ``speed`` (n,) [m/s] (the EDGE schedule)."""
        p = self.params
        span = max(p.v_fast - p.v_slow, 1e-9)
        w = np.clip((np.asarray(speed) - p.v_slow) / span, 0.0, 1.0)
        return np.radians(p.offset_deg + w * (p.offset_fast_deg - p.offset_deg))

    def _leg(self, h, speed):
        p = self.params
        reach = np.sqrt(np.maximum((self.r_det - p.range_margin) ** 2 - h**2, 0.0))
        cap = reach - self.r_turn - speed * self.t_turn
        return np.minimum(self.leg, np.maximum(cap, 0.0))

    def _approach_course(self, bearing, rel, v_t, speed, v_hat, moving, dep):
        p, V = self.params, self.k.V_g
        assert self.side is not None  # (n,): set by _reset_rows
        off = self.offset_for(speed)
        pos = -rel  # the UAV relative to the target
        back = -v_hat  # the target's backward track (0 at rest)
        psi = np.arctan2(back[:, 0] * pos[:, 1] - back[:, 1] * pos[:, 0], np.sum(back * pos, axis=1))
        lateral = np.hypot(pos[:, 0], pos[:, 1]) * np.abs(np.sin(psi))
        # the rate of psi under each side: the UAV relative to the target moves at V u(chi) - v_t
        rates = []
        for s in (1.0, -1.0):
            chi = bearing - s * off
            vr = V * np.stack([np.cos(chi), np.sin(chi)], axis=-1) - v_t
            rates.append(pos[:, 0] * vr[:, 1] - pos[:, 1] * vr[:, 0])  # |pos|^2 d(psi)/dt
        want = np.where(psi * rates[0] <= psi * rates[1], 1.0, -1.0)  # the side that turns psi back harder
        flip = moving & ~dep & (np.abs(psi) > math.radians(p.weave_deg)) & (lateral > p.weave_min_m)
        self.side = np.where(flip, want, self.side)
        self.side = np.where(moving, self.side, 1.0)
        return wrap_angle(bearing - self.side * off)

    def _course_rate(self, chi_d, chi, rel, v_t, dep):
        """The racetrack's course rate plus, on approach, ``k_ff`` times the bearing's rate (the target's
        line of sight turns at ``cross(rel, v_t - v_uav) / |rel|^2``): no steady lag behind a turning bearing."""
        base = super()._course_rate(chi_d, chi, rel, v_t, dep)
        v_uav = self.k.V_g * np.stack([np.cos(chi), np.sin(chi)], axis=-1)
        vr = v_t - v_uav
        rate = (rel[:, 0] * vr[:, 1] - rel[:, 1] * vr[:, 0]) / np.maximum(np.sum(rel * rel, axis=1), 1.0)
        return base + np.where(dep, 0.0, self.params.k_ff * rate)

    def _closing(self, speed):
        """The weave's closing speed from behind, ``V cos(offset) - v_t + close_extra`` (at least ``v_close_min``),
        for the horizon rule (the racetrack's ``V - v_t`` overstates it: it turns back too early)."""
        p = self.params
        return np.maximum(self.k.V_g * np.cos(self.offset_for(speed)) - speed + p.close_extra, p.v_close_min)
