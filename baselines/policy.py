"""Shared machinery of the analytic baselines: env constants, observation -> angles, the policy protocol.

A baseline sees only the observation (index table in :class:`uavtrack_env.env.UAVTrackEnv`)
and the constants of its env's :class:`~uavtrack_env.params.EnvConfig` (camera ``f``, ``M``,
mount ``az``/``el``, ``frame_dt``, ``V_g``, ``g``, action limits). It recovers the bearing
angles (eta, xi) from the observed pixels and attitude with the env's own inverse map,
:func:`uavtrack_env.camera.pixels_to_angles` (Sec III-C), and runs its law.

The policy protocol (what the benchmark harness, :mod:`agents.harness.episodes`, relies on):

``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``
    stable-baselines3's protocol, on a single observation ``(8,)`` or a batch ``(n, 8)`` of
    RAW observations, returning PHYSICAL-unit actions ``(phi_c [rad], gamma_dot [rad/s])``.
    ``stable_baselines3.common.evaluation.evaluate_policy`` runs the baselines unchanged.
``diagnostics() -> dict[str, np.ndarray]`` (optional)
    What the policy estimated at its last ``predict`` call, one entry per batch row (n,):
    ``"range_hat"`` its range estimate [m] (NaN where it has none), ``"eta"``, ``"xi"``
    the bearing angles its law used [rad]; a policy may add more keys (GL_range adds
    ``"range_std"``). The harness computes range errors from ``"range_hat"`` only, so a
    policy without this method (e.g. a learned agent) has no range metrics.
``privileged = True`` and ``observe_truth(truth) -> None`` (PRIVILEGED references only)
    A policy whose class sets ``privileged = True`` reads the ground truth: before EVERY
    ``predict`` the caller passes it the truth of the frame the observation shows, a mapping
    keyed by :data:`uavtrack_env.state.TRUTH_KEYS` (the env's ``info``; the harness gives
    arrays with a leading batch axis, finished rows holding their last values), and
    ``predict`` without it raises ``RuntimeError``. Such a policy is an upper reference
    (the tables' "privileged (ceiling)" row), never a baseline: the harness leaves it out
    of the paired comparisons and of :func:`agents.harness.episodes.available_baselines`.
    :class:`baselines.privileged.RacetrackPlanner` (``"privileged_racetrack"``) is one.

:class:`GuidancePolicy` implements ``predict`` and ``diagnostics`` for the analytic laws.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, TypeAlias

import numpy as np
import numpy.typing as npt

from uavtrack_env import camera, task
from uavtrack_env.params import EnvConfig

if TYPE_CHECKING:  # annotations only: the baselines import neither gymnasium nor stable-baselines3
    import gymnasium as gym
    from stable_baselines3.common.vec_env import VecEnv

OBS_PX_X, OBS_PX_Y, OBS_DETECTED, OBS_SINCE, OBS_PHI, OBS_GAMMA, OBS_VG, OBS_ALT = range(len(task.OBS_NAMES))
"""Observation indices (see :data:`uavtrack_env.task.OBS_NAMES`)."""
OBS_LAYOUTS = {
    len(task.OBS_NAMES): task.OBS_NAMES,
    task.OBS_DIM: task.OBS_NAMES + task.NAV_OBS_NAMES,
    len(task.OBS_NAMES) + len(task.WIND_OBS_NAMES): task.OBS_NAMES + task.WIND_OBS_NAMES,
    task.OBS_ROWS: task.OBS_NAMES + task.NAV_OBS_NAMES + task.WIND_OBS_NAMES,
}
"""Observation width -> its entries: the pursuit ids (8), with the navigation entries (11), in wind
(10, 13: the air data, airspeed and crab angle, are the last two)."""


OBS_CRAB = -1
"""Index of the crab angle psi - chi in an observation with the air data (:func:`has_air_data`)."""


def has_navigation(obs: np.ndarray) -> bool:
    """Whether the batch ``obs`` (n, d), d in :data:`OBS_LAYOUTS`, carries the navigation entries (persistent ids)."""
    return task.NAV_OBS_NAMES[0] in OBS_LAYOUTS[obs.shape[1]]


def has_air_data(obs: np.ndarray) -> bool:
    """Whether the batch ``obs`` (n, d), d in :data:`OBS_LAYOUTS`, carries the air data (the wind ids): airspeed and
    crab are then the last two."""
    return task.WIND_OBS_NAMES[0] in OBS_LAYOUTS[obs.shape[1]]


HISTORY_FRAMES = 100
"""Frames of observed attitude a policy keeps to pair stale pixels with their image's attitude."""

