"""Persistent tracking v1: the detectable mask, the score, the reward's alignment, the crash bound, the seeds."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env
from uavtrack_env.presets import DETECTION_RANGE, crash_penalty_bound, persistent_v1_config
from uavtrack_env.state import F

V1_IDS = ("UAVTrack-Persistent-v1", "UAVTrack-Persistent-Maneuver-v1")


def _euler_body_from_ned(phi, theta, psi):
    """R_b^n (NED -> body) of the 3-2-1 Euler angles, written out (an independent construction)."""
    cph, sph, cth, sth, cps, sps = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    yaw = np.array([[cps, sps, 0], [-sps, cps, 0], [0, 0, 1]])
    pitch = np.array([[cth, 0, -sth], [0, 1, 0], [sth, 0, cth]])
    roll = np.array([[1, 0, 0], [0, cph, sph], [0, -sph, cph]])
    return roll @ pitch @ yaw


def _detectable_by_geometry(info, config) -> bool:
    """In the image of a forward camera (pinhole, f = M / (2 tan(fov / 2))) and within the detection range,
    from the truth positions and attitude alone (the camera on the body: roll phi, pitch gamma, yaw chi)."""
    phi, gamma, chi = info["uav_attitude"]
    d = np.asarray(info["target_ned"]) - np.asarray(info["uav_ned"])
    x, y, z = _euler_body_from_ned(phi, gamma, chi) @ d
    M, f = config.camera.M, config.camera.f
    in_image = x > 0 and abs(f * y / x) <= M / 2 and abs(f * z / x) <= M / 2
    return bool(in_image and np.linalg.norm(d) <= config.sensor.detection_range)


@pytest.mark.parametrize("env_id", V1_IDS)
def test_detectable_mask_matches_the_geometry(env_id):
    env = gym.make(env_id)
    cfg = env.unwrapped.config
    rng = np.random.default_rng(3)
    checked = flips = 0
    for seed in range(3):
        _, info = env.reset(seed=seed)
        prev = info["detectable"]
        for _ in range(1500):  # random commands: the target leaves and re-enters the image, and the range
            _, _, term, trunc, info = env.step(rng.uniform(env.action_space.low, env.action_space.high))
            want = _detectable_by_geometry(info, cfg)
            # frames within a hair of the image edge may differ by rounding; count them
            assert info["detectable"] == want or _near_edge(info, cfg)
            assert info["detectable"] == (info["visible"] and info["range"] <= DETECTION_RANGE)
            checked += 1
            flips += info["detectable"] != prev
            prev = info["detectable"]
            if term or trunc:
                break
    assert checked > 1000 and flips > 4  # both values seen, many times


def _near_edge(info, cfg, tol=1e-6):
    px = np.abs(np.asarray(info["pixel_true"]))
    return bool(np.any(np.abs(px - cfg.camera.M / 2) < tol) or abs(info["range"] - DETECTION_RANGE) < tol)


def test_beyond_range_the_target_is_visible_but_not_detectable():
    """A target in the image at 1,000 m: visible, not detectable, and the v1 reward pays nothing for it."""
    env = gym.make("UAVTrack-Persistent-v1", range_min=950.0, range_max=1000.0, eta0_max_deg=0.0)
    _, info = env.reset(seed=1)
    _, r, _, _, info = env.step(np.zeros(2))
    assert info["visible"] and info["range"] > DETECTION_RANGE and not info["detectable"]
    assert info["reward_terms"]["track"] == 0.0
    v0 = gym.make("UAVTrack-Persistent-v0", range_min=950.0, range_max=1000.0, eta0_max_deg=0.0)
    v0.reset(seed=1)
    _, _, _, _, info0 = v0.step(np.zeros(2))
    assert info0["reward_terms"]["track"] > 0.0  # v0 paid for it (the loophole)


@pytest.mark.parametrize("env_id", V1_IDS)
def test_the_score_is_the_track_term_summed(env_id):
    """The harness's frac_horizon_detectable x T equals the summed track term of the same episodes."""
    from agents.harness.episodes import run_episodes

    kw = {"time_limit_s": 30.0}
    rows, _ = run_episodes("supervised_gl_sliding", env_id, [7, 8], batch=2, env_kwargs=kw)
    env = gym.make(env_id, **kw)
    from baselines import POLICIES

    T = env.unwrapped.config.frame_steps
    for row, seed in zip(rows, (7, 8), strict=True):
        pol = POLICIES["supervised_gl_sliding"](env)
        obs, info = env.reset(seed=seed)
        state, start, track, ret, done = None, True, 0.0, 0.0, False
        while not done:
            a, state = pol.predict(obs[None], state=state, episode_start=np.array([start]), deterministic=True)
            start = False
            obs, r, term, trunc, info = env.step(a[0])
            track += info["reward_terms"]["track"]
            ret += r
            done = term or trunc
        assert row["frac_horizon_detectable"] * T == pytest.approx(track, abs=1e-9)
        assert row["return"] == pytest.approx(ret, rel=1e-12)
        assert 0 < row["frac_horizon_detectable"] <= row["frac_horizon_in_view"]


