"""Parameters of the simulation, as frozen dataclasses with validation.

User-facing angles are given in degrees in fields named ``*_deg``; everything the
physics uses is SI and radians, exposed through read-only properties (``phi_max``,
``fov`` ...). Every default comes from ``shared/paper/ERRATA.md`` ("Parameters the
paper does not give") unless it says otherwise.

An invalid value raises :class:`ValueError` at construction, naming the field and the
allowed range. Numeric fields take ints and floats (numpy scalars too); booleans and
strings are refused, not converted (``"3"`` and ``True`` are not numbers here).

Lower bounds that keep a step finite (:data:`V_G_MIN`, :data:`FOV_DEG_MIN`, :data:`FRAME_RATE_MIN`):
with every other field at its extreme (``g`` <= 100, ``phi_max_deg``, ``gamma_max_deg`` <= 80,
``V_g`` <= 200, ``M`` <= 1e5), the largest turn rate is ``g tan(phi_max) / (V_g cos(gamma_max))
<= 100 * 5.67 / (0.174 V_g) = 3.3e3 / V_g`` rad/s and a frame lasts ``dt = 1 / frame_rate``, so one
frame turns the course by at most ``3.3e3 / (V_g frame_rate)`` rad and moves the UAV at most
``200 / frame_rate`` m; the focal length is ``f = M / (2 tan(fov / 2)) <= 1e5 / (2 tan(fov / 2))``
px. At ``V_g = 1e-308`` the turn rate is inf (NaN after one step); at ``fov_deg = 1e-308`` ``f``
is inf; at ``frame_rate = 1e-308`` ``dt`` and the frame count overflow. With ``V_g >= 1e-3`` m/s,
``frame_rate >= 1e-3`` Hz and ``fov_deg >= 1e-3`` deg the bounds are 3.3e12 rad, 2e5 m and
1.2e10 px: finite, with ~290 orders of magnitude to spare for the RK4 stage sums, the squares of
the EKF and the pixel coordinates (``f x / z``). (Whether the target can start in view at a narrow
field of view is the scenario's check, at ``reset``.)

Every accepted :class:`EnvConfig` integrates stably: the RK4 step ``dt / rk4_substeps``
must keep the first-order lags of the truth inside RK4's stability region (see
:data:`RK4_MAX_STEP_RATE`), checked in :meth:`EnvConfig.__post_init__`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import Field, dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any, ClassVar, Self

from . import targets

G = 9.80665
"""Standard gravity [m/s^2] (the paper's g)."""


RK4_REAL_STABILITY = 2.785
"""|h lambda| at which classical RK4 stops being stable on the negative real axis.

For a first-order lag ``y' = lambda (u - y)`` (lambda < 0 real) one RK4 step of size h
multiplies the error by ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`` with ``z = h lambda``;
``|R(z)| <= 1`` for ``-2.7853 <= z <= 0`` (the real root of ``R(z) = 1`` besides 0), and
``R`` grows like ``z^4/24`` beyond: the roll at alpha_phi = 100, dt = 50 ms (z = -5)
multiplies its error by 11 per frame."""

RK4_SAFETY_FACTOR = 2.0
"""Margin below the stability limit: at ``z = -2.785 / 2 = -1.39`` a step still damps the
lag's error to ``R = 0.28`` (exact decay ``e^z = 0.25``), monotonically."""

RK4_MAX_STEP_RATE = RK4_REAL_STABILITY / RK4_SAFETY_FACTOR
"""Largest allowed ``h * rate`` of a lag per RK4 substep (h = frame period / rk4_substeps)."""


V_G_MIN = 1e-3
"""Smallest ``AircraftParams.V_g`` [m/s] (module docstring: keeps the turn rate finite)."""
FOV_DEG_MIN = 1e-3
"""Smallest ``CameraParams.fov_deg`` [deg] (module docstring: keeps the focal length finite)."""
FRAME_RATE_MIN = 1e-3
"""Smallest ``CameraParams.frame_rate`` [Hz] (module docstring: keeps the frame period finite)."""


def _number(cls_name: str, name: str, value: Any) -> float:
    """``value`` as a float; ValueError naming the field for bools, strings and other non-numbers."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = "a bool" if isinstance(value, bool) or type(value).__name__ == "bool_" else type(value).__name__
        raise ValueError(f"{cls_name}.{name} must be a number (int or float), got {value!r} ({kind})")
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range (~1.8e308)
        shown = f"{str(value)[:20]}... ({len(str(value))} digits)" if len(str(value)) > 24 else repr(value)
        raise ValueError(f"{cls_name}.{name} = {shown} is beyond the float range (|x| <= 1.8e308)") from None


def _check(cls_name: str, name: str, value: Any, lo: float, hi: float, *, lo_open=False, hi_open=False):
    """Raise ValueError unless value is a number (not a bool or string), finite, and
    ``lo (<|<=) value (<|<=) hi``."""
    v = _number(cls_name, name, value)
    ok = math.isfinite(v) or (math.isinf(hi) and v == math.inf and not hi_open)
    ok = ok and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        raise ValueError(f"{cls_name}.{name} = {value!r} is outside the allowed range {lb}{lo}, {hi}{rb}")


class _Validated:
    """Mixin: ``_ranges`` maps field name -> (lo, hi, lo_open, hi_open)."""

    _ranges: dict[str, tuple] = {}
    if TYPE_CHECKING:  # every subclass is a dataclass (so fields() and replace() apply to self)
        __dataclass_fields__: ClassVar[dict[str, Field[Any]]]

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in self._ranges:
                lo, hi, lo_open, hi_open = self._ranges[f.name]
                _check(type(self).__name__, f.name, getattr(self, f.name), lo, hi, lo_open=lo_open, hi_open=hi_open)
        self._validate_more()

    def _validate_more(self):
        pass

    def replace(self, **changes: Any) -> Self:
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)


INF = math.inf


@dataclass(frozen=True)
class AircraftParams(_Validated):
    """UAV kinematics, eqs (3)-(9), and its physical limits.

    ``V_g`` is constant (ERRATA 4). ``alpha_phi`` is the roll response rate of eq (9).
    """

    V_g: float = 15.0
    alpha_phi: float = 3.0
    phi_max_deg: float = 45.0
    gamma_max_deg: float = 45.0
    gamma_dot_max: float = 0.5
    g: float = G

    _ranges = {
        "V_g": (V_G_MIN, 200.0, False, False),
        "alpha_phi": (0.0, 100.0, True, False),
        "phi_max_deg": (0.0, 80.0, True, False),
        "gamma_max_deg": (0.0, 80.0, True, False),
        "gamma_dot_max": (0.0, 10.0, True, False),
        "g": (0.0, 100.0, True, False),
    }

    @property
    def phi_max(self) -> float:
        return math.radians(self.phi_max_deg)

    @property
    def gamma_max(self) -> float:
        return math.radians(self.gamma_max_deg)


@dataclass(frozen=True)
class CameraParams(_Validated):
    """The fixed camera of Sec II-F and III-C.

    ``M`` is the width of the square image [px], ``fov_deg`` its field of view,
    ``az_deg``/``el_deg`` the mount angles of eq (1) (0, 0: forward-facing) and
    ``frame_rate`` [Hz] the camera, guidance and EKF rate (commands are held between
    frames).
    """

    M: int = 640
    fov_deg: float = 60.0
    az_deg: float = 0.0
    el_deg: float = 0.0
    frame_rate: float = 20.0

    _ranges = {
        "M": (2, 100000, False, False),
        "fov_deg": (FOV_DEG_MIN, 170.0, False, False),
        "az_deg": (-180.0, 180.0, False, False),
        "el_deg": (-90.0, 90.0, False, False),
        "frame_rate": (FRAME_RATE_MIN, 1000.0, False, False),
    }

    def _validate_more(self):
        if int(self.M) != self.M:
            raise ValueError(f"CameraParams.M = {self.M!r} must be an integer number of pixels in [2, 100000]")

    @property
    def f(self) -> float:
        """Focal length [px]: f = M / (2 tan(nu / 2)) (Sec III-C)."""
        return self.M / (2.0 * math.tan(math.radians(self.fov_deg) / 2.0))

    @property
    def half_width(self) -> float:
        """M / 2 [px]: the normaliser of the observed pixel coordinates."""
        return self.M / 2.0

    @property
    def az(self) -> float:
        return math.radians(self.az_deg)

    @property
    def el(self) -> float:
        return math.radians(self.el_deg)

    @property
    def dt(self) -> float:
        """Frame period [s]."""
        return 1.0 / self.frame_rate


@dataclass(frozen=True)
class SensorParams(_Validated):
    """Detector model: Gaussian pixel noise, missed detections, frame delay.

    ``sigma_px`` is the standard deviation of the pixel noise on each axis,
    ``p_miss`` the probability that a frame with the target in view gives no
    detection, ``delay_frames`` the number of frames between the image and the
    observation that reports it. ``detection_range`` [m] is the largest range at which
    the detector finds the target (a target further away is in the image but not
    detected; default unlimited). ``nav_obs`` adds the onboard navigation entries to the
    observation (course, and the flat-earth geolocation of the latest detection relative
    to the aircraft; see :class:`~uavtrack_env.env.UAVTrackEnv`).
    """

    sigma_px: float = 1.0
    p_miss: float = 0.0
    delay_frames: int = 0
    detection_range: float = INF
    nav_obs: bool = False

    _ranges = {
        "sigma_px": (0.0, 100.0, False, False),
        "p_miss": (0.0, 1.0, False, True),
        "delay_frames": (0, 100, False, False),
        "detection_range": (0.0, INF, True, False),
    }

    def _validate_more(self):
        if int(self.delay_frames) != self.delay_frames:
            raise ValueError(f"SensorParams.delay_frames = {self.delay_frames!r} must be an integer in [0, 100]")
        if not isinstance(self.nav_obs, bool):
            raise ValueError(f"SensorParams.nav_obs = {self.nav_obs!r} must be True or False")


@dataclass(frozen=True)
class TargetParams(_Validated):
    """Ground-target motion: ``model`` names an entry of :data:`uavtrack_env.targets.MODELS`.

    ``constant_velocity`` (the paper): heading and speed fixed for the episode.
    ``maneuvering``: piecewise-constant turn rate, drawn uniformly in
    ``[-turn_rate_max, turn_rate_max]`` for segments lasting ``segment_s`` seconds
    (uniform in the range), and a commanded speed uniform in ``[speed_min, speed_max]``
    that the speed follows with time constant ``tau_speed``.
    """

    model: str = "constant_velocity"
    speed_min: float = 0.0
    speed_max: float = 12.0
    turn_rate_max: float = 0.2
    segment_min_s: float = 3.0
    segment_max_s: float = 10.0
    tau_speed: float = 2.0

    _ranges = {
        "speed_min": (0.0, 100.0, False, False),
        "speed_max": (0.0, 100.0, False, False),
        "turn_rate_max": (0.0, 2.0, False, False),
        "segment_min_s": (0.0, 1e6, True, False),
        "segment_max_s": (0.0, 1e6, True, False),
        "tau_speed": (0.0, 1e6, True, False),
    }

    def _validate_more(self):
        targets.get(self.model)  # ValueError naming TargetParams.model and the registered models
        if self.speed_max < self.speed_min:
            raise ValueError(
                f"TargetParams.speed_max = {self.speed_max} must be in [speed_min={self.speed_min}, 100.0]"
            )
        if self.segment_max_s < self.segment_min_s:
            raise ValueError(
                f"TargetParams.segment_max_s = {self.segment_max_s} must be >= segment_min_s={self.segment_min_s}"
            )


@dataclass(frozen=True)
class ScenarioParams(_Validated):
    """Initial geometry.

    ``kind="paper"``: the paper's start (Sec VI, ERRATA defaults): UAV at
    (0, 500) m, altitude 100 m, course -90 deg; target at (100, 0) m heading North at
    10 m/s.  ``kind="random"``: horizontal range, altitude, relative bearing of the
    target (``eta0``, so it starts in view), UAV course, target heading and speed drawn
    uniformly in the given ranges.
    """

    kind: str = "random"
    range_min: float = 300.0
    range_max: float = 700.0
    altitude_min: float = 60.0
    altitude_max: float = 150.0
    eta0_max_deg: float = 20.0
    paper_uav_ne: tuple[float, float] = (0.0, 500.0)
    paper_altitude: float = 100.0
    paper_chi0_deg: float = -90.0
    paper_target_ne: tuple[float, float] = (100.0, 0.0)
    paper_target_heading_deg: float = 0.0
    paper_target_speed: float = 10.0

    _ranges = {
        "range_min": (0.0, 1e5, True, False),
        "range_max": (0.0, 1e5, True, False),
        "altitude_min": (0.0, 1e4, True, False),
        "altitude_max": (0.0, 1e4, True, False),
        "eta0_max_deg": (0.0, 90.0, False, True),
        "paper_altitude": (0.0, 1e4, True, False),
        "paper_chi0_deg": (-360.0, 360.0, False, False),
        "paper_target_heading_deg": (-360.0, 360.0, False, False),
        "paper_target_speed": (0.0, 100.0, False, False),
    }

    def _validate_more(self):
        for name in ("paper_uav_ne", "paper_target_ne"):
            v = getattr(self, name)
            if isinstance(v, str) or not hasattr(v, "__len__") or len(v) != 2:
                raise ValueError(f"ScenarioParams.{name} = {v!r} must be a pair (north, east) of numbers [m]")
            ne = tuple(_number("ScenarioParams", name, x) for x in v)
            if not all(math.isfinite(x) and abs(x) <= 1e5 for x in ne):
                raise ValueError(f"ScenarioParams.{name} = {v!r} must be finite, within [-1e5, 1e5] m")
            object.__setattr__(self, name, ne)  # a list (e.g. from JSON) is stored as the tuple
        if self.kind not in ("paper", "random"):
            raise ValueError(f"ScenarioParams.kind = {self.kind!r} must be one of ('paper', 'random')")
        if self.range_max < self.range_min:
            raise ValueError(f"ScenarioParams.range_max = {self.range_max} must be >= range_min={self.range_min}")
        if self.altitude_max < self.altitude_min:
            raise ValueError(
                f"ScenarioParams.altitude_max = {self.altitude_max} must be >= altitude_min={self.altitude_min}"
            )


LOST_FRAMES_NEVER = 1_000_000
"""The former "never" value of ``TaskParams.lost_frames`` (its top), read as ``ends_on_target_lost=False``."""
END_THRESHOLDS = {"lost_frames": "ends_on_target_lost", "min_range": "ends_on_overflight"}
"""Threshold -> flag: a threshold changed without its flag (:meth:`TaskParams.replace`, :func:`make_config`)
turns its end on, as the threshold alone did before the flags (the former "off" values still turn it off)."""


@dataclass(frozen=True)
class TaskParams(_Validated):
    """Episode end, reward and integration.

        Episode end: ``target_lost`` after ``lost_frames`` consecutive frames with the
        target out of view (if ``ends_on_target_lost``), ``crashed`` below ``altitude_floor``
        [m], ``ceiling`` above ``altitude_ceiling`` [m] (default none), ``overflight`` below
        ``min_range`` [m] (if ``ends_on_overflight``), ``time_limit`` at ``time_limit_s``.
        ``[altitude_floor, altitude_ceiling]`` is the safe altitude band; leaving it above
        costs ``penalty_crash`` too. The task kinds differ in these flags: the pursuit ids
        end on both, the persistent ids on neither. The former "off" values are still read as
        the flags: ``lost_frames = 1_000_000`` (:data:`LOST_FRAMES_NEVER`) as
        ``ends_on_target_lost=False``, ``min_range = 0`` as ``ends_on_overflight=False``; and a
        threshold changed without its flag turns its end on (:data:`END_THRESHOLDS`).

        Reward per frame (see :func:`uavtrack_env.task.reward_terms_e`)::

            r = w_view * seen * (1 - w_center_frac * min(e, 1))
                - w_effort * ((phi_c / phi_max)^2 + (gamma_dot / gamma_dot_max)^2) / 2
                - penalty_lost * [target_lost] - penalty_crash * [crashed or ceiling]
                - penalty_overflight * [overflight]
                - w_band * clip(1 - d / band_margin, 0, 1)^2

    with ``d`` the distance [m] from the altitude to the nearer edge of the band
    ``[altitude_floor, altitude_ceiling]`` (a dense warning before the band's end; 0 by default).

        with ``e`` the distance of the (true) target pixel from the image centre divided
        by M/2.  ``rk4_substeps`` RK4 steps integrate each frame.
    """

    time_limit_s: float = 120.0
    altitude_floor: float = 0.0
    altitude_ceiling: float = INF
    min_range: float = 20.0
    lost_frames: int = 1
    w_view: float = 1.0
    w_center_frac: float = 0.5
    w_effort: float = 0.05
    penalty_lost: float = 10.0
    penalty_crash: float = 20.0
    penalty_overflight: float = 0.0
    w_band: float = 0.0
    band_margin: float = 20.0
    rk4_substeps: int = 1
    track_detectable: bool = False
    ends_on_target_lost: bool = True
    ends_on_overflight: bool = True

    _ranges = {
        "time_limit_s": (0.0, 1e6, True, False),
        "altitude_floor": (0.0, 1e4, False, False),
        "altitude_ceiling": (0.0, INF, True, False),
        "min_range": (0.0, 1e5, False, False),
        "lost_frames": (1, 1000000, False, False),
        "w_view": (0.0, 1e3, False, False),
        "w_center_frac": (0.0, 1.0, False, False),
        "w_effort": (0.0, 1e3, False, False),
        "penalty_lost": (0.0, 1e6, False, False),
        "penalty_crash": (0.0, 1e6, False, False),
        "penalty_overflight": (0.0, 1e6, False, False),
        "w_band": (0.0, 1e3, False, False),
        "band_margin": (0.0, 1e4, True, False),
        "rk4_substeps": (1, 10000, False, False),
    }

    def _validate_more(self):
        for name in ("track_detectable", "ends_on_target_lost", "ends_on_overflight"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"TaskParams.{name} = {getattr(self, name)!r} must be True or False")
        # the former sentinels (saved configs, overrides): read as the flags they stood for
        if self.lost_frames >= LOST_FRAMES_NEVER:
            object.__setattr__(self, "ends_on_target_lost", False)
        if self.min_range == 0:
            object.__setattr__(self, "ends_on_overflight", False)
        for name in ("lost_frames", "rk4_substeps"):
            v = getattr(self, name)
            if int(v) != v:
                raise ValueError(f"TaskParams.{name} = {v!r} must be an integer")
        if not self.altitude_ceiling > self.altitude_floor:
            raise ValueError(
                f"TaskParams.altitude_ceiling = {self.altitude_ceiling!r} must be above "
                f"altitude_floor = {self.altitude_floor!r}"
            )

    def replace(self, **changes: Any) -> TaskParams:
        """A copy with ``changes`` applied (validated again); a threshold of :data:`END_THRESHOLDS`
        changed without its flag turns its end on."""
        for threshold, flag in END_THRESHOLDS.items():
            if threshold in changes and flag not in changes:
                changes[flag] = True
        return replace(self, **changes)

    @property
    def lost_frames_limit(self) -> float:
        """Consecutive frames out of view that end the episode: ``lost_frames``, or inf when
        ``ends_on_target_lost`` is False (what the step compares with)."""
        return float(self.lost_frames) if self.ends_on_target_lost else INF

    @property
    def overflight_range(self) -> float:
        """[m] The range below which the episode ends in an overflight: ``min_range``, or 0 (never:
        a range is >= 0) when ``ends_on_overflight`` is False (what the step compares with)."""
        return float(self.min_range) if self.ends_on_overflight else 0.0


TURBULENCE = {"none": (0.0, 0.0, 0.0), "light": (1.06, 1.06, 0.7), "moderate": (2.12, 2.12, 1.4)}
"""Dryden intensities ``(sigma_u, sigma_v, sigma_w)`` [m/s] at low altitude (MIL-F-8785C, as Beard &
McLain 2012 Sec 4.4 tabulate them with ``L_u = L_v = 200`` m, ``L_w = 50`` m)."""


@dataclass(frozen=True)
class WindParams(_Validated):
    """Wind (:mod:`uavtrack_env.wind`; ERRATA 15-17): a steady part drawn at each reset plus Dryden gusts.

    ``steady_min``, ``steady_max`` [m/s]: the steady wind's speed, uniform in the range at each reset
    (below the airspeed ``AircraftParams.V_g``, or the aircraft could not make headway);
    ``from_deg``: the direction it blows from, clockwise from north [deg], or None: uniform at each
    reset. ``sigma_u``, ``sigma_v``, ``sigma_w`` [m/s]: gust intensities along the wind, across it
    and vertical (:data:`TURBULENCE` has the standard levels); ``L_u``, ``L_v``, ``L_w`` [m] their
    scale lengths. The default is still air, the paper's assumption (``enabled`` False: the
    kernels skip the wind and every output is the same as without this section).
    """

    steady_min: float = 0.0
    steady_max: float = 0.0
    from_deg: float | None = None
    sigma_u: float = 0.0
    sigma_v: float = 0.0
    sigma_w: float = 0.0
    L_u: float = 200.0
    L_v: float = 200.0
    L_w: float = 50.0

    _ranges = {
        "steady_min": (0.0, 200.0, False, False),
        "steady_max": (0.0, 200.0, False, False),
        "sigma_u": (0.0, 50.0, False, False),
        "sigma_v": (0.0, 50.0, False, False),
        "sigma_w": (0.0, 50.0, False, False),
        "L_u": (0.0, 1e5, True, False),
        "L_v": (0.0, 1e5, True, False),
        "L_w": (0.0, 1e5, True, False),
    }

    def _validate_more(self):
        if self.steady_max < self.steady_min:
            raise ValueError(f"WindParams.steady_max = {self.steady_max} must be >= steady_min={self.steady_min}")
        if self.from_deg is not None:
            _check("WindParams", "from_deg", self.from_deg, -360.0, 360.0)

    @property
    def enabled(self) -> bool:
        """Any wind at all (a steady part or gusts)."""
        return self.steady_max > 0.0 or self.sigma_u > 0.0 or self.sigma_v > 0.0 or self.sigma_w > 0.0


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment: one frozen dataclass per concern."""

    aircraft: AircraftParams = field(default_factory=AircraftParams)
    camera: CameraParams = field(default_factory=CameraParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    target: TargetParams = field(default_factory=TargetParams)
    scenario: ScenarioParams = field(default_factory=ScenarioParams)
    task: TaskParams = field(default_factory=TaskParams)
    wind: WindParams = field(default_factory=WindParams)

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, SECTIONS[f.name]):
                raise ValueError(f"EnvConfig.{f.name} must be a {SECTIONS[f.name].__name__}, got {v!r}")
        # the start must lie inside the safe altitude band
        sc, tk = self.scenario, self.task
        starts = (
            {"paper_altitude": sc.paper_altitude}
            if sc.kind == "paper"
            else {"altitude_min": sc.altitude_min, "altitude_max": sc.altitude_max}
        )
        for name, h in starts.items():
            if not tk.altitude_floor <= h <= tk.altitude_ceiling:
                raise ValueError(
                    f"ScenarioParams.{name} = {h!r} starts outside the altitude band "
                    f"[TaskParams.altitude_floor, altitude_ceiling] = [{tk.altitude_floor}, {tk.altitude_ceiling}]"
                )
        if self.wind.steady_max >= self.aircraft.V_g:
            raise ValueError(
                f"WindParams.steady_max = {self.wind.steady_max!r} must be below the airspeed AircraftParams.V_g = "
                f"{self.aircraft.V_g!r} (in a wind as fast as the aircraft it cannot make headway)"
            )
        self._check_rk4_step()

    def _check_rk4_step(self):
        """ValueError unless every first-order lag of the truth is stable under RK4 at ``dt / rk4_substeps``.

        The truth's only feedback loops are two first-order lags: the roll, rate
        ``alpha_phi`` (eq 9), and, for the manoeuvring target, its speed, rate
        ``1 / tau_speed`` (a model with ``speed_lag``; the constant-velocity target holds
        ``v_c = v``, so its speed never moves). The rest is quadrature (position, course, heading) or clipped
        (gamma), so the Jacobian is triangular with eigenvalues ``-alpha_phi``,
        ``-1/tau_speed`` and 0: RK4 is stable iff each ``h * rate`` is below
        :data:`RK4_REAL_STABILITY`; we ask for :data:`RK4_MAX_STEP_RATE` (a safety factor
        of :data:`RK4_SAFETY_FACTOR`).
        """
        dt, n = self.camera.dt, int(self.task.rk4_substeps)
        rates = {"AircraftParams.alpha_phi": float(self.aircraft.alpha_phi)}
        if targets.get(self.target.model).speed_lag:
            rates["1 / TargetParams.tau_speed"] = 1.0 / float(self.target.tau_speed)
        bad = {k: r for k, r in rates.items() if r * dt / n > RK4_MAX_STEP_RATE}
        if not bad:
            return
        need = n
        for r in bad.values():
            m = max(1, math.ceil(r * dt / RK4_MAX_STEP_RATE))
            while r * dt / m > RK4_MAX_STEP_RATE:
                m += 1
            need = max(need, m)
        terms = "; ".join(f"{k} * dt / rk4_substeps = {r:g} * {dt:g} / {n} = {r * dt / n:.3g}" for k, r in bad.items())
        limit = (
            f"RK4 would be unstable: {terms} exceeds {RK4_MAX_STEP_RATE:.3f} (RK4's real-axis stability limit "
            f"{RK4_REAL_STABILITY} with a safety factor of {RK4_SAFETY_FACTOR:g}; dt = 1 / CameraParams.frame_rate)"
        )
        hi = TaskParams._ranges["rk4_substeps"][1]
        if need <= hi:
            raise ValueError(f"{limit}: use TaskParams.rk4_substeps >= {need}, or a higher frame_rate")
        raise ValueError(
            f"{limit}: it would take TaskParams.rk4_substeps = {need} (> {hi}); raise CameraParams.frame_rate "
            f"or make the lag slower ({', '.join(bad)})"
        )

    @property
    def frame_steps(self) -> int:
        """Number of frames in the time limit."""
        return int(round(self.task.time_limit_s * self.camera.frame_rate))

    def replace(self, **changes: Any) -> EnvConfig:
        return replace(self, **changes)


SECTIONS = {
    "aircraft": AircraftParams,
    "camera": CameraParams,
    "sensor": SensorParams,
    "target": TargetParams,
    "scenario": ScenarioParams,
    "task": TaskParams,
    "wind": WindParams,
}