RecurrentState: TypeAlias = tuple[np.ndarray, ...] | None
"""The ``state`` of SB3's ``predict`` protocol (the baselines pass it through unchanged)."""
EnvSource: TypeAlias = "EnvConfig | gym.Env[Any, Any] | gym.vector.VectorEnv[Any, Any, Any] | VecEnv"
"""What a baseline is built from (:func:`resolve_config`): an env config, a gymnasium ``Env`` (wrapped or
not), a gymnasium ``VectorEnv`` or a stable-baselines3 ``VecEnv``."""


def batch_observations(observation: npt.ArrayLike) -> tuple[np.ndarray, bool]:
    """``observation`` (d,) or (n, d) as a float64 batch (n, d), and whether it was one row.

    ``d`` is one of :data:`OBS_LAYOUTS` (8: the pursuit ids, 11: with the navigation entries, 10 and
    13: the same in wind). Raises ValueError on
    another shape, entries that are not numbers (strings are refused, not parsed), or a NaN/inf
    entry or one beyond :data:`OBS_MAX_ABS` (naming the entries), before any policy state changes.
    The pixel entries are clipped to the env's own bound (``task.OBS_PIXEL_BOUND``), so an
    out-of-space pixel value cannot drive an estimator to NaN.
    """
    raw = np.asarray(observation)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"observation must be real numbers, got dtype {raw.dtype}")
    obs = raw.astype(np.float64)
    single = obs.ndim == 1
    if single:
        obs = obs[None, :]
    if obs.ndim != 2 or obs.shape[1] not in OBS_LAYOUTS:
        raise ValueError(f"observation must have shape (d,) or (n, d) with d in {tuple(OBS_LAYOUTS)}, got {obs.shape}")
    names = OBS_LAYOUTS[obs.shape[1]]
    if not np.all(np.isfinite(obs)):
        bad = sorted({names[j] for j in np.argwhere(~np.isfinite(obs))[:, 1]})
        raise ValueError(f"observation must be finite; NaN/inf in {bad}")
    if np.any(np.abs(obs) > OBS_MAX_ABS):
        bad = sorted({names[j] for j in np.argwhere(np.abs(obs) > OBS_MAX_ABS)[:, 1]})
        raise ValueError(f"observation entries {bad} exceed {OBS_MAX_ABS:g} in magnitude (no env observes that)")
    b = task.OBS_PIXEL_BOUND
    obs[:, :2] = np.clip(obs[:, :2], -b, b)
    return obs, single


OBS_MAX_ABS = 1e9
"""Largest magnitude of an observation entry the baselines accept (the envs' are below 1e6)."""


def episode_starts(n_before: int | None, n: int, episode_start: npt.ArrayLike | None) -> np.ndarray:
    """The rows (n,) that start an episode: all of them on the first call or when the batch size
    changes from ``n_before``; else ``episode_start`` (None: none). ValueError on a wrong shape."""
    if n_before != n:
        return np.ones(n, dtype=bool)
    if episode_start is None:
        return np.zeros(n, dtype=bool)
    starts = np.asarray(episode_start, dtype=bool).reshape(-1)
    if starts.shape != (n,):
        raise ValueError(f"episode_start must have shape ({n},), got {np.shape(episode_start)}")
    return starts


class Policy(Protocol):
    """The required part of the policy protocol (see the module docstring); ``diagnostics()`` is optional."""

    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, RecurrentState]: ...


PolicyFactory: TypeAlias = Callable[[EnvSource], Policy]
"""``env -> policy``: a policy class or a factory function (the values of :data:`baselines.POLICIES`)."""


def resolve_config(env: EnvSource) -> EnvConfig:
    """The :class:`EnvConfig` behind ``env``.

    ``env`` may be an ``EnvConfig``, a gymnasium ``Env`` (wrapped or not: its
    ``.unwrapped.config``), a gymnasium ``VectorEnv`` (its ``.config`` or
    ``get_attr("config")[0]``) or a stable-baselines3 ``VecEnv`` (``get_attr("config")[0]``).
    """
    if isinstance(env, EnvConfig):
        return env
    for getter in (
        lambda e: e.unwrapped.config,
        lambda e: e.config,
        lambda e: e.get_attr("config")[0],
    ):
        try:
            cfg = getter(env)
        except Exception:  # noqa: BLE001 - try the next way of reaching the config
            continue
        if isinstance(cfg, EnvConfig):
            return cfg
    raise ValueError(
        f"env must be an EnvConfig or a (vector) env of uavtrack_env exposing .config, got {type(env).__name__}"
    )


