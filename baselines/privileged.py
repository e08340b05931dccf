"""PRIVILEGED reference planner for the persistent ids: a truth-based racetrack behind the target.

**This policy reads the ground truth** (UAV and target positions, the UAV's attitude) that
no onboard sensor gives. It is an upper reference (the "ceiling" row of the benchmark
tables), never a baseline: a policy that sees only the observation cannot be expected to
reach it, and the harness never pairs it against the baselines.

How it gets the truth (the privileged part of the policy protocol, :mod:`baselines.policy`):
the class sets ``privileged = True``, and before EVERY ``predict`` call the caller hands
it the truth of the same frame with :meth:`RacetrackPlanner.observe_truth`: the env's
``info`` (single env: scalars and (3,) arrays; vector env: arrays with a leading env
axis), of which it reads ``uav_ned``, ``uav_attitude``, ``target_ned`` and ``time``
(:data:`uavtrack_env.state.INFO_KEYS`). ``predict`` without fresh truth raises
``RuntimeError``. The target's velocity is not in ``info``: the planner differences
``target_ned`` over ``time`` (exact for the constant-velocity target, smoothed with
time constant ``tau_v`` for the manoeuvring one).

The design (two modes per batch row)::

    APPROACH  course toward the target's bearing minus ``offset_deg`` (the target sits that
              far right of the nose: a slow inward spiral that closes at V_g cos(offset)
              instead of V_g); flight-path angle held at ``h_ref`` but kept inside the image's
              vertical window around the target's elevation (so it dives at the end); the
              altitude guard bounds the dive. A pursuit ends up BEHIND a moving target.
       |  break off: the target would leave the bottom of the image even at the lowest
       v  pitch the guard allows, or it is within ``d_break`` horizontally
    DEPART    max-bank turn onto the course AGAINST the target's motion at break-off (a
              target at rest: the reverse of the approach course), climb back to ``h_ref``,
              fly until ``leg`` metres from the target, then APPROACH again (the return turn
              brings it back into view). A departure also ends after ``max_depart_factor *
              leg / V_g`` (a manoeuvring target may follow), or once the approach from where
              the UAV is would outlast the episode (horizon rule: in view until the end).

A racetrack along the target's track: long in-view legs from behind (closing at
``V_g - v``), short blind legs against its motion (opening at ``V_g + v``); a target at
rest gets a racetrack through it. The leg is kept inside the env's detection range, so the
frames in view are frames a detector could report. The altitude guard
(:meth:`RacetrackPlanner._guard`) allows, at altitude h, only dives it can pull out of
above ``altitude_floor + floor_margin`` at half the pitch-rate limit (mirrored under the
ceiling). The planner maximises time in view, not centring: its pixel error is no reference.

Tuned on the training seeds 0-49 of ``UAVTrack-Persistent-v0`` (``h_ref``, ``leg``,
``offset_deg``, ``view_margin_deg``, guard); see ``tests/test_privileged.py`` for the checks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from uavtrack_env.dynamics import wrap_angle

from .policy import EnvSource, GuidancePolicy, RecurrentState
from .supervisor import guard_band

TRUTH_USED = ("uav_ned", "uav_attitude", "target_ned", "time")
"""The ``info`` keys :meth:`RacetrackPlanner.observe_truth` needs."""
APPROACH, DEPART = 0, 1
MODES = ("approach", "depart")


@dataclass(frozen=True)
class RacetrackParams:
    """Tuning of :class:`RacetrackPlanner` (SI, angles in degrees where named ``*_deg``)."""

    h_ref: float = 100.0
    """Altitude held on the legs [m] (clipped into the guarded band)."""
    floor_margin: float = 15.0
    """The guard levels the UAV off this far above ``altitude_floor`` [m]."""
    ceiling_margin: float = 20.0
    """... and this far below ``altitude_ceiling`` [m]."""
    pullout_frac: float = 0.5
    """The guard plans pull-outs at this fraction of gamma_dot_max (the rest is margin)."""
    guard_blend: float = 20.0
    """Below the floor margin the commanded climb grows to gamma_max over this height [m] (ceiling: mirrored)."""
    view_margin_deg: float = 6.0
    """The pitch keeps the target this far inside the image's vertical half-angle."""
    offset_deg: float = 20.0
    """The approach course is the target's bearing minus this (the target sits right of the nose) [deg]."""
    leg: float = 650.0
    """Distance behind the target at which the departure turns back [m] (capped at 0.9 x detection range)."""
    d_break: float = 20.0
    """Horizontal distance to the target that always ends an approach [m]."""
    max_depart_factor: float = 2.0
    """A departure ends after at most this many times ``leg / V_g`` [s]."""
    v_close_min: float = 2.0
    """Floor of the closing speed the horizon rule assumes [m/s]."""
    v_moving: float = 1.0
    """Slower targets count as at rest (the departure reverses the approach course) [m/s]."""
    tau_v: float = 1.0
    """Time constant of the target-velocity estimate [s]."""
    k_chi: float = 1.2
    """Course-error gain [1/s]: commanded course rate = k_chi * course error."""
    k_gamma: float = 3.0
    """Flight-path-angle gain [1/s]: gamma_dot = k_gamma * (gamma_d - gamma)."""
    k_h: float = 0.02
    """Altitude-hold gain [rad/m]: gamma_d = k_h * (h_ref - h)."""
    gamma_margin_deg: float = 2.0
    """Commanded flight-path angles stay this far inside gamma_max."""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"RacetrackParams.{f.name} = {v!r} must be finite and >= 0")


