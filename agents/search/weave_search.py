"""Search and validation of the privileged weaving planner (:class:`baselines.privileged_weave.WeavePlanner`).

    python -m agents.search.weave_search search --out weave-search.json       # CEM on train seeds, both ids
    python -m agents.search.weave_search validate --result weave-search.json  # the best few on validation seeds
    python -m agents.search.weave_search compare                              # the defaults vs privileged_racetrack

The score is issue 19's v1 metric, the fraction of the horizon with the target DETECTABLE: in the
image (``info["visible"]``) and within the detection range (``info["range"] <=
config.sensor.detection_range``); frames after an early end (leaving the altitude band) count as
not detectable. :func:`detectable_episodes` takes it from the harness (``frac_horizon_detectable``), on the v0 ids,
whose episodes the v1 ids repeat (same seeds, same episodes).

Seeds (:mod:`agents.harness.splits`): ``train`` for the search, ``validation`` for the choice among the search's
best candidates; test seeds are refused (:func:`check_seeds`).

The search is the cross-entropy method of :mod:`agents.search.policysearch` (noisy CEM, Szita & Lorincz
2006) over :data:`SPACE`, each candidate flown on the same ``episodes`` train seeds of BOTH ids; its
score is the mean over the two ids of the mean fraction detectable, with each episode that left the
band costing a whole episode (a crash is never worth it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.ceiling_bound import SPEED_BINS, episode_bound
from baselines.policy import EnvSource, PolicyFactory
from baselines.privileged import RacetrackPlanner
from baselines.privileged_weave import WeaveParams, WeavePlanner

from ..harness.episodes import run_episodes
from ..harness.speedbins import bin_of, episode_geometry
from ..harness.splits import SELECTABLE, check_selection, split_seeds

IDS = ("UAVTrack-Persistent-v0", "UAVTrack-Persistent-Maneuver-v0")
"""The persistent ids (their v1 versions repeat the episodes and score the detectable fraction)."""


@dataclass(frozen=True)
class Dim:
    mean: float
    std: float
    lo: float
    hi: float


SPACE = {
    "offset_deg": Dim(20.0, 5.0, 5.0, 29.0),
    "offset_fast_deg": Dim(27.0, 2.0, 15.0, 29.5),
    "v_slow": Dim(3.0, 2.0, 0.0, 12.0),
    "v_fast": Dim(9.0, 2.0, 0.0, 12.0),
    "weave_deg": Dim(4.0, 2.0, 0.5, 20.0),
    "weave_min_m": Dim(10.0, 5.0, 0.0, 60.0),
    "leg": Dim(650.0, 80.0, 200.0, 780.0),
    "h_ref": Dim(100.0, 25.0, 60.0, 200.0),
    "view_margin_deg": Dim(6.0, 2.0, 1.0, 15.0),
    "range_margin": Dim(20.0, 10.0, 0.0, 100.0),
    "close_extra": Dim(1.0, 0.7, 0.0, 4.0),
    "k_ff": Dim(0.5, 0.3, 0.0, 1.0),
}
"""Searched :class:`~baselines.privileged_weave.WeaveParams` fields: initial mean and std, range."""


def check_seeds(seeds: Iterable[int]) -> list[int]:
    """``seeds`` as ints; refuses any outside the train and validation splits
    (``agents.harness.splits.check_selection``)."""
    seeds = [int(s) for s in seeds]
    check_selection(seeds, "agents.search.weave_search")
    return seeds


def seed_range(name: str, n: int) -> list[int]:
    """The first ``n`` seeds of ``"train"`` or ``"validation"`` (:func:`agents.harness.splits.split_seeds`)."""
    if name not in SELECTABLE:
        raise ValueError(f"split = {name!r}: the search flies only {SELECTABLE}")
    return split_seeds(name, n)


def detectable_episodes(
    factory: PolicyFactory, env_id: str, seeds: Iterable[int], batch: int = 100, geometry: bool = False
) -> dict[str, np.ndarray]:
    """Fly ``factory(env)`` (a privileged policy: the harness gives it the truth before every predict) on
    ``seeds`` through the harness's episode loop (:func:`agents.harness.episodes.run_episodes`).

    Returns per-episode arrays: ``detectable`` (the score, ``frac_horizon_detectable``), ``in_view`` (in
    the image at any range), ``left_band`` (bool) and, with ``geometry``, ``speed`` (episode-mean target
    speed [m/s]) and ``range0`` (initial 3-D range [m]) from :func:`agents.harness.speedbins.episode_geometry`.
    """

    seeds = check_seeds(seeds)
    rows, _ = run_episodes(factory, env_id, seeds, batch=batch)
    out = {
        "detectable": np.array([r["frac_horizon_detectable"] for r in rows]),
        "in_view": np.array([r["frac_horizon_in_view"] for r in rows]),
        "left_band": np.array([r["left_band"] > 0.5 for r in rows]),
    }
    if geometry:
        geo = episode_geometry(env_id, seeds)
        out["speed"] = np.array([geo[s][0] for s in seeds])
        out["range0"] = np.array([geo[s][1] for s in seeds])
    return out


def weave(**params: Any) -> Callable[[EnvSource], WeavePlanner]:
    """A factory ``env -> WeavePlanner(env, **params)``."""

    return lambda env: WeavePlanner(env, **params)


def racetrack(env: EnvSource) -> RacetrackPlanner:
    return RacetrackPlanner(env)


def paired(a: np.ndarray, b: np.ndarray) -> dict:
    """Mean paired difference ``a - b`` with its 95 % t interval and the two-sided paired t-test's p."""
    from scipy import stats  # lazy: scipy.stats is slow to import

    d = np.asarray(a) - np.asarray(b)
    n = d.size
    se = d.std(ddof=1) / math.sqrt(n)
    t = stats.t.ppf(0.975, n - 1)
    p = float(stats.ttest_rel(a, b).pvalue) if se > 0 else 0.0
    return {"n": n, "diff": float(d.mean()), "ci95": [float(d.mean() - t * se), float(d.mean() + t * se)], "p": p,
            "wins": int((d > 0).sum()), "losses": int((d < 0).sum())}  # fmt: skip


