"""The seed protocol: three disjoint, named seed ranges, so that a published number is a test result.

========== ======================= ==========================================================
split      seeds                   what it is for
========== ======================= ==========================================================
train      [0, 500,000)            tuning, policy search, training envs (``train.py --seed s``:
                                   envs ``s .. s + n_envs - 1``)
validation [500,000, 1,000,000)    model selection: checkpoint choice (``train.py``'s periodic
                                   evaluations, ``best/``), choosing among candidates, as often
                                   as you like
test       [2,000,000, 3,000,000)  the published tables (``python evaluate.py --split test``),
                                   run once per release; never used to choose anything
========== ======================= ==========================================================

``[1,000,000, 2,000,000)`` holds the v0 tables' held-out seeds (:data:`LEGACY_HELDOUT`): they were scored
more than once while choosing, so they are no test set any more; the pursuit ids' published rows were
measured there and stay reproducible with ``--seed-base 1000000``.

Episode ``i`` of a split is seed ``start + i`` (:func:`split_seeds`). Everything that chooses (the
harness's ``--select``, :mod:`agents.search.policysearch`, the training's evaluations) calls
:func:`check_selection`, which refuses test seeds.
"""

from __future__ import annotations

from collections.abc import Iterable

SPLITS = {"train": (0, 500_000), "validation": (500_000, 1_000_000), "test": (2_000_000, 3_000_000)}
"""Split name -> [start, stop) of its seeds."""
LEGACY_HELDOUT = (1_000_000, 2_000_000)
"""The v0 tables' held-out seeds (see the module docstring)."""
SELECTABLE = ("train", "validation")
"""The splits a choice may be made on."""


def split_of(seed: int) -> str | None:
    """The split holding ``seed`` (``"heldout_v0"`` for :data:`LEGACY_HELDOUT`, None outside every range)."""
    for name, (lo, hi) in SPLITS.items():
        if lo <= seed < hi:
            return name
    lo, hi = LEGACY_HELDOUT
    return "heldout_v0" if lo <= seed < hi else None


def split_seeds(split: str, n: int, offset: int = 0) -> list[int]:
    """Seeds ``offset .. offset + n - 1`` of ``split``; ValueError naming the split and its size."""
    if split not in SPLITS:
        raise ValueError(f"split = {split!r} must be one of {tuple(SPLITS)}")
    lo, hi = SPLITS[split]
    if n < 0 or offset < 0 or lo + offset + n > hi:
        raise ValueError(f"{n} episodes from offset {offset} do not fit the {split} split ({hi - lo} seeds)")
    return list(range(lo + offset, lo + offset + n))


def splits_of(seeds: Iterable[int]) -> set[str | None]:
    """The splits the seeds fall into."""
    return {split_of(int(s)) for s in seeds}


def check_selection(seeds: Iterable[int], who: str) -> None:
    """ValueError unless every seed lies in a selectable split (train or validation): ``who`` (e.g.
    ``"--select"``) chooses on these episodes, and a choice made on test seeds makes the test a
    validation."""
    bad = sorted(str(s) for s in splits_of(seeds) - set(SELECTABLE))
    if bad:
        raise ValueError(
            f"{who}: chooses on episodes of the {', '.join(bad)} seeds; choices are made on train or validation "
            f"seeds only ({', '.join(f'{k} {SPLITS[k]}' for k in SELECTABLE)}), then the chosen policy is scored "
            f"once on test"
        )
