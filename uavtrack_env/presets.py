"""The configurations behind the registered ids."""

from __future__ import annotations

import math

from .params import TURBULENCE, EnvConfig, ScenarioParams, SensorParams, TargetParams, TaskParams, WindParams


def paper_config() -> EnvConfig:
    """``UAVTrack-Paper-v0``: the paper's scenario exactly as ERRATA.md fixes it.

    Deterministic but for the 1 px pixel noise; constant-velocity target heading North
    at 10 m/s; the episode ends below 20 m range, below the ground, or when the target
    leaves the image (time limit 120 s, never reached by the paper's laws).
    """
    return EnvConfig(
        scenario=ScenarioParams(kind="paper"),
        target=TargetParams(model="constant_velocity"),
        sensor=SensorParams(sigma_px=1.0),
        task=TaskParams(time_limit_s=120.0),
    )


def random_config() -> EnvConfig:
    """``UAVTrack-v0``: randomised start, constant-velocity target (0-12 m/s), 1 px noise."""
    return EnvConfig(
        scenario=ScenarioParams(kind="random"),
        target=TargetParams(model="constant_velocity", speed_min=0.0, speed_max=12.0),
        sensor=SensorParams(sigma_px=1.0),
        task=TaskParams(time_limit_s=120.0),
    )


def maneuver_config() -> EnvConfig:
    """``UAVTrack-Maneuver-v0``: as ``UAVTrack-v0`` with a manoeuvring target, 10 % missed
    detections and a one-frame delay."""
    return EnvConfig(
        scenario=ScenarioParams(kind="random"),
        target=TargetParams(model="maneuvering", speed_min=0.0, speed_max=12.0, turn_rate_max=0.2),
        sensor=SensorParams(sigma_px=1.0, p_miss=0.1, delay_frames=1),
        task=TaskParams(time_limit_s=120.0),
    )


PERSISTENT_TASK = TaskParams(
    time_limit_s=300.0,
    altitude_floor=40.0,
    altitude_ceiling=300.0,
    ends_on_overflight=False,
    ends_on_target_lost=False,
    penalty_crash=100.0,
    w_band=1.0,
    band_margin=30.0,
)
"""The persistent ids' task: 300 s horizon, the safe band [40, 300] m (leaving it ends the
episode with ``penalty_crash`` = 100, and the ``band`` term warns within 30 m of either
edge, down to -1 per frame at the edge), no end on overflight or on loss of view
(``ends_on_overflight``, ``ends_on_target_lost`` False)."""
DETECTION_RANGE = 800.0
"""[m] The persistent ids' detector range: a 4.5 m car spans f * 4.5 / r = 3.1 px at 800 m
(f = 554 px), about the smallest blob a detector reports reliably."""


def persistent_config() -> EnvConfig:
    """``UAVTrack-Persistent-v0``: keep the target in view over 300 s.

    Start as ``UAVTrack-v0`` (target in view), constant-velocity target 0-12 m/s, 1 px
    noise, detection up to :data:`DETECTION_RANGE`, the onboard navigation entries in the
    observation; the episode ends only on leaving the altitude band or at the horizon.
    """
    return EnvConfig(
        scenario=ScenarioParams(kind="random"),
        target=TargetParams(model="constant_velocity", speed_min=0.0, speed_max=12.0),
        sensor=SensorParams(sigma_px=1.0, detection_range=DETECTION_RANGE, nav_obs=True),
        task=PERSISTENT_TASK,
    )


def persistent_maneuver_config() -> EnvConfig:
    """``UAVTrack-Persistent-Maneuver-v0``: as ``UAVTrack-Persistent-v0`` with the manoeuvring
    target, 10 % missed detections and a one-frame delay."""
    m = maneuver_config()
    return persistent_config().replace(
        target=m.target, sensor=m.sensor.replace(detection_range=DETECTION_RANGE, nav_obs=True)
    )


PERSISTENT_V1_TASK = PERSISTENT_TASK.replace(
    w_center_frac=0.0,
    w_effort=0.005,
    w_band=0.0,
    penalty_crash=100.0,
    track_detectable=True,
)
"""The v1 persistent task: the reward is the score. Per frame ``+1`` when the target is detectable (in
the image and within :data:`DETECTION_RANGE`), minus a small effort term (at most ``w_effort`` =
0.005 per frame, 30 over the 6,000 frames); leaving the band ends the episode with ``-penalty_crash``
= -100. No centring and no band-proximity term (centring stays a reported metric). The undiscounted
return is the metric times the horizon's frames, minus the effort, minus 100 on a band exit, so it
ranks policies as the metric does (measured: docs/persistent_v1.md). Why 100 makes a dive into the
floor never pay, for discount factors up to 0.999: :func:`crash_penalty_bound`."""


