"""Policy search for the supervised law's parameters (:mod:`agents.files.tuned_law`): the cross-entropy method.

    python -m agents.search.policysearch --env-id UAVTrack-Persistent-Maneuver-v0 --out search-maneuver.json

``theta`` is a vector of named parameters of :class:`~baselines.supervised_clock.SupervisedGLSlidingClock`
(:data:`SPACE`: the turn-back rule's ``a``, ``b``, the deviated pursuit's ``eta_ref_deg``,
``xi_ref_deg``, and supervisor parameters; ``--params`` picks which, the rest keep their defaults).
The cross-entropy method (CEM; Rubinstein 1999, for control e.g. Szita & Lorincz 2006) keeps a
Gaussian over ``theta``; each generation samples ``population`` candidates (clipped into each
parameter's range), flies each on
the same training episodes (seeds ``seed_base`` ..., below the held-out ones) through the
benchmark's own episode loop, and refits the Gaussian to the ``elites`` best by the mean fraction
of the horizon in view. The search's own randomness is seeded (``seed``), and
the episodes are the harness's identical seeded episodes, so a run is reproducible. The result
(the best candidate ever flown, so its training score is optimistic; the history) is written to
``--out`` (refused if it exists) in the format of ``agents/pretrained/tuned_law.json``
(:func:`record`): ``agents.files.tuned_law.load_theta(env_id, <file>)`` reads it.
"""

from __future__ import annotations

import os
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from baselines.supervised_clock import SupervisedGLSlidingClock

from ..cli import parse_options, run_main
from ..files.safeio import write_json
from ..files.tuned_law import SPACE, policy_kwargs
from ..harness.episodes import env_config, run_episodes
from ..harness.metrics import SCORE, is_persistent
from ..harness.splits import SPLITS, split_of


@dataclass
class SearchOptions:
    """Options of ``python -m agents.search.policysearch`` (every field a flag, its help in ``metadata``)."""

    env_id: str = field(default="UAVTrack-Persistent-Maneuver-v0", metadata={"help": "a persistent id"})
    out: str = field(default="", metadata={"help": "the result file (required; JSON, refused if it exists)"})
    episodes: int = field(default=48, metadata={"help": "training episodes per candidate (seeds seed_base ...)"})
    seed_base: int = field(default=0, metadata={"help": "seed of the first training episode"})
    population: int = field(default=16, metadata={"help": "candidates per generation"})
    elites: int = field(default=5, metadata={"help": "best candidates the Gaussian is refitted to"})
    generations: int = field(default=8, metadata={"help": "generations"})
    params: list[str] = field(
        default_factory=lambda: list(SPACE), metadata={"help": f"searched parameters, of {list(SPACE)}"}
    )
    mean: list[float] = field(default_factory=list, metadata={"help": "initial mean per parameter (default: SPACE's)"})
    std: list[float] = field(default_factory=list, metadata={"help": "initial std per parameter (default: SPACE's)"})
    noise: float = field(
        default=0.1, metadata={"help": "added spread per generation, a fraction of the initial std (noisy CEM)"}
    )
    seed: int = field(default=0, metadata={"help": "seed of the search's sampling"})

    def initial(self) -> tuple[np.ndarray, np.ndarray]:
        """The initial (mean, std) over :attr:`params`."""
        mean = self.mean or [SPACE[k].mean for k in self.params]
        std = self.std or [SPACE[k].std for k in self.params]
        return np.array(mean, float), np.array(std, float)

    def validate(self) -> None:
        if not self.out:
            raise ValueError("out is required: the result file")
        _refuse_existing(self.out)
        if not os.path.isdir(os.path.dirname(os.path.abspath(self.out))):
            raise ValueError(f"out = {self.out}: its folder does not exist (create it first)")
        if not is_persistent(env_config(self.env_id, {})):
            raise ValueError(f"env_id = {self.env_id} is not a persistent id (the metric is the horizon in view)")
        if self.episodes < 2 or self.population < 2 or not 1 <= self.elites < self.population or self.generations < 1:
            raise ValueError("episodes >= 2, population >= 2, 1 <= elites < population and generations >= 1 required")
        if (
            self.seed_base < 0
            or split_of(self.seed_base) != "train"
            or split_of(self.seed_base + self.episodes - 1) != "train"
        ):
            raise ValueError(
                f"seed_base + [0, episodes) must lie in the train seeds {SPLITS['train']} (agents.harness.splits)"
            )
        bad = [k for k in self.params if k not in SPACE]
        if bad or not self.params or len(set(self.params)) != len(self.params):
            raise ValueError(f"params = {self.params}: distinct names of {list(SPACE)} required")
        for name in ("mean", "std"):
            v = getattr(self, name)
            if v and len(v) != len(self.params):
                raise ValueError(f"{name} has {len(v)} values for {len(self.params)} params")
        mean, std = self.initial()
        if min(std) <= 0:
            raise ValueError(f"std = {std.tolist()} must be > 0")
        if self.noise < 0:
            raise ValueError(f"noise = {self.noise} must be >= 0")
        for k, m in zip(self.params, mean, strict=True):
            if not SPACE[k].lo <= m <= SPACE[k].hi:
                raise ValueError(f"mean of {k} = {m} outside its range [{SPACE[k].lo}, {SPACE[k].hi}]")


