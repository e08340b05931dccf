"""The task: observation layout, reward terms and episode-end rules (batched)."""

from __future__ import annotations

from typing import Any, overload

import numpy as np

from . import dynamics
from ._ops import Comps, Elem, Mask, clip, where
from .params import EnvConfig
from .state import P

OBS_NAMES = (
    "eps_x_norm",
    "eps_y_norm",
    "detected",
    "time_since_detection",
    "phi",
    "gamma",
    "V_g",
    "altitude",
)
"""Observation index -> name (see :class:`uavtrack_env.env.UAVTrackEnv`)."""
NAV_OBS_NAMES = ("course", "fix_fwd_km", "fix_right_km")
"""The onboard navigation entries appended when ``SensorParams.nav_obs`` (persistent ids)."""
WIND_OBS_NAMES = ("airspeed", "crab")
"""The air-data entries appended on the wind ids (``WindParams.enabled``): the airspeed V_a [m/s]
(pitot) and the crab angle ``psi - chi`` [rad] (magnetometer heading minus the INS course); with
them ``V_g`` and ``course`` are the ground speed and the course over the ground (ERRATA 15)."""
OBS_DIM = len(OBS_NAMES) + len(NAV_OBS_NAMES)
"""Entries of an observation with the navigation entries (the persistent ids without wind)."""
OBS_ROWS = OBS_DIM + len(WIND_OBS_NAMES)
"""Rows of the core's observation buffer: the air-data entries follow the entries shown before them
(row :func:`wind_obs_row`), so that the front ends show the first ``len(obs_names(config))`` rows."""
FIX_BOUND_KM = 20.0
"""The geolocation entries are kept in [-20, 20] km (a fix near the horizon can land far off)."""
OBS_PIXEL_BOUND = 2.0
"""Observed normalised pixels are kept in [-2, 2] (only extreme noise at the edge hits it)."""

END_REASONS = ("", "crashed", "overflight", "target_lost", "time_limit", "ceiling")
"""Codes of ``end_code``: 0 still running, then the ends (priority in :func:`end_code_e`)."""
CRASHED, OVERFLIGHT, TARGET_LOST, TIME_LIMIT, CEILING = 1, 2, 3, 4, 5


def obs_names(config: EnvConfig) -> tuple[str, ...]:
    """The observation entries of an env with ``config`` (an :class:`~uavtrack_env.params.EnvConfig`)."""
    return (
        OBS_NAMES + (NAV_OBS_NAMES if config.sensor.nav_obs else ()) + (WIND_OBS_NAMES if config.wind.enabled else ())
    )


def wind_obs_row(nav_obs: float) -> int:
    """The buffer row of the first air-data entry: after the navigation entries when ``nav_obs``
    (a flag as 0/1 or bool), else where they would be."""
    return len(OBS_NAMES) + len(NAV_OBS_NAMES) if nav_obs > 0.5 else len(OBS_NAMES)