def test_the_return_ranks_scripted_trajectories_as_the_score():
    """Scripted policies with very different scores: the v1 return orders them as the score does (and is
    the detectable frames minus at most w_effort per frame, minus the crash penalty); the v0 return does not
    have to."""
    from agents.harness.episodes import run_episodes
    from agents.harness.stats import spearman

    def const(a):
        return lambda env: _Const(a)

    scripted = {
        "level": const([0.0, 0.0]),  # flies off: a few seconds in view
        "circle": const([0.3, 0.0]),  # a level circle: the target passes through the image now and then
        "dive": const([0.0, -0.5]),  # into the floor
        "law": "supervised_gl_sliding",
        "deviated": "supervised_gl_sliding_deviated",
    }
    kw = {"time_limit_s": 60.0}
    T = persistent_v1_config().replace(task=persistent_v1_config().task.replace(time_limit_s=60.0)).frame_steps
    score, ret = [], []
    for name, target in scripted.items():
        rows, _ = run_episodes(target, "UAVTrack-Persistent-v1", [11, 12, 13], batch=3, env_kwargs=kw)
        for r in rows:
            crash = 100.0 * r["left_band"]
            det = r["frac_horizon_detectable"] * T
            steps = r["length_s"] * 20
            assert det - crash - 0.005 * steps - 1e-9 <= r["return"] <= det - crash + 1e-9, name
            score.append(r["frac_horizon_detectable"])
            ret.append(r["return"])
        if name == "dive":
            assert all(r["left_band"] == 1.0 for r in rows)
    assert spearman(ret, score) >= 0.95


class _Const:
    def __init__(self, a):
        self.a = np.asarray(a, float)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(self.a, (np.shape(obs)[0], 1)), state


def test_a_dive_into_the_floor_never_pays_at_the_chosen_penalty():
    """crash_penalty_bound's premise on the real dynamics, and the inequality at penalty_crash = 100."""
    cfg = persistent_v1_config()
    ac = cfg.aircraft
    # the premise: from the steepest dive, a full pull-up levels off within gamma_max / gamma_dot_max
    # seconds, losing at most V (1 - cos gamma_max) / gamma_dot_max of altitude (the closed form of
    # h' = -V sin(gamma), gamma' = gamma_dot_max)
    env = gym.make("UAVTrack-Persistent-v1", altitude_min=150.0, altitude_max=150.0)
    env.reset(seed=0)
    for _ in range(200):  # into the steepest dive
        env.step(np.array([0.0, -ac.gamma_dot_max]))
        if env.unwrapped.core.sT[4, 0] <= -ac.gamma_max + 1e-12:
            break
    core = env.unwrapped.core
    h0 = -core.sT[2, 0]
    frames = 0
    while core.sT[4, 0] < 0:
        env.step(np.array([0.0, ac.gamma_dot_max]))
        frames += 1
    loss = h0 - (-core.sT[2, 0])
    assert frames <= math.ceil(cfg.camera.frame_rate * ac.gamma_max / ac.gamma_dot_max)
    closed = ac.V_g * (1 - math.cos(ac.gamma_max)) / ac.gamma_dot_max
    assert loss == pytest.approx(closed, rel=0.02)
    # the inequality, for the discounts and decision intervals the recipes use
    for discount, k in ((1.0, 1), (0.999, 1), (0.992 ** (1 / 10), 10), (0.999, 20)):
        assert cfg.task.penalty_crash > crash_penalty_bound(cfg, discount, k)
    # and it can fail: a penalty of 50 does not cover the undiscounted bound
    assert crash_penalty_bound(cfg) > 50.0