def _refuse_existing(out: str) -> None:
    if os.path.exists(out):
        raise ValueError(f"out = {out} exists: refused (earlier results would be lost)")


def evaluate_theta(env_id: str, seeds: list[int], theta: dict, env_kwargs: dict | None = None) -> np.ndarray:
    """The score (fraction of the horizon detectable) of each episode ``seeds`` under :class:`SupervisedGLSlidingClock`
    with ``theta`` (names of :data:`SPACE`; ``{"a": -inf}``: the plain ``supervised_gl_sliding``)."""
    kw = policy_kwargs(theta)
    rows, _ = run_episodes(
        lambda env: SupervisedGLSlidingClock(env, **kw), env_id, seeds, batch=len(seeds), env_kwargs=env_kwargs or {}
    )
    return np.array([r[SCORE["persistent"]] for r in rows])


def search(opts: SearchOptions, env_kwargs: dict | None = None) -> dict:
    """Run the CEM of ``opts``; return ``{"theta", "train_frac", "baseline_train_frac", "start_train_frac",
    "history", ...}`` (``baseline``: ``supervised_gl_sliding``; ``start``: the initial mean)."""
    rng = np.random.default_rng(opts.seed)
    seeds = list(range(opts.seed_base, opts.seed_base + opts.episodes))
    mu, sd = opts.initial()
    sd0 = sd.copy()
    lo, hi = (np.array([getattr(SPACE[k], e) for k in opts.params]) for e in ("lo", "hi"))

    def score(x: np.ndarray) -> float:
        return float(evaluate_theta(opts.env_id, seeds, dict(zip(opts.params, x, strict=True)), env_kwargs).mean())

    t0 = time.perf_counter()
    base = float(evaluate_theta(opts.env_id, seeds, {"a": -np.inf}, env_kwargs).mean())
    start = score(mu)
    best, history = (mu.copy(), start), []
    for g in range(opts.generations):
        cands = np.clip(mu + sd * rng.standard_normal((opts.population, len(mu))), lo, hi)
        scores = np.array([score(x) for x in cands])
        order = np.argsort(-scores)
        elite = cands[order[: opts.elites]]
        # the refit, plus noise (Szita & Lorincz 2006: keeps the Gaussian from collapsing early)
        mu, sd = elite.mean(axis=0), np.hypot(elite.std(axis=0), opts.noise * sd0) + 1e-3 * (hi - lo)
        if scores[order[0]] > best[1]:
            best = (cands[order[0]].copy(), float(scores[order[0]]))
        history.append({"generation": g, "candidates": cands.tolist(), "scores": scores.tolist(),
                        "mean": mu.tolist(), "std": sd.tolist()})  # fmt: skip
    return {
        "env_id": opts.env_id,
        "theta": {k: float(v) for k, v in zip(opts.params, best[0], strict=True)},
        "train_frac": best[1],
        "baseline_train_frac": base,
        "start_train_frac": start,
        "train_seeds": [seeds[0], seeds[-1]],
        "evaluations": opts.generations * opts.population + 2,
        "wall_time_s": time.perf_counter() - t0,
        "options": asdict(opts),
        "history": history,
    }


def record(result: dict, argv: list[str]) -> dict:
    """``{env_id: entry}``, the format of ``agents/pretrained/tuned_law.json``: ``result`` without its env id and
    options, plus ``command`` (how it was made) and ``search`` (the options but the id and the file), so
    ``agents.files.tuned_law.load_theta(env_id, <file>)`` reads a search's own output."""
    entry = {k: v for k, v in result.items() if k not in ("env_id", "options")}
    entry["command"] = "python -m agents.search.policysearch " + shlex.join(argv)
    entry["search"] = {k: v for k, v in result["options"].items() if k not in ("env_id", "out")}
    return {result["env_id"]: entry}


def main(argv: Sequence[str] | None = None) -> int:
    prog = "python -m agents.search.policysearch"
    argv = sys.argv[1:] if argv is None else list(argv)
    opts = parse_options(SearchOptions, "CEM policy search for the supervised law's parameters.", argv, prog)

    def run() -> int:
        opts.validate()
        result = search(opts)
        _refuse_existing(opts.out)  # it may have appeared while the search ran
        write_json(opts.out, record(result, argv))  # atomic
        theta = ", ".join(f"{k} = {v:.3g}" for k, v in result["theta"].items())
        frac, base, start = result["train_frac"], result["baseline_train_frac"], result["start_train_frac"]
        print(f"{opts.env_id}: {theta}: training frac {frac:.4f} (supervised_gl_sliding {base:.4f}, the initial "
              f"mean {start:.4f}), {result['wall_time_s']:.0f} s -> {opts.out}")  # fmt: skip
        return 0

    return run_main(prog, run)


if __name__ == "__main__":
    sys.exit(main())
