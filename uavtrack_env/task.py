"""The task: observation layout, reward terms and episode-end rules (batched)."""

from __future__ import annotations

import numpy as np

from ._ops import clip, where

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


def observation_e(px_x, px_y, detected, since_det, phi, gamma, V_g, altitude, half_width):
    """The observation as an 8-tuple, elementwise (index table in the env docstring)."""
    return (
        clip(px_x / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND),
        clip(px_y / half_width, -OBS_PIXEL_BOUND, OBS_PIXEL_BOUND),
        1.0 * detected,
        1.0 * since_det,
        1.0 * phi,
        1.0 * gamma,
        1.0 * V_g,
        1.0 * altitude,
    )


def assemble_observation(out, px_x, px_y, detected, since_det, phi, gamma, V_g, altitude, half_width):
    """Fill ``out`` (N, OBS_DIM) float32 with the observation (index table in the env docstring)."""
    for k, v in enumerate(observation_e(px_x, px_y, detected, since_det, phi, gamma, V_g, altitude, half_width)):
        out[:, k] = v
    return out


def centre_error(eps_x, eps_y, half_width):
    """Distance of the pixel from the image centre divided by M/2."""
    return np.hypot(eps_x, eps_y) / half_width


def reward_terms_e(
    visible, e, phi_c, gamma_dot, end_code, w_view, w_center_frac, w_effort,
    penalty_crash, penalty_overflight, penalty_lost, phi_max, gamma_dot_max,
):  # fmt: skip
    """Reward terms (track, effort, end), elementwise, with the task weights as scalars.

    .. math::
        r_{track} = w_{view} [\\text{visible}] (1 - w_{cf} \\min(e, 1)),\\quad
        r_{effort} = -\\frac{w_{effort}}{2}\\left((\\phi^c/\\phi_{max})^2
                     + (\\dot\\gamma/\\dot\\gamma_{max})^2\\right),\\quad
        r_{end} = -P_{reason}

    Bounded per step: ``r in [-max(P) - w_effort, w_view]``.
    """
    track = where(visible, w_view * (1.0 - w_center_frac * np.minimum(e, 1.0)), 0.0)
    a, b = phi_c / phi_max, gamma_dot / gamma_dot_max
    effort = -0.5 * w_effort * (a * a + b * b)
    penalty = where(
        end_code == CRASHED,
        penalty_crash,
        where(end_code == OVERFLIGHT, penalty_overflight, where(end_code == TARGET_LOST, penalty_lost, 0.0)),
    )
    return track, effort, -penalty


def reward_terms(visible, e, phi_c, gamma_dot, end_code, task, phi_max, gamma_dot_max):
    """Reward terms (each an array (N,)); their sum is the reward (:func:`reward_terms_e`).

    ``task`` is the :class:`~uavtrack_env.params.TaskParams` with the weights and penalties.
    """
    return reward_terms_e(
        np.asarray(visible), np.asarray(e), np.asarray(phi_c), np.asarray(gamma_dot), np.asarray(end_code),
        task.w_view, task.w_center_frac, task.w_effort,
        task.penalty_crash, task.penalty_overflight, task.penalty_lost, phi_max, gamma_dot_max,
    )  # fmt: skip


def end_code_e(altitude, r, lost_count, frame, altitude_floor, min_range, lost_frames, max_frames):
    """Episode-end code, elementwise, by priority (see :func:`end_code`)."""
    code = where(frame >= max_frames, TIME_LIMIT, 0)
    code = where(lost_count >= lost_frames, TARGET_LOST, code)
    code = where(r < min_range, OVERFLIGHT, code)
    return where(altitude < altitude_floor, CRASHED, code)


def end_code(altitude, r, lost_count, frame, task, max_frames):
    """Episode-end rules, by priority: crashed, overflight, target_lost, time_limit.

    ``crashed``: altitude below ``task.altitude_floor``; ``overflight``: range below
    ``task.min_range``; ``target_lost``: ``lost_count`` consecutive frames out of view
    reached ``task.lost_frames``; ``time_limit``: ``frame`` reached ``max_frames``
    (a truncation). Returns int codes (N,) indexing :data:`END_REASONS`.
    """
    code = end_code_e(
        np.asarray(altitude), np.asarray(r), np.asarray(lost_count), np.asarray(frame),
        task.altitude_floor, task.min_range, task.lost_frames, max_frames,
    )  # fmt: skip
    return np.broadcast_to(np.asarray(code, dtype=np.int64), np.broadcast(altitude, r, lost_count, frame).shape).copy()
