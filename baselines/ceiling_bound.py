"""The kinematic upper bound on the fraction of the horizon with the target detectable (``docs/ceiling.md``).

The 3-D range r to the target changes at ``dr/dt = u . (v_t - V n)`` (``u`` the unit line of sight,
``n`` the nose: no angle of attack or sideslip, ``docs/errata.md`` "Flight assumptions", so the body-fixed
camera's axis is the velocity). With the target in the image, the angle between ``n`` and ``u`` is at
most ``theta`` (the image's corner, ``atan(sqrt(2) tan(fov / 2))``, for the rigorous bound; the edge
``fov / 2`` for issue 19's approximate one), so ``dr/dt <= v_t - V cos(theta)``; out of view ``dr/dt <=
v_t + V``. Integrated over the horizon T, with T_in the time detectable (in view, a subset)::

    r(T) - r0 <= integral of v_t dt - V cos(theta) T_in + V (T - T_in)

and ``r(T) >= altitude_floor`` (inside the band the range is at least the altitude), hence::

    T_in / T <= min(1, (r0 - h_floor + (V + v_mean) T) / (V (1 + cos theta) T))

with ``v_mean`` the episode-mean target speed: it holds for the manoeuvring target too (only the
mean speed enters). Turns, the pitch needed to hold the target vertically and the altitude band's
limits are ignored (each only costs time in view), so the corner version is an upper bound; the
edge version is the issue's "target held at the image edge" model, an approximation that a UAV
holding the target in an image corner can exceed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from uavtrack_env.params import EnvConfig
from uavtrack_env.presets import persistent_config

SPEED_BINS = ((0.0, 3.0), (3.0, 6.0), (6.0, 9.0), (9.0, 12.0))
"""Episode-mean target speed bins [m/s] (issue 19's table)."""


def view_angle(fov_deg: float, corner: bool = True) -> float:
    """The largest angle [rad] between the optical axis and a ray to a point in the square image of
    full field of view ``fov_deg`` (edge to edge): the corner's ``atan(sqrt(2) tan(fov/2))`` or the edge's ``fov/2``."""
    half = math.radians(fov_deg) / 2.0
    return math.atan(math.sqrt(2.0) * math.tan(half)) if corner else half


def kinematic_bound(
    v_mean: npt.ArrayLike,
    r0: npt.ArrayLike,
    *,
    V: float,
    fov_deg: float,
    horizon: float,
    r_min: float,
    corner: bool = True,
) -> np.ndarray:
    """``min(1, (r0 - r_min + (V + v_mean) T) / (V (1 + cos theta) T))`` (module docstring), elementwise.

    ``v_mean``: episode-mean target speed [m/s]; ``r0``: the initial 3-D range [m]; ``V``: the UAV's
    speed [m/s]; ``horizon`` T [s]; ``r_min``: the least possible final range [m] (the band's floor).
    """
    theta = view_angle(fov_deg, corner)
    v, r0 = np.asarray(v_mean, float), np.asarray(r0, float)
    frac = (r0 - r_min + (V + v) * horizon) / (V * (1.0 + math.cos(theta)) * horizon)
    return np.minimum(1.0, frac)


def _constants(config):
    cfg = config if config is not None else persistent_config()
    return {
        "V": cfg.aircraft.V_g,
        "fov_deg": cfg.camera.fov_deg,
        "horizon": cfg.task.time_limit_s,
        "r_min": cfg.task.altitude_floor,
    }


def episode_bound(
    v_mean: npt.ArrayLike, r0: npt.ArrayLike, corner: bool = True, config: EnvConfig | None = None
) -> np.ndarray:
    """:func:`kinematic_bound` with the constants of ``config`` (default: ``UAVTrack-Persistent-v0``'s)."""
    return kinematic_bound(v_mean, r0, corner=corner, **_constants(config))


def start_ranges(config: EnvConfig | None = None, n: int = 41) -> np.ndarray:
    """A grid over the start's 3-D ranges: horizontal range and altitude each uniform in the scenario's
    ranges (:class:`uavtrack_env.params.ScenarioParams`), as the env draws them; (n * n,) [m]."""
    sc = (config if config is not None else persistent_config()).scenario
    d = np.linspace(sc.range_min, sc.range_max, n)
    h = np.linspace(sc.altitude_min, sc.altitude_max, n)
    return np.hypot(*np.meshgrid(d, h)).ravel()


def edge_bound(v_t: float, config: EnvConfig | None = None, corner: bool = False) -> float:
    """The bound at target speed ``v_t`` [m/s], averaged over the start's ranges (:func:`start_ranges`).
    ``corner=False`` (the default): issue 19's edge model (closing at ``V cos(fov/2) - v_t`` in view);
    ``corner=True``: the rigorous bound."""
    return float(np.mean(episode_bound(v_t, start_ranges(config), corner, config)))


def corner_bound(v_t: float, config: EnvConfig | None = None) -> float:
    """:func:`edge_bound` with the image's corner: the rigorous upper bound."""
    return edge_bound(v_t, config, corner=True)


def bin_bounds(
    bins: Sequence[tuple[float, float]] = SPEED_BINS, config: EnvConfig | None = None, corner: bool = False, n: int = 61
) -> list[float]:
    """The bound averaged over each speed bin (mean speed uniform in it, as the constant-velocity id draws
    it) and the start's ranges: one value per bin."""
    return [float(np.mean([edge_bound(v, config, corner) for v in np.linspace(lo, hi, n)])) for lo, hi in bins]


if __name__ == "__main__":
    for (lo, hi), e, c in zip(SPEED_BINS, bin_bounds(), bin_bounds(corner=True), strict=True):
        print(f"{lo:g}-{hi:g} m/s: edge {e:.3f}, corner {c:.3f}")
