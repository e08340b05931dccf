"""The benchmark's progress: the ETA weighs the jobs by their frames; through a pipe, one line per job."""

from __future__ import annotations

import io

import pytest

from agents.harness.progress import BenchmarkProgress

LIMITS = {"UAVTrack-v0": 2400, "UAVTrack-Persistent-v1": 6000}


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_eta_weighs_the_jobs_by_their_frames_not_their_episodes():
    """A pursuit job done in 10 s, a persistent one (2.5x the frames per episode) to go: 25 s left, not 10."""
    clock, out = Clock(), io.StringIO()
    p = BenchmarkProgress([("UAVTrack-v0", "a"), ("UAVTrack-Persistent-v1", "b")], 10, LIMITS, out, False, clock)
    assert p.eta_s() is None  # nothing measured yet
    p.start(0)
    clock.t = 10.0
    p.advance(0, 24_000, 10)  # 10 episodes that ran to the time limit, 2,400 frames/s
    p.finish(0)
    assert p.eta_s() == pytest.approx(60_000 / 2_400)  # the persistent job's 10 x 6,000 frames at that rate
    assert "about 0:25 left" in out.getvalue()


def test_the_frames_per_episode_are_measured_on_the_finished_jobs_of_the_same_id():
    """Short pursuit episodes (500 frames, not the 2,400 of the limit) make the next job on that id shorter."""
    clock = Clock()
    jobs = [("UAVTrack-v0", "a"), ("UAVTrack-v0", "b"), ("UAVTrack-Persistent-v1", "c")]
    p = BenchmarkProgress(jobs, 10, LIMITS, io.StringIO(), False, clock)
    assert p.expected_total() == 2 * 24_000 + 60_000  # before any measurement: the frame limits
    clock.t = 5.0
    p.advance(0, 5_000, 10)
    assert p.expected_frames(1) == 24_000  # an unfinished job measures nothing yet (its first episodes are short)
    p.finish(0)
    assert p.frames_per_episode("UAVTrack-v0") == 500 and p.expected_frames(1) == 5_000
    assert p.frames_per_episode("UAVTrack-Persistent-v1") == 6_000  # the other id keeps its limit
    assert p.eta_s() == pytest.approx((5_000 + 60_000) / 1_000)
    p.advance(1, 7_000, 4)  # a job past its estimate counts what it ran
    assert p.expected_frames(1) == 7_000


def test_through_a_pipe_the_benchmark_prints_one_line_per_job(capsys, tmp_path):
    from agents.commands import evaluate_main

    argv = ["--policies", "gl_range", "gl_sliding", "--env-ids", "UAVTrack-v0", "UAVTrack-Persistent-v1"]
    argv += ["--episodes", "3", "--batch", "2", "--env-kwargs", '{"time_limit_s": 2}', "--no-plots"]
    argv += ["--n-boot", "20", "--n-perm", "20", "--out", str(tmp_path / "o")]
    assert evaluate_main(argv) == 0
    lines = capsys.readouterr().err.splitlines()  # splitlines also splits a bar's carriage returns
    assert len(lines) == 4, lines  # 2 policies x 2 ids
    assert lines[0].startswith("[1/4] UAVTrack-v0 gl_range: 3 episodes in ") and lines[-1].endswith(", done)")


def test_on_a_terminal_the_bar_counts_frames_and_its_total_follows_the_estimate():
    out = io.StringIO()
    p = BenchmarkProgress([("UAVTrack-v0", "a"), ("UAVTrack-v0", "b")], 10, LIMITS, out, True, Clock())
    assert p.bar.total == 48_000 and p.bar.smoothing == 0  # the average rate: the bar's ETA is eta_s()
    p.start(0)
    p.advance(0, 5_000, 10)
    p.finish(0)
    assert (p.bar.n, p.bar.total) == (5_000, 10_000)
    p.close()
    assert "UAVTrack-v0 a" in out.getvalue()
