"""The PRIVILEGED racetrack reference: the predict protocol, the truth it needs, the altitude guard, its flight."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401
from agents.harness.episodes import (
    available_baselines,
    default_policies,
    is_privileged,
    policy_role,
    privileged_references,
    run_episodes,
)
from agents.search.weave_search import detectable_episodes, racetrack, seed_range, weave
from baselines import POLICIES
from baselines.ceiling_bound import bin_bounds, edge_bound, kinematic_bound, start_ranges, view_angle
from baselines.privileged import DEPART, RacetrackParams, RacetrackPlanner
from baselines.privileged_weave import WeaveParams, WeavePlanner
from uavtrack_env.dynamics import wrap_angle
from uavtrack_env.presets import DETECTION_RANGE

ENV = "UAVTrack-Persistent-v0"


def _vec(n, **kw):
    return gym.make_vec(ENV, num_envs=n, vectorization_mode="vector_entry_point", **kw)


def test_registered_as_a_privileged_reference_not_a_baseline():
    assert POLICIES["privileged_racetrack"] is RacetrackPlanner and RacetrackPlanner.privileged is True
    assert is_privileged("privileged_racetrack") and policy_role("privileged_racetrack") == "privileged"
    assert "privileged_racetrack" in privileged_references()
    assert "privileged_racetrack" not in available_baselines()
    import baselines.privileged as module

    assert "PRIVILEGED" in RacetrackPlanner.__doc__ and "PRIVILEGED" in module.__doc__  # labelled as such
    assert "privileged_racetrack" in default_policies(ENV)  # the ceiling row of the persistent ids
    assert "privileged_racetrack" not in default_policies("UAVTrack-v0")  # the pursuit tables stay as they were


def test_refuses_to_act_without_the_truth_and_follows_the_predict_protocol():
    env = _vec(3)
    obs, info = env.reset(seed=[0, 1, 2])
    pol = POLICIES["privileged_racetrack"](env)
    with pytest.raises(RuntimeError, match="PRIVILEGED.*observe_truth"):
        pol.predict(obs)
    pol.observe_truth(info)
    state = ("opaque",)
    action, out_state = pol.predict(obs, state=state, episode_start=np.ones(3, bool))
    assert out_state is state
    assert action.shape == (3, 2) and action.dtype == np.float32
    hi = env.single_action_space.high
    assert np.all(np.abs(action) <= hi + 1e-7)
    with pytest.raises(RuntimeError, match="observe_truth"):  # the truth serves one predict only
        pol.predict(obs)
    pol.observe_truth(info)
    with pytest.raises(ValueError, match="truth for 3 envs"):
        pol.predict(obs[:2])
    with pytest.raises(KeyError, match="target_ned"):
        pol.observe_truth({k: v for k, v in info.items() if k != "target_ned"})
    # a single env: the info's scalars and (3,) arrays, an (11,) observation
    single = gym.make(ENV)
    o, inf = single.reset(seed=5)
    one = RacetrackPlanner(single)
    one.observe_truth(inf)
    a, _ = one.predict(o)
    assert a.shape == (2,)


def test_altitude_guard_allows_only_dives_it_can_pull_out_of():
    pol = RacetrackPlanner(gym.make(ENV).unwrapped.config)
    k, q = pol.k, pol.params.pullout_frac * pol.k.gamma_dot_max
    h = np.array([pol.h_lo - 30.0, pol.h_lo - 5.0, pol.h_lo, pol.h_lo + 3.0, pol.h_lo + 10.0, pol.h_lo + 60.0])
    g_lo, g_hi = pol._guard(h)
    assert g_lo[2] == pytest.approx(0.0, abs=1e-12)  # level at the margin
    assert g_lo[0] > g_lo[1] > 0  # below it: climb, harder the lower
    assert g_lo[-1] == pytest.approx(-pol.gamma_lim)  # high up: the full dive
    assert np.all(g_hi >= g_lo) and np.all(g_hi > 0)
    # independent check: integrate the pull-out from each allowed dive at rate q; it must stay above h_lo
    for h0, g0 in zip(h[2:], g_lo[2:], strict=True):
        z, g, dt = h0, g0, 1e-3
        while g < 0:
            z -= k.V_g * math.sin(-g) * dt
            g += q * dt
        assert z >= pol.h_lo - 0.05


def _fly(n, seconds, seeds, **env_kw):
    """Run the planner; per frame: its modes, the UAV course, the target in view, the target position."""
    env = _vec(n, time_limit_s=seconds, **env_kw)
    pol = RacetrackPlanner(env)
    obs, info = env.reset(seed=seeds)
    log = {"mode": [], "chi": [], "visible": [], "target": []}
    for t in range(int(round(seconds * 20))):
        pol.observe_truth(info)
        a, _ = pol.predict(obs, episode_start=np.full(n, t == 0))
        for key, v in (("mode", pol.mode), ("chi", info["uav_attitude"][:, 2]), ("visible", info["visible"])):
            log[key].append(np.array(v, copy=True))
        log["target"].append(info["target_ned"][:, :2].copy())
        obs, _, term, trunc, info = env.step(a)
        assert not term.any(), info.get("end_reason")  # never leaves the altitude band
        if trunc.any():
            break
    return {k: np.array(v) for k, v in log.items()}


def test_departs_against_the_targets_motion_and_comes_back_into_view():
    log = _fly(4, 120.0, [0, 1, 2, 3], target={"speed_min": 10.0, "speed_max": 10.0})
    step = log["target"][1] - log["target"][0]
    heading = np.arctan2(step[:, 1], step[:, 0])  # constant-velocity targets
    modes, chi, vis = log["mode"], log["chi"], log["visible"]
    departed = 0
    for i in range(4):
        dep = np.flatnonzero(modes[:, i] == DEPART)
        if dep.size < 200:
            continue  # never broke off long enough to check
        departed += 1
        first_leg = dep[: np.argmax(np.diff(dep) > 1)] if np.any(np.diff(dep) > 1) else dep
        settled = first_leg[100:]  # 5 s after the break-off: the turn is over
        err = np.abs(wrap_angle(chi[settled, i] - (heading[i] + np.pi)))
        assert np.median(err) < math.radians(10)  # against the target's motion
        later = np.arange(len(modes)) > first_leg[-1]
        assert vis[later, i].any()  # the return turn brings the target back into view
    assert departed >= 2


def test_racetrack_through_a_target_at_rest_reacquires_and_keeps_it_in_view_long():
    m, _ = run_episodes(
        "privileged_racetrack",
        ENV,
        range(4),
        batch=4,
        env_kwargs={"time_limit_s": 120.0, "target": {"speed_min": 0.0, "speed_max": 0.0}},
    )
    assert all(e["end_reason"] == "time_limit" and e["left_band"] == 0 for e in m)
    assert all(e["reacquisitions"] >= 1 for e in m)  # broke off, came back
    assert np.mean([e["frac_horizon_in_view"] for e in m]) > 0.5  # a pursuit law on the nose: ~0.07 (it crashes)


# --------------------------------------------------------------------------- the weaving planner (issue 19's ceiling)
MANEUVER = "UAVTrack-Persistent-Maneuver-v0"


def test_weave_registered_as_a_privileged_reference_not_a_baseline():
    assert POLICIES["privileged_weave"] is WeavePlanner and WeavePlanner.privileged is True
    assert issubclass(WeavePlanner, RacetrackPlanner)  # the racetrack's machinery, not a copy
    assert policy_role("privileged_weave") == "privileged" and "privileged_weave" in privileged_references()
    assert "privileged_weave" not in available_baselines() and "privileged_weave" in default_policies(ENV)
    assert "PRIVILEGED" in WeavePlanner.__doc__
    pol = WeavePlanner(gym.make(ENV).unwrapped.config, leg=500.0, weave_deg=3.0)
    assert isinstance(pol.params, WeaveParams) and pol.params.leg == 500.0 and pol.params.weave_deg == 3.0
    assert RacetrackPlanner(gym.make(ENV).unwrapped.config).params == RacetrackParams()  # the racetrack keeps its own
    with pytest.raises(ValueError, match="v_fast"):
        WeaveParams(v_slow=5.0, v_fast=4.0)
    with pytest.raises(RuntimeError, match="observe_truth"):  # the truth protocol is the racetrack's
        env = _vec(2)
        obs, _ = env.reset(seed=[0, 1])
        WeavePlanner(env).predict(obs)


def test_weave_never_leaves_the_band_and_keeps_its_legs_inside_detection_range():
    for env_id in (ENV, MANEUVER):
        m, _ = run_episodes("privileged_weave", env_id, [11, 12, 13], batch=3)
        assert all(e["end_reason"] == "time_limit" and e["left_band"] == 0 for e in m), env_id
    pol = WeavePlanner(gym.make(ENV).unwrapped.config)
    assert pol.r_det == DETECTION_RANGE  # the env's own detection range
    h, v = np.array([60.0, 100.0, 250.0]), np.array([0.0, 6.0, 12.0])
    leg = pol._leg(h, v)
    # the return turn (radius R, the target's run during a half turn) ends inside the detection range
    far = np.hypot(leg + pol.r_turn + v * pol.t_turn, h)
    assert np.all(far <= DETECTION_RANGE - pol.params.range_margin + 1e-9) and np.all(leg > 0)


def _weave_log(seconds, **params):
    """A target moving West at 10 m/s, the UAV 500 m East of it (right behind it): side, psi, visible per frame."""
    sc = {"kind": "paper", "paper_uav_ne": (0.0, 500.0), "paper_target_ne": (0.0, 0.0),
          "paper_target_heading_deg": -90.0, "paper_target_speed": 10.0, "paper_chi0_deg": -90.0}  # fmt: skip
    env = _vec(1, time_limit_s=seconds, scenario=sc)
    pol = WeavePlanner(env, **params)
    obs, info = env.reset(seed=[0])
    side, psi, vis = [], [], []
    for t in range(int(round(seconds * 20))):
        pol.observe_truth(info)
        a, _ = pol.predict(obs, episode_start=np.array([t == 0]))
        pos = info["uav_ned"][0, :2] - info["target_ned"][0, :2]
        psi.append(math.degrees(math.atan2(-pos[0], pos[1])))  # off the backward track (East), positive North
        side.append(pol.side[0])
        vis.append(bool(info["visible"][0]))
        obs, _, term, trunc, info = env.step(a)
        assert not term.any()
        if trunc.any():
            break
    return np.array(side), np.abs(np.array(psi)), np.array(vis)


def test_weaving_flips_the_side_and_stays_behind_the_target():
    side, psi, vis = _weave_log(60.0)
    flips = np.count_nonzero(np.diff(side) != 0)
    assert flips >= 3 and set(np.unique(side)) == {-1.0, 1.0}
    assert psi.max() < WeaveParams().weave_deg + 3.0  # in the cone behind the target
    assert vis.mean() > 0.9
    one_side, psi1, _ = _weave_log(60.0, weave_deg=180.0)  # the weave off: the racetrack's one-sided pursuit
    assert np.all(one_side == 1.0) and psi1.max() > 20.0  # drifts around the target


def test_weave_beats_the_racetrack_on_fixed_train_episodes():
    seeds = seed_range("train", 8)
    for env_id in (ENV, MANEUVER):
        w = detectable_episodes(weave(), env_id, seeds)
        r = detectable_episodes(racetrack, env_id, seeds)
        assert w["left_band"].sum() == 0
        assert w["detectable"].mean() - r["detectable"].mean() > 0.01, env_id


def test_kinematic_bound_against_hand_computed_values():
    # v_t = 0, r0 = 500 m, floor 40 m, V = 15 m/s, T = 300 s, the edge (30 deg):
    # (500 - 40 + 15 * 300) / (15 * (1 + cos 30 deg) * 300) = 4960 / 8397.11 = 0.59068
    assert kinematic_bound(0.0, 500.0, V=15.0, fov_deg=60.0, horizon=300.0, r_min=40.0, corner=False) == (
        pytest.approx(4960.0 / (15.0 * (1.0 + math.sqrt(3.0) / 2.0) * 300.0))
    )
    assert 4960.0 / (15.0 * (1.0 + math.sqrt(3.0) / 2.0) * 300.0) == pytest.approx(0.59068, abs=1e-5)
    # the corner: atan(sqrt(2) tan 30 deg) = atan(sqrt(2/3)) = 39.23 deg
    assert math.degrees(view_angle(60.0)) == pytest.approx(39.2315, abs=1e-4)
    # a target faster than V cos(corner) = 11.62 m/s is never lost: the bound is 1
    assert kinematic_bound(11.7, 300.0, V=15.0, fov_deg=60.0, horizon=300.0, r_min=40.0) == 1.0
    assert kinematic_bound(11.7, 300.0, V=15.0, fov_deg=60.0, horizon=300.0, r_min=40.0, corner=False) < 1.0
    # the per-bin table rises with speed, the corner above the edge, both at most 1
    edge, corner = bin_bounds(), bin_bounds(corner=True)
    assert all(np.diff(edge) > 0) and all(e < c <= 1.0 for e, c in zip(edge, corner, strict=True))
    # the start's 3-D ranges: horizontal 300-700 m, altitude 60-150 m, each uniform (the preset's scenario)
    r0 = start_ranges()
    assert r0.min() == pytest.approx(math.hypot(300.0, 60.0)) and r0.max() == pytest.approx(math.hypot(700.0, 150.0))
    assert edge_bound(0.0) == pytest.approx(
        np.mean((r0 - 40.0 + 15.0 * 300.0) / (15.0 * (1.0 + math.sqrt(3.0) / 2.0) * 300.0))
    )
