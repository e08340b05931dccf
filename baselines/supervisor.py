"""The supervisor's parts: altitude guard, steering, onboard navigation, and the state machine.

Used by :mod:`baselines.supervised` around the paper's laws (the diagram and the
transition conditions are there). Everything here runs on batches of raw observations of
the persistent ids (11 entries, with the navigation entries 8-10) and on env constants
(:class:`Constants`); no ground truth.

Altitude guard (:func:`altitude_guard`), from the kinematics ``h' = V sin(gamma)`` with
``|gamma'| <= gamma_dot_max``: pulling out of a dive ``gamma < 0`` at the rate
``G = guard_rate * gamma_dot_max`` loses

.. math::
    \\Delta h(\\gamma) = \\int_0^{|\\gamma|/G} V \\sin(|\\gamma| - G t)\\, dt = \\frac{V}{G} (1 - \\cos\\gamma),

so at an altitude ``b`` above the protected floor the steepest admissible flight-path angle is
``gamma_lo = -arccos(1 - b G / V)``. Along that boundary ``gamma_lo' = G sin(gamma) / sin(gamma_lo)``
(differentiate ``1 - cos(gamma_lo) = G b / V``), which is ``G`` on it, within the authority.
The guard bounds the commanded rate from below by this feed-forward plus a proportional
pull back onto the boundary, so ``gamma >= gamma_lo(h)`` stays true and the aircraft levels
off at the protected floor ``floor + V dt sin(gamma_max)``: one frame of the steepest
descent, what a command held over a frame can lose before the next correction. The ceiling
is the mirror image.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from uavtrack_env.dynamics import wrap_angle
from uavtrack_env.geolocation import geolocation_sigma
from uavtrack_env.params import EnvConfig

from .ekf import ASSUMED_SIGMA_PX
from .geolocation import Q_DENSITY, TargetTracker, dead_reckon_step
from .policy import OBS_ALT, OBS_CRAB, OBS_DETECTED, OBS_GAMMA, OBS_PHI, OBS_VG, Constants, has_air_data

OBS_CHI, OBS_FIX_FWD, OBS_FIX_RIGHT = 8, 9, 10
"""Indices of the navigation entries of the persistent ids (:data:`uavtrack_env.task.NAV_OBS_NAMES`)."""

TRACK, BREAK_OFF, REPOSITION, REACQUIRE, SEARCH = range(5)
MODE_NAMES = ("track", "break_off", "reposition", "reacquire", "search")
"""Mode code -> name (the ``"mode"`` diagnostic)."""


@dataclass(frozen=True)
class SupervisorParams:
    """The supervisor's parameters (``docs/supervised.md`` records how the tuned ones were chosen).

    Tuned on training seeds: ``cruise_altitude`` [m] (REPOSITION holds it; BREAK-OFF climbs to
    it), ``standoff`` [m] (how far behind the target, along its motion, REPOSITION goes before
    turning back), ``break_margin_deg`` (BREAK-OFF starts when the target's depression comes
    within this of the deepest the camera can hold), ``tracker_q`` [m^2/s^3] (the target
    tracker's CWNA density), ``slow_speed`` [m/s] (below, the target's heading is not used:
    the standoff is back along the last approach), ``climb_deg`` (BREAK-OFF's climb angle).
    Fixed by design: ``lost_after_s`` (TRACK without a detection this long is REACQUIRE: 10
    frames, three times a 1e-3 run of 10 % misses), ``confirm_s`` (REACQUIRE with the
    predicted target inside the camera cone and the detection range this long but no
    detection: the track is wrong, SEARCH; 40 frames, which 10 % misses never explain),
    ``search_turns`` (SEARCH lasts this many full turns at phi_max), the gains ``k_heading``
    [1/s] (course rate per rad of bearing error), ``k_altitude`` [1/s] (climb rate per m of
    altitude error / V), ``k_gamma`` [1/s] (all below the roll bandwidth alpha_phi),
    ``view_margin_deg`` (REACQUIRE keeps the predicted target this far inside the vertical
    field of view; SEARCH's cone test too), ``waypoint_radius`` [m], ``guard_rate``
    (fraction of gamma_dot_max the guard's pull-out plans with; the rest is the guard's
    feedback authority), ``guard_gain`` [1/s].
    The horizon rule (off unless ``clock``; :mod:`baselines.supervised_clock`): with an onboard clock
    (frames since the episode start), REPOSITION also ends once the time left is about one
    approach long, ``T - t < turn_back_a + turn_back_b * r_hat / V_g`` (``turn_back_a`` [s],
    ``r_hat`` the track's slant range at the previous frame, ``T`` the episode's time limit).
    In wind (off by default: the laws as derived for still air; ``docs/errata.md``, ERRATA 18):
    ``air_data`` dead-reckons on the observed ground speed instead of the constant airspeed and
    steers the course with the wind triangle's roll, ``tan(phi) = V_g chi_dot / (g cos(psi - chi))``,
    when the observation carries the air data (the wind ids); ``gust_margin`` [m] moves the
    guard's band edges in by this much more, room for the sink of vertical gusts.
    """

    cruise_altitude: float = 60.0
    standoff: float = 700.0
    break_margin_deg: float = 2.0
    tracker_q: float = Q_DENSITY
    slow_speed: float = 0.5
    lost_after_s: float = 0.5
    confirm_s: float = 2.0
    search_turns: float = 1.0
    climb_deg: float = 30.0
    k_heading: float = 1.0
    k_altitude: float = 0.2
    k_gamma: float = 2.0
    view_margin_deg: float = 5.0
    waypoint_radius: float = 50.0
    guard_rate: float = 0.9
    guard_gain: float = 2.0
    clock: bool = False
    turn_back_a: float = 0.0
    turn_back_b: float = 1.0
    air_data: bool = False
    gust_margin: float = 0.0

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"SupervisorParams.{name} = {v!r} must be finite and >= 0")
        if not 0 < self.guard_rate <= 1:
            raise ValueError(f"SupervisorParams.guard_rate = {self.guard_rate!r} must be in (0, 1]")


# --------------------------------------------------------------------------- guidance primitives
def pullout_angle(room: float | np.ndarray, V: float, q: float, gamma_max: float) -> np.ndarray:
    """The steepest |gamma| [rad] whose pull-out, at pitch rate ``q`` [rad/s] and speed ``V``, loses at
    most ``room`` [m] of altitude (``room`` < 0 counts as 0), capped at ``gamma_max``.

    Levelling off from ``gamma`` at a constant rate ``q`` loses ``int V sin(g) dg / q = V (1 - cos gamma) / q``
    metres, so ``gamma = arccos(1 - room q / V)``.
    """
    return np.arccos(np.clip(1.0 - np.maximum(room, 0.0) * q / V, math.cos(gamma_max), 1.0))


_EDGE_SIGNS = np.array([-1.0, 1.0])
"""The sign of the admissible angle at each edge of the band: a dive toward the floor, a climb toward the ceiling."""


def guard_band(
    h: float | np.ndarray,
    floor: float,
    ceiling: float,
    V: float,
    q: float,
    gamma_max: float,
    recover: Callable[[np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """The altitude guard: the flight-path angles [rad] admissible at altitude ``h`` [m] in the protected
    band [``floor``, ``ceiling``], the one rule of the supervisor's and the privileged planner's guards.

    ``room`` = (h - floor, ceiling - h), the metres from each edge. Inside (room > 0): the steepest dive
    (floor) or climb (ceiling) whose pull-out at pitch rate ``q`` [rad/s] and speed ``V`` loses at most
    the room, :func:`pullout_angle` (capped at ``gamma_max``). Beyond an edge: the angle back in,
    ``recover(depth)`` >= 0 at ``depth`` = -room metres out (a climb below the floor, a dive above the
    ceiling); each guard passes its own recovery rule.

    Returns ``(gamma, room)``, both stacked on a leading axis of 2 (the floor, then the ceiling):
    ``gamma[0]`` the steepest dive allowed (gamma_lo), ``gamma[1]`` the steepest climb (gamma_hi).
    """
    room = np.stack(np.broadcast_arrays(h - floor, ceiling - h))
    signs = _EDGE_SIGNS.reshape((2,) + (1,) * (room.ndim - 1))
    mag = np.where(room > 0, pullout_angle(room, V, q, gamma_max), -recover(-room))  # the admissible |gamma|
    return signs * mag, room


def safe_band_angles(h: float | np.ndarray, c: Constants, rate: float = 0.9) -> tuple[np.ndarray, np.ndarray]:
    """The supervisor's :func:`guard_band` at altitude ``h``: the env's safe band shrunk by
    :attr:`~baselines.policy.Constants.guard_margin` at each edge, pull-outs at ``rate`` of the
    pitch-rate limit and, beyond an edge, the angle back in within ~2 s. Returns ``(gamma, room)``."""
    m = c.guard_margin

    def back_in(depth: np.ndarray) -> np.ndarray:  # the angle whose climb (or descent) covers `depth` metres in ~2 s
        return np.arcsin(np.clip(depth / (c.V_g * 2.0), 0.0, math.sin(c.gamma_max)))

    return guard_band(h, c.floor + m, c.ceiling - m, c.V_g, rate * c.gamma_dot_max, c.gamma_max, back_in)


def altitude_guard(
    gamma_dot: float | np.ndarray,
    h: float | np.ndarray,
    gamma: float | np.ndarray,
    c: Constants,
    rate: float = 0.9,
    gain: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``gamma_dot`` [rad/s] bounded so that the aircraft never leaves the safe band (module docstring).

    Returns ``(gamma_dot, gamma_lo, gamma_hi)``: the guarded rate and the admissible
    flight-path angles at ``h`` (``gamma_lo`` the steepest dive, ``gamma_hi`` the steepest climb) of
    :func:`safe_band_angles`; the rate steers onto them with ``gain`` and feeds their motion forward.
    """
    G = rate * c.gamma_dot_max
    sg = np.sin(gamma)
    gam, b = safe_band_angles(h, c, rate)  # (gamma_lo, gamma_hi) and the metres from each protected limit
    free = 1.0 - np.maximum(b, 0.0) * G / c.V_g < math.cos(c.gamma_max)  # far from the limit: gamma_max bounds
    signs = _EDGE_SIGNS.reshape((2,) + (1,) * (b.ndim - 1))
    mag = signs * gam  # the admissible |gamma| at each limit
    gamma_lo, gamma_hi = gam[0], gam[1]
    extra = np.ndim(gamma) - (b.ndim - 1)
    if extra > 0:  # gamma has more axes than h: broadcast the limits against it after the leading axis
        signs, free, mag, gam = (a.reshape(a.shape[:1] + (1,) * extra + a.shape[1:]) for a in (signs, free, mag, gam))
    with np.errstate(divide="ignore", invalid="ignore"):  # the feed-forward along each boundary
        ff = np.where(free | (mag < 1e-6), 0.0, (-signs * G) * np.clip(sg / np.sin(gam), -1.0, 1.0))
    gd = ff + gain * (gam - gamma)
    return np.maximum(np.minimum(gamma_dot, gd[1]), gd[0]), gamma_lo, gamma_hi  # the floor wins a conflict


def roll_toward(
    bearing: float | np.ndarray,
    phi: float | np.ndarray,
    c: Constants,
    k_heading: float,
    V: float | np.ndarray | None = None,
    cos_crab: float | np.ndarray = 1.0,
) -> np.ndarray:
    """Roll command [rad] turning the course toward a relative ``bearing`` [rad] (right +).

    ``phi_c = atan(V k_heading wrap(bearing) / g)`` (eq 6: course rate ``k_heading`` times the
    error), clipped to phi_max. Behind the aircraft (``|bearing| > 160 deg``) the turn keeps the
    side it already banks to, so the command does not flip across the tail. In wind (ERRATA 18)
    ``V`` is the ground speed and ``cos_crab`` = cos(psi - chi): the course rate of a coordinated
    turn is ``chi_dot = g tan(phi) cos(psi - chi) / V_g`` (default: still air, ``V = V_g``, no crab).
    """
    b = wrap_angle(bearing)
    behind = (np.abs(b) > math.radians(160.0)) & (np.abs(phi) > math.radians(3.0))
    b = np.where(behind, np.sign(phi) * np.abs(b), b)
    V = c.V_g if V is None else V
    return np.clip(np.arctan(V * k_heading * b / (c.g * cos_crab)), -c.phi_max, c.phi_max)


def gamma_for_altitude(
    h_ref: float, h: float | np.ndarray, c: Constants, k_altitude: float, climb: float
) -> np.ndarray:
    """Gamma [rad] of a first-order altitude hold: ``V sin(gamma) = k (h_ref - h)``, ``|gamma| <= climb``."""
    return np.arcsin(np.clip(k_altitude * (h_ref - h) / c.V_g, -math.sin(climb), math.sin(climb)))


# --------------------------------------------------------------------------- onboard navigation
class Navigator:
    """Dead-reckoned own position and a :class:`~baselines.geolocation.TargetTracker` on the fixes, batched.

    Each frame: the aircraft's position (n, e) advances by :func:`dead_reckon_step` on the
    observed gamma and course (V_g constant); a fresh detection's fix (entries 9-10, along and
    across the current course from the aircraft now) becomes an absolute fix
    ``pos + R(chi) (fwd, right)`` folded into the tracker with the covariance of
    :func:`uavtrack_env.geolocation.geolocation_sigma` (:data:`baselines.ekf.ASSUMED_SIGMA_PX`). A detection
    whose fix did not move (its ray missed the ground: the env kept the last fix) is not used.
    The frame's origin is each episode's start position. With ``air_data`` and an observation that
    carries it (the wind ids) the step is flown at the observed ground speed (ERRATA 18), the course
    being the course over the ground already.
    """

    def __init__(self, c: Constants, q: float, air_data: bool = False) -> None:
        self.c, self.q, self.air_data = c, float(q), bool(air_data)
        self.n: int | None = None

    def _allocate(self, n):
        self.n = n
        self.pos = np.zeros((n, 2))
        self.prev = np.zeros((n, 2))  # (gamma, chi) of the last frame
        self.last_fix = np.full((n, 2), np.nan)
        self.tracker = TargetTracker(n, q=self.q)

    def step(self, obs: np.ndarray, starts: np.ndarray, restart: np.ndarray | None = None) -> np.ndarray:
        """Advance with the observation batch ``obs`` (n, 11); ``starts`` (n,) new episodes; a fresh fix in
        the rows ``restart`` (n,) starts a new track instead of updating the old one."""
        n = obs.shape[0]
        if self.n != n:
            self._allocate(n)
        c, tr = self.c, self.tracker
        gamma, chi, h = obs[:, OBS_GAMMA], obs[:, OBS_CHI], obs[:, OBS_ALT]
        V = c.V_g
        if self.air_data and has_air_data(obs):  # ERRATA 18: the horizontal ground speed, sqrt(V_g^2 - v_d^2)
            vh = np.sqrt(np.maximum(obs[:, OBS_VG] ** 2 - (c.V_g * np.sin(gamma)) ** 2, 0.0))
            V = vh / np.cos(gamma)  # dead_reckon_step flies V cos(gamma) horizontally
        dn, de = dead_reckon_step(V, self.prev[:, 0], gamma, self.prev[:, 1], chi, c.frame_dt)
        self.pos[:, 0] += dn
        self.pos[:, 1] += de
        self.prev[:, 0], self.prev[:, 1] = gamma, chi
        if starts.any():
            self.pos[starts] = 0.0
            self.last_fix[starts] = np.nan
            tr.initialised[starts] = False
            tr.x[starts], tr.P[starts], tr.misses[starts] = np.nan, np.nan, 0
        tr.predict(c.frame_dt, mask=tr.initialised & ~starts)
        fwd, right = obs[:, OBS_FIX_FWD] * 1e3, obs[:, OBS_FIX_RIGHT] * 1e3
        cc, sc = np.cos(chi), np.sin(chi)
        off = np.empty((n, 2))  # (n, e) offset to the fix
        off[:, 0], off[:, 1] = cc * fwd - sc * right, sc * fwd + cc * right
        fix = self.pos + off
        moved = ~(np.linalg.norm(fix - self.last_fix, axis=-1) < 1e-2)  # NaN (no fix yet) counts as moved
        fresh = (obs[:, OBS_DETECTED] > 0.5) & moved & (np.hypot(fwd, right) > 0) & (h > 0)
        self.last_fix = np.where(fresh[:, None], fix, self.last_fix)
        if fresh.any():
            if restart is not None:
                tr.initialised[fresh & restart] = False
            _, _, R = geolocation_sigma(off, np.maximum(h, 1.0), c.f, ASSUMED_SIGMA_PX)
            tr.update(fix, R, mask=fresh)
        return fresh

    def relative(self, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The track relative to the aircraft: (rel (n, 2) [m], horizontal distance, bearing from North [rad],
        depression [rad]); NaN rows without a track."""
        rel = self.tracker.x[:, :2] - self.pos
        d = np.hypot(rel[:, 0], rel[:, 1])
        return rel, d, np.arctan2(rel[:, 1], rel[:, 0]), np.arctan2(h, d)


# --------------------------------------------------------------------------- the state machine
class Supervisor:
    """The mode logic and the non-TRACK commands, batched (see :mod:`baselines.supervised`).

    Per frame: :meth:`step` (navigation, transitions; returns the rows entering TRACK so
    the caller can restart its law there), then :meth:`command` (the mode's command, the
    law's in TRACK, all through :func:`altitude_guard`).
    """

    def __init__(self, config: EnvConfig, params: SupervisorParams | None = None) -> None:
        self.p = SupervisorParams() if params is None else params
        self.c = replace(Constants.from_config(config), gust_margin=self.p.gust_margin)
        self.nav = Navigator(self.c, self.p.tracker_q, self.p.air_data)
        self.n: int | None = None

    def _allocate(self, n):
        self.n = n
        self.mode = np.full(n, TRACK, dtype=np.int64)
        self.away = np.zeros((n, 2))  # unit vector target -> standoff point, frozen at break-off
        self.unseen = np.zeros(n, dtype=np.int64)  # REACQUIRE frames with the track in view but no detection
        self.searching = np.zeros(n, dtype=np.int64)  # frames in SEARCH
        self.reacquisitions = np.zeros(n, dtype=np.int64)
        self.breakoffs = np.zeros(n, dtype=np.int64)
        self.searches = np.zeros(n, dtype=np.int64)
        self.frames = np.zeros(n, dtype=np.int64)  # the clock: frames since each row's episode start
        # the navigation geometry of the last step, Navigator.relative's (none yet)
        self._geom: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def hold_limit(self, h: np.ndarray) -> np.ndarray:
        """The deepest depression [rad] the camera can hold at altitude ``h``: the guard's steepest dive + FOV/2."""
        c = self.c
        gam, _ = safe_band_angles(h, c, self.p.guard_rate)  # the guard's own band: -gamma_lo of altitude_guard
        return np.minimum(-gam[0], c.gamma_max) + c.half_fov

    def step(self, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Navigation and mode transitions for ``obs`` (n, 11); returns the bool rows entering TRACK."""
        n = obs.shape[0]
        if self.n != n:
            self._allocate(n)
            starts = np.ones(n, dtype=bool)
        p, c, nav = self.p, self.c, self.nav
        mode = self.mode
        self.frames[starts] = 0
        turn_back = self._turn_back()  # from the clock and the previous frame's track (before nav.step)
        in_track, in_reacq, in_search = mode == TRACK, mode == REACQUIRE, mode == SEARCH
        in_break, in_repos = mode == BREAK_OFF, mode == REPOSITION
        nav.step(obs, starts, restart=in_search)
        h = obs[:, OBS_ALT]
        has = nav.tracker.initialised
        rel, d, brg, dep = nav.relative(h)
        self._geom = (rel, d, brg, dep)
        self._h = h
        detected = obs[:, OBS_DETECTED] > 0.5
        lost = obs[:, 3] > p.lost_after_s
        too_steep = has & (dep > self.hold_limit(h) - math.radians(p.break_margin_deg))
        # the track should be seen: inside the cone (the inscribed one, whatever the roll) and the detection range
        gamma, chi = obs[:, OBS_GAMMA], obs[:, OBS_CHI]
        r = np.hypot(d, h)
        los_cos = (np.cos(gamma) * (np.cos(chi) * rel[:, 0] + np.sin(chi) * rel[:, 1]) + np.sin(gamma) * -h) / r
        cone = math.cos(c.half_fov - math.radians(p.view_margin_deg))
        expected = ~has | ((los_cos > cone) & (r < c.detection_range))
        not_detected, not_steep = ~detected, ~too_steep
        self.unseen = np.where(in_reacq & expected & not_detected, self.unseen + 1, 0)
        self.searching = np.where(in_search, self.searching + 1, 0)
        turn = 2.0 * math.pi * c.V_g / (c.g * math.tan(c.phi_max))  # [s] a full turn at phi_max
        new = mode.copy()
        # TRACK -> BREAK-OFF (the target is about to pass under the image) or -> REACQUIRE (lost)
        # REACQUIRE -> TRACK (detected) or -> BREAK-OFF (passing over the predicted position unseen)
        new[in_track & lost & not_steep] = REACQUIRE
        new[(in_track | in_reacq) & too_steep] = BREAK_OFF
        new[in_reacq & detected & not_steep] = TRACK
        # REACQUIRE -> SEARCH (the track has been in view, unseen, for confirm_s: it is wrong)
        new[in_reacq & not_detected & (self.unseen * c.frame_dt >= p.confirm_s)] = SEARCH
        # SEARCH -> TRACK (detected: a new track) or -> REACQUIRE (after search_turns turns)
        new[in_search & detected] = TRACK
        new[in_search & not_detected & (self.searching * c.frame_dt >= p.search_turns * turn + 1.0)] = REACQUIRE
        # BREAK-OFF -> REPOSITION (back at cruise altitude)
        new[in_break & (h >= p.cruise_altitude - 5.0)] = REPOSITION
        # REPOSITION -> REACQUIRE (at the standoff point, or beyond it)
        if in_repos.any():
            behind = np.einsum("ni,ni->n", -rel, self.away)  # distance from the target toward the standoff side
            wp_dist = np.hypot(*(self.away * p.standoff - (-rel)).T)
            back = (behind >= p.standoff) | (wp_dist < p.waypoint_radius) | ~has | turn_back
            new[in_repos & back] = REACQUIRE
        # the standoff direction, frozen when BREAK-OFF starts: against the target's motion, or
        # (slow target) back along the approach
        brk = (new == BREAK_OFF) & ~in_break
        if brk.any():
            v = nav.tracker.x[:, 2:]
            speed = np.hypot(v[:, 0], v[:, 1])
            fast = speed > p.slow_speed
            approach = rel / np.maximum(d, 1e-9)[:, None]
            heading = v / np.maximum(speed, 1e-9)[:, None]
            self.away[brk] = -np.where(fast[:, None], heading, approach)[brk]
            self.breakoffs += brk
        new[starts] = np.where(detected[starts], TRACK, REACQUIRE)
        for count in (self.reacquisitions, self.breakoffs, self.searches):
            count[starts] = 0
        entering = (new == TRACK) & ((mode != TRACK) | starts)
        self.reacquisitions += entering & ~starts
        self.searches += (new == SEARCH) & ~in_search
        self.mode = new
        self.frames += 1
        return entering

    def _turn_back(self):
        """The horizon rule's rows (n,) (``SupervisorParams.clock``): ``T - t < a + b r_hat / V_g``, ``t`` this
        frame's clock, ``r_hat`` the track's slant range at the previous frame (0 without a track); False
        without the clock or before the first frame's geometry."""
        p, c = self.p, self.c
        if not p.clock or self._geom is None:
            return False
        left = c.horizon - self.frames * c.frame_dt
        r_hat = np.nan_to_num(self.track_range(), nan=0.0)
        return left < p.turn_back_a + p.turn_back_b * r_hat / c.V_g

    def guarded_law(self, obs: np.ndarray, starts: np.ndarray, law_action: np.ndarray) -> np.ndarray:
        """(n, 2): ``law_action`` with the altitude guard, for observations without the navigation entries
        (every row in TRACK, no track)."""
        n = obs.shape[0]
        if self.n != n:
            self._allocate(n)
        self.mode[:] = TRACK
        self._geom = (np.full((n, 2), np.nan),) + (np.full(n, np.nan),) * 3
        self._h = obs[:, OBS_ALT]
        self.nav.n = None  # a later batch with navigation entries starts afresh
        gamma_dot, _, _ = altitude_guard(
            law_action[:, 1], obs[:, OBS_ALT], obs[:, OBS_GAMMA], self.c, self.p.guard_rate, self.p.guard_gain
        )
        return np.stack([law_action[:, 0], gamma_dot], axis=-1)

    def track_range(self) -> np.ndarray:
        """Slant range [m] from the aircraft to the tracked target at the last :meth:`step` (NaN without a track)."""
        assert self._geom is not None, "Supervisor.track_range() before the first step"
        return np.hypot(self._geom[1], self._h)  # NaN rows without a track (NaN geometry)

    def command(self, obs: np.ndarray, law_action: np.ndarray) -> np.ndarray:
        """(n, 2) unclipped (phi_c, gamma_dot): the law's ``law_action`` in TRACK, the mode's elsewhere, guarded."""
        p, c = self.p, self.c
        phi, gamma, h, chi = obs[:, OBS_PHI], obs[:, OBS_GAMMA], obs[:, OBS_ALT], obs[:, OBS_CHI]
        assert self._geom is not None, "Supervisor.command() before its step()"
        rel, d, brg, dep = self._geom
        has = self.nav.tracker.initialised
        mode = self.mode
        climb = math.radians(p.climb_deg)
        # steering: toward the standoff point (BREAK-OFF, REPOSITION) or the predicted target (REACQUIRE)
        wp = rel + self.away * p.standoff  # aircraft -> standoff point
        to_wp = np.arctan2(wp[:, 1], wp[:, 0]) - chi
        to_tgt = brg - chi
        bearing = np.where(mode == REACQUIRE, to_tgt, to_wp)
        if p.air_data and has_air_data(obs):  # the wind triangle's roll (ERRATA 18)
            phi_c = roll_toward(bearing, phi, c, p.k_heading, obs[:, OBS_VG], np.cos(obs[:, OBS_CRAB]))
        else:
            phi_c = roll_toward(bearing, phi, c, p.k_heading)
        phi_c = np.where(has, phi_c, 0.0)
        phi_c = np.where(mode == SEARCH, np.where(phi < 0, -c.phi_max, c.phi_max), phi_c)  # keep turning
        # vertical: climb (BREAK-OFF), hold cruise altitude (REPOSITION), hold it inside the view of
        # the predicted target (REACQUIRE)
        g_hold = gamma_for_altitude(p.cruise_altitude, h, c, p.k_altitude, climb)
        g_des = np.where(mode == BREAK_OFF, np.maximum(g_hold, climb * (h < p.cruise_altitude)), g_hold)
        win = c.half_fov - math.radians(p.view_margin_deg)
        in_view = np.clip(g_hold, -dep - win, -dep + win)
        g_des = np.where((mode == REACQUIRE) & has, in_view, g_des)
        gamma_dot = p.k_gamma * (g_des - gamma)
        track = mode == TRACK
        phi_c = np.where(track, law_action[:, 0], phi_c)
        gamma_dot = np.where(track, law_action[:, 1], gamma_dot)
        gamma_dot, _, _ = altitude_guard(gamma_dot, h, gamma, c, p.guard_rate, p.guard_gain)
        return np.stack([phi_c, gamma_dot], axis=-1)
