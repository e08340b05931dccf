"""The benchmark harness: identical episodes across policies, reproducible metrics, statistics."""

from __future__ import annotations

import json
import math
import os

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401
from agents.harness.benchmark import BenchmarkOptions, run_benchmark
from agents.harness.episodes import END_REASONS, available_baselines, parse_spec, run_episodes, vector_backend_available
from agents.harness.stats import bootstrap_ci, paired, sign_flip_pvalue, summarize

SHORT = {"time_limit_s": 6.0}  # 120 frames per episode at most
BACKENDS = ["single"] + (["vector"] if vector_backend_available() else [])


class Weave:
    """A stand-in policy: a fixed roll/pitch-rate sequence (same for every batch entry)."""

    def __init__(self, amp=0.3):
        self.amp, self.k = amp, 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.atleast_2d(observation)
        if episode_start is not None and np.all(episode_start):
            self.k = 0
        self.k += 1
        a = np.array([self.amp * np.sin(0.05 * self.k), 0.02 * np.cos(0.03 * self.k)], dtype=np.float32)
        return np.tile(a, (obs.shape[0], 1)), state


def _strip(eps):
    return json.loads(json.dumps(eps, default=float).replace("NaN", "null"))


def test_harness_twice_gives_identical_metrics(tmp_path):
    def run(out, workers):
        opts = BenchmarkOptions(
            workers=workers,
            policies=["gl_range", "gl_sliding"],
            env_ids=["UAVTrack-v0"],
            episodes=4,
            batch=3,
            out=str(out),
            plots=False,
            progress_bar=False,
            n_boot=200,
            n_perm=200,
            env_kwargs=SHORT,
        )
        return run_benchmark(opts)

    a, b = run(tmp_path / "a", 1), run(tmp_path / "b", 2)  # also: results do not depend on the worker count
    assert _strip(a["episodes"]) == _strip(b["episodes"])
    eps = a["episodes"]["UAVTrack-v0"]["gl_range"]
    assert [e["seed"] for e in eps] == [500_000 + i for i in range(4)]  # the default split: validation
    assert all(math.isfinite(e["range_err_final"]) for e in eps)  # GL_range's diagnostics() give range_hat
    assert all(math.isnan(e["range_err_final"]) for e in a["episodes"]["UAVTrack-v0"]["gl_sliding"])
    for name in ("episodes.csv", "episodes.json", "summary.json", "table.md"):
        assert os.path.getsize(tmp_path / "a" / name) > 0
    assert len(json.loads((tmp_path / "a" / "episodes.json").read_text())) == 8
    assert "gl_range" in a["table"] and "gl_sliding" in a["table"]


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seeds_give_same_target_paths_for_different_policies(backend):
    seeds = [1_000_000 + i for i in range(3)]
    kw = dict(batch=3, env_kwargs=SHORT, backend=backend, traj_episodes=(0, 1, 2))
    _, s1 = run_episodes("gl_range", "UAVTrack-Maneuver-v0", seeds, **kw)
    _, s2 = run_episodes(Weave(), "UAVTrack-Maneuver-v0", seeds, **kw)
    _, s3 = run_episodes(Weave(), "UAVTrack-Maneuver-v0", [s + 10 for s in seeds], **kw)
    for i in range(3):
        t1, t2, t3 = s1["traj"][i]["target"], s2["traj"][i]["target"], s3["traj"][i]["target"]
        n = min(len(t1), len(t2))
        assert n > 10
        np.testing.assert_array_equal(t1[:n], t2[:n])  # same manoeuvres for both policies
        assert not np.allclose(s1["traj"][i]["uav"][:n], s2["traj"][i]["uav"][:n])  # different flights
        assert not np.allclose(t3[: min(n, len(t3))], t2[: min(n, len(t3))])  # other seeds, other paths


