"""Parameter dataclasses: ERRATA defaults and validation that names the field and its range."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

import uavtrack_env  # noqa: F401  (registers the ids)
from uavtrack_env.overrides import UnknownParameterError, make_config
from uavtrack_env.params import (
    AircraftParams,
    CameraParams,
    EnvConfig,
    ScenarioParams,
    SensorParams,
    TargetParams,
    TaskParams,
)
from uavtrack_env.presets import preset_config
from uavtrack_env.sb3 import make_sb3_vec_env


def test_defaults_are_the_errata_values():
    c = EnvConfig()
    assert c.aircraft.V_g == 15.0 and c.aircraft.alpha_phi == 3.0
    assert c.camera.M == 640 and c.camera.fov_deg == 60.0 and c.camera.frame_rate == 20.0
    assert c.camera.f == pytest.approx(554.3, abs=0.05)
    assert c.camera.az == 0.0 and c.camera.el == 0.0
    assert c.sensor.sigma_px == 1.0
    assert c.task.min_range == 20.0 and c.task.altitude_floor == 0.0
    p = preset_config("paper").scenario
    assert p.paper_uav_ne == (0.0, 500.0) and p.paper_altitude == 100.0 and p.paper_chi0_deg == -90.0
    assert p.paper_target_ne == (100.0, 0.0) and p.paper_target_speed == 10.0 and p.paper_target_heading_deg == 0.0
    for name in ("paper", "random", "maneuver"):
        assert preset_config(name).task.time_limit_s == pytest.approx(120.0)


def test_units_degrees_outside_radians_inside():
    a = AircraftParams(phi_max_deg=30.0, gamma_max_deg=20.0)
    assert a.phi_max == pytest.approx(math.pi / 6) and a.gamma_max == pytest.approx(math.radians(20))
    c = CameraParams(az_deg=90.0, el_deg=-30.0, frame_rate=10.0)
    assert c.az == pytest.approx(math.pi / 2) and c.el == pytest.approx(-math.pi / 6) and c.dt == pytest.approx(0.1)


BAD = [
    (AircraftParams, "V_g", 0.0),
    (AircraftParams, "V_g", float("nan")),
    (AircraftParams, "phi_max_deg", 90.0),
    (AircraftParams, "gamma_dot_max", -1.0),
    (AircraftParams, "alpha_phi", float("inf")),
    (CameraParams, "M", 1),
    (CameraParams, "M", 640.5),
    (CameraParams, "fov_deg", 0.0),
    (CameraParams, "fov_deg", 180.0),
    (CameraParams, "el_deg", 91.0),
    (CameraParams, "frame_rate", 0.0),
    (SensorParams, "sigma_px", -0.1),
    (SensorParams, "p_miss", 1.0),
    (SensorParams, "delay_frames", -1),
    (SensorParams, "delay_frames", 1.5),
    (TargetParams, "model", "teleporting"),
    (TargetParams, "speed_min", -1.0),
    (TargetParams, "tau_speed", 0.0),
    (ScenarioParams, "kind", "nowhere"),
    (ScenarioParams, "range_min", 0.0),
    (ScenarioParams, "eta0_max_deg", 90.0),
    (TaskParams, "time_limit_s", 0.0),
    (TaskParams, "min_range", -1.0),
    (TaskParams, "lost_frames", 0),
    (TaskParams, "rk4_substeps", 0),
    (TaskParams, "rk4_substeps", 2.5),
    (TaskParams, "w_center_frac", 1.5),
    (TaskParams, "penalty_crash", "a lot"),
]


@pytest.mark.parametrize(("cls", "name", "value"), BAD, ids=[f"{c.__name__}.{n}={v!r}" for c, n, v in BAD])
def test_invalid_value_raises_naming_the_field(cls, name, value):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name}"):
        cls(**{name: value})


def test_cross_field_checks():
    with pytest.raises(ValueError, match="speed_max"):
        TargetParams(speed_min=5.0, speed_max=4.0)
    with pytest.raises(ValueError, match="segment_max_s"):
        TargetParams(segment_min_s=5.0, segment_max_s=4.0)
    with pytest.raises(ValueError, match="range_max"):
        ScenarioParams(range_min=500.0, range_max=400.0)
    with pytest.raises(ValueError, match="altitude_max"):
        ScenarioParams(altitude_min=200.0, altitude_max=100.0)


def test_message_gives_the_allowed_range():
    with pytest.raises(ValueError, match=r"p_miss = 1\.5 is outside the allowed range \[0\.0, 1\.0\)"):
        SensorParams(p_miss=1.5)


def test_make_config_overrides_and_errors():
    c = make_config(preset_config("paper"), sigma_px=0.0, camera={"fov_deg": 90.0}, task=TaskParams(lost_frames=3))
    assert c.sensor.sigma_px == 0.0 and c.camera.f == pytest.approx(320.0) and c.task.lost_frames == 3
    assert c.scenario.kind == "paper"
    with pytest.raises(ValueError, match="unknown environment parameter 'gust'"):
        make_config(gust=3.0)
    with pytest.raises(ValueError, match="wind must be a WindParams or a dict"):
        make_config(wind=3.0)
    with pytest.raises(ValueError, match="SensorParams.sigma_px"):
        make_config(sensor={"sigma_px": -1.0})
    with pytest.raises(ValueError, match="unknown CameraParams field 'zoom'; CameraParams's fields are M, az_deg"):
        make_config(camera={"zoom": 2.0})
    with pytest.raises(ValueError, match="EnvConfig.camera"):
        EnvConfig(camera="wide")


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"sigma_px": -1.0}, "sigma_px"),
        ({"fov_deg": 0.0}, "fov_deg"),
        ({"p_miss": 2.0}, "p_miss"),
        ({"time_limit_s": -5.0}, "time_limit_s"),
        ({"V_g": float("nan")}, "V_g"),
        ({"delay_frames": 0.5}, "delay_frames"),
        ({"model": "zigzag"}, "model"),
        ({"not_a_field": 1}, "not_a_field"),
        ({"config": "paper"}, "config"),
    ],
)
def test_gym_make_rejects_bad_parameters(kwargs, field):
    with pytest.raises(ValueError, match=field):
        gym.make("UAVTrack-v0", **kwargs)


def test_frozen():
    with pytest.raises(AttributeError):
        EnvConfig().camera.M = 10


@pytest.mark.parametrize(
    "make",
    [
        lambda: gym.make("UAVTrack-v0", frameskip=4),
        lambda: gym.make_vec("UAVTrack-v0", 2, vectorization_mode="vector_entry_point", frameskip=4),
        lambda: make_sb3_vec_env("UAVTrack-v0", 2, frameskip=4),
        lambda: make_config(frameskip=4),
    ],
    ids=["make", "make_vec", "sb3", "make_config"],
)
def test_an_unknown_keyword_is_a_type_error_and_a_value_error_naming_it_and_the_allowed(make):
    # TypeError: what Python raises for an unexpected keyword (TorchRL's GymEnv probes frameskip= and
    # catches it); ValueError: what callers of the other bad-parameter errors already catch
    with pytest.raises(TypeError, match="unknown environment parameter 'frameskip'") as e:
        make()
    assert isinstance(e.value, ValueError) and isinstance(e.value, UnknownParameterError)
    msg = str(e.value)
    assert "unexpected keyword argument 'frameskip'" in msg  # Python's wording, which TorchRL's GymEnv matches
    assert "allowed are a sub-config (aircraft, camera, sensor, target, scenario, task" in msg
    assert "sigma_px" in msg and "time_limit_s" in msg


def test_an_unknown_sub_config_field_is_a_type_error_listing_that_sub_configs_fields():
    with pytest.raises(TypeError, match=r"unknown SensorParams field 'sigma'; did you mean 'sigma_px'\?") as e:
        make_config(sensor={"sigma": 1.0})
    assert isinstance(e.value, ValueError) and "SensorParams's fields are" in str(e.value)
