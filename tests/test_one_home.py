"""One home per fact in the baselines: one constants class from the config, one altitude guard."""

from __future__ import annotations

import math

import numpy as np

import baselines.privileged as privileged
import baselines.supervisor as supervisor
from baselines.policy import Constants, GuidancePolicy
from uavtrack_env import config_of


def test_one_constants_class_read_from_the_config():
    cfg = config_of("UAVTrack-Persistent-v1", fov_deg=70.0, time_limit_s=200.0)
    c = Constants.from_config(cfg)
    assert supervisor.Constants is Constants  # the supervisor's constants are the baselines' (one class)
    assert GuidancePolicy(cfg).k == c and supervisor.Supervisor(cfg).c == c
    cam, ac, tk = cfg.camera, cfg.aircraft, cfg.task
    assert (c.f, c.M, c.az, c.el, c.frame_dt, c.dt) == (cam.f, cam.M, cam.az, cam.el, cam.dt, cam.dt)
    assert (c.V_g, c.g, c.phi_max, c.gamma_max, c.gamma_dot_max) == (
        ac.V_g,
        ac.g,
        ac.phi_max,
        ac.gamma_max,
        ac.gamma_dot_max,
    )
    assert (c.floor, c.ceiling, c.horizon, c.detection_range) == (
        tk.altitude_floor,
        tk.altitude_ceiling,
        200.0,
        cfg.sensor.detection_range,
    )
    assert c.half_fov == math.atan(0.5 * cam.M / cam.f)
    assert c.guard_margin == ac.V_g * cam.dt * math.sin(ac.gamma_max)


def test_both_altitude_guards_are_the_one_guard_band(monkeypatch):
    calls = []
    real = supervisor.guard_band

    def spy(*args, **kwargs):
        calls.append(args[1:3])  # the protected band (floor, ceiling)
        return real(*args, **kwargs)

    monkeypatch.setattr(supervisor, "guard_band", spy)
    monkeypatch.setattr(privileged, "guard_band", spy)
    cfg = config_of("UAVTrack-Persistent-v1")
    c = Constants.from_config(cfg)
    h = np.linspace(0.0, 350.0, 71)
    supervisor.altitude_guard(np.zeros_like(h), h, np.zeros_like(h), c)
    supervisor.Supervisor(cfg).hold_limit(h)
    planner = privileged.RacetrackPlanner(cfg)
    g_lo, g_hi = planner._guard(h)
    m = c.guard_margin
    assert calls == [(c.floor + m, c.ceiling - m)] * 2 + [(planner.h_lo, planner.h_hi)]
    # the band's rule: level at each protected edge, a dive allowed inside, a climb forced below the floor
    gam, room = real(
        np.array([planner.h_lo, 0.5 * (planner.h_lo + planner.h_hi), planner.h_lo - 20.0]),
        planner.h_lo,
        planner.h_hi,
        c.V_g,
        0.5 * c.gamma_dot_max,
        planner.gamma_lim,
        lambda depth: np.minimum(depth / 40.0, 1.0) * planner.gamma_lim,
    )
    assert gam[0, 0] == 0.0 and gam[0, 1] < 0.0 and gam[0, 2] == 0.5 * planner.gamma_lim
    assert np.array_equal(room[0], [0.0, 0.5 * (planner.h_hi - planner.h_lo), -20.0])


# --------------------------------------------------------------------------- the pixel noise a filter assumes
def test_one_assumed_pixel_noise_distinct_from_the_envs_truth(monkeypatch):
    import pytest

    import baselines.ekf as ekf
    import baselines.geo_range as geo_range
    import baselines.target_ekf as target_ekf

    f = 400.0
    assert ekf.ASSUMED_SIGMA_PX == 1.5  # the ERRATA default (docs/errata.md, Defaults)
    assert np.array_equal(ekf.RangeEKF(2, f=f).R, (1.5 / f) ** 2 * np.eye(2))
    assert np.array_equal(target_ekf.TargetEKF(2, f=f).R, (1.5 / f) ** 2 * np.eye(2))
    assert geo_range.GeoRange(2, f=f).assumed_sigma_px == 1.5
    # the env's truth is not what a filter assumes: a noisier env leaves the filters' assumption alone
    cfg = config_of("UAVTrack-v0", sigma_px=4.0)
    assert target_ekf.TargetEKF.factory(cfg)(1).R[0, 0] == (1.5 / cfg.camera.f) ** 2
    assert geo_range.GeoRange.factory(cfg)(1).assumed_sigma_px == 1.5
    # the former keywords still work, with a DeprecationWarning, and give the same filter
    with pytest.warns(DeprecationWarning, match="r_pixels"):
        old = target_ekf.TargetEKF(2, f=f, r_pixels=2.0)
    assert np.array_equal(old.R, target_ekf.TargetEKF(2, f=f, assumed_sigma_px=2.0).R)
    with pytest.warns(DeprecationWarning, match="sigma_px"):
        assert geo_range.GeoRange(2, f=f, sigma_px=2.0).assumed_sigma_px == 2.0
    with pytest.raises(ValueError, match="not both"):
        target_ekf.TargetEKF(2, f=f, assumed_sigma_px=2.0, r_pixels=2.0)
    with pytest.raises(ValueError, match=r"GeoRange.assumed_sigma_px = -1.0 must be finite and > 0"):
        geo_range.GeoRange(2, f=f, assumed_sigma_px=-1.0)
    # one place: the supervisor's fixes read the same constant
    monkeypatch.setattr(supervisor, "ASSUMED_SIGMA_PX", 3.0)
    seen = []
    real = supervisor.geolocation_sigma
    monkeypatch.setattr(supervisor, "geolocation_sigma", lambda *a: seen.append(a[3]) or real(*a))
    env_cfg = config_of("UAVTrack-Persistent-v1")
    from uavtrack_env.vector_env import UAVTrackVectorEnv

    env = UAVTrackVectorEnv(2, config=env_cfg)
    obs, _ = env.reset(seed=0)
    sup = supervisor.Supervisor(env_cfg)
    sup.step(obs, np.ones(2, bool))
    assert seen and set(seen) == {3.0}
