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
