"""The per-episode metrics of the benchmark, declared once in :data:`METRIC_TABLE`.

Every metric is one :class:`Metric` row: its name (a key of each per-episode dict and a
CSV column), its table label, the compact table's short title, its digits, whether it is a
per-episode value summarised as a mean with a bootstrap CI (``"mean"``) or a 0/1 event counted
over the episodes (``"count"``), and the kinds of env id (:data:`ENV_KINDS`) whose tables show it and whose
paired comparisons test it. :data:`METRICS`, the table columns and the paired metrics of
:mod:`agents.harness.report` all derive from this table: a new metric is one row here and its value
in :meth:`Tally.rows`.

Env kinds (:func:`env_kind`): ``"persistent"`` ids never end on loss of view within the
horizon (``task.ends_on_target_lost`` False, or ``lost_frames`` beyond the horizon's frames:
``UAVTrack-Persistent-*``), every
other id is a ``"pursuit"`` id (the episode ends at overflight, on loss of view or on the
ground). The persistent metrics are NaN on pursuit ids.

Definitions (frames are the frames after each step, frame ``dt``, the horizon ``T`` frames
= ``config.frame_steps``; "in view" is ``info["visible"]``, the target inside the image;
"detectable" is ``info["detectable"]``, in the image AND within ``sensor.detection_range``,
the geometric condition of a detection, not the random missed-detection draw; on ids without a
detection range the two are the same):

- ``frac_horizon_detectable``: detectable frames / ``T``, THE persistent score (:data:`SCORE`;
  an episode that ends early, e.g. a crash, counts the rest of the horizon as not detectable).
  On the v1 ids it is the reward's ``track`` term summed over the episode, divided by ``T``
  (``task.track_detectable``; the env computes the flag once, in :func:`uavtrack_env.step.sense_rows`);
- ``frac_horizon_in_view``: in-view frames / ``T`` at any range (a secondary column: a target
  in the image beyond the detection range is no detection);
- gaps: the maximal runs of not-detectable frames within the horizon, the frames after an early
  end included (so a crash at 100 s leaves a gap to 300 s). ``gap_median_s`` their median,
  ``gap_max_s`` the longest [s]; no gap (always detectable): longest 0, median NaN;
- ``reacquisitions``: not-detectable -> detectable transitions after the target was detectable
  once (so after the first loss);
- ``left_band``: the episode ended ``crashed`` or ``ceiling`` (left the safe altitude band);
- ``reached_target``: the episode ended ``overflight``, or ``crashed`` (ground contact on the
  pursuit ids, whose floor is the ground) within :data:`REACH_FACTOR` x ``task.overflight_range`` of
  the target (final 3-D range): the end of a pursuit dive, not a crash. ``crash_away``: left
  the band and did not reach the target. (The env's end reasons are unchanged; on the
  persistent ids, which do not end on overflight, ``overflight_range`` = 0, so every ground contact
  is a crash.)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from uavtrack_env import task

if TYPE_CHECKING:
    from uavtrack_env.params import EnvConfig

ENV_KINDS = ("pursuit", "persistent")
REACH_FACTOR = 3.0
"""A crash within this many ``min_range`` of the target "reached" it. On ``UAVTrack-v0`` /
``-Maneuver-v0`` the ground contacts of GL_sliding and GL_range (held-out seeds) happen at 1.0-1.6
``min_range`` (20-32 m), the starts at 15-35 ``min_range``: 3 keeps a margin without calling a
miss by a wide margin a hit."""
BAND_ENDS = (task.END_REASONS[task.CRASHED], task.END_REASONS[task.CEILING])
"""End reasons of leaving the safe altitude band (:data:`uavtrack_env.task.END_REASONS`)."""


@dataclass(frozen=True)
class Metric:
    """One per-episode metric (see the module docstring)."""

    name: str
    label: str
    short: str  # the compact table's column title (its legend gives the label)
    digits: int = 1
    kind: str = "mean"
    tables: tuple[str, ...] = ()
    paired: tuple[str, ...] = ()
    doc: str = ""


BOTH = ENV_KINDS
PURSUIT, PERSISTENT = ("pursuit",), ("persistent",)

METRIC_TABLE = (
    Metric("time_in_view_s", "time in view [s]", "in view [s]", 1, "mean", PURSUIT, PURSUIT, "in-view frames x dt"),
    Metric(
        "frac_in_view", "frac. in view", "frac view", 3, "mean", PURSUIT, (), "in-view frames / the episode's frames"
    ),
    Metric(
        "frac_horizon_detectable", "frac. detectable", "detect", 3, "mean", PERSISTENT, PERSISTENT, "detectable / T"
    ),
    Metric("frac_horizon_in_view", "frac. in view (any range)", "view any", 3, "mean", PERSISTENT, (), "in view / T"),
    Metric(
        "reacquisitions", "reacq.", "reacq", 1, "mean", PERSISTENT, PERSISTENT, "regained detectability after a loss"
    ),
    Metric("gap_median_s", "median gap [s]", "gap med", 1, "mean", PERSISTENT, (), "median not-detectable gap"),
    Metric("gap_max_s", "longest gap [s]", "gap max", 1, "mean", PERSISTENT, PERSISTENT, "longest not-detectable gap"),
    Metric(
        "rms_px", "RMS px err (in view)", "px rms", 1, "mean", BOTH, BOTH, "RMS true pixel distance from the centre"
    ),
    Metric("return", "return", "return", 1, "mean", BOTH, BOTH, "sum of rewards"),
    Metric(
        "effort",
        "effort",
        "effort",
        3,
        "mean",
        BOTH,
        PURSUIT,
        "mean ((phi_c/phi_max)^2 + (gamma_dot/gamma_dot_max)^2)/2",
    ),
    Metric(
        "range_err_final",
        "range err (final)",
        "rerr fin",
        3,
        "mean",
        PURSUIT,
        (),
        "|range_hat - range| / range, last frame",
    ),
    Metric(
        "range_err_rms", "range err (RMS)", "rerr rms", 3, "mean", PURSUIT, (), "RMS of it over frames with an estimate"
    ),
    Metric("length_s", "length [s]", "length", 1, "mean", (), (), "episode length"),
    Metric("final_range", "final range [m]", "fin range", 1, "mean", (), (), "3-D range at the last frame"),
    Metric(
        "reached_target", "reached target", "reached", 0, "count", PURSUIT, (), "overflight or a crash near the target"
    ),
    Metric("crash_away", "crash away", "crash away", 0, "count", PURSUIT, (), "left the band, not near the target"),
    Metric("left_band", "crashes", "crashes", 0, "count", PERSISTENT, (), "ended crashed or ceiling"),
)
"""The metrics, in table and CSV order."""
METRICS = tuple(m.name for m in METRIC_TABLE)
SCORE = {"pursuit": "time_in_view_s", "persistent": "frac_horizon_detectable"}
"""Per env kind, the benchmark's score (higher is better): what searches, model selection and the
headline tables rank by."""
PERSISTENT_ONLY = ("frac_horizon_detectable", "frac_horizon_in_view", "reacquisitions", "gap_median_s", "gap_max_s")
"""The metrics that are NaN on pursuit ids."""
BY_NAME = {m.name: m for m in METRIC_TABLE}
COUNT_METRICS = tuple(m.name for m in METRIC_TABLE if m.kind == "count")


def table_metrics(kind: str, counts: bool = False) -> tuple[str, ...]:
    """The table columns of env kind ``kind``: the mean metrics, or (``counts``) the counted ones."""
    return tuple(m.name for m in METRIC_TABLE if kind in m.tables and (m.kind == "count") == counts)


def paired_metrics(kind: str) -> tuple[str, ...]:
    """The metrics the paired comparisons test on env kind ``kind``."""
    return tuple(m.name for m in METRIC_TABLE if kind in m.paired)


def is_persistent(config: EnvConfig) -> bool:
    """Whether an :class:`~uavtrack_env.params.EnvConfig` is a persistent task: no end on loss of
    view within the horizon (``task.ends_on_target_lost`` False, or ``lost_frames`` beyond ``frame_steps``)."""
    return config.task.lost_frames_limit > config.frame_steps


def env_kind(config: EnvConfig) -> str:
    """``"persistent"`` (:func:`is_persistent`) or ``"pursuit"``."""
    return "persistent" if is_persistent(config) else "pursuit"


# --------------------------------------------------------------------------- episode-level rules
def reached_target(end_reason: str, final_range: float, min_range: float, factor: float = REACH_FACTOR) -> bool:
    """``overflight``, or ``crashed`` with the final range within ``factor * min_range`` (module docstring)."""
    if end_reason == task.END_REASONS[task.OVERFLIGHT]:
        return True
    near = min_range > 0 and final_range <= factor * min_range  # min_range 0 (persistent ids): never
    return end_reason == task.END_REASONS[task.CRASHED] and bool(near)


def visibility_metrics(detectable: npt.ArrayLike, horizon_frames: int, dt: float) -> dict[str, float]:
    """The persistent metrics of one episode from its per-frame detectable flags (module docstring).

    ``detectable`` (frames,): the target detectable after each step of the episode (its length may be
    below ``horizon_frames`` when it ended early: the rest counts as not detectable). Returns
    ``frac_horizon_detectable``, ``reacquisitions``, ``gap_median_s``, ``gap_max_s``.
    """
    s = np.zeros(horizon_frames, bool)
    seen = np.asarray(detectable, bool)[:horizon_frames]
    s[: seen.size] = seen
    # run starts/ends of the not-detectable runs, by the edges of the padded indicator
    out = np.concatenate([[0], (~s).astype(np.int8), [0]])
    edges = np.diff(out)
    gaps = (np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)) * dt
    ever = np.cumsum(s) > 0  # detectable at this frame or before
    reacq = int(np.sum(s[1:] & ~s[:-1] & ever[:-1]))
    return {
        "frac_horizon_detectable": float(s.sum() / horizon_frames),
        "reacquisitions": float(reacq),
        "gap_median_s": float(np.median(gaps)) if gaps.size else float("nan"),
        "gap_max_s": float(gaps.max()) if gaps.size else 0.0,
    }


# --------------------------------------------------------------------------- the per-frame tally
class Tally:
    """Per-episode sums over the frames of a batch of ``n`` episodes, turned into :data:`METRICS` rows."""

    def __init__(self, n: int) -> None:
        self.steps = np.zeros(n, np.int64)
        self.ret, self.effort, self.in_view = np.zeros(n), np.zeros(n), np.zeros(n, np.int64)
        self.detectable = np.zeros(n, np.int64)
        self.sq_px = np.zeros(n)
        self.rerr_sq, self.rerr_n, self.rerr_last = np.zeros(n), np.zeros(n, np.int64), np.full(n, np.nan)
        self.final_range = np.full(n, np.nan)
        self.seen: list[np.ndarray] = []  # per frame (n,) detectable, of the active rows

    def range_estimate(self, range_hat: np.ndarray, true_range: np.ndarray, active: np.ndarray) -> None:
        """The policy's range estimates (n,) (NaN: none) against the true ranges of the same frame."""
        err = np.abs(range_hat - true_range) / true_range
        has = active & np.isfinite(err)
        self.rerr_sq += np.where(has, err**2, 0.0)
        self.rerr_n += has
        self.rerr_last = np.where(active, err, self.rerr_last)

    def frame(
        self,
        active: np.ndarray,
        rew: np.ndarray,
        u: np.ndarray,
        seen: np.ndarray,
        px_err: np.ndarray,
        true_range: np.ndarray,
        detectable: np.ndarray | None = None,
    ) -> None:
        """One frame: rewards, the action ``u`` in units of its bounds, target in view (``seen``, of the
        active rows), its pixel error, range, and detectable (of the active rows; default: ``seen``)."""
        det = np.asarray(seen if detectable is None else detectable, bool)
        self.ret += np.where(active, rew, 0.0)
        self.effort += np.where(active, 0.5 * (u[:, 0] ** 2 + u[:, 1] ** 2), 0.0)
        self.in_view += seen
        self.detectable += det
        self.sq_px += np.where(seen, px_err**2, 0.0)
        self.final_range = np.where(active, true_range, self.final_range)
        self.seen.append(det.copy())
        self.steps += active

    def rows(self, first: int, seeds: Sequence[int], config: EnvConfig, reasons: Sequence[str]) -> list[dict[str, Any]]:
        """One dict per episode: ``episode``, ``seed``, :data:`METRICS` and ``end_reason``."""
        dt, persistent = config.camera.dt, is_persistent(config)
        seen = np.array(self.seen).reshape(-1, len(seeds))  # (frames, n)
        out = []
        for i, seed in enumerate(seeds):
            steps, in_view, rerr_n = self.steps[i], self.in_view[i], self.rerr_n[i]
            reached = reached_target(reasons[i], float(self.final_range[i]), config.task.overflight_range)
            nan = float("nan")
            if persistent:
                vis = visibility_metrics(seen[:steps, i], config.frame_steps, dt)
                vis["frac_horizon_in_view"] = float(in_view / config.frame_steps)
            else:
                vis = dict.fromkeys(PERSISTENT_ONLY, nan)
            out.append(
                {
                    "episode": first + i,
                    "seed": seed,
                    "return": float(self.ret[i]),
                    "length_s": float(steps * dt),
                    "time_in_view_s": float(in_view * dt),
                    "frac_in_view": float(in_view / steps),
                    "rms_px": float(np.sqrt(self.sq_px[i] / in_view)) if in_view else nan,
                    "effort": float(self.effort[i] / steps),
                    "range_err_final": float(self.rerr_last[i]),
                    "range_err_rms": float(np.sqrt(self.rerr_sq[i] / rerr_n)) if rerr_n else nan,
                    **vis,
                    "final_range": float(self.final_range[i]),
                    "reached_target": float(reached),
                    "crash_away": float(reasons[i] in BAND_ENDS and not reached),
                    "left_band": float(reasons[i] in BAND_ENDS),
                    "end_reason": reasons[i],
                }
            )
        return out
