"""UAVTrackEnv: a fixed-wing UAV with a fixed forward camera tracking a ground target."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import numpy.typing as npt

from . import state
from .core import BatchCore, as_actions
from .frontend import CameraConstants, action_space, build_config, episode_seeds, observation_space
from .params import EnvConfig
from .state import F, I
from .task import END_REASONS, end_flags

if TYPE_CHECKING:  # the renderer (and matplotlib) is imported lazily, when rendering
    from .render import Renderer

_CODE, _REWARD = int(I.CODE), int(F.REWARD)  # plain ints on the hot path


class UAVTrackEnv(CameraConstants, gym.Env):
    """
    ## Description

    A fixed-wing UAV flies at constant ground speed with a camera bolted to its nose
    (no gimbal) and must keep a moving ground target in the image (Sun & Pack, Sec II-III).
    The truth is simulated in the inertial NED frame: UAV kinematics eqs (3)-(9)
    (ERRATA 3-5), a constant-velocity or manoeuvring target, RK4 over each camera
    frame (20 Hz by default) with the command held. The camera turns the geometry
    into the target's pixel coordinates (Sec III-C), with Gaussian noise, missed
    detections and a frame delay as options.

    ## Action Space

    ``Box(-high, high, (2,), float32)``, physical units:

    | Num | Action                         | Min            | Max           |
    |-----|--------------------------------|----------------|---------------|
    | 0   | roll command phi^c [rad]       | -phi_max       | phi_max       |
    | 1   | flight-path-angle rate [rad/s] | -gamma_dot_max | gamma_dot_max |

    Roll follows the command at rate ``alpha_phi`` (eq 9); gamma integrates the rate
    and stops at ``+-gamma_max``. Finite values outside the bounds are clipped to
    them (Gymnasium's Box convention); NaN/inf or a shape other than (2,) raises
    ``ValueError``. Defaults: phi_max = 45 deg, gamma_dot_max = 0.5 rad/s.

    ## Observation Space

    ``Box((8,), float32)``: only what the UAV senses onboard.

    | Num | Observation                                            | Min   | Max   |
    |-----|--------------------------------------------------------|-------|-------|
    | 0   | eps_x / (M/2) of the latest detection (right +)        | -2    | 2     |
    | 1   | eps_y / (M/2) of the latest detection (down +)         | -2    | 2     |
    | 2   | detection flag: 1 if this observation has a fresh one  | 0     | 1     |
    | 3   | time since that detection (or episode start) [s]       | 0     | T + dt |
    | 4   | roll phi [rad]                                         | -phi_max   | phi_max   |
    | 5   | flight-path angle gamma = pitch [rad]                  | -gamma_max | gamma_max |
    | 6   | ground speed V_g [m/s] (constant, ERRATA 4)            | 0     | V_g   |
    | 7   | altitude above the ground plane [m]                    | floor - V dt | h0 + V T |

    With ``SensorParams.nav_obs`` (the persistent ids) three onboard navigation entries follow:

    | Num | Observation                                                     | Min | Max |
    |-----|-----------------------------------------------------------------|-----|-----|
    | 8   | course chi [rad] (INS/GPS), wrapped to [-pi, pi)                | -pi | pi  |
    | 9   | latest fix, along the current course from the aircraft [km]    | -20 | 20  |
    | 10  | latest fix, across the course (right +) [km]                    | -20 | 20  |

    In wind (``WindParams.enabled``: ``UAVTrack-Wind-v0``, ``UAVTrack-Persistent-Wind-v1``) entry 6
    is the ground speed and the course is the course over the ground (ERRATA 15), and two air-data
    entries follow the last entry above (rows 8-9 without the navigation entries, 11-12 with them):

    | Num   | Observation                                                   | Min | Max |
    |-------|---------------------------------------------------------------|-----|-----|
    | 8/11  | airspeed V_a [m/s] (pitot; constant)                          | 0   | V_a |
    | 9/12  | crab angle psi - chi [rad]: heading minus course, wrapped     | -pi | pi  |

    Entry 6's bound is then ``V_a + steady_max`` plus 8 standard deviations of the gusts.

    The fix is the flat-earth geolocation (:mod:`uavtrack_env.geolocation`) of the latest
    observed detection, computed from its noisy pixel and the attitude, altitude and GPS
    position of the frame it was taken in (delayed with it), then expressed relative to the
    aircraft now; 0 before the first fix; no ground truth of the target.

    Pixels are measured from the image centre, noisy, and delayed by ``delay_frames``;
    after a missed detection entries 0-1 hold the last detection. With the documented
    constants ``camera_f`` [px], ``camera_M`` [px], ``frame_dt`` [s],
    ``camera_az``/``camera_el`` [rad] the paper's laws recover (eta, xi) from entries
    0, 1, 4, 5 (Sec III-C).

    ## Rewards

    Per frame, with ``e`` the true distance of the target pixel from the centre over M/2:

    | term     | value                                                          |
    |----------|----------------------------------------------------------------|
    | track    | ``w_view * visible * (1 - w_center_frac * min(e, 1))`` (1, 0.5)|
    | effort   | ``-w_effort/2 * ((phi_c/phi_max)^2 + (gamma_dot/gamma_dot_max)^2)`` (0.05) |
    | end      | ``-penalty_lost`` (10), ``-penalty_crash`` (20), ``-penalty_overflight`` (0) on the last step |
    | band     | ``-w_band * clip(1 - d / band_margin, 0, 1)^2`` (0, 20 m), ``d`` distance to the band's edge |

    Each term is in ``info["reward_terms"]``. A step's reward lies in
    ``[-max penalty - w_effort - w_band, w_view]``; an episode's return is about the number of
    frames with the target in view, weighted by how central it is.

    ## Starting State

    ``UAVTrack-Paper-v0``: the paper's start (ERRATA). Otherwise: horizontal range
    U[300, 700] m, altitude U[60, 150] m, course U[-pi, pi), target bearing
    eta0 U[-20, 20] deg (in view), target heading U[-pi, pi), speed U[0, 12] m/s;
    gamma0 = phi0 = 0, V_g = 15 m/s.

    ## Episode End

    Terminated (``info["end_reason"]``): ``"target_lost"`` (out of the image or behind
    the camera for ``lost_frames`` frames, if ``ends_on_target_lost``), ``"crashed"``
    (altitude below ``altitude_floor``, 0 m), ``"ceiling"`` (above ``altitude_ceiling``,
    none), ``"overflight"`` (range below ``min_range``, 20 m, if ``ends_on_overflight``).
    Truncated: ``"time_limit"`` at ``time_limit_s`` (120 s).

    The persistent ids (``UAVTrack-Persistent-v0``, ``-Maneuver-v0``) never end on loss of
    view or overflight (``ends_on_target_lost`` and ``ends_on_overflight`` False); only
    leaving the band [40, 300] m ends them (``crashed`` / ``ceiling``, penalty 100), else
    the 300 s horizon truncates. The detector finds the
    target up to 800 m (``detection_range``).

    ## Arguments

    ```python
    gymnasium.make("UAVTrack-v0", render_mode=None, config=None, **overrides)
    ```

    ``preset`` ("paper", "random", "maneuver") picks the base configuration,
    ``config`` an :class:`~uavtrack_env.params.EnvConfig`, and keyword overrides change
    single fields (``sigma_px=2.0``, ``camera={"fov_deg": 90}``). Bad values raise
    ``ValueError`` naming the field and its range; an unknown keyword raises
    :class:`~uavtrack_env.overrides.UnknownParameterError`, a ``TypeError`` (as Python's for an
    unexpected keyword) and a ``ValueError``, naming it and the allowed ones.

    ## Info

    The same keys at every step, reset included (replay buffers such as Tianshou's need that):
    ``uav_ned`` (3,), ``uav_attitude`` (phi, gamma, chi), ``target_ned`` (3,) (float64 arrays),
    ``range``, ``rho``, ``eta``, ``xi``, ``time`` [s] (``np.float64``), ``pixel_true``
    (eps_x, eps_y) [px] (float64 array), ``visible``, ``detectable`` (in the image and within
    ``detection_range``: the persistent score), ``detected`` (``np.bool_``), ``wind_ned`` (the
    wind at this frame, steady + gust, NED [m/s]; zeros in still air), ``wind_steady_ned`` (the
    episode's steady wind alone) (float64 arrays; with wind ``uav_attitude`` is the body's
    (phi, gamma_a, psi)),
    ``reward_terms`` (a dict of ``np.float64``; zeros at reset) and ``end_reason`` (``""``
    while the episode runs, at reset too).

    ## Version History

    * v0: initial version.
    * v1 (``UAVTrack-Persistent-v1``, ``UAVTrack-Persistent-Maneuver-v1``): the reward is the
      score, +1 per detectable frame (``track_detectable``; ``w_center_frac`` 0, ``w_band`` 0,
      ``w_effort`` 0.005, ``penalty_crash`` 100), ``docs/persistent_v1.md``.
    * ``UAVTrack-Wind-v0``, ``UAVTrack-Persistent-Wind-v1``: the v0 pursuit and the v1 persistent
      task in wind (``docs/wind.md``).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        render_mode: str | None = None,
        config: EnvConfig | None = None,
        preset: str | None = None,
        **overrides: Any,
    ) -> None:
        self.config = build_config(preset, config, overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r} must be one of {self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(self.config.camera.frame_rate))}
        self.observation_space = observation_space(self.config)
        self.action_space = action_space(self.config)
        self.core = BatchCore(self.config, 1)
        self._history: list[np.ndarray] | None = None  # truth states since reset, for render()
        self._renderer: Renderer | None = None
        self._needs_reset = True

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.core.reset_envs([0], episode_seeds([self.np_random], [0]))
        self._needs_reset = False
        if self.render_mode is not None:
            self._history = [self.core.sT[:, 0].copy()]
        info = state.info_single(self.core, 0, stepped=False)
        info["end_reason"] = ""
        if self.render_mode == "human":
            self.render()
        return self.core.obs[0].copy(), info

    def step(self, action: npt.ArrayLike) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        core = self.core
        core.advance(as_actions(action, 1, single=True))  # the step rejects NaN/inf and clips
        info = state.info_single(core, 0, stepped=True)
        code = int(core.intsT[_CODE, 0])
        terminated, truncated = end_flags(code)  # Python bools for an int code
        info["end_reason"] = END_REASONS[code]  # "" while the episode runs
        if code:
            self._needs_reset = True
        if self._history is not None:
            self._history.append(core.sT[:, 0].copy())
        if self.render_mode == "human":
            self.render()
        return core.obsT[: core.obs_dim, 0].copy(), float(core.fsT[_REWARD, 0]), terminated, truncated, info

    def render(self) -> np.ndarray | None:  # type: ignore[override, unused-ignore]  # gymnasium 1.2: RenderFrame
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from . import render as _render  # lazy: the renderer (and matplotlib) only when rendering

        if self._renderer is None:
            self._renderer = _render.Renderer(self.config)
        if not self._history:
            raise RuntimeError("call reset() before render()")
        c = self.core
        frame = self._renderer.draw(
            np.asarray(self._history),
            c.obs[0],
            state.info_single(c, 0, stepped=False),
            ended=self._needs_reset and int(c.intsT[I.FRAME, 0]) > 0,
        )
        if self.render_mode == "human":
            self._renderer.show(frame)
            return None
        return frame

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        d = self.__dict__.copy()
        d["_renderer"] = None
        return d