def test_v1_keeps_everything_but_the_reward_of_v0():
    """Same seed, same actions: v0 and v1 give the same observations and truth, other rewards."""
    for v0, v1 in (("UAVTrack-Persistent-v0", V1_IDS[0]), ("UAVTrack-Persistent-Maneuver-v0", V1_IDS[1])):
        a, b = gym.make(v0), gym.make(v1)
        oa, _ = a.reset(seed=5)
        ob, _ = b.reset(seed=5)
        assert np.array_equal(oa, ob)
        rng = np.random.default_rng(0)
        diff = 0
        for _ in range(300):
            act = rng.uniform(a.action_space.low, a.action_space.high)
            oa, ra, *_, ia = a.step(act)
            ob, rb, *_, ib = b.step(act)
            assert np.array_equal(oa, ob) and np.array_equal(ia["uav_ned"], ib["uav_ned"])
            diff += ra != rb
        assert diff > 0
    assert set(V1_IDS) <= set(uavtrack_env.ENV_IDS)


# --------------------------------------------------------------------------- the seed protocol
def test_the_seed_splits_are_disjoint_and_named():
    from agents.harness.splits import LEGACY_HELDOUT, SPLITS, split_of, split_seeds

    ranges = sorted([*SPLITS.values(), LEGACY_HELDOUT])
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:], strict=False))
    for name, (lo, hi) in SPLITS.items():
        assert split_of(lo) == name and split_of(hi - 1) == name
    assert split_of(1_500_000) == "heldout_v0" and split_of(5_000_000) is None
    assert split_seeds("test", 3) == [2_000_000, 2_000_001, 2_000_002]
    with pytest.raises(ValueError, match="do not fit"):
        split_seeds("train", 500_001)


def test_the_harness_refuses_to_select_on_test(tmp_path):
    from agents.commands import evaluate_main
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    kw = dict(policies=["gl_range", "gl_sliding"], env_ids=["UAVTrack-v0"], episodes=2, progress_bar=False)
    with pytest.raises(ValueError, match="choices are made on train or validation"):
        BenchmarkOptions(split="test", select=True, out=str(tmp_path / "a"), **kw).validate()
    with pytest.raises(ValueError, match="choices are made on train or validation"):
        BenchmarkOptions(seed_base=2_000_100, select=True, out=str(tmp_path / "b"), **kw).validate()
    argv = ["--policies", "gl_range", "--env-ids", "UAVTrack-v0", "--episodes", "2", "--split", "test", "--select"]
    assert evaluate_main(argv + ["--out", str(tmp_path / "c")]) == 2
    assert not (tmp_path / "c").exists()  # refused before anything ran or was written
    res = run_benchmark(
        BenchmarkOptions(
            split="validation", select=True, out=str(tmp_path / "d"), plots=False, n_boot=50, n_perm=50, **kw
        )
    )
    assert res["selected"]["UAVTrack-v0"]["policy"] in ("gl_range", "gl_sliding")
    assert (tmp_path / "d" / "selected.json").exists()


def test_the_policy_search_refuses_seeds_outside_train(tmp_path):
    from agents.search.policysearch import SearchOptions

    for base in (499_990, 500_000, 2_000_000):
        with pytest.raises(ValueError, match="train seeds"):
            SearchOptions(env_id=V1_IDS[0], out=str(tmp_path / "out.json"), seed_base=base).validate()
    SearchOptions(env_id=V1_IDS[0], out=str(tmp_path / "out.json"), seed_base=1000).validate()


def test_speed_bins_measure_the_targets_own_speed():
    """The constant-velocity target's episode-mean speed is its drawn speed (the state's v), and bins are
    closed below, the last one closed above too."""
    from agents.harness.speedbins import bin_of, episode_geometry
    from baselines.ceiling_bound import SPEED_BINS

    kw = {"time_limit_s": 5.0}
    geo = episode_geometry(V1_IDS[0], [3, 4, 5], kw)
    for seed in (3, 4, 5):
        env = gym.make(V1_IDS[0], **kw)
        env.reset(seed=seed)
        v = env.unwrapped.core.sT[11, 0]  # the target speed row of the joint state (dynamics' order)
        assert geo[seed][0] == pytest.approx(v, rel=1e-9, abs=1e-9)
        assert geo[seed][1] == pytest.approx(env.unwrapped.core.fsT[F.RANGE, 0])
    assert bin_of(0.0) == 0 and bin_of(2.999) == 0 and bin_of(3.0) == 1 and bin_of(12.0) == len(SPEED_BINS) - 1
    assert bin_of(12.5) is None