def speed_bins(speed: np.ndarray, values: np.ndarray) -> list[dict]:
    """Per speed bin (:func:`agents.harness.speedbins.bin_of`): count, mean of ``values``."""

    bins = np.array([bin_of(float(v)) for v in speed], dtype=object)
    rows = []
    for i, (lo, hi) in enumerate(SPEED_BINS):
        m = bins == i
        rows.append({"bin": [lo, hi], "n": int(m.sum()), "mean": float(values[m].mean()) if m.any() else float("nan")})
    return rows


# --------------------------------------------------------------------------- the search
def score(params: dict, seeds: list[int], ids: Sequence[str] = IDS) -> tuple[float, dict]:
    """The search's objective: mean over ``ids`` of the mean fraction detectable, a crash scoring 0."""
    per = {}
    for env_id in ids:
        r = detectable_episodes(weave(**params), env_id, seeds)
        per[env_id] = {"frac": float(r["detectable"].mean()), "crashes": int(r["left_band"].sum())}
    total = float(np.mean([per[e]["frac"] - per[e]["crashes"] / len(seeds) for e in ids]))
    return total, per


def cem(episodes: int = 40, population: int = 12, elites: int = 4, generations: int = 5, noise: float = 0.1,
        seed: int = 0, params: Sequence[str] | None = None, log: Callable[[str], None] = print,
        checkpoint: Callable[[list[dict]], None] | None = None, ids: Sequence[str] = IDS,
        start: dict[str, float] | None = None, std_scale: float = 1.0) -> dict:  # fmt: skip
    """Noisy CEM over ``params`` (names of :data:`SPACE`) on the first ``episodes`` train seeds of ``ids``;
    ``checkpoint(flown)`` after every generation (the candidates flown so far); ``start``: the initial mean
    (default SPACE's means; fields outside ``params`` are held at these values), ``std_scale`` times SPACE's std."""
    names = list(params or SPACE)
    fixed = {k: v for k, v in (start or {}).items() if k not in names}
    rng = np.random.default_rng(seed)
    seeds = seed_range("train", episodes)
    mu = np.array([(start or {}).get(k, SPACE[k].mean) for k in names])
    sd = sd0 = std_scale * np.array([SPACE[k].std for k in names])
    lo, hi = (np.array([getattr(SPACE[k], e) for k in names]) for e in ("lo", "hi"))
    flown, t0 = [], time.perf_counter()

    def fly(x: np.ndarray) -> float:
        theta = {**fixed, **{k: float(v) for k, v in zip(names, x, strict=True)}}
        if theta.get("v_fast", 1) < theta.get("v_slow", 0):
            theta["v_fast"] = theta["v_slow"]
        s, per = score(theta, seeds, ids)
        flown.append({"theta": theta, "score": s, "per_id": per})
        return s

    start_score = fly(mu)
    log(f"start {start_score:.4f}")
    for g in range(generations):
        cands = np.clip(mu + sd * rng.standard_normal((population, len(mu))), lo, hi)
        scores = np.array([fly(x) for x in cands])
        order = np.argsort(-scores)
        elite = cands[order[:elites]]
        mu, sd = elite.mean(axis=0), np.hypot(elite.std(axis=0), noise * sd0) + 1e-3 * (hi - lo)
        if checkpoint is not None:
            checkpoint(flown)
        log(f"generation {g}: best {scores[order[0]]:.4f}, mean {scores.mean():.4f}, "
            f"{time.perf_counter() - t0:.0f} s")  # fmt: skip
    mean_theta = {k: float(v) for k, v in zip(names, mu, strict=True)}
    fly(mu)
    flown[-1]["final_mean"] = True
    base = {e: float(detectable_episodes(racetrack, e, seeds)["detectable"].mean()) for e in ids}
    return {"train_seeds": [seeds[0], seeds[-1]], "episodes": episodes, "params": names, "ids": list(ids),
            "options": {"population": population, "elites": elites, "generations": generations, "noise": noise,
                        "seed": seed},
            "racetrack_train": base, "final_mean": mean_theta, "flown": flown,
            "wall_time_s": time.perf_counter() - t0}  # fmt: skip


