"""The persistent-tracking ids: what ends them (and what does not), the detection range, the
navigation entries against the truth, and the parameter checks."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401
from uavtrack_env import geolocation
from uavtrack_env.overrides import make_config
from uavtrack_env.presets import preset_config

IDS = ("UAVTrack-Persistent-v0", "UAVTrack-Persistent-Maneuver-v0")


@pytest.mark.parametrize("env_id", IDS)
def test_episode_continues_after_loss_of_view_and_overflight(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=11)
    lost = passed = False
    min_range = np.inf
    for t in range(2400):  # 120 s: fly at the target (nose on it), then straight on over it, then circle
        d = info["target_ned"] - info["uav_ned"]
        chi = info["uav_attitude"][2]
        bearing = math.atan2(d[1], d[0])
        err = (bearing - chi + math.pi) % (2 * math.pi) - math.pi
        phi_c = float(np.clip(2.0 * err, -0.7, 0.7)) if t < 1200 else 0.6
        gamma_dot = float(np.clip(-2.0 * obs[5] + 0.02 * (80.0 - obs[7]), -0.5, 0.5))  # hold 80 m
        obs, r, term, trunc, info = env.step(np.array([phi_c, gamma_dot]))
        assert not term and not trunc, info.get("end_reason")
        min_range = min(min_range, np.hypot(*d[:2]))
        passed |= min_range < 30.0
        lost |= not info["visible"]
    assert passed and lost  # flew over the target and lost it: neither ended the episode
    assert info["time"] == pytest.approx(120.0)


@pytest.mark.parametrize(("gamma_dot", "reason"), [(-0.5, "crashed"), (0.5, "ceiling")])
def test_leaving_the_band_ends_with_the_documented_reason(gamma_dot, reason):
    env = gym.make("UAVTrack-Persistent-v0")
    env.reset(seed=2)
    for _ in range(6000):
        obs, r, term, trunc, info = env.step(np.array([0.0, gamma_dot]))
        if term or trunc:
            break
    assert term and not trunc and info["end_reason"] == reason
    h = -info["uav_ned"][2]
    assert (h < 40.0) if reason == "crashed" else (h > 300.0)
    assert info["reward_terms"]["end"] == -100.0 and info["reward_terms"]["band"] == -1.0


def test_detection_stops_beyond_the_detection_range():
    env = gym.make("UAVTrack-Persistent-v0", sigma_px=0.0, detection_range=450.0)
    seen_far = seen_near = 0
    for seed in range(40):
        obs, info = env.reset(seed=seed)
        for _ in range(60):
            obs, _, _, _, info = env.step(np.zeros(2))
            if info["visible"]:
                if info["range"] > 450.0:
                    assert not info["detected"]
                    seen_far += 1
                else:
                    assert info["detected"]
                    seen_near += 1
    assert seen_far > 100 and seen_near > 100


def test_navigation_entries_against_the_truth():
    env = gym.make("UAVTrack-Persistent-v0", sigma_px=0.0)
    obs, info = env.reset(seed=5)
    checked = 0
    last = None
    for t in range(1200):
        phi_c = 0.4 if t % 400 < 200 else -0.2
        obs, _, term, trunc, info = env.step(np.array([phi_c, -0.5 * obs[5]]))
        chi = info["uav_attitude"][2]
        assert obs[8] == pytest.approx(math.atan2(math.sin(chi), math.cos(chi)), abs=1e-6)
        if info["visible"]:
            seen = {k: np.array(info[k], dtype=float) for k in ("pixel_true", "uav_attitude", "uav_ned", "target_ned")}
        if info["detected"]:  # noise-free: the fix is the target itself
            last = info["target_ned"][:2].copy()
        if last is not None:  # the latest fix, relative to the aircraft now, along and across its course
            d = last - info["uav_ned"][:2]
            fwd = math.cos(chi) * d[0] + math.sin(chi) * d[1]
            right = -math.sin(chi) * d[0] + math.cos(chi) * d[1]
            assert obs[9] * 1e3 == pytest.approx(fwd, abs=0.05) and obs[10] * 1e3 == pytest.approx(right, abs=0.05)
            checked += 1
        assert obs in env.observation_space
    assert checked > 1000
    # the kernel the entries come from, on the last visible frame's noise-free pixel: the true ground offset
    d, ok = geolocation.geolocate(seen["pixel_true"], seen["uav_attitude"], -seen["uav_ned"][2], env.unwrapped.camera_f)
    assert ok and np.allclose(d, seen["target_ned"][:2] - seen["uav_ned"][:2], atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"detection_range": 0.0}, "detection_range"),
        ({"detection_range": -5.0}, "detection_range"),
        ({"altitude_ceiling": 30.0}, "altitude_ceiling"),
        ({"altitude_floor": -1.0}, "altitude_floor"),
        ({"altitude_floor": 70.0}, "altitude_min"),  # the random start (60-150 m) would begin below the floor
        ({"altitude_ceiling": 120.0}, "altitude_max"),  # ... or above the ceiling
    ],
)
def test_bad_band_and_detection_parameters_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        make_config(preset_config("persistent"), **kwargs)


def test_pursuit_ids_are_unchanged_by_the_new_parameters():
    for name in ("paper", "random", "maneuver"):
        cfg = preset_config(name)
        assert cfg.sensor.detection_range == math.inf and not cfg.sensor.nav_obs
        assert cfg.task.altitude_ceiling == math.inf and cfg.task.w_band == 0.0
        assert gym.make(
            {"paper": "UAVTrack-Paper-v0", "random": "UAVTrack-v0", "maneuver": "UAVTrack-Maneuver-v0"}[name]
        ).observation_space.shape == (8,)