@dataclass(frozen=True)
class Constants:
    """The env constants a baseline or a supervisor uses beside the observation, from the env's
    :class:`~uavtrack_env.params.EnvConfig` (SI, radians): the one class of them
    (:func:`resolve_config` gives the config).

    Camera ``f``, ``M`` [px], mount ``az``, ``el``, ``frame_dt`` [s], ``half_fov`` =
    ``atan(M / (2 f))``; aircraft ``V_g``, ``g``, ``phi_max``, ``gamma_max``, ``gamma_dot_max``;
    task ``floor``, ``ceiling`` (the safe band [m]), ``horizon`` (the time limit [s]); sensor
    ``detection_range`` [m]. ``gust_margin`` [m] is the policy's own (not the env's): room the guard
    keeps for vertical gusts (:class:`~baselines.supervisor.SupervisorParams`).
    """

    f: float
    M: float
    az: float
    el: float
    frame_dt: float
    V_g: float
    g: float
    phi_max: float
    gamma_max: float
    gamma_dot_max: float
    half_fov: float
    floor: float
    ceiling: float
    detection_range: float
    horizon: float
    gust_margin: float = 0.0

    @classmethod
    def from_config(cls, config: EnvConfig) -> Constants:
        cam, ac, tk = config.camera, config.aircraft, config.task
        return cls(
            f=cam.f,
            M=float(cam.M),
            az=cam.az,
            el=cam.el,
            frame_dt=cam.dt,
            V_g=ac.V_g,
            g=ac.g,
            phi_max=ac.phi_max,
            gamma_max=ac.gamma_max,
            gamma_dot_max=ac.gamma_dot_max,
            half_fov=math.atan(0.5 * cam.M / cam.f),
            floor=tk.altitude_floor,
            ceiling=tk.altitude_ceiling,
            detection_range=config.sensor.detection_range,
            horizon=tk.time_limit_s,
        )

    @property
    def dt(self) -> float:
        """[s] The frame period, :attr:`frame_dt` (the name the supervisor's callers used)."""
        return self.frame_dt

    @property
    def guard_margin(self) -> float:
        """[m] One frame of the steepest climb or descent, ``V dt sin(gamma_max)``, plus :attr:`gust_margin`."""
        return self.V_g * self.frame_dt * math.sin(self.gamma_max) + self.gust_margin

    @property
    def action_low(self) -> np.ndarray:
        return np.array([-self.phi_max, -self.gamma_dot_max])

    @property
    def action_high(self) -> np.ndarray:
        return np.array([self.phi_max, self.gamma_dot_max])


