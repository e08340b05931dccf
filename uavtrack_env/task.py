"""The task: observation layout, reward terms and episode-end rules (batched)."""

from __future__ import annotations

import numpy as np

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
OBS_DIM = len(OBS_NAMES)
OBS_PIXEL_BOUND = 2.0
"""Observed normalised pixels are kept in [-2, 2] (only extreme noise at the edge hits it)."""

END_REASONS = ("", "crashed", "overflight", "target_lost", "time_limit")
"""Codes of ``end_code``: 0 still running, then by priority."""
CRASHED, OVERFLIGHT, TARGET_LOST, TIME_LIMIT = 1, 2, 3, 4


def assemble_observation(out, px_x, px_y, detected, since_det, phi, gamma, V_g, altitude, half_width):
    """Fill ``out`` (N, OBS_DIM) float32 with the observation (index table in the env docstring)."""
    out[:, 0] = np.clip(px_x / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND)
    out[:, 1] = np.clip(px_y / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND)
    out[:, 2] = detected
    out[:, 3] = since_det
    out[:, 4] = phi
    out[:, 5] = gamma
    out[:, 6] = V_g
    out[:, 7] = altitude
    return out


def centre_error(eps_x, eps_y, half_width):
    """Distance of the pixel from the image centre divided by M/2."""
    return np.hypot(eps_x, eps_y) / half_width


def reward_terms(visible, e, phi_c, gamma_dot, end_code, task, phi_max, gamma_dot_max):
    """Reward terms (each an array (N,)); their sum is the reward.

    .. math::
        r_{track} = w_{view} [\\text{visible}] (1 - w_{cf} \\min(e, 1)),\\quad
        r_{effort} = -\\frac{w_{effort}}{2}\\left((\\phi^c/\\phi_{max})^2
                     + (\\dot\\gamma/\\dot\\gamma_{max})^2\\right),\\quad
        r_{end} = -P_{reason}

    Bounded per step: ``r in [-max(P) - w_effort, w_view]``.
    """
    track = np.where(visible, task.w_view * (1.0 - task.w_center_frac * np.minimum(e, 1.0)), 0.0)
    effort = -0.5 * task.w_effort * ((phi_c / phi_max) ** 2 + (gamma_dot / gamma_dot_max) ** 2)
    penalties = np.array([0.0, task.penalty_crash, task.penalty_overflight, task.penalty_lost, 0.0])
    end = -penalties[end_code]
    return track, effort, end


def end_code(altitude, r, lost_count, frame, task, max_frames):
    """Episode-end rules, by priority: crashed, overflight, target_lost, time_limit.

    ``crashed``: altitude below ``task.altitude_floor``; ``overflight``: range below
    ``task.min_range``; ``target_lost``: ``lost_count`` consecutive frames out of view
    reached ``task.lost_frames``; ``time_limit``: ``frame`` reached ``max_frames``
    (a truncation). Returns int codes (N,) indexing :data:`END_REASONS`.
    """
    code = np.zeros(np.shape(r), dtype=np.int64)
    code = np.where(frame >= max_frames, TIME_LIMIT, code)
    code = np.where(lost_count >= task.lost_frames, TARGET_LOST, code)
    code = np.where(r < task.min_range, OVERFLIGHT, code)
    code = np.where(altitude < task.altitude_floor, CRASHED, code)
    return code
