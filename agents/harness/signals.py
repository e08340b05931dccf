"""Metrics of one episode's sampled signals, for the studies over the harness's episodes (``experiments/``).

Oscillation of a signal (the paper reproduction's table, ``experiments/paper_reproduction.py``): sign
changes with a hysteresis (:func:`crossings`), the excursion past zero (:func:`overshoot`) and the total
variation per unit time (:func:`total_variation`). The end of a pixel-error series
(:func:`trailing_gap`, the headroom study): the share of an episode's last frames out of view.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
import numpy.typing as npt


def crossings(x: Iterable[float], h: float) -> int:
    """Sign changes of ``x`` with hysteresis ``h``: swings from below -h to above +h or back."""
    state, n = 0, 0
    for v in x:
        s = 1 if v > h else -1 if v < -h else 0
        if s and state and s != state:
            n += 1
        if s:
            state = s
    return n


def overshoot(x: np.ndarray) -> float:
    """Largest excursion of ``x`` [px] to the side opposite its initial sign (0 if none)."""
    return float(max(0.0, np.max(-np.sign(x[0]) * x))) if len(x) else math.nan


def total_variation(x: npt.ArrayLike, duration: float) -> float:
    """``sum |x_k+1 - x_k| / duration``: the total variation of a sampled signal per unit time."""
    x = np.asarray(x, dtype=float)
    return float(np.sum(np.abs(np.diff(x))) / duration) if len(x) > 1 and duration > 0 else math.nan


def trailing_gap(pixel_err: Sequence[Sequence[float]]) -> np.ndarray:
    """Per episode: the share of its frames at the end that are out of view (NaN pixel error; the
    ``series["pixel_err"]`` of :func:`agents.harness.episodes.run_episodes`)."""
    out = []
    for series in pixel_err:
        seen = ~np.isnan(np.asarray(series, dtype=np.float64))
        last = np.flatnonzero(seen)
        out.append((len(seen) - 1 - last[-1]) / len(seen) if last.size else 1.0)
    return np.array(out)
