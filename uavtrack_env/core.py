"""The batched simulation shared by :class:`UAVTrackEnv` (N = 1) and the vector env.

One step, for N environments at once (DESIGN.md data flow)::

    action -> validate, clip -> target inputs from the target stream
           -> RK4 over the frame (UAV + target truth, NED)
           -> geometry (r, eta, xi, rho) -> camera projection, in-view test
           -> sensor model (noise, missed detection, delay) from the noise stream
           -> observation, reward terms, end code

Random streams, per environment: each episode draws one 63-bit episode seed from the
env's ``np_random`` and spawns three independent generators from it: ``geometry``
(initial state), ``target`` (manoeuvres) and ``noise`` (pixel noise and missed
detections, drawn in fixed blocks whatever the target's visibility). The target's path
and the noise sequence therefore depend on the seed alone, never on the actions.
"""

from __future__ import annotations

import numpy as np

from . import camera, dynamics, geometry, scenarios, task
from .dynamics import CHI, GAMMA, PD, PHI, TV, VG
from .params import EnvConfig

NOISE_BLOCK = 64
"""Frames of sensor-noise draws made at once from an env's noise stream."""
_MAX_RESAMPLE = 100


def validate_actions(actions, n, low, high):
    """Check shape (n, 2) and finiteness; return the actions clipped to [low, high].

    Raises ValueError on a wrong shape or a NaN/inf entry. Finite values outside the
    bounds are clipped (Gymnasium Box convention, as ``ClipAction`` does).
    """
    a = np.asarray(actions, dtype=np.float64)
    if a.shape != (n, 2):
        raise ValueError(f"action must have shape {(n, 2) if n > 1 else (2,)}, got {np.shape(actions)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {np.asarray(actions).tolist()}")
    return np.clip(a, low, high)


