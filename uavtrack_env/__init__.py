"""uavtrack_env: Gymnasium environments for vision-based tracking of a ground target by
a fixed-wing UAV with a fixed (non-gimbaled) camera (Sun & Pack).

Importing the package registers the ids below; ``gymnasium.make("uavtrack_env:<id>")``
imports it first.
"""

from __future__ import annotations

import gymnasium as gym

from .params import (
    AircraftParams,
    CameraParams,
    EnvConfig,
    ScenarioParams,
    SensorParams,
    TargetParams,
    TaskParams,
)

__version__ = "0.1.0"

ENV_IDS = {
    "UAVTrack-Paper-v0": "paper",
    "UAVTrack-v0": "random",
    "UAVTrack-Maneuver-v0": "maneuver",
    "UAVTrack-Persistent-v0": "persistent",
    "UAVTrack-Persistent-Maneuver-v0": "persistent_maneuver",
    "UAVTrack-Persistent-v1": "persistent_v1",
    "UAVTrack-Persistent-Maneuver-v1": "persistent_maneuver_v1",
}
"""Registered id -> preset (see :mod:`uavtrack_env.presets`)."""

for _id, _preset in ENV_IDS.items():
    if _id not in gym.registry:
        # no max_episode_steps: the episode length is the config's (time_limit_s x frame_rate, end_reason
        # "time_limit") for every front end, also when time_limit_s or frame_rate is overridden past the
        # preset (a registered cap would cut gym.make / make_vec episodes silently, but not the SB3 adapter's);
        # an explicit gym.make(..., max_episode_steps=n) still adds Gymnasium's TimeLimit.
        gym.register(
            id=_id,
            entry_point="uavtrack_env.env:UAVTrackEnv",
            vector_entry_point="uavtrack_env.vector_env:UAVTrackVectorEnv",
            kwargs={"preset": _preset},
        )


def __getattr__(name):
    # heavy classes are imported lazily so that `import uavtrack_env` stays light
    if name == "UAVTrackEnv":
        from .env import UAVTrackEnv

        return UAVTrackEnv
    if name == "UAVTrackVectorEnv":
        from .vector_env import UAVTrackVectorEnv

        return UAVTrackVectorEnv
    raise AttributeError(name)


__all__ = [
    "ENV_IDS",
    "AircraftParams",
    "CameraParams",
    "EnvConfig",
    "ScenarioParams",
    "SensorParams",
    "TargetParams",
    "TaskParams",
    "UAVTrackEnv",
    "UAVTrackVectorEnv",
]