def observation_angles(
    obs: np.ndarray, k: Constants, attitude: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(eta, xi) [rad] from the observed pixels and attitude, Sec III-C.

    ``eps = obs[..., 0:2] * M / 2`` and ``(phi, gamma)`` through
    :func:`uavtrack_env.camera.pixels_to_angles` (theta = gamma).

    Parameters
    ----------
    obs : array (..., 8)
    k : Constants
    attitude : array (..., 2), optional
        ``(phi, gamma)`` when the image behind the pixels was taken; default the
        observation's current ``obs[..., 4], obs[..., 5]``.
    """
    half = 0.5 * k.M
    phi, gamma = (obs[..., OBS_PHI], obs[..., OBS_GAMMA]) if attitude is None else (attitude[..., 0], attitude[..., 1])
    return camera.pixels_to_angles(obs[..., OBS_PX_X] * half, obs[..., OBS_PX_Y] * half, phi, gamma, k.f, k.az, k.el)


def roll_for_course_rate(chi_dot: npt.ArrayLike, V_g: float | np.ndarray, g: float) -> np.ndarray:
    """The roll that gives the course rate ``chi_dot`` in eq (6): ``phi = atan(V_g chi_dot / g)``.

    The outer ``tan^{-1}(V_g / g (...))`` of eqs (16) and (21).
    """
    return np.arctan(V_g / g * np.asarray(chi_dot, dtype=float))


def sat(mu: npt.ArrayLike) -> np.ndarray:
    """The paper's saturation (Theorem 2): ``sgn(mu)`` where ``|mu| > 1``, else ``mu``.

    .. math::
        \\mathrm{sat}(\\mu) = \\begin{cases} \\mathrm{sgn}(\\mu), & |\\mu| > 1 \\\\
                                   \\mu, & \\text{otherwise} \\end{cases}
    """
    mu = np.asarray(mu, dtype=float)
    return np.where(np.abs(mu) > 1.0, np.sign(mu), mu)


class GuidancePolicy:
    """Base class: the policy protocol (SB3 ``predict``, ``diagnostics``), batching, ``episode_start`` resets.

    Subclasses implement :meth:`_command`: the law, observation batch -> unclipped
    (phi_c, gamma_dot), starting new episodes (internal state) in the rows flagged.

    Parameters
    ----------
    env : gymnasium Env, VectorEnv, SB3 VecEnv or EnvConfig
        Where the camera, timing and aircraft constants come from (:func:`resolve_config`).

    Attributes
    ----------
    n : int or None
        Batch size of the last call; None before the first.
    eta, xi : array (n,)
        Angles used by the law at the last call [rad].
    """

    def __init__(self, env: EnvSource) -> None:
        self.config = resolve_config(env)
        self.k = Constants.from_config(self.config)
        self.delay = int(self.config.sensor.delay_frames)
        self.n: int | None = None
        self.eta: np.ndarray | None = None
        self.xi: np.ndarray | None = None
        self._hist: np.ndarray | None = None  # (n, H, 2) ring of observed (phi, gamma), newest at self._ptr
        self._ptr = 0

    # ------------------------------------------------------------------ protocol
    def predict(
        self,
        observation: np.ndarray,
        state: RecurrentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, RecurrentState]:
        """Actions for ``observation`` (SB3 protocol).

        Parameters
        ----------
        observation : array (8,) or (n, 8)
            Observations of :class:`uavtrack_env.env.UAVTrackEnv` (one per env).
        state : any
            Returned unchanged (the laws keep their state, e.g. the EKFs, internally).
        episode_start : bool array (n,), optional
            Rows where ``observation`` is the first of a new episode: their internal
            state (EKF) is reset from it. All rows start new episodes on the first call
            and whenever the batch size changes.
        deterministic : bool
            Ignored: the laws are deterministic.

        Returns
        -------
        action : float32 array (2,) or (n, 2)
            (phi_c [rad], gamma_dot [rad/s]) clipped to the env's action bounds.
        state
            ``state``, unchanged.

        Raises
        ------
        ValueError
            Wrong shape, or a NaN/inf entry in ``observation``.
        """
        return self._act(observation, episode_start), state

    def diagnostics(self) -> dict[str, np.ndarray]:
        """What the law estimated at the last :meth:`predict` call, one entry per batch row (n,).

        ``"range_hat"`` the range estimate [m] (NaN: this law estimates none), ``"eta"``,
        ``"xi"`` the bearing angles the law used [rad] (see the module docstring).

        Raises
        ------
        RuntimeError
            Before the first :meth:`predict` call.
        """
        if self.n is None or self.eta is None or self.xi is None:
            raise RuntimeError(f"{type(self).__name__}.diagnostics() before the first predict()")
        return {"range_hat": np.full(self.n, np.nan), "eta": self.eta.copy(), "xi": self.xi.copy()}

    def _act(self, observation, episode_start, **law_inputs) -> np.ndarray:
        """Check and batch ``observation``, flag episode starts, run the law (``law_inputs`` go to
        :meth:`_command`), clip; the action in the shape of ``observation``."""
        obs, single = batch_observations(observation)
        starts = episode_starts(self.n, obs.shape[0], episode_start)
        self.n = obs.shape[0]
        self.eta, self.xi = self._angles(obs, starts)
        cmd = self._command(obs, starts, self.eta, self.xi, **law_inputs)
        action = np.clip(cmd, self.k.action_low, self.k.action_high).astype(np.float32)
        return action[0] if single else action

    def _angles(self, obs, starts):
        """(eta, xi) of the observed pixels, each with the attitude of the frame its image was taken.

        The pixels of ``obs`` come from the image ``delay_frames + round(obs[3] / frame_dt)``
        frames ago (sensor delay, then frames since that detection), so they are combined with
        the observed (phi, gamma) of that frame, kept in a ring of the last
        ``HISTORY_FRAMES`` frames (older: the oldest kept). With no delay and a fresh
        detection this is the current attitude.
        """
        n = obs.shape[0]
        att = obs[:, [OBS_PHI, OBS_GAMMA]]
        H = self.delay + 1 + HISTORY_FRAMES
        if self._hist is None or self._hist.shape[0] != n:
            self._hist = np.repeat(att[:, None, :], H, axis=1)
            self._ptr = 0
        self._ptr = (self._ptr + 1) % H
        self._hist[:, self._ptr] = att
        self._hist[starts] = att[starts, None, :]  # a new episode: no history before its first frame
        age = self.delay + np.rint(obs[:, OBS_SINCE] / self.k.frame_dt).astype(np.int64)
        image_att = self._hist[np.arange(n), (self._ptr - np.minimum(age, H - 1)) % H]
        return observation_angles(obs, self.k, image_att)

    # ------------------------------------------------------------------ hooks
    def _command(self, obs, starts, eta, xi):
        """Unclipped commands (n, 2) for the batch ``obs`` (n, 8).

        ``starts`` (n,) flags new episodes (every row after a change of batch size);
        ``eta, xi`` (n,) are the bearing angles of the observed pixels (:meth:`_angles`).
        A subclass may take further keyword inputs, passed by its own ``predict`` through
        :meth:`_act` (GL_range's ``rho`` oracle).
        """
        raise NotImplementedError
