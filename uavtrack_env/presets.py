"""The configurations behind the registered ids."""

from __future__ import annotations

from .params import EnvConfig, ScenarioParams, SensorParams, TargetParams, TaskParams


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


PRESETS = {"paper": paper_config, "random": random_config, "maneuver": maneuver_config}


def preset_config(name: str) -> EnvConfig:
    if name not in PRESETS:
        raise ValueError(f"preset = {name!r} must be one of {tuple(PRESETS)}")
    return PRESETS[name]()