def crash_penalty_bound(config: EnvConfig, discount: float = 1.0, decision_frames: int = 1) -> float:
    """The smallest ``penalty_crash`` above which leaving the altitude band never pays (v1 reward).

    Take any policy that leaves the band, and ``t*`` the last decision at which leaving was still
    avoidable. From then on the exit comes within ``N`` frames: a maximal pull-up (``gamma_dot_max``)
    brings gamma from at worst ``-gamma_max`` to 0 in ``gamma_max / gamma_dot_max`` seconds, after
    which the altitude no longer falls, and every other command gives a lower (or equal) altitude at
    every instant (``h' = V_g sin(gamma)`` is monotone in gamma, gamma in the command); if that pull-up
    still reaches the floor, every command does, no later. So ``N <= ceil(frame_rate gamma_max /
    gamma_dot_max) + decision_frames`` (an action held over ``decision_frames`` frames makes the last
    avoidable decision up to that many frames earlier; the ceiling mirrors the floor). The policy that
    copies it to ``t*`` and then pulls out and flies level turns (in the band for ever) loses at most
    the ``N`` rewards of +1 before the exit and pays at most ``w_effort`` per remaining frame, against
    ``-penalty_crash`` at the exit. Leaving never pays, undiscounted, when
    ``penalty > N + w_effort T`` (``T`` the horizon's frames) and, with a per-frame discount ``d <
    1``, when ``d^N penalty > N + w_effort / (1 - d)``. Returns the larger of the two (the
    undiscounted one alone for ``discount = 1``).
    """
    ac, tk = config.aircraft, config.task
    n = math.ceil(config.camera.frame_rate * ac.gamma_max / ac.gamma_dot_max) + int(decision_frames)
    undiscounted = n + tk.w_effort * config.frame_steps
    if discount >= 1.0:
        return undiscounted
    return max(undiscounted, (n + tk.w_effort / (1.0 - discount)) / discount**n)


def persistent_v1_config() -> EnvConfig:
    """``UAVTrack-Persistent-v1``: ``UAVTrack-Persistent-v0`` with the reward of
    :data:`PERSISTENT_V1_TASK` (dynamics, starts, target, sensor, band and horizon unchanged: the
    same seed gives the same episode under the same actions)."""
    return persistent_config().replace(task=PERSISTENT_V1_TASK)


def persistent_maneuver_v1_config() -> EnvConfig:
    """``UAVTrack-Persistent-Maneuver-v1``: ``UAVTrack-Persistent-Maneuver-v0`` with the v1 reward."""
    return persistent_maneuver_config().replace(task=PERSISTENT_V1_TASK)


WIND = WindParams(
    steady_min=0.0,
    steady_max=8.0,
    from_deg=None,
    **dict(zip(("sigma_u", "sigma_v", "sigma_w"), TURBULENCE["light"], strict=True)),
)
"""The wind ids' wind: a steady wind of 0-8 m/s (about half the 15 m/s airspeed at the top) from a direction
drawn at each reset, and light Dryden turbulence (:data:`uavtrack_env.params.TURBULENCE`)."""


def wind_config() -> EnvConfig:
    """``UAVTrack-Wind-v0``: ``UAVTrack-v0`` in :data:`WIND` (the paper's laws' robustness study): the
    observation adds the airspeed and the crab angle, and its ``V_g`` is the ground speed."""
    return random_config().replace(wind=WIND)


def persistent_wind_v1_config() -> EnvConfig:
    """``UAVTrack-Persistent-Wind-v1``: ``UAVTrack-Persistent-v1`` in :data:`WIND` (its ``course`` is the
    course over the ground; the air-data entries follow the navigation entries)."""
    return persistent_v1_config().replace(wind=WIND)


PRESETS = {
    "paper": paper_config,
    "random": random_config,
    "maneuver": maneuver_config,
    "persistent": persistent_config,
    "persistent_maneuver": persistent_maneuver_config,
    "persistent_v1": persistent_v1_config,
    "persistent_maneuver_v1": persistent_maneuver_v1_config,
    "wind": wind_config,
    "persistent_wind_v1": persistent_wind_v1_config,
}


def preset_config(name: str) -> EnvConfig:
    if name not in PRESETS:
        raise ValueError(f"preset = {name!r} must be one of {tuple(PRESETS)}")
    return PRESETS[name]()