_RACETRACK: dict = {}


def evaluate(params: dict, split: str = "validation", episodes: int = 100) -> dict:
    """``WeavePlanner(**params)`` against ``privileged_racetrack`` on the first ``episodes`` seeds of ``split``
    of both ids: paired difference, crashes, per-speed-bin means (beside :func:`baselines.ceiling_bound.bin_bounds`)."""

    seeds = seed_range(split, episodes)
    out = {"split": split, "seeds": [seeds[0], seeds[-1]], "params": params}
    for env_id in IDS:
        w = detectable_episodes(weave(**params), env_id, seeds, geometry=True)
        key = (env_id, seeds[0], len(seeds))
        if key not in _RACETRACK:  # the reference is flown once per episode set
            _RACETRACK[key] = detectable_episodes(racetrack, env_id, seeds)
        r = _RACETRACK[key]
        bound = episode_bound(w["speed"], w["range0"])
        edge = episode_bound(w["speed"], w["range0"], corner=False)
        out[env_id] = {
            "weave": float(w["detectable"].mean()), "racetrack": float(r["detectable"].mean()),
            "paired": paired(w["detectable"], r["detectable"]),
            "crashes": int(w["left_band"].sum()), "racetrack_crashes": int(r["left_band"].sum()),
            "weave_in_view_any_range": float(w["in_view"].mean()),
            "bins": [{**b, "racetrack": rb["mean"], "corner_bound": cb["mean"], "edge_bound": eb["mean"]}
                     for b, rb, cb, eb in zip(speed_bins(w["speed"], w["detectable"]),
                                              speed_bins(w["speed"], r["detectable"]),
                                              speed_bins(w["speed"], bound), speed_bins(w["speed"], edge),
                                              strict=True)],
        }  # fmt: skip
    return out


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.search.weave_search", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("search", help="CEM on train seeds")
    s.add_argument("--out", required=True)
    s.add_argument("--episodes", type=int, default=40)
    s.add_argument("--population", type=int, default=12)
    s.add_argument("--elites", type=int, default=4)
    s.add_argument("--generations", type=int, default=5)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--params", nargs="*", default=list(SPACE))
    s.add_argument("--ids", nargs="+", default=list(IDS))
    s.add_argument("--start", default="", help="JSON of the initial mean (e.g. a validated candidate's params)")
    s.add_argument("--std-scale", type=float, default=1.0)
    v = sub.add_parser("validate", help="the best candidates of a search on validation seeds")
    v.add_argument("--result", required=True, nargs="+")
    v.add_argument("--top", type=int, default=4)
    v.add_argument("--episodes", type=int, default=100)
    v.add_argument("--out", default="")
    c = sub.add_parser("compare", help="the WeavePlanner defaults vs privileged_racetrack")
    c.add_argument("--split", default="validation", choices=["train", "validation"])
    c.add_argument("--episodes", type=int, default=100)
    c.add_argument("--out", default="")
    a = ap.parse_args(argv)
    for path in [getattr(a, "out", "")]:
        if path and os.path.exists(path):
            raise SystemExit(f"{path} exists: refused")
    if a.cmd == "search":

        def checkpoint(flown: list[dict]) -> None:  # the candidates so far (a search cut short can still be validated)
            with open(a.out + ".partial", "w") as f:
                json.dump({"flown": flown}, f)

        start = json.loads(a.start) if a.start else None
        res = cem(a.episodes, a.population, a.elites, a.generations, seed=a.seed, params=a.params,
                  checkpoint=checkpoint, ids=a.ids, start=start, std_scale=a.std_scale)  # fmt: skip
        res["command"] = "python -m agents.search.weave_search " + " ".join(sys.argv[1:] if argv is None else argv)
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
        return 0
    if a.cmd == "validate":
        cands = []
        for path in a.result:
            with open(path) as f:
                res = json.load(f)
            cands += sorted(res["flown"], key=lambda r: -r["score"])[: a.top]
        results = []
        for c_ in cands:
            ev = evaluate(c_["theta"], "validation", a.episodes)
            ev["train_score"] = c_["score"]
            ev["score"] = float(np.mean([ev[e]["weave"] - ev[e]["crashes"] / a.episodes for e in IDS]))
            results.append(ev)
            diffs = " ".join(f"{e}: {ev[e]['paired']['diff']:+.4f} crashes {ev[e]['crashes']}" for e in IDS)
            print(f"train {c_['score']:.4f} validation {ev['score']:.4f} {diffs}")
        if a.out:
            with open(a.out, "w") as f:
                json.dump(results, f, indent=1)
        return 0

    ev = evaluate({}, a.split, a.episodes)
    ev["params"] = {k: getattr(WeaveParams(), k) for k in SPACE}
    print(json.dumps(ev, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(ev, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
