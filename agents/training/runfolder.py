"""Run folders of :func:`agents.training.trainer.train`: locking, refusal of non-empty folders, Ctrl-C.

- :class:`RunLock`: an exclusive ``fcntl.flock`` on ``<run>/.train.lock`` for a run's lifetime
  (released on exit, by the kernel if the process dies; the file stays, removing it would race).
- :func:`check_out`: a non-empty ``out`` is refused unless resumed into or overwritten.
- run.json and the evaluations appear complete or not at all (:mod:`agents.files.safeio`'s atomic writes).
- :class:`StopRequest`: the first SIGINT asks training to stop at the next env step (so a checkpoint
  can be saved); a second raises KeyboardInterrupt.
- :func:`eval_history`, :func:`segment_of`: what a resumed run continues (its evaluations, its record).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import shutil
import signal
import sys
import threading
import zipfile
from collections.abc import Callable
from types import FrameType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cli import field_default
from ..files.safeio import inside

if TYPE_CHECKING:
    from .options import TrainOptions

try:
    import fcntl
except ImportError:  # not POSIX: runs are not locked
    fcntl = None  # type: ignore[assignment]  # (the module, or None here: every use checks first)

LOCK_FILE = ".train.lock"
"""The lock file in a run folder (held with ``fcntl.flock`` while a run trains into it)."""


class RunFolderError(ValueError):
    """A run folder that ``train`` refuses to write into (not empty, or in use)."""


class RunLock:
    """An exclusive, non-blocking ``flock`` on ``<run_dir>/.train.lock``, released by :meth:`release`
    (or by the kernel when the process ends). The file stays: removing it would race."""

    def __init__(self, run_dir: str) -> None:
        self.path = os.path.join(run_dir, LOCK_FILE)
        self.fd: int | None = None

    def acquire(self) -> None:
        """Take the lock, or raise :class:`RunFolderError` naming the folder and the holder's pid."""
        if fcntl is None:
            return
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise RunFolderError(
                f"{os.path.dirname(self.path)} is in use by another train.py (pid {holder}); wait for it to "
                "finish or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self.fd = fd

    def holder(self) -> str | None:
        """The pid of another process holding the lock, else None (tests without taking it or writing)."""
        if fcntl is None or not os.path.isfile(self.path):
            return None
        fd = os.open(self.path, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            return os.read(fd, 64).decode(errors="replace").strip() or "?"
        else:
            fcntl.flock(fd, fcntl.LOCK_UN)
            return None
        finally:
            os.close(fd)

    def release(self) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


def contents(run_dir: str) -> list[str]:
    """What ``run_dir`` holds besides the lock file ([] if it does not exist)."""
    if not os.path.isdir(run_dir):
        if os.path.exists(run_dir):
            raise RunFolderError(f"--out {run_dir} exists and is not a folder")
        return []
    return sorted(f for f in os.listdir(run_dir) if f != LOCK_FILE)


def check_out(run_dir: str, overwrite: bool, resume: str | None, into: bool, locked: bool = False) -> None:
    """RunFolderError unless ``run_dir`` may be written: not locked by another run (unless we hold
    the lock: ``locked``), and empty, resumed ``into``, or ``overwrite`` (which may not delete the
    checkpoint ``resume`` being resumed)."""
    held = contents(run_dir)
    pid = None if locked else RunLock(run_dir).holder()
    if pid is not None:
        raise RunFolderError(
            f"{run_dir} is in use by another train.py (pid {pid}); wait for it to finish or choose another --out"
        )
    if not held or into:
        return
    if overwrite:
        if resume and inside(resume, run_dir):
            raise RunFolderError(
                f"--overwrite would delete the checkpoint {resume} being resumed; resume into the run "
                "without --overwrite, or choose another --out"
            )
        return
    shown = ", ".join(held[:5]) + (", ..." if len(held) > 5 else "")
    raise RunFolderError(
        f"--out {run_dir} is not empty ({shown}); pass --resume <checkpoint of that run> to continue it, "
        "--overwrite to replace it, or choose another --out"
    )


def clear(run_dir: str) -> None:
    """Delete everything in ``run_dir`` but the lock file."""
    for name in contents(run_dir):
        p = os.path.join(run_dir, name)
        if os.path.isdir(p) and not os.path.islink(p):
            shutil.rmtree(p)
        else:
            os.remove(p)


def segment_of(record: dict) -> dict:
    """A run.json written before segments were recorded, as its one segment."""
    keys = ("started", "finished", "resumed_from", "start_timesteps", "total_timesteps", "wall_time_s", "fps")
    seg = {k: record[k] for k in keys if k in record}
    seg["end_timesteps"] = record.get("final_timesteps")
    seg["status"] = record.get("status", "finished" if "finished" in record else "unknown")
    return seg


EVAL_FILE = os.path.join("eval", "evaluations.npz")
"""The periodic evaluations of a run (SB3's EvalCallback format), relative to the run folder."""


def eval_history(run_dir: str, eval_episodes: int, upto: int | None = None) -> dict | None:
    """The evaluations of ``run_dir/eval/evaluations.npz`` (read without pickle) and their best
    mean, or None if there are none.

    ``upto`` (the timesteps of the checkpoint being resumed): evaluations after it belong to a
    segment that the resume discards (a run killed after its last checkpoint) and are dropped, so
    the continued history has one evaluation per timestep; ``dropped`` counts them.

    ValueError naming the file when it is unreadable (truncated, not a zip) or holds another number
    of episodes per evaluation than ``eval_episodes`` (SB3 could not append to it).
    """

    path = os.path.join(run_dir, EVAL_FILE)
    if not os.path.isfile(path):
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            hist = {k: z[k] for k in ("timesteps", "results", "ep_lengths")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"resume: cannot read the run's evaluations {path}: {type(e).__name__}: {e}") from None
    if hist["results"].ndim != 2 or len(hist["results"]) != len(hist["timesteps"]) != len(hist["ep_lengths"]):
        raise ValueError(f"resume: {path} is not an EvalCallback log")
    hist["dropped"] = 0
    if upto is not None:
        keep = hist["timesteps"] <= upto
        hist = {k: v[keep] for k, v in hist.items() if k != "dropped"} | {"dropped": int((~keep).sum())}
    if len(hist["timesteps"]) == 0:
        return {**hist, "best_mean_reward": -np.inf} if hist["dropped"] else None
    if eval_episodes > 0 and hist["results"].shape[1] != eval_episodes:
        raise ValueError(
            f"resume: {path} has {hist['results'].shape[1]} episodes per evaluation, --eval-episodes is "
            f"{eval_episodes}: use the same number (or another --out)"
        )
    hist["best_mean_reward"] = float(np.max(hist["results"].mean(axis=1)))
    return hist


def write_eval_history(run_dir: str, hist: dict) -> None:
    """Write ``hist`` (timesteps, results, ep_lengths) to the run's evaluation file atomically."""
    path = os.path.join(run_dir, EVAL_FILE)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = f"{path[:-4]}.tmp-{os.getpid()}.npz"
    np.savez(
        tmp,
        timesteps=np.asarray(hist["timesteps"]),
        results=np.asarray(hist["results"]),
        ep_lengths=np.asarray(hist["ep_lengths"]),
    )
    os.replace(tmp, path)


def resume_command(opts: TrainOptions, checkpoint: str, run_dir: str, script: str = "train.py") -> str:
    """The ``python train.py ...`` line that continues the run of ``opts`` (a TrainOptions) from
    ``checkpoint`` into ``run_dir``: every option that differs from its default, and the budget."""
    args = ["python", script]
    for f in dataclasses.fields(opts):
        if f.name in ("resume", "out", "overwrite"):
            continue
        v = getattr(opts, f.name)
        default = field_default(f, type(opts).__name__)
        if v == default and f.name not in ("env_id", "timesteps", "seed"):
            continue
        flag = "--" + f.name.replace("_", "-")
        if isinstance(v, bool):
            args.append(flag if v else "--no-" + f.name.replace("_", "-"))
        elif v is not None:
            args += [flag, json.dumps(v) if isinstance(v, dict) else str(v)]
    args += ["--resume", checkpoint, "--out", run_dir]
    return " ".join(shlex.quote(a) for a in args)


class StopRequest:
    """While entered (main thread only), SIGINT sets :attr:`requested` (training stops at the next
    env step and saves a checkpoint); a second SIGINT raises KeyboardInterrupt at once."""

    def __init__(self) -> None:
        self.requested = False
        self._old: Callable[[int, FrameType | None], Any] | int | None = None

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        print(
            "\ntrain.py: interrupted; saving a checkpoint at the next step (Ctrl-C again to stop at once)",
            file=sys.stderr,
            flush=True,
        )

    def __enter__(self) -> StopRequest:
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None
