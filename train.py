"""Train a learned agent (PPO) on a uavtrack env, then benchmark it against the baselines.

    python train.py                                   # PPO on UAVTrack-v0, default budget (< 15 min on 2 cores)
    python train.py --env-id UAVTrack-Maneuver-v0 --timesteps 1000000 --seed 1
    python train.py --resume runs/<run>/checkpoints/step_000200000 --timesteps 600000   # continues <run>

The same program as the installed console script ``uavtrack-train`` (:func:`agents.commands.train_main`).
Options: see ``python train.py --help`` (the dataclass :class:`agents.training.options.TrainOptions`).
A non-empty ``--out`` is refused unless resuming into it or with ``--overwrite``; a run
folder is locked while training. Ctrl-C saves ``<run>/interrupted``, prints the command
that resumes it and exits with status 130. Bad input prints one line and exits with 2.
torch runs on ``$UAVTRACK_TORCH_THREADS`` threads (default 1), this script's choice
(:func:`agents.cli.set_torch_threads`); the library's ``train()`` leaves the count alone.
"""

from __future__ import annotations

import sys


def main(argv=None) -> int:
    from agents.commands import train_main

    return train_main(argv, prog="train.py")


if __name__ == "__main__":
    sys.exit(main())
