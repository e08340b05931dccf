"""What the three front ends share: configuration, spaces, camera constants, seeds, ends.

:class:`~uavtrack_env.env.UAVTrackEnv` (Gymnasium, N = 1),
:class:`~uavtrack_env.vector_env.UAVTrackVectorEnv` (Gymnasium vector) and
:class:`~uavtrack_env.sb3.UAVTrackSB3VecEnv` (SB3 VecEnv) are thin shells around one
:class:`~uavtrack_env.core.BatchCore`; their common parts live here, once. The ``info``
dicts come from :mod:`uavtrack_env.state` (one schema for every front end).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from gymnasium import spaces

from . import task
from .overrides import make_config
from .params import EnvConfig
from .presets import preset_config

END_REASON_ARRAY = np.array(task.END_REASONS, dtype=object)
"""End code -> reason, for fancy indexing."""


def build_config(preset: str | None, config: EnvConfig | None, overrides: dict) -> EnvConfig:
    """Resolve the constructor arguments shared by the front ends: ``config`` or the preset's
    configuration (default ``"random"``), with the keyword ``overrides`` applied (validated)."""
    if config is not None and not isinstance(config, EnvConfig):
        raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
    base = config if config is not None else preset_config(preset or "random")
    return make_config(base, **overrides)


def observation_space(config: EnvConfig) -> spaces.Box:
    """The observation Box (index table in :class:`~uavtrack_env.env.UAVTrackEnv`)."""
    ac, b, tk, sc, w = config.aircraft, task.OBS_PIXEL_BOUND, config.task, config.scenario, config.wind
    dt = config.camera.dt
    # the fastest ground speed: the airspeed, plus with wind the steady part and 8 standard
    # deviations of the gusts (a Gaussian gust beyond it: probability ~1e-15 per frame)
    v_max = ac.V_g + (w.steady_max + 8.0 * float(np.hypot(np.hypot(w.sigma_u, w.sigma_v), w.sigma_w))) * w.enabled
    # finite bounds: the time since detection cannot exceed the episode; the altitude ends at
    # most one frame's descent below the floor and at most v_max * T above the highest start
    since_max = tk.time_limit_s + dt
    alt_start = sc.paper_altitude if sc.kind == "paper" else sc.altitude_max
    alt_lo = tk.altitude_floor - 1.01 * v_max * dt
    alt_hi = alt_start + v_max * (tk.time_limit_s + dt)
    alt_hi = min(alt_hi, tk.altitude_ceiling + 1.01 * v_max * dt)
    low = [-b, -b, 0.0, 0.0, -ac.phi_max, -ac.gamma_max, 0.0, alt_lo]
    high = [b, b, 1.0, since_max, ac.phi_max, ac.gamma_max, v_max, alt_hi]
    if config.sensor.nav_obs:
        k = task.FIX_BOUND_KM
        low += [-np.pi, -k, -k]
        high += [np.pi, k, k]
    if w.enabled:  # airspeed, crab angle
        low += [0.0, -np.pi]
        high += [ac.V_g, np.pi]
    return spaces.Box(np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32)


def action_space(config: EnvConfig) -> spaces.Box:
    """The action Box: (phi_c [rad], gamma_dot [rad/s]) within the aircraft's limits."""
    ac = config.aircraft
    high = np.array([ac.phi_max, ac.gamma_dot_max], dtype=np.float32)
    return spaces.Box(-high, high, dtype=np.float32)


def episode_seeds(rngs: Sequence[np.random.Generator | None], idx: Iterable[int]) -> list[int]:
    """One 63-bit episode seed per env of ``idx``, drawn from that env's own ``np_random``
    (as ``gymnasium.Env.reset`` makes it), so env i of a batch equals a single env."""
    seeds = []
    for i in idx:
        rng = rngs[i]
        assert rng is not None, f"env {i} has no np_random"  # the front ends make it before the first reset
        seeds.append(int(rng.integers(0, 2**63 - 1)))
    return seeds


class CameraConstants:
    """The documented env constants a policy may use beside the observation (mixin; reads
    ``self.config``): ``camera_f`` [px], ``camera_M`` [px], ``camera_az``/``camera_el``
    [rad] and ``frame_dt`` [s]."""

    config: EnvConfig

    camera_f = property(lambda self: self.config.camera.f, doc="Focal length f [px].")
    camera_M = property(lambda self: self.config.camera.M, doc="Image side M [px].")
    camera_az = property(lambda self: self.config.camera.az, doc="Camera mount azimuth [rad].")
    camera_el = property(lambda self: self.config.camera.el, doc="Camera mount elevation [rad].")
    frame_dt = property(lambda self: self.config.camera.dt, doc="Frame period [s].")
