"""What an onboard target tracker gives a learned agent: the predicted target, from the camera's fixes only.

An agent with ``decision = {..., "tracker": True}`` (:mod:`agents.interface.decision`) sees, beside each raw
observation, the :data:`TRACKER_NAMES` entries of a constant-velocity Kalman filter on the geolocation
fixes (:class:`baselines.supervisor.Navigator`: the same dead reckoning and
:class:`~baselines.geolocation.TargetTracker` the supervised laws fly on, with their default ``q``).
Nothing here is ground truth: the filter runs on the observation's own entries (detection flag, the
latest fix along and across the course, gamma, course, altitude; V_g constant), every frame, also
while the agent holds an action.

Entries, in the course frame of the aircraft now (``fwd`` along the ground course, ``right`` 90 deg
clockwise of it), zero in rows without a track yet:

- ``track_fwd_km``, ``track_right_km``: the predicted target position minus the dead-reckoned own
  position [km];
- ``track_v_fwd``, ``track_v_right``: the predicted target velocity [m/s];
- ``track_sigma_km``: the position's standard deviation, ``sqrt(P_nn + P_ee)`` [km] (it grows while
  the target is unseen: the filter's prediction ``P = F P F^T + Q``);
- ``has_track``: 1 once the episode's first fix has started a track, else 0.

It needs the persistent ids' onboard navigation entries (``SensorParams.nav_obs``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from baselines.policy import OBS_LAYOUTS, Constants, has_navigation
from baselines.supervisor import OBS_CHI, Navigator, SupervisorParams
from uavtrack_env.params import EnvConfig
from uavtrack_env.task import NAV_OBS_NAMES

TRACKER_NAMES = ("track_fwd_km", "track_right_km", "track_v_fwd", "track_v_right", "track_sigma_km", "has_track")
"""The entries :class:`OnboardTracker` appends to each observation, in order."""
N_TRACKER = len(TRACKER_NAMES)


def check_config(config: EnvConfig, where: str = "decision.tracker") -> None:
    """ValueError naming ``where`` unless ``config`` gives the navigation entries the tracker needs."""
    if not config.sensor.nav_obs:
        raise ValueError(
            f"{where}: the onboard tracker needs the navigation entries {NAV_OBS_NAMES} "
            "(sensor nav_obs = True, as on the persistent ids)"
        )


def tracker_space(box: spaces.Box) -> spaces.Box:
    """``box`` (the raw observation) with the :data:`TRACKER_NAMES` entries appended (unbounded but
    ``has_track`` in [0, 1])."""
    low = np.concatenate([box.low, np.full(N_TRACKER - 1, -np.inf), [0.0]]).astype(box.dtype)
    high = np.concatenate([box.high, np.full(N_TRACKER - 1, np.inf), [1.0]]).astype(box.dtype)
    return spaces.Box(low, high, dtype=box.dtype)  # type: ignore[arg-type, unused-ignore]  # gymnasium 1.2 stub


class OnboardTracker:
    """Batched: one :class:`~baselines.supervisor.Navigator` per row, fed every frame."""

    def __init__(self, config: EnvConfig) -> None:
        check_config(config)
        # with the air data (the wind ids) the navigator dead-reckons on the ground speed (ERRATA 18)
        self.nav = Navigator(Constants.from_config(config), SupervisorParams().tracker_q, air_data=True)
        self.last: np.ndarray | None = None  # (n, N_TRACKER) the features of the last frame

    def features(self, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
        """Advance the filters by one frame on ``obs`` (n, 11) raw (13 in wind); ``starts`` (n,) bool rows whose
        episode starts with this observation (all rows on the first call). Returns (n, :data:`N_TRACKER`) float64."""
        obs = np.asarray(obs, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] not in OBS_LAYOUTS or not has_navigation(obs):
            widths = tuple(d for d, names in OBS_LAYOUTS.items() if NAV_OBS_NAMES[0] in names)
            raise ValueError(f"the onboard tracker takes observations of shape (n, d), d in {widths}, got {obs.shape}")
        n = len(obs)
        starts = np.asarray(starts, dtype=bool).reshape(n)
        if self.nav.n != n:
            starts = np.ones(n, dtype=bool)  # Navigator re-allocates: every row starts afresh
        self.nav.step(obs, starts)
        tr = self.nav.tracker
        have = tr.initialised.copy()
        rel = tr.x[:, :2] - self.nav.pos  # (n, e) [m]
        chi = obs[:, OBS_CHI]
        c, s = np.cos(chi), np.sin(chi)

        def along(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # (n, e) -> (fwd, right) of the course chi
            return c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1]

        fwd, right = along(rel)
        v_fwd, v_right = along(tr.x[:, 2:4])
        sigma = np.sqrt(np.abs(tr.P[:, 0, 0] + tr.P[:, 1, 1]))
        out = np.stack([fwd * 1e-3, right * 1e-3, v_fwd, v_right, sigma * 1e-3, have.astype(np.float64)], axis=1)
        out[~have] = 0.0  # NaN (no track) as zeros, flagged by has_track; a track's rows are finite
        self.last = out
        return out
