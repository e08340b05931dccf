"""Benchmark policies on identical seeded episodes: baselines by name, saved agents by path, module:factory.

    python evaluate.py                                   # pretrained agents vs both baselines, 100 held-out episodes
    python evaluate.py --policies gl_range gl_sliding ppo=runs/<run>/best --env-ids UAVTrack-v0 --episodes 20
    python evaluate.py --policies gl_range mine=examples.custom_policy:ProportionalPolicy --env-ids UAVTrack-v0

The same program as the installed console script ``uavtrack-evaluate`` and ``python -m agents.harness.benchmark``
(:func:`agents.commands.evaluate_main`). Writes episodes.csv/json, summary.json, table.md and PNG plots
into --out (default runs/benchmark/<time>) and prints the table; ``--append-results results`` adds one
row per policy to ``results/<env_id>.csv``. Options: ``python evaluate.py --help``
(:class:`agents.harness.benchmark.BenchmarkOptions`). Agent folders load without unpickling anything
(:func:`agents.files.loading.load_agent`); a folder whose statistics are a pickle is refused. Bad input prints
one line and exits with status 2; Ctrl-C prints one line and exits with status 130, writing no results (they
are written once every episode ran). torch runs on ``$UAVTRACK_TORCH_THREADS`` threads (default 1, worker
processes too), this script's choice (:func:`agents.cli.set_torch_threads`).
"""

from __future__ import annotations

import sys

from agents.commands import check_inputs  # noqa: F401  (its old home)


def main(argv=None) -> int:
    from agents.commands import evaluate_main

    return evaluate_main(argv, prog="evaluate.py")


if __name__ == "__main__":
    sys.exit(main())