class RacetrackPlanner(GuidancePolicy):
    """PRIVILEGED truth-based racetrack (see the module docstring): an upper reference, not a baseline.

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
        Source of the aircraft, camera, task and sensor constants.
    params : RacetrackParams, optional
    **overrides
        Fields of :class:`RacetrackParams` (``RacetrackPlanner(env, leg=500)``).

    Attributes
    ----------
    privileged : bool
        True: the harness calls :meth:`observe_truth` before every :meth:`predict`.
    mode : int array (n,)
        :data:`APPROACH` or :data:`DEPART` per row after the last call.
    """

    privileged = True

    def __init__(self, env: EnvSource, params: RacetrackParams | None = None, **overrides: float) -> None:
        super().__init__(env)
        p = params if params is not None else RacetrackParams()
        # type(p): a subclass's params class keeps its own fields
        self.params = p = type(p)(**{**{f.name: getattr(p, f.name) for f in fields(p)}, **overrides})
        ac, tk, cam = self.config.aircraft, self.config.task, self.config.camera
        self.gamma_lim = ac.gamma_max - math.radians(p.gamma_margin_deg)
        self.h_lo = tk.altitude_floor + p.floor_margin
        self.h_hi = tk.altitude_ceiling - p.ceiling_margin
        self.half_fov = 0.5 * math.radians(cam.fov_deg)
        self.window = self.half_fov - math.radians(p.view_margin_deg)
        self.leg = min(p.leg, 0.9 * self.config.sensor.detection_range)
        self.horizon = tk.time_limit_s
        self.offset = math.radians(p.offset_deg)
        self.t_turn = math.pi * ac.V_g / (ac.g * math.tan(ac.phi_max))  # a half turn at full bank [s]
        self._truth: dict[str, np.ndarray] | None = None
        self.mode: np.ndarray | None = None

    # ------------------------------------------------------------------ the privileged input
    def observe_truth(self, truth: Mapping[str, npt.ArrayLike]) -> None:
        """Hand over the ground truth of the frame the next :meth:`predict` acts on.

        ``truth``: a mapping with (at least) :data:`TRUTH_USED`, as the env's ``info``:
        ``uav_ned`` / ``target_ned`` (3,) or (n, 3) [m], ``uav_attitude`` (phi, gamma, chi)
        (3,) or (n, 3) [rad], ``time`` scalar or (n,) [s]. Used by the next ``predict`` only.
        """
        missing = [k for k in TRUTH_USED if k not in truth]
        if missing:
            raise KeyError(f"{type(self).__name__}.observe_truth: truth lacks {missing} (needs {TRUTH_USED})")
        t = {k: np.asarray(truth[k], dtype=np.float64) for k in TRUTH_USED}
        t = {k: (v.reshape(-1) if k == "time" else v.reshape(-1, 3)) for k, v in t.items()}
        sizes = {v.shape[0] for v in t.values()}
        if len(sizes) != 1:
            raise ValueError(f"truth arrays disagree on the batch size: { {k: v.shape for k, v in t.items()} }")
        self._truth = t

    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, RecurrentState]:
        """Actions (SB3 protocol, as :meth:`GuidancePolicy.predict`) from the truth given by
        :meth:`observe_truth` for this frame (the observation is checked, not used).

        Raises
        ------
        RuntimeError
            No :meth:`observe_truth` since the last call: this planner reads the ground truth.
        ValueError
            The truth's batch size is not the observation's.
        """
        truth, self._truth = self._truth, None
        if truth is None:
            raise RuntimeError(
                f"{type(self).__name__} is a PRIVILEGED reference: it reads the ground truth. Call "
                "observe_truth(info) with the info of the same frame before every predict() "
                "(the benchmark harness does this for policies with privileged = True)."
            )
        rows = 1 if np.ndim(observation) == 1 else np.shape(observation)[0]
        if truth["time"].shape[0] != rows:
            raise ValueError(f"truth for {truth['time'].shape[0]} envs, observation for {rows}")
        return self._act(observation, episode_start, truth=truth), state

    # ------------------------------------------------------------------ the planner
    def _reset_rows(self, n, starts, truth):
        if self.mode is None or self.mode.shape[0] != n:
            self.mode = np.zeros(n, np.int64)
            self.v_t = np.zeros((n, 2))
            self.v_known = np.zeros(n, bool)
            self.prev_tgt = truth["target_ned"][:, :2].copy()
            self.prev_time = truth["time"].copy()
            self.u_dep = np.zeros((n, 2))
            self.t_dep = np.zeros(n)
            starts = np.ones(n, bool)
        self.mode[starts] = APPROACH
        self.v_t[starts] = 0.0
        self.v_known[starts] = False
        self.prev_tgt[starts] = truth["target_ned"][starts, :2]
        self.prev_time[starts] = truth["time"][starts]

    def _target_velocity(self, truth):
        tgt, time = truth["target_ned"][:, :2], truth["time"]
        dt = time - self.prev_time
        fresh = dt > 0
        v_meas = (tgt - self.prev_tgt) / np.where(fresh, dt, 1.0)[:, None]
        a = np.where(self.v_known, np.clip(dt / max(self.params.tau_v, 1e-9), 0.0, 1.0), 1.0)[:, None]
        self.v_t = np.where(fresh[:, None], self.v_t + a * (v_meas - self.v_t), self.v_t)
        self.v_known |= fresh
        self.prev_tgt, self.prev_time = tgt.copy(), time.copy()
        return self.v_t

    def _guard(self, h):
        """The altitude guard (:func:`baselines.supervisor.guard_band`, this planner's margins, rate and
        recovery): the flight-path angles allowed at altitude ``h`` (n,), as (lowest, highest).

        Above ``h_lo`` the UAV may dive as steeply as lets it pull out by ``h_lo`` at ``pullout_frac``
        of its pitch-rate limit: the pull-out from ``-gamma`` loses ``V_g (1 - cos gamma) / q`` metres;
        below ``h_lo`` it must climb (at up to ``gamma_lim``, reached ``guard_blend`` below). The
        ceiling is the mirror image.
        """
        p, V = self.params, self.k.V_g
        q = p.pullout_frac * self.k.gamma_dot_max

        def recover(depth: np.ndarray) -> np.ndarray:  # outside the margin, `depth` metres out: steer back in
            return self.gamma_lim * np.clip(depth / max(p.guard_blend, 1e-9), 0.0, 1.0)

        gam, _ = guard_band(h, self.h_lo, self.h_hi, V, q, self.gamma_lim, recover)
        g_lo, g_hi = gam[0], gam[1]
        return g_lo, np.maximum(g_hi, g_lo)

    # ------------------------------------------------------------------ hooks (:mod:`baselines.privileged_weave`)
    def _leg(self, h, speed):
        """Horizontal distance from the target at which a departure turns back [m]: ``self.leg`` (a float)
        here; a subclass may return one per row from the altitude ``h`` (n,) and target speed ``speed`` (n,)."""
        return self.leg

    def _approach_course(self, bearing, rel, v_t, speed, v_hat, moving, dep):
        """The APPROACH course (n,) [rad]: the target's ``bearing`` minus ``offset_deg`` (target right of the
        nose). ``rel``: target minus UAV, horizontal (n, 2) [m]; ``v_t``, ``speed``, ``v_hat``, ``moving``: the
        target velocity estimate, its norm, its direction (0 at rest), whether it moves; ``dep``: rows departing."""
        return bearing - self.offset

    def _closing(self, speed):
        """The closing speed (n,) [m/s] the horizon rule assumes for an approach: ``V_g - speed``, at least
        ``v_close_min``."""
        return np.maximum(self.k.V_g - speed, self.params.v_close_min)

    def _course_rate(self, chi_d, chi, rel, v_t, dep):
        """The commanded course rate (n,) [rad/s]: ``k_chi`` times the course error ``chi_d - chi``."""
        return self.params.k_chi * wrap_angle(chi_d - chi)

    def _command(self, obs, starts, eta, xi, truth=None):
        p, k = self.params, self.k
        n = obs.shape[0]
        self._reset_rows(n, starts, truth)
        assert self.mode is not None  # (n,): set by _reset_rows
        v_t = self._target_velocity(truth)
        uav, tgt = truth["uav_ned"], truth["target_ned"]
        _, gamma, chi = truth["uav_attitude"].T
        h = -uav[:, 2]
        rel = tgt[:, :2] - uav[:, :2]
        d = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        elev = -np.arctan2(tgt[:, 2] - uav[:, 2], d)  # LOS elevation, positive up (target below: < 0)

        g_lo, g_hi = self._guard(h)
        h_ref = np.clip(p.h_ref, self.h_lo, self.h_hi)
        g_alt = np.clip(p.k_h * (h_ref - h), -self.gamma_lim, self.gamma_lim)

        speed = np.hypot(v_t[:, 0], v_t[:, 1])
        moving = speed > p.v_moving
        v_hat = np.where(moving[:, None], v_t / np.maximum(speed, 1e-9)[:, None], 0.0)

        # APPROACH -> DEPART: the target would leave the image's bottom at the lowest allowed pitch, or is close
        app = self.mode == APPROACH
        lost_below = elev + self.half_fov < g_lo
        brk = app & (lost_below | (d < p.d_break))
        back = np.stack([-np.cos(chi), -np.sin(chi)], axis=-1)  # at rest: reverse the approach course
        self.u_dep = np.where(brk[:, None], np.where(moving[:, None], -v_hat, back), self.u_dep)
        self.mode = np.where(brk, DEPART, self.mode)
        dep = self.mode == DEPART
        self.t_dep = np.where(brk, truth["time"], self.t_dep)
        # back to APPROACH: `leg` metres from the target (along the departure course for the constant-velocity
        # target), or after the time such a leg takes (a manoeuvring target may follow the UAV)
        leg = self._leg(h, speed)
        too_long = truth["time"] - self.t_dep > p.max_depart_factor * leg / k.V_g
        # near the horizon: turn back once the approach from here would outlast the episode
        closing = self._closing(speed)
        late = d / closing + self.t_turn >= self.horizon - truth["time"]
        ret = dep & ((d >= leg) | too_long | late)
        self.mode = np.where(ret, APPROACH, self.mode)
        dep = self.mode == DEPART

        # course and flight-path angle per mode
        approach = self._approach_course(bearing, rel, v_t, speed, v_hat, moving, dep)
        chi_d = np.where(dep, np.arctan2(self.u_dep[:, 1], self.u_dep[:, 0]), approach)
        gamma_view = np.clip(g_alt, elev - self.window, elev + self.window)
        gamma_d = np.where(dep, g_alt, gamma_view)
        gamma_d = np.clip(np.clip(gamma_d, g_lo, g_hi), -self.gamma_lim, self.gamma_lim)
        chi_rate = self._course_rate(chi_d, chi, rel, v_t, dep)
        phi_c = np.arctan(k.V_g * chi_rate / k.g)
        gamma_dot = p.k_gamma * (gamma_d - gamma)
        return np.stack([phi_c, gamma_dot], axis=-1)
