"""The benchmark's progress: an ETA weighted by episode length, one line per job through a pipe.

The work of a benchmark is counted in frames stepped, not in episodes: a pursuit episode can end
after a few seconds, a persistent one always runs its 300 s (6,000 frames), so counting episodes
makes the ETA of a run that starts with pursuit jobs 2-4x too short. A frame here is one row of
an env batch stepped once (the vector env steps every row of a batch until its longest episode
ends, so a batch of ``n`` costs ``n`` frames per step; the single-env backend steps only the
running rows).

The expected frames of a job (one policy on one env id) that has not finished are its episodes x
the frames per episode measured on the finished jobs of the same env id, or, before any finished,
the env's frame limit (``config.frame_steps``: the time limit x the frame rate); a finished job
counts the frames it took. The ETA is the expected frames still to run at the rate measured so
far (frames done / elapsed time): :meth:`BenchmarkProgress.eta_s`.

On a terminal the progress is a tqdm bar in frames (its total the expected frames, its rate the
average since the start, so its ETA is this one); otherwise (a pipe, a log file) one line per
finished job.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from typing import TextIO

from tqdm.auto import tqdm


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class BenchmarkProgress:
    """Progress of the ``(env_id, label)`` jobs of a benchmark, ``episodes`` episodes each.

    ``frame_limits``: ``{env_id: frames of a full episode}``; ``stream``: where it writes (default
    ``sys.stderr``); ``tty``: a bar (True) or one line per job (False; default: whether ``stream``
    is a terminal); ``clock``: seconds (tests give their own).
    """

    def __init__(
        self,
        jobs: Sequence[tuple[str, str]],
        episodes: int,
        frame_limits: dict[str, int],
        stream: TextIO | None = None,
        tty: bool | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.jobs = [tuple(j) for j in jobs]
        self.episodes = int(episodes)
        self.frame_limits = dict(frame_limits)
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.clock = clock
        self.t0 = clock()
        self.frames = [0] * len(self.jobs)  # frames stepped per job
        self.done_episodes = [0] * len(self.jobs)
        self.finished = [False] * len(self.jobs)
        self.started: list[float | None] = [None] * len(self.jobs)  # set by start() (in-process jobs)
        self.bar: tqdm | None = None
        if self.tty:
            # smoothing 0: the rate is the average since the start, so the bar's ETA is eta_s()
            self.bar = tqdm(
                total=self.expected_total(), desc="frames", unit="fr", unit_scale=True, smoothing=0, file=self.stream
            )

    # ------------------------------------------------------------------ the estimate
    def frames_per_episode(self, env_id: str) -> float:
        """Frames per episode measured on the finished jobs of ``env_id``; its frame limit before any."""
        done = [i for i, (e, _) in enumerate(self.jobs) if e == env_id and self.finished[i] and self.done_episodes[i]]
        if not done:
            return float(self.frame_limits[env_id])
        return sum(self.frames[i] for i in done) / sum(self.done_episodes[i] for i in done)

    def expected_frames(self, i: int) -> float:
        """Job ``i``'s frames: what it took if finished, otherwise at least its episodes x the estimate."""
        if self.finished[i]:
            return float(self.frames[i])
        return max(float(self.frames[i]), self.episodes * self.frames_per_episode(self.jobs[i][0]))

    def expected_total(self) -> int:
        return int(round(sum(self.expected_frames(i) for i in range(len(self.jobs)))))

    def eta_s(self) -> float | None:
        """Seconds left: the expected frames still to run / the frames per second so far (None before any)."""
        done = sum(self.frames)
        elapsed = self.clock() - self.t0
        if done <= 0 or elapsed <= 0:
            return None
        return max(self.expected_total() - done, 0) / (done / elapsed)

    # ------------------------------------------------------------------ events
    def start(self, i: int) -> None:
        """Job ``i`` starts (the bar names it)."""
        self.started[i] = self.clock()
        if self.bar is not None:
            self.bar.set_postfix_str(f"{self.jobs[i][0]} {self.jobs[i][1]}", refresh=False)

    def advance(self, i: int, frames: int, episodes: int = 0) -> None:
        """Job ``i`` stepped ``frames`` more frames and finished ``episodes`` more episodes."""
        self.frames[i] += int(frames)
        self.done_episodes[i] += int(episodes)
        if self.bar is not None and frames:
            self.bar.update(int(frames))

    def finish(self, i: int) -> None:
        """Job ``i`` is done: the estimates of its env id's other jobs are updated; through a pipe, one line."""
        self.finished[i] = True
        if self.bar is not None:
            self.bar.total = max(self.expected_total(), self.bar.n)
            self.bar.refresh()
            return
        k = sum(self.finished)
        eta = self.eta_s()
        env_id, label = self.jobs[i]
        left = f"about {_clock(eta)} left" if eta is not None and k < len(self.jobs) else "done"
        started = self.started[i]
        took = "" if started is None else f" in {self.clock() - started:.1f} s"
        print(
            f"[{k}/{len(self.jobs)}] {env_id} {label}: {self.done_episodes[i]} episodes{took} "
            f"({_clock(self.clock() - self.t0)} elapsed, {left})",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
