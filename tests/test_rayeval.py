"""Distributed evaluation (``evaluate.py --ray-address``): Ray tasks give the local run's numbers.

Ray runs in local mode (``--ray-address local``, 2 CPUs). CI installs the ``ray`` extra, so these
run there; without it they are skipped, except the one that proves the missing-extra message.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from agents.harness.benchmark import BenchmarkOptions, run_benchmark

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV_ID = "UAVTrack-Persistent-v0"
NEEDS_RAY = 'needs the ray extra: pip install -e ".[ray]"'


@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray", reason=NEEDS_RAY)
    yield ray
    ray.shutdown()


def _opts(out, **kw):
    base = dict(
        env_ids=[ENV_ID], episodes=6, batch=2, plots=False, progress_bar=False, n_boot=200, n_perm=200, out=str(out),
        env_kwargs={"time_limit_s": 60.0},  # a fifth of the horizon: the same code, a shorter test
    )  # fmt: skip
    return BenchmarkOptions(**{**base, **kw})


def test_distributed_evaluation_equals_local(ray_local, tmp_path):
    """Same seeds -> the same per-episode metrics, pixel-error series and trajectories, bitwise (NaN = NaN)."""
    policies = ["gl_sliding", "supervised_gl_sliding", "privileged_racetrack"]
    local = run_benchmark(_opts(tmp_path / "local", policies=policies, traj_episode=3))
    dist = run_benchmark(_opts(tmp_path / "ray", policies=policies, traj_episode=3, ray_address="local", ray_cpus=2))
    assert set(dist["episodes"][ENV_ID]) == set(policies)
    for p in policies:
        a, b = local["episodes"][ENV_ID][p], dist["episodes"][ENV_ID][p]
        assert [r["episode"] for r in b] == list(range(6)) and [r["seed"] for r in b] == [r["seed"] for r in a]
        np.testing.assert_equal(b, a)  # every metric of every episode, NaNs in the same places
        sa, sb = local["series"][ENV_ID][p], dist["series"][ENV_ID][p]
        np.testing.assert_equal(sb["pixel_err"], sa["pixel_err"])
        assert set(sb["traj"]) == {3}  # the plotted episode lives in the second chunk: its index survived
        np.testing.assert_array_equal(sb["traj"][3]["uav"], sa["traj"][3]["uav"])
    # the episodes differ from each other (a broken chunking that repeated one chunk would still be "equal" runs)
    fracs = [r["frac_horizon_in_view"] for r in dist["episodes"][ENV_ID]["supervised_gl_sliding"]]
    assert len(set(fracs)) > 1
    assert local["table"] == dist["table"]


def test_chunks_run_on_two_ray_workers(ray_local, tmp_path):
    """The chunks are Ray tasks in worker processes (not this one), spread over both CPUs."""
    log = tmp_path / "pids"
    log.mkdir()

    class PidPolicy:  # defined here: Ray serializes it by value to the workers
        def __init__(self, folder):
            self.folder, self.started = str(folder), False

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            import time

            if not self.started:  # once per chunk: note the process, and hold the CPU a moment
                self.started = True
                open(os.path.join(self.folder, f"{os.getpid()}-{time.monotonic_ns()}"), "w").close()
                time.sleep(1.0)
            n = np.asarray(observation).reshape(-1, 11).shape[0]
            return np.tile([0.2, 0.0], (n, 1)), state

    policy = PidPolicy(log)
    opts = _opts(tmp_path / "ray", episodes=4, batch=1, ray_address="local", ray_cpus=2)
    from agents.harness.rayeval import run_jobs_on_ray

    results = run_jobs_on_ray([(ENV_ID, "pid", policy)], list(range(1_000_000, 1_000_004)), opts)
    rows, _ = results[(ENV_ID, "pid")]
    assert [r["episode"] for r in rows] == [0, 1, 2, 3]
    pids = {name.split("-")[0] for name in os.listdir(log)}
    assert len(os.listdir(log)) == 4  # one policy copy per chunk
    assert str(os.getpid()) not in pids and len(pids) >= 2


def test_ray_options_are_checked():
    # checked before Ray is imported: runs without the extra too
    with pytest.raises(ValueError, match="workers = 2 and ray_address"):
        BenchmarkOptions(policies=["gl_range"], env_ids=[ENV_ID], ray_address="local", workers=2).validate()


def test_ray_cpus_is_checked_once_ray_is_there():
    pytest.importorskip("ray", reason=NEEDS_RAY)  # validate() imports Ray before it looks at ray_cpus
    with pytest.raises(ValueError, match="ray_cpus = 2: .*only with ray_address local"):
        BenchmarkOptions(policies=["gl_range"], env_ids=[ENV_ID], ray_address="auto", ray_cpus=2).validate()


def test_without_ray_the_flag_says_how_to_install(tmp_path):
    """Ray blocked from import: one line naming the extra's install command, exit 2, no folder left."""
    out = tmp_path / "out"
    script = textwrap.dedent(
        f"""
        import sys
        sys.modules["ray"] = None  # import ray -> ImportError, as without the extra
        from agents.commands import evaluate_main
        sys.exit(evaluate_main(["--policies", "gl_range", "--env-ids", "{ENV_ID}", "--episodes", "1",
                                "--ray-address", "local", "--out", {str(out)!r}], prog="evaluate.py"))
        """
    )
    r = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("evaluate.py: error:"), r.stderr
    assert 'pip install -e ".[ray]"' in lines[0] and "--ray-address" in lines[0]
    assert not out.exists()
