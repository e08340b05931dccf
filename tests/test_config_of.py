"""uavtrack_env.config_of: the config of a registered id, pure (no env built)."""

from __future__ import annotations

import gymnasium as gym
import pytest

import uavtrack_env
from uavtrack_env import config_of, core


@pytest.mark.parametrize("env_id", list(uavtrack_env.ENV_IDS))
def test_config_of_is_the_made_envs_config(env_id):
    env = gym.make(env_id)
    assert config_of(env_id) == env.unwrapped.config
    env.close()
    env = gym.make(env_id, sigma_px=2.5, camera={"fov_deg": 90.0})
    assert config_of(f"uavtrack_env:{env_id}", sigma_px=2.5, camera={"fov_deg": 90.0}) == env.unwrapped.config
    env.close()


def test_config_of_builds_no_env(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("config_of built a core")

    monkeypatch.setattr(core.BatchCore, "__init__", refuse)
    monkeypatch.setattr(gym, "make", refuse)
    assert config_of("UAVTrack-v0", sigma_px=2.0).sensor.sigma_px == 2.0


def test_config_of_refuses_unknown_ids_and_bad_parameters():
    with pytest.raises(ValueError, match=r"env_id = 'UAVTrack-v9' must be one of .*'UAVTrack-v0'"):
        config_of("UAVTrack-v9")
    with pytest.raises(ValueError, match="env_id"):
        config_of(None)
    with pytest.raises(ValueError, match="no_such_parameter"):
        config_of("UAVTrack-v0", no_such_parameter=1.0)
    with pytest.raises(ValueError, match="sigma_px"):
        config_of("UAVTrack-v0", sigma_px=-1.0)
