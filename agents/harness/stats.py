"""Statistics of the benchmark: bootstrap CIs of means and IQMs, paired sign-flip tests, performance profiles.

The resampling is SciPy's: :func:`scipy.stats.bootstrap` (percentile intervals) and
:func:`scipy.stats.permutation_test` on one sample of paired differences with
``permutation_type="samples"``, which flips their signs: the paired sign-flip test (exact, all
``2^n`` sign vectors, for up to 16 pairs).

Besides the mean, each metric gets its IQM (interquartile mean, ``scipy.stats.trim_mean(x, 0.25)``)
with a bootstrap CI, and the tables' headline metrics get performance profiles (the fraction of
episodes scoring above each threshold): the reporting of Agarwal et al., *Deep RL at the Edge of the
Statistical Precipice* (NeurIPS 2021, the rliable library), the RL community's standard. rliable
itself is not a dependency: its 1.2.0 installs but fails to import beside pandas 3 (arch 7.2's
``deprecate_kwarg`` TypeError). rliable's stratified bootstrap resamples runs within each task; here
each env id is one task whose episodes are the runs, so per env id it is the plain bootstrap over
episodes used below. :func:`performance_profile` is our own: one line of numpy, with pointwise
percentile-bootstrap bands.

Every resampling uses a fixed seed, so the same episodes give the same intervals and p-values.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from .episodes import END_REASONS
from .metrics import COUNT_METRICS, METRICS

EXACT_PAIRS = 16
"""Up to this many pairs the sign-flip test enumerates all 2^n sign vectors (exact p-value)."""


def iqm(x: npt.ArrayLike, axis: int | None = None) -> float | np.ndarray:
    """Interquartile mean: the mean of the middle 50 % (``scipy.stats.trim_mean(x, 0.25)``, rliable's IQM)."""
    from scipy.stats import trim_mean  # lazy: scipy.stats is slow to import

    return trim_mean(x, 0.25, axis=axis)


def _finite(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64).ravel()
    return x[np.isfinite(x)]


def _bootstrap(x, statistic, n_boot: int, level: float, seed: int) -> tuple[float, float, float]:
    x = _finite(x)
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    point = float(statistic(x, axis=-1))
    if x.size == 1 or np.all(x == x[0]):
        return point, point, point
    from scipy.stats import bootstrap  # lazy: scipy.stats is slow to import

    res = bootstrap(
        (x,),
        statistic,
        n_resamples=n_boot,
        confidence_level=level,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(seed),
    )
    return point, float(res.confidence_interval.low), float(res.confidence_interval.high)


def bootstrap_ci(
    x: npt.ArrayLike, n_boot: int = 10_000, level: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """(mean, low, high): the percentile bootstrap CI of the mean of ``x`` (NaNs dropped; SciPy's bootstrap)."""
    return _bootstrap(x, np.mean, n_boot, level, seed)


def iqm_ci(x: npt.ArrayLike, n_boot: int = 10_000, level: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """(IQM, low, high): the percentile bootstrap CI of the interquartile mean of ``x`` (NaNs dropped)."""
    return _bootstrap(x, iqm, n_boot, level, seed)


def sign_flip_pvalue(d: npt.ArrayLike, n_perm: int = 10_000, seed: int = 0) -> float:
    """Two-sided p-value of the paired sign-flip permutation test of mean(d) = 0 (SciPy's permutation_test).

    Under H0 each paired difference is symmetric about 0, so flipping signs at random gives the
    null distribution of the mean: exact enumeration for <= :data:`EXACT_PAIRS` pairs, else
    ``n_perm`` random sign vectors (then ``p >= 1 / (1 + n_perm)``, never 0).
    """
    d = _finite(d)
    if d.size == 0:
        return float("nan")
    if np.all(d == 0) or d.size == 1:  # one pair: its two sign flips reach |mean| alike (scipy needs two)
        return 1.0
    from scipy.stats import permutation_test  # lazy: scipy.stats is slow to import

    n = n_perm if d.size > EXACT_PAIRS else max(n_perm, 2**d.size)  # scipy is exact when n >= 2^size
    res = permutation_test(
        (d,),
        np.mean,
        permutation_type="samples",
        vectorized=True,
        n_resamples=n,
        alternative="two-sided",
        rng=np.random.default_rng(seed),
    )
    return float(min(res.pvalue, 1.0))


def performance_profile(
    x: npt.ArrayLike,
    taus: npt.ArrayLike,
    higher_is_better: bool = True,
    n_boot: int = 1000,
    level: float = 0.95,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """The fraction of episodes scoring above (``higher_is_better``) or below each threshold in ``taus``.

    Returns ``{"tau", "frac", "lo", "hi"}``: the profile and its pointwise percentile-bootstrap band
    over episodes (NaNs dropped; all NaN when no episode has a value).
    """
    x, taus = _finite(x), np.asarray(taus, dtype=np.float64)
    if x.size == 0:
        nan = np.full(taus.shape, np.nan)
        return {"tau": taus, "frac": nan, "lo": nan, "hi": nan}

    def frac(v: np.ndarray) -> np.ndarray:  # (..., n) -> (..., len(taus))
        hit = v[..., :, None] > taus if higher_is_better else v[..., :, None] < taus
        return hit.mean(axis=-2)

    rng = np.random.default_rng(seed)
    boots = frac(x[rng.integers(0, x.size, size=(n_boot, x.size))])
    a = (1.0 - level) / 2.0
    lo, hi = np.quantile(boots, [a, 1.0 - a], axis=0)
    return {"tau": taus, "frac": frac(x), "lo": lo, "hi": hi}


def summarize(episodes: Sequence[dict], n_boot: int = 10_000) -> dict:
    """Per metric (mean, CI low, CI high, n, and the IQM with its CI) and end-reason counts for one
    policy x env id.

    ``out[metric] = {"mean", "lo", "hi", "n", "iqm", "iqm_lo", "iqm_hi"}``; the counted metrics
    (:data:`agents.harness.metrics.COUNT_METRICS`, 0/1 per episode) also get ``"sum"``: the number of
    episodes with the event (their IQM is not meaningful and is left out).
    """
    out: dict[str, Any] = {"n": len(episodes), "end_reasons": {r: 0 for r in END_REASONS}}
    for ep in episodes:
        out["end_reasons"][ep["end_reason"]] = out["end_reasons"].get(ep["end_reason"], 0) + 1
    for m in METRICS:
        x = np.array([ep[m] for ep in episodes], dtype=np.float64)
        mean, lo, hi = bootstrap_ci(x, n_boot)
        out[m] = {"mean": mean, "lo": lo, "hi": hi, "n": int(np.isfinite(x).sum())}
        if m in COUNT_METRICS:
            out[m]["sum"] = int(np.nansum(x))
        else:
            q, qlo, qhi = iqm_ci(x, n_boot)
            out[m].update(iqm=q, iqm_lo=qlo, iqm_hi=qhi)
    return out


def paired(a: Sequence[dict], b: Sequence[dict], metric: str, n_boot: int = 10_000, n_perm: int = 10_000) -> dict:
    """Paired comparison of ``a - b`` on ``metric`` over episodes present in both (by seed)."""
    by_seed = {ep["seed"]: ep[metric] for ep in b}
    d = np.array([ep[metric] - by_seed[ep["seed"]] for ep in a if ep["seed"] in by_seed], dtype=np.float64)
    mean, lo, hi = bootstrap_ci(d, n_boot)
    return {"mean_diff": mean, "lo": lo, "hi": hi, "p": sign_flip_pvalue(d, n_perm), "n": int(np.isfinite(d).sum())}


def spearman(x: npt.ArrayLike, y: npt.ArrayLike) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (ties get their mean rank); NaN when either is constant."""
    from scipy.stats import rankdata  # lazy: scipy.stats is slow to import

    rx, ry = rankdata(np.asarray(x, float)), rankdata(np.asarray(y, float))
    if rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def reward_alignment(per_policy: dict, score: str) -> dict:
    """How the episode return ranks the episodes and policies against ``score`` (the benchmark's metric):
    ``{"spearman": over every (policy, episode), "n": rows, "within": {policy: Spearman over its episodes}}``.
    A reward is aligned when its undiscounted return ranks as the score does: 1 is perfect."""
    rets = [e["return"] for eps in per_policy.values() for e in eps]
    scores = [e[score] for eps in per_policy.values() for e in eps]
    within = {p: spearman([e["return"] for e in eps], [e[score] for e in eps]) for p, eps in per_policy.items()}
    return {"spearman": spearman(rets, scores), "n": len(rets), "within": within}