@overload
def end_flags(code: int) -> tuple[bool, bool]: ...
@overload
def end_flags(code: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
def end_flags(code: int | np.ndarray) -> tuple[Any, Any]:  # (the overloads above type it)
    """Gymnasium's (terminated, truncated) of end codes: the time limit truncates, every
    other end terminates."""
    return (code > 0) & (code != TIME_LIMIT), code == TIME_LIMIT


def observation_e(
    px_x: Elem,
    px_y: Elem,
    detected: Mask,
    since_det: Elem,
    phi: Elem,
    gamma: Elem,
    V_g: Elem,
    altitude: Elem,
    chi: Elem,
    dn: Elem,
    de: Elem,
    half_width: float,
) -> tuple[Elem, ...]:
    """The observation as an :data:`OBS_DIM`-tuple, elementwise (index table in the env docstring).

    ``chi`` the course [rad] (reported wrapped to [-pi, pi)), ``(dn, de)`` [m] the ground
    offset from the aircraft to the latest fix, reported along and across the course in km:
    ``fwd = cos(chi) dn + sin(chi) de``, ``right = -sin(chi) dn + cos(chi) de``.
    """
    c, s = np.cos(chi), np.sin(chi)
    return (
        clip(px_x / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND),
        clip(px_y / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND),
        1.0 * detected,
        1.0 * since_det,
        1.0 * phi,
        1.0 * gamma,
        1.0 * V_g,
        1.0 * altitude,
        np.arctan2(s, c),
        clip((c * dn + s * de) * 1e-3, -FIX_BOUND_KM, FIX_BOUND_KM),
        clip((c * de - s * dn) * 1e-3, -FIX_BOUND_KM, FIX_BOUND_KM),
    )


def centre_error(eps_x: Elem, eps_y: Elem, half_width: float) -> Elem:
    """Distance of the pixel from the image centre divided by M/2."""
    return np.hypot(eps_x, eps_y) / half_width


def reward_terms_e(
    x: Comps, seen: Mask, e: Elem, phi_c: Elem, gamma_dot: Elem, end_code: Elem, prm: np.ndarray
) -> tuple[Elem, Elem, Elem, Elem]:
    """Reward terms (track, effort, end, band), elementwise; ``seen`` the frames the track term
    counts (the target in the image, or, with ``task.track_detectable``, detectable: in the image
    and within the detection range, the persistent v1 score); ``x`` the joint state after the step
    (a 12-tuple, for terms that depend on it), weights from the parameter vector ``prm``
    (:data:`uavtrack_env.state.P`). The order is :data:`uavtrack_env.state.REWARD_TERMS`.

    .. math::
        r_{track} = w_{view} [\\text{seen}] (1 - w_{cf} \\min(e, 1)),\\quad
        r_{effort} = -\\frac{w_{effort}}{2}\\left((\\phi^c/\\phi_{max})^2
                     + (\\dot\\gamma/\\dot\\gamma_{max})^2\\right),\\quad
        r_{end} = -P_{reason},\\quad
        r_{band} = -w_{band}\\, \\mathrm{clip}(1 - d / d_m, 0, 1)^2

    with ``d`` the altitude's distance to the nearer edge of the band [floor, ceiling] and
    ``d_m`` = ``band_margin``. Bounded per step: ``r in [-max(P) - w_effort - w_band, w_view]``.
    """
    w_view = prm[P.W_VIEW]
    track = where(seen, w_view * (1.0 - prm[P.W_CENTER_FRAC] * np.minimum(e, 1.0)), 0.0)
    a, b = phi_c / prm[P.PHI_MAX], gamma_dot / prm[P.GAMMA_DOT_MAX]
    effort = -0.5 * prm[P.W_EFFORT] * (a * a + b * b)
    penalty = where(end_code == TARGET_LOST, prm[P.PENALTY_LOST], 0.0)
    penalty = where(end_code == OVERFLIGHT, prm[P.PENALTY_OVERFLIGHT], penalty)
    penalty = where((end_code == CRASHED) | (end_code == CEILING), prm[P.PENALTY_CRASH], penalty)
    h = -x[dynamics.PD]
    d = np.minimum(h - prm[P.ALTITUDE_FLOOR], prm[P.ALTITUDE_CEILING] - h)
    near = clip(1.0 - d / prm[P.BAND_MARGIN], 0.0, 1.0)
    band = -prm[P.W_BAND] * near * near
    return track, effort, -penalty, band


def end_code_e(altitude: Elem, r: Elem, lost_count: Elem, frame: Elem, prm: np.ndarray) -> Elem:
    """Episode-end code, elementwise, by priority: crashed, ceiling, overflight, target_lost, time_limit.

    ``crashed``: altitude below ``altitude_floor``; ``ceiling``: above ``altitude_ceiling``; ``overflight``: range below
    ``min_range``; ``target_lost``: ``lost_count`` consecutive frames out of view reached
    ``lost_frames``; ``time_limit``: ``frame`` reached the episode's frames (a truncation).
    Returns int codes indexing :data:`END_REASONS`; thresholds from ``prm``.
    """
    code = where(frame >= prm[P.MAX_FRAMES], TIME_LIMIT, 0)
    code = where(lost_count >= prm[P.LOST_FRAMES], TARGET_LOST, code)
    code = where(r < prm[P.MIN_RANGE], OVERFLIGHT, code)
    code = where(altitude > prm[P.ALTITUDE_CEILING], CEILING, code)
    return where(altitude < prm[P.ALTITUDE_FLOOR], CRASHED, code)