@pytest.mark.parametrize("backend", BACKENDS)
def test_metrics_equal_a_hand_written_episode_loop(backend):
    seeds = [1_000_000 + i for i in range(3)]
    metrics, series = run_episodes(Weave(), "UAVTrack-v0", seeds, batch=2, env_kwargs=SHORT, backend=backend)
    env = gym.make("UAVTrack-v0", **SHORT)
    hi = env.action_space.high.astype(np.float64)
    for m, seed in zip(metrics, seeds, strict=True):
        policy = Weave()
        obs, info = env.reset(seed=seed)
        ret, n, vis, sq, eff, done = 0.0, 0, 0, 0.0, 0.0, False
        while not done:
            a = policy.predict(obs, episode_start=np.array([n == 0]))[0][0]
            obs, r, term, trunc, info = env.step(a)
            done = term or trunc
            ret, n, eff = ret + r, n + 1, eff + 0.5 * np.sum((np.clip(a, -hi, hi) / hi) ** 2)
            if info["visible"]:
                vis, sq = vis + 1, sq + float(np.sum(info["pixel_true"] ** 2))
        assert m["return"] == pytest.approx(ret, rel=1e-12)
        assert m["length_s"] == pytest.approx(n * env.unwrapped.frame_dt)
        assert m["time_in_view_s"] == pytest.approx(vis * env.unwrapped.frame_dt)
        assert m["frac_in_view"] == pytest.approx(vis / n)
        assert m["rms_px"] == pytest.approx(math.sqrt(sq / vis), rel=1e-9)
        assert m["effort"] == pytest.approx(eff / n, rel=1e-6)
        assert m["end_reason"] == info["end_reason"]
    assert len(series["pixel_err"][0]) == round(metrics[0]["length_s"] / env.unwrapped.frame_dt)


def test_sign_flip_test_and_bootstrap_against_closed_forms():
    # all five differences positive: only the all-+ and all-- sign vectors reach |mean| -> p = 2 / 2^5
    assert sign_flip_pvalue([1.0, 2.0, 3.0, 4.0, 5.0]) == pytest.approx(2 / 32)
    assert sign_flip_pvalue([1.0, -1.0, 2.0, -2.0]) == pytest.approx(1.0)
    assert sign_flip_pvalue([0.0, 0.0]) == 1.0
    assert sign_flip_pvalue([3.0]) == 1.0 and bootstrap_ci([3.0]) == (3.0, 3.0, 3.0)  # one pair, one episode
    rng = np.random.default_rng(1)
    assert sign_flip_pvalue(rng.normal(1.0, 1.0, 100)) < 1e-3  # Monte-Carlo branch, clear shift
    x = rng.normal(3.0, 2.0, 2000)
    mean, lo, hi = bootstrap_ci(x, n_boot=4000)
    half = 1.96 * x.std(ddof=1) / math.sqrt(x.size)  # normal-theory half-width
    assert mean == pytest.approx(x.mean())
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    assert lo < 3.0 < hi
    eps = [{"seed": i, "m": float(i)} for i in range(10)]
    same = paired(eps, eps, "m", n_boot=100, n_perm=100)
    assert same["mean_diff"] == 0.0 and same["p"] == 1.0
    shifted = paired([{"seed": i, "m": i + 2.0} for i in range(10)], eps, "m", n_boot=100)
    assert shifted["mean_diff"] == pytest.approx(2.0) and shifted["p"] == pytest.approx(2 / 1024)


