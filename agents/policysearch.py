"""Policy search for the turn-back rule (:mod:`agents.turnback`): the cross-entropy method on the metric.

    python -m agents.policysearch --env-id UAVTrack-Persistent-Maneuver-v0 --out runs/turnback-maneuver.json

The cross-entropy method (CEM; Rubinstein 1999, for control e.g. Szita & Lorincz 2006) keeps a
Gaussian over ``theta = (a, b)``; each generation samples ``population`` candidates, flies each on
the same training episodes (seeds ``seed_base`` ..., below the held-out ones) through the
benchmark's own episode loop, and refits the Gaussian to the ``elites`` best by the mean fraction
of the horizon in view (``b`` is kept >= 0). The search's own randomness is seeded (``seed``), and
the episodes are the harness's identical seeded episodes, so a run is reproducible. The result
(the best candidate ever flown, the history) is written to ``--out`` (refused if it exists).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from .episodes import HELDOUT_SEED_BASE


@dataclass
class SearchOptions:
    """Options of ``python -m agents.policysearch`` (every field a flag, its help in ``metadata``)."""

    env_id: str = field(default="UAVTrack-Persistent-Maneuver-v0", metadata={"help": "a persistent id"})
    out: str = field(default="", metadata={"help": "the result file (JSON; refused if it exists)"})
    episodes: int = field(default=48, metadata={"help": "training episodes per candidate (seeds seed_base ...)"})
    seed_base: int = field(default=0, metadata={"help": "seed of the first training episode"})
    population: int = field(default=8, metadata={"help": "candidates per generation"})
    elites: int = field(default=3, metadata={"help": "best candidates the Gaussian is refitted to"})
    generations: int = field(default=5, metadata={"help": "generations"})
    mean: list[float] = field(default_factory=lambda: [10.0, 1.0], metadata={"help": "initial mean of (a, b)"})
    std: list[float] = field(default_factory=lambda: [20.0, 0.5], metadata={"help": "initial std of (a, b)"})
    seed: int = field(default=0, metadata={"help": "seed of the search's sampling"})

    def validate(self):
        if not self.out:
            raise ValueError("out is required: the result file")
        if os.path.exists(self.out):
            raise ValueError(f"out = {self.out} exists: refused (earlier results would be lost)")
        if self.episodes < 2 or self.population < 2 or not 1 <= self.elites < self.population or self.generations < 1:
            raise ValueError("episodes >= 2, population >= 2, 1 <= elites < population and generations >= 1 required")
        if self.seed_base + self.episodes > HELDOUT_SEED_BASE:
            raise ValueError(f"seed_base + episodes must stay below the held-out seeds ({HELDOUT_SEED_BASE})")
        if len(self.mean) != 2 or len(self.std) != 2 or min(self.std) <= 0:
            raise ValueError("mean and std are (a, b) pairs, std > 0")


def evaluate_theta(env_id: str, seeds: list[int], a: float, b: float, env_kwargs: dict | None = None) -> np.ndarray:
    """The fraction of the horizon in view of each episode ``seeds`` under :class:`TurnBackPolicy` ``(a, b)``."""
    from .episodes import run_episodes
    from .turnback import TurnBackPolicy

    rows, _ = run_episodes(
        lambda env: TurnBackPolicy(env, a, b), env_id, seeds, batch=len(seeds), env_kwargs=env_kwargs or {}
    )
    return np.array([r["frac_horizon_in_view"] for r in rows])


def search(opts: SearchOptions, env_kwargs: dict | None = None) -> dict:
    """Run the CEM of ``opts``; return ``{"a", "b", "train_frac", "baseline_train_frac", "history", ...}``."""
    rng = np.random.default_rng(opts.seed)
    seeds = list(range(opts.seed_base, opts.seed_base + opts.episodes))
    mu, sd = np.array(opts.mean, float), np.array(opts.std, float)
    base = float(evaluate_theta(opts.env_id, seeds, -np.inf, 0.0, env_kwargs).mean())
    best, history, t0 = None, [], time.perf_counter()
    for g in range(opts.generations):
        cands = mu + sd * rng.standard_normal((opts.population, 2))
        cands[:, 1] = np.abs(cands[:, 1])  # b >= 0
        scores = np.array([evaluate_theta(opts.env_id, seeds, a, b, env_kwargs).mean() for a, b in cands])
        order = np.argsort(-scores)
        elite = cands[order[: opts.elites]]
        mu, sd = elite.mean(axis=0), np.maximum(elite.std(axis=0), 1e-3)
        for (a, b), s in zip(cands, scores, strict=True):
            if best is None or s > best[2]:
                best = (float(a), float(b), float(s))
        history.append({"generation": g, "candidates": cands.tolist(), "scores": scores.tolist(),
                        "mean": mu.tolist(), "std": sd.tolist()})  # fmt: skip
    return {
        "env_id": opts.env_id,
        "a": best[0],
        "b": best[1],
        "train_frac": best[2],
        "baseline_train_frac": base,
        "train_seeds": [seeds[0], seeds[-1]],
        "evaluations": opts.generations * opts.population + 1,
        "wall_time_s": time.perf_counter() - t0,
        "options": asdict(opts),
        "history": history,
    }


def main(argv=None) -> int:
    from .cli import parse_options, run_main

    prog = "python -m agents.policysearch"
    opts = parse_options(SearchOptions, "CEM policy search for the turn-back rule.", argv, prog)

    def run() -> int:
        opts.validate()
        result = search(opts)
        with open(opts.out, "x") as f:
            json.dump(result, f, indent=1)
        a, b, frac, base = result["a"], result["b"], result["train_frac"], result["baseline_train_frac"]
        print(f"{opts.env_id}: a = {a:.2f} s, b = {b:.3f}: training frac {frac:.4f} (supervised_gl_sliding "
              f"{base:.4f}), {result['wall_time_s']:.0f} s -> {opts.out}")  # fmt: skip
        return 0

    return run_main(prog, run)


if __name__ == "__main__":
    import sys

    sys.exit(main())