class BatchCore:
    """State and step of N environments (see the module docstring)."""

    def __init__(self, config: EnvConfig, n: int):
        if not isinstance(config, EnvConfig):
            raise ValueError(f"config must be an EnvConfig, got {type(config).__name__}")
        if int(n) != n or n < 1:
            raise ValueError(f"num_envs = {n!r} must be an integer >= 1")
        self.config = config
        self.n = n = int(n)
        ac, cam, sen, tp = config.aircraft, config.camera, config.sensor, config.target
        self.phi_max, self.gamma_max, self.gamma_dot_max = ac.phi_max, ac.gamma_max, ac.gamma_dot_max
        self.action_low = np.array([-ac.phi_max, -ac.gamma_dot_max])
        self.action_high = np.array([ac.phi_max, ac.gamma_dot_max])
        self.f, self.M, self.half = cam.f, cam.M, cam.half_width
        self.az, self.el = cam.az, cam.el
        self.dt = cam.dt
        self.max_frames = config.frame_steps
        self.delay = int(sen.delay_frames)
        self.maneuvering = tp.model == "maneuvering"
        self._dyn = (ac.alpha_phi, ac.g, ac.gamma_max, tp.tau_speed)

        self.s = np.zeros((n, dynamics.N_STATE))
        self.w = np.zeros((n, 2))  # target inputs (omega, v_c)
        self.seg_left = np.zeros(n, dtype=np.int64)
        self.frame = np.zeros(n, dtype=np.int64)
        self.lost_count = np.zeros(n, dtype=np.int64)
        self.last_px = np.zeros((n, 2))
        self.since_det = np.zeros(n)
        self.buf = np.zeros((n, self.delay + 1, 3))  # delayed (z_x, z_y, detected)
        self.noise_normal = np.zeros((n, NOISE_BLOCK, 2))
        self.noise_uniform = np.zeros((n, NOISE_BLOCK))
        self.noise_cursor = np.zeros(n, dtype=np.int64)
        self.geom_rng = [None] * n
        self.target_rng = [None] * n
        self.noise_rng = [None] * n
        self.obs = np.zeros((n, task.OBS_DIM), dtype=np.float32)
        self.last_action = np.zeros((n, 2))
        self._all = np.arange(n)
        self.g = {}  # latest ground truth arrays

    # ------------------------------------------------------------------ reset
    def reset_envs(self, idx, episode_seeds):
        """Start new episodes in envs ``idx`` (sequence of ints) from ``episode_seeds``."""
        for i, seed in zip(idx, episode_seeds, strict=True):
            geom, tgt, noise = (np.random.Generator(np.random.PCG64(c)) for c in np.random.SeedSequence(seed).spawn(3))
            self.geom_rng[i], self.target_rng[i], self.noise_rng[i] = geom, tgt, noise
            for _ in range(_MAX_RESAMPLE):
                s0 = scenarios.initial_state(self.config, geom)
                d = geometry.relative_v1(s0)
                ex, ey, z = camera.project(d, s0[GAMMA], s0[PHI], self.f, self.az, self.el)
                if camera.in_view(ex, ey, z, self.M):
                    break
            else:
                raise ValueError(
                    f"the scenario parameters never start with the target in view ({_MAX_RESAMPLE} draws); "
                    "reduce ScenarioParams.eta0_max_deg or the altitude/range ratio"
                )
            self.s[i] = s0
            if self.maneuvering:
                self._new_segment(i)
            else:
                self.w[i] = (0.0, s0[TV])
                self.seg_left[i] = np.iinfo(np.int64).max
            self._refill_noise(i)
        idx = np.asarray(idx, dtype=np.int64)
        self.frame[idx] = 0
        self.lost_count[idx] = 0
        self.since_det[idx] = 0.0
        self.last_px[idx] = 0.0
        self.last_action[idx] = 0.0
        self._sense(idx, reset=True)

    def _new_segment(self, i):
        frames, omega, v_c = dynamics.maneuver_segment(self.target_rng[i], self.config.target, 1.0 / self.dt)
        self.w[i] = (omega, v_c)
        self.seg_left[i] = frames

    def _refill_noise(self, i):
        rng = self.noise_rng[i]
        self.noise_normal[i] = rng.standard_normal((NOISE_BLOCK, 2))
        self.noise_uniform[i] = rng.random(NOISE_BLOCK)
        self.noise_cursor[i] = 0

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """Advance every env one frame with ``actions`` (N, 2) (validated and clipped).

        Returns (obs, reward, terminated, truncated, end_code, terms) with ``terms`` the
        reward terms (track, effort, end).
        """
        u = validate_actions(actions, self.n, self.action_low, self.action_high)
        self.last_action = u
        if self.maneuvering:
            for i in np.flatnonzero(self.seg_left <= 0):
                self._new_segment(i)
            self.seg_left -= 1
        self.s = dynamics.integrate_frame(self.s, u, self.w, self.dt, self.config.task.rk4_substeps, *self._dyn)
        self.frame += 1
        self._sense(self._all)
        g = self.g
        self.lost_count = np.where(g["visible"], 0, self.lost_count + 1)
        code = task.end_code(-self.s[:, PD], g["range"], self.lost_count, self.frame, self.config.task, self.max_frames)
        terms = task.reward_terms(
            g["visible"], g["centre_error"], u[:, 0], u[:, 1], code, self.config.task, self.phi_max, self.gamma_dot_max
        )
        reward = terms[0] + terms[1] + terms[2]
        terminated = (code > 0) & (code != task.TIME_LIMIT)
        truncated = code == task.TIME_LIMIT
        return self.obs, reward, terminated, truncated, code, terms

    def _sense(self, rows, reset=False):
        """Geometry, projection, sensor model and observation for the envs ``rows`` (int array)."""
        s = self.s[rows]
        d = geometry.relative_v1(s)
        r, eta, xi = geometry.spherical(d)
        ex, ey, z = camera.project(d, s[:, GAMMA], s[:, PHI], self.f, self.az, self.el)
        visible = camera.in_view(ex, ey, z, self.M)
        # sensor noise from each env's own stream, one frame of its block per step
        for i in rows[self.noise_cursor[rows] >= NOISE_BLOCK]:
            self._refill_noise(i)
        cur = self.noise_cursor[rows]
        zx, zy, det = camera.measure(
            ex,
            ey,
            visible,
            self.noise_normal[rows, cur],
            self.noise_uniform[rows, cur],
            self.config.sensor.sigma_px,
            self.config.sensor.p_miss,
        )
        self.noise_cursor[rows] = cur + 1
        # frame delay: ring buffer of the last delay+1 measurements
        k = self.delay
        meas = np.stack([zx, zy, det.astype(float)], axis=-1)
        if k > 0:
            frame = self.frame[rows]
            if reset:
                self.buf[rows] = meas[:, None, :]
            else:
                self.buf[rows, frame % (k + 1)] = meas
            meas = self.buf[rows, (frame - k) % (k + 1)]
        det_obs = meas[:, 2] > 0.5
        last_px = np.where(det_obs[:, None], meas[:, :2], self.last_px[rows])
        since = np.zeros(len(rows)) if reset else np.where(det_obs, 0.0, self.since_det[rows] + self.dt)
        self.last_px[rows] = last_px
        self.since_det[rows] = since
        self.obs[rows] = task.assemble_observation(
            np.empty((len(rows), task.OBS_DIM), dtype=np.float32),
            *(last_px[:, 0], last_px[:, 1], det_obs, since),
            *(s[:, PHI], s[:, GAMMA], s[:, VG], -s[:, PD]),
            self.half,
        )
        truth = {
            "range": r,
            "eta": eta,
            "xi": xi,
            "rho": s[:, VG] / r,
            "eps_x": ex,
            "eps_y": ey,
            "visible": visible,
            "centre_error": task.centre_error(ex, ey, self.half),
        }
        for key, v in truth.items():
            if key not in self.g:
                self.g[key] = np.zeros(self.n, dtype=v.dtype)
            self.g[key][rows] = v

    # ------------------------------------------------------------------ truth
    def truth(self, i):
        """Ground truth of env ``i`` as the documented ``info`` dict (copies)."""
        s, g = self.s[i], self.g
        return {
            "uav_ned": s[0:3].copy(),
            "uav_attitude": np.array([s[PHI], s[GAMMA], s[CHI]]),
            "target_ned": s[7:10].copy(),
            "range": float(g["range"][i]),
            "rho": float(g["rho"][i]),
            "eta": float(g["eta"][i]),
            "xi": float(g["xi"][i]),
            "pixel_true": np.array([g["eps_x"][i], g["eps_y"][i]]),
            "visible": bool(g["visible"][i]),
            "time": float(self.frame[i] * self.dt),
        }