def test_plots_and_bad_policy(tmp_path):
    opts = BenchmarkOptions(
        policies=["gl_sliding", "weave=" + "/nonexistent/agent"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        out=str(tmp_path),
        progress_bar=False,
        workers=1,
        env_kwargs=SHORT,
    )
    with pytest.raises(FileNotFoundError, match="/nonexistent/agent"):
        run_benchmark(opts)
    opts.policies = ["gl_sliding", "gl_range"]
    res = run_benchmark(opts)
    assert len(res["plots"]) == 4 and all(os.path.getsize(p) > 10_000 for p in res["plots"])
    assert any(os.path.basename(p) == "profile_UAVTrack-v0.png" for p in res["plots"])  # performance profiles


class DummyBaseline(Weave):
    """A baseline known only to ``baselines.POLICIES`` (built from an env like the real ones)."""

    def __init__(self, env):
        super().__init__(amp=0.1)


def test_a_policy_registered_in_baselines_is_a_baseline(tmp_path, monkeypatch):
    import baselines

    monkeypatch.setitem(baselines.POLICIES, "gl_dummy", DummyBaseline)
    assert parse_spec("gl_dummy") == ("gl_dummy", "gl_dummy")  # a name, not a path
    assert available_baselines()[-1] == "gl_dummy"
    opts = BenchmarkOptions(
        policies=["gl_dummy", "gl_sliding"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        out=str(tmp_path),
        plots=False,
        progress_bar=False,
        n_boot=100,
        n_perm=100,
        env_kwargs=SHORT,
    )
    res = run_benchmark(opts)  # a path "gl_dummy" would raise FileNotFoundError
    eps = res["episodes"]["UAVTrack-v0"]["gl_dummy"]
    assert len(eps) == 2 and all(math.isnan(e["range_err_rms"]) for e in eps)  # no diagnostics(): no range metrics
    assert res["paired"]["UAVTrack-v0"] == {}  # two baselines: no agent - baseline pairs


def test_end_reasons_are_the_envs():
    from uavtrack_env import task

    assert END_REASONS == task.END_REASONS[1:]  # all but the running code, in the env's order


# --------------------------------------------------------------------------- persistent metrics, reached target, truth
def _runs(seen):
    """Independent count: (value, run length) pairs with itertools.groupby."""
    import itertools

    return [(bool(k), len(list(g))) for k, g in itertools.groupby(seen)]


def test_visibility_metrics_on_hand_made_sequences():
    from agents.harness.metrics import visibility_metrics

    # 10 frames flown of a 20-frame horizon (ended early): gaps of 3, 1 and 10 (the rest of the horizon) frames
    m = visibility_metrics([1, 1, 0, 0, 0, 1, 1, 1, 0, 1], horizon_frames=20, dt=0.5)
    assert m == {"frac_horizon_detectable": 0.3, "reacquisitions": 2.0, "gap_median_s": 1.5, "gap_max_s": 5.0}
    # starting out of view: the first acquisition is no REacquisition
    m = visibility_metrics([0, 0, 1, 1, 0, 1], horizon_frames=6, dt=1.0)
    assert m["reacquisitions"] == 1.0 and m["gap_median_s"] == 1.5 and m["gap_max_s"] == 2.0
    m = visibility_metrics([1] * 8, horizon_frames=8, dt=0.05)  # never lost: no gap
    assert m["frac_horizon_detectable"] == 1.0 and m["reacquisitions"] == 0 and m["gap_max_s"] == 0.0
    assert math.isnan(m["gap_median_s"])
    # random sequences against the run-length count
    rng = np.random.default_rng(7)
    for _ in range(50):
        T = int(rng.integers(5, 60))
        flown = int(rng.integers(1, T + 1))
        seen = np.repeat(rng.random(T) < 0.6, rng.integers(1, 4, T))[:flown]
        full = list(seen) + [False] * (T - len(seen))
        runs = _runs(full)
        gaps = [n * 0.05 for v, n in runs if not v]
        in_before = [any(v for v, _ in runs[:j]) for j in range(len(runs))]
        reacq = sum(1 for j, (v, _) in enumerate(runs) if v and j > 0 and in_before[j])
        m = visibility_metrics(seen, T, 0.05)
        assert m["frac_horizon_detectable"] == pytest.approx(sum(full) / T)
        assert m["reacquisitions"] == reacq
        assert m["gap_max_s"] == pytest.approx(max(gaps, default=0.0))
        if gaps:
            assert m["gap_median_s"] == pytest.approx(float(np.median(gaps)))


def test_reached_target_rule_on_synthetic_ends():
    from agents.harness.metrics import REACH_FACTOR, Tally, reached_target
    from uavtrack_env.presets import persistent_config, random_config

    r = 20.0
    assert reached_target("overflight", 19.0, r)
    assert reached_target("crashed", REACH_FACTOR * r - 0.1, r)  # the end of the dive
    assert not reached_target("crashed", REACH_FACTOR * r + 0.1, r)  # a crash away from the target
    assert not reached_target("ceiling", 1.0, r) and not reached_target("time_limit", 1.0, r)
    assert not reached_target("crashed", 0.0, 0.0)  # min_range 0 (persistent ids): a crash is a crash
    # through the tally: three episodes ending crashed near, crashed far, overflight
    cfg = random_config()
    tally = Tally(3)
    for k in range(5):
        active = np.array([True, True, k < 3])
        tally.frame(active, np.ones(3), np.zeros((3, 2)), active, np.zeros(3), np.array([30.0, 200.0, 10.0]) + k)
    rows = tally.rows(0, [1, 2, 3], cfg, ["crashed", "crashed", "overflight"])
    assert [e["final_range"] for e in rows] == [34.0, 204.0, 12.0]
    assert [e["reached_target"] for e in rows] == [1.0, 0.0, 1.0]
    assert [e["crash_away"] for e in rows] == [0.0, 1.0, 0.0]
    assert [e["left_band"] for e in rows] == [1.0, 1.0, 0.0]
    assert all(math.isnan(e["frac_horizon_in_view"]) for e in rows)  # a pursuit id: no persistent metrics
    cfg = persistent_config().replace(task=persistent_config().task.replace(time_limit_s=1.0))  # 20 frames
    rows = Tally.rows(tally, 0, [1, 2, 3], cfg, ["crashed", "ceiling", "time_limit"])
    assert [e["left_band"] for e in rows] == [1.0, 1.0, 0.0] and [e["reached_target"] for e in rows] == [0, 0, 0]
    assert [e["frac_horizon_in_view"] for e in rows] == [5 / 20, 5 / 20, 3 / 20]


class TruthSpy:
    """A privileged stand-in: checks it gets one fresh truth per predict; row 0 dives into the floor."""

    privileged = True

    def __init__(self, env):
        self.fresh, self.calls, self.truths = False, 0, []

    def observe_truth(self, truth):
        assert not self.fresh, "two observe_truth() calls without a predict()"
        self.fresh = True
        self.truths.append({k: np.array(v, copy=True) for k, v in truth.items()})

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        assert self.fresh, "predict() without observe_truth()"
        self.fresh = False
        self.calls += 1
        obs = np.atleast_2d(observation)
        t = self.truths[-1]
        assert t["uav_ned"].shape == (obs.shape[0], 3)
        np.testing.assert_allclose(obs[:, 7], -t["uav_ned"][:, 2], rtol=1e-5)  # the truth of the observed frame
        a = np.zeros((obs.shape[0], 2), np.float32)
        a[0, 1] = -0.5
        return a, state


@pytest.mark.parametrize("backend", BACKENDS)
def test_privileged_policy_gets_the_truth_before_every_predict(backend):
    spy = TruthSpy(None)
    m, _ = run_episodes(
        spy, "UAVTrack-Persistent-v0", [3, 4], batch=2, env_kwargs={"time_limit_s": 15.0}, backend=backend
    )
    assert m[0]["end_reason"] == "crashed" and m[1]["end_reason"] == "time_limit"
    assert spy.calls == len(spy.truths) == 300
    steps0 = round(m[0]["length_s"] * 20)
    frozen = np.array([t["uav_ned"][0] for t in spy.truths[steps0:]])
    assert len(frozen) > 10 and np.all(frozen == frozen[0])  # a finished row keeps its last truth


def test_persistent_table_has_the_new_columns_and_the_ceiling_row(tmp_path):
    from agents.harness.benchmark import paired_comparisons
    from agents.harness.metrics import table_metrics
    from agents.harness.report import CEILING_TAG, LABELS, format_table

    opts = BenchmarkOptions(
        policies=["gl_sliding", "privileged_racetrack"],
        env_ids=["UAVTrack-Persistent-v1"],
        episodes=3,
        seed_base=1_000_000,  # episodes where the pursuit law reaches the floor within 20 s
        out=str(tmp_path),
        plots=True,
        progress_bar=False,
        n_boot=100,
        n_perm=100,
        env_kwargs={"time_limit_s": 20.0},
    )
    res = run_benchmark(opts)
    eps = res["episodes"]["UAVTrack-Persistent-v1"]
    for e in eps["privileged_racetrack"] + eps["gl_sliding"]:
        assert e["frac_horizon_in_view"] == pytest.approx(e["time_in_view_s"] / 20.0)
        assert e["left_band"] == float(e["end_reason"] in ("crashed", "ceiling"))
        assert e["frac_horizon_detectable"] <= e["frac_horizon_in_view"]
    assert all(e["end_reason"] == "time_limit" for e in eps["privileged_racetrack"])
    assert all(e["end_reason"] == "crashed" for e in eps["gl_sliding"])  # a pursuit law dives into the floor
    assert all(e["frac_horizon_in_view"] < e["frac_in_view"] for e in eps["gl_sliding"])  # the rest: out of view
    table = res["table"]
    head = next(line for line in table.splitlines() if line.startswith("| policy"))
    assert all(LABELS[m] in head for m in table_metrics("persistent"))
    assert "crashes (#)" in head and "time in view [s]" not in head
    ceiling = next(line for line in table.splitlines() if CEILING_TAG in line)
    assert ceiling.startswith("| privileged_racetrack") and table.index("| gl_sliding") < table.index(ceiling)
    assert res["paired"]["UAVTrack-Persistent-v1"] == {}  # the ceiling is no baseline and no agent
    assert len(res["plots"]) == 4  # box plots, performance profiles, pixel error, trajectories
    # with an agent: paired against the baseline only, on the persistent paired metrics
    agent = [dict(e, frac_horizon_detectable=e["frac_horizon_detectable"] + 0.1) for e in eps["gl_sliding"]]
    per = {"agent": agent, **eps}
    roles = {"agent": "agent", "gl_sliding": "baseline", "privileged_racetrack": "privileged"}
    pr = paired_comparisons({"P": per}, 100, 100, {"P": "persistent"}, roles)
    assert list(pr["P"]) == ["agent - gl_sliding"]
    assert pr["P"]["agent - gl_sliding"]["frac_horizon_detectable"]["mean_diff"] == pytest.approx(0.1)
    summary = {"P": {p: summarize(e, n_boot=50) for p, e in per.items()}}
    assert "agent - gl_sliding" in format_table(summary, pr, {"P": "persistent"}, roles)


def test_pursuit_tables_count_reached_targets_apart_from_crashes():
    from agents.harness.report import ends_header

    opts = BenchmarkOptions(
        policies=["gl_sliding"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        plots=False,
        progress_bar=False,
        n_boot=50,
        n_perm=50,
        env_kwargs=SHORT,
    )
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        opts.out = out
        res = run_benchmark(opts)
    head, _, row = res["table"].splitlines()[2:5]
    cells = [c.strip() for c in row.strip("|").split("|")]
    names = [c.strip() for c in head.strip("|").split("|")]
    assert names[-2:] == ["reached target (#)", "crash away (#)"]
    ends = cells[names.index(ends_header())].split(" / ")
    assert len(ends) == len(END_REASONS) == len(ends_header().split(" / "))
    eps = res["episodes"]["UAVTrack-v0"]["gl_sliding"]
    assert int(cells[-2]) == sum(e["reached_target"] for e in eps)
    assert int(cells[-1]) == sum(e["crash_away"] for e in eps)


def test_evaluate_checks_accept_every_registered_policy_by_name():
    """The CLI's input check knows baselines and privileged references by name (not as agent paths)."""
    from agents.commands import check_inputs
    from agents.harness.benchmark import BenchmarkOptions

    opts = BenchmarkOptions(
        policies=["privileged_racetrack", "supervised_gl_sliding", "gl_range"], env_ids=["UAVTrack-Persistent-v0"]
    )
    check_inputs(opts)  # raises on a policy it takes for a missing agent folder


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_observer_sees_every_frame_and_changes_no_output(backend):
    """observe(frame, obs, action, truth, active): after every predict, then once with action None; a row's
    frames are the calls while it runs and the first call after (its last frame); the outputs are unchanged."""
    seeds, kw = [1_000_000, 1_000_001, 1_000_002], dict(batch=3, env_kwargs={"time_limit_s": 40.0}, backend=backend)
    calls = []

    def observe(frame, obs, action, truth, active):
        calls.append((frame, obs, action, truth, active))

    plain = run_episodes("gl_range", "UAVTrack-v0", seeds, **kw)
    m, series = run_episodes("gl_range", "UAVTrack-v0", seeds, observe=observe, **kw)
    assert repr(m) == repr(plain[0]) and repr(series["pixel_err"]) == repr(plain[1]["pixel_err"])
    assert [c[0] for c in calls] == list(range(len(calls)))
    assert calls[-1][2] is None and not calls[-1][4].any() and all(c[2].shape == (3, 2) for c in calls[:-1])
    assert len({round(r["length_s"] * 20) for r in m}) > 1  # rows that end at different frames
    for i in range(3):
        steps = round(m[i]["length_s"] * 20)
        assert sum(c[4][i] for c in calls) == steps  # the frames it ran
        last = calls[steps]  # the first call after: the frame it ended on
        assert not last[4][i] and last[3]["time"][i] == pytest.approx(steps / 20)
        seen = [c[3]["pixel_true"][i] for c in calls[1 : steps + 1]]
        vis = [c[3]["visible"][i] for c in calls[1 : steps + 1]]
        px = [float(np.hypot(*p)) if v else math.nan for p, v in zip(seen, vis, strict=True)]
        np.testing.assert_array_equal(px, series["pixel_err"][i])  # the truth of each frame, as the metrics saw it
