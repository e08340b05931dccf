"""uavtrack_env: Gymnasium environments for vision-based tracking of a ground target by
a fixed-wing UAV with a fixed (non-gimbaled) camera (Sun & Pack).

Importing the package registers the ids below; ``gymnasium.make("uavtrack_env:<id>")``
imports it first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym

from .overrides import make_config
from .params import (
    AircraftParams,
    CameraParams,
    EnvConfig,
    ScenarioParams,
    SensorParams,
    TargetParams,
    TaskParams,
    WindParams,
)
from .presets import preset_config

if TYPE_CHECKING:  # imported lazily at run time (the module __getattr__ below)
    from .env import UAVTrackEnv
    from .vector_env import UAVTrackVectorEnv

__version__ = "0.1.0"

ENV_IDS = {
    "UAVTrack-Paper-v0": "paper",
    "UAVTrack-v0": "random",
    "UAVTrack-Maneuver-v0": "maneuver",
    "UAVTrack-Persistent-v0": "persistent",
    "UAVTrack-Persistent-Maneuver-v0": "persistent_maneuver",
    "UAVTrack-Persistent-v1": "persistent_v1",
    "UAVTrack-Persistent-Maneuver-v1": "persistent_maneuver_v1",
    "UAVTrack-Wind-v0": "wind",
    "UAVTrack-Persistent-Wind-v1": "persistent_wind_v1",
}
"""Registered id -> preset (see :mod:`uavtrack_env.presets`)."""


def preset_of(env_id: str) -> str:
    """The preset behind a registered id (``"UAVTrack-v0"`` or ``"uavtrack_env:UAVTrack-v0"``);
    ValueError naming ``env_id`` and listing the ids otherwise."""
    name = env_id.split(":", 1)[1] if isinstance(env_id, str) and ":" in env_id else env_id
    if not isinstance(name, str) or name not in ENV_IDS:
        raise ValueError(f"env_id = {str(env_id)[:200]!r} must be one of {tuple(ENV_IDS)}")
    return ENV_IDS[name]


def config_of(env_id: str, **overrides: Any) -> EnvConfig:
    """The :class:`EnvConfig` of a registered id with parameter ``overrides`` applied, as
    ``gymnasium.make(env_id, **overrides).unwrapped.config`` would give it, but pure: no env is
    built. ValueError naming an unknown id (listing the ids) or a bad or unknown parameter."""
    return make_config(preset_config(preset_of(env_id)), **overrides)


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


def __getattr__(name: str) -> type:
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
    "WindParams",
    "config_of",
    "preset_of",
]
