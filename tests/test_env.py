"""UAVTrackEnv: API checks, determinism, pickling, bad input, info, episode ends, sensor model."""

from __future__ import annotations

import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import centring_action

import uavtrack_env
from uavtrack_env import camera, task
from uavtrack_env.core import BatchCore
from uavtrack_env.env import UAVTrackEnv
from uavtrack_env.presets import preset_config
from uavtrack_env.state import INFO_KEYS, REWARD_TERMS, info_batch, parameter_vector

IDS = list(uavtrack_env.ENV_IDS)


def _run(env, actions_fn, n, seed):
    """Step ``env`` n times (resetting at episode ends); return the list of (obs, r, term, trunc, info)."""
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for k in range(n):
        obs, r, term, trunc, info = env.step(actions_fn(obs, k))
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
    return out


def _assert_info_equal(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], dict):
            _assert_info_equal(a[k], b[k])
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


# ---------------------------------------------------------------------------- API


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_env_checker(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    # the checker's only warnings allowed: the documented unbounded entries (time since detection, altitude)
    other = [str(w.message) for w in caught if "gymnasium" in w.filename and "infinity" not in str(w.message)]
    assert not other, other
    env_r = gym.make(env_id, render_mode="rgb_array")
    check_env(env_r.unwrapped)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_env_checker(env_id):
    from stable_baselines3.common.env_checker import check_env

    check_env(gym.make(env_id), warn=True)


def test_registration_and_metadata():
    for env_id in IDS:
        assert env_id in gym.registry
        env = gym.make(f"uavtrack_env:{env_id}")
        u = env.unwrapped
        assert isinstance(u, UAVTrackEnv)
        assert u.metadata["render_fps"] == 20 and set(u.metadata["render_modes"]) == {"rgb_array", "human"}
        assert u.config == preset_config(uavtrack_env.ENV_IDS[env_id])
        assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
        assert env.observation_space.shape == (len(task.obs_names(u.config)),) and env.action_space.shape == (2,)
        # documented constants for policies
        assert u.camera_f == pytest.approx(554.256, abs=1e-3) and u.camera_M == 640
        assert u.frame_dt == pytest.approx(0.05) and u.camera_az == 0.0 and u.camera_el == 0.0
    with pytest.raises(ValueError, match="render_mode"):
        UAVTrackEnv(render_mode="ascii")
    with pytest.raises(ValueError, match="preset"):
        UAVTrackEnv(preset="mars")


def test_paper_start_is_the_papers():
    env = gym.make("UAVTrack-Paper-v0")
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["uav_ned"], [0.0, 500.0, -100.0])
    np.testing.assert_array_equal(info["target_ned"], [100.0, 0.0, 0.0])
    np.testing.assert_allclose(info["uav_attitude"], [0.0, 0.0, -math.pi / 2])
    assert info["range"] == pytest.approx(math.sqrt(100**2 + 500**2 + 100**2))
    assert info["visible"]
    # by hand: flying West, the target is 500 m ahead, 100 m to the right (North) and 100 m below,
    # so it appears at f * (100/500, 100/500) px, right of and below the centre
    f = env.unwrapped.camera_f
    np.testing.assert_allclose(info["pixel_true"], [f / 5, f / 5], rtol=1e-12)
    assert info["eta"] == pytest.approx(math.atan2(100, 500)) and info["xi"] == pytest.approx(
        -math.atan2(100, math.hypot(500, 100))
    )


# ---------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "action",
    [
        np.array([np.nan, 0.0]),
        np.array([0.0, np.inf]),
        np.array([-np.inf, 0.0]),
        np.zeros(3),
        np.zeros((1, 2)),
        np.zeros(1),
        0.0,
        "up",
    ],
    ids=["nan", "inf", "-inf", "shape3", "shape1x2", "shape1", "scalar", "str"],
)
def test_bad_actions_raise_value_error(action):
    env = gym.make("UAVTrack-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


def test_step_before_reset_and_after_the_end_raises():
    env = UAVTrackEnv(preset="paper")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    wrapped = gym.make("UAVTrack-v0")
    with pytest.raises((RuntimeError, gym.error.ResetNeeded)):
        wrapped.step(np.zeros(2))
    env.reset(seed=0)
    while True:
        _, _, term, trunc, _ = env.step(np.array([0.785, 0.0]))  # hard roll: target lost soon
        if term or trunc:
            break
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))


def test_out_of_bounds_actions_are_clipped():
    a = gym.make("UAVTrack-Paper-v0", sigma_px=0.0).unwrapped
    b = gym.make("UAVTrack-Paper-v0", sigma_px=0.0).unwrapped
    a.reset(seed=1)
    b.reset(seed=1)
    hi = a.action_space.high.astype(np.float64)
    for _ in range(10):
        oa, ra, *_, ia = a.step(np.array([5.0, -7.0]))
        ob, rb, *_, ib = b.step(np.array([hi[0], -hi[1]]))
        np.testing.assert_allclose(oa, ob, rtol=0, atol=1e-6)
        assert ra == pytest.approx(rb, abs=1e-6)
        np.testing.assert_allclose(ia["uav_attitude"], ib["uav_attitude"], atol=1e-7)


# ---------------------------------------------------------------------------- info


INFO_SHAPES = {
    "wind_ned": (3,),
    "wind_steady_ned": (3,),
    "uav_ned": (3,),
    "uav_attitude": (3,),
    "target_ned": (3,),
    "range": (),
    "rho": (),
    "eta": (),
    "xi": (),
    "pixel_true": (2,),
    "visible": (),
    "detectable": (),
}


@pytest.mark.parametrize("env_id", IDS)
def test_info_keys_shapes_and_consistency(env_id):
    env = gym.make(env_id)
    obs, info = env.reset(seed=3)
    keys = set(info)  # the same keys at every step, reset included (Tianshou's buffer needs that)
    assert keys == {*INFO_SHAPES, "time", "detected", "reward_terms", "end_reason"}
    assert info["reward_terms"] == dict.fromkeys(REWARD_TERMS, 0.0) and info["end_reason"] == ""
    steps = 0
    while True:
        assert set(info) == keys
        for k, shape in INFO_SHAPES.items():
            assert np.shape(info[k]) == shape, k
            assert np.all(np.isfinite(info[k])), k
        # numpy values, not Python floats and bools (TorchRL's info readers build specs from them)
        for key in INFO_KEYS:
            v = info[key.name]
            if isinstance(key.rows, tuple):
                assert type(v) is np.ndarray and v.dtype == np.float64, key.name
            else:
                assert type(v) is (np.bool_ if key.kind is bool else np.float64), (key.name, type(v))
        assert set(info["reward_terms"]) == set(REWARD_TERMS)
        assert all(type(v) is np.float64 for v in info["reward_terms"].values())
        # the truth is self-consistent, from first principles
        d = info["target_ned"] - info["uav_ned"]
        phi, gamma, chi = info["uav_attitude"]
        assert info["range"] == pytest.approx(np.linalg.norm(d), rel=1e-12)
        # rho = V_g / r with V_g the ground speed: the airspeed 15 along the body's (chi, gamma) plus the
        # wind (the wind triangle, ERRATA 15; 15 m/s in still air)
        v = 15.0 * np.array([math.cos(chi) * math.cos(gamma), math.sin(chi) * math.cos(gamma), -math.sin(gamma)])
        assert info["rho"] == pytest.approx(np.linalg.norm(v + info["wind_ned"]) / np.linalg.norm(d), rel=1e-12)
        eta = np.angle(np.exp(1j * (math.atan2(d[1], d[0]) - chi)))
        assert np.angle(np.exp(1j * (info["eta"] - eta))) == pytest.approx(0.0, abs=1e-9)
        assert info["xi"] == pytest.approx(-math.atan2(d[2], math.hypot(d[0], d[1])), abs=1e-9)
        if info["visible"]:
            px = info["pixel_true"]
            assert np.all(np.abs(px) <= 320.0)
            e2, x2 = camera.pixels_to_angles(px[0], px[1], phi, gamma, env.unwrapped.camera_f)
            assert np.angle(np.exp(1j * (e2 - info["eta"]))) == pytest.approx(0.0, abs=1e-9)
            assert x2 == pytest.approx(info["xi"], abs=1e-9)
        obs, r, term, trunc, info = env.step(centring_action(obs))
        steps += 1
        if term or trunc:
            assert info["end_reason"] in task.END_REASONS[1:]
            break
        assert info["end_reason"] == ""
    assert steps > 100


# ---------------------------------------------------------------------------- determinism


def test_seeded_determinism_300_steps():
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (300, 2)) * [0.8, 0.5]
    runs = []
    for _ in range(2):
        env = gym.make("UAVTrack-Maneuver-v0")
        runs.append(_run(env, lambda obs, k: acts[k], 300, seed=42))
    assert len(runs[0]) == len(runs[1]) > 300
    for (o1, r1, t1, tr1, i1), (o2, r2, t2, tr2, i2) in zip(*runs, strict=True):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and t1 == t2 and tr1 == tr2
        _assert_info_equal(i1, i2)
    # a different seed gives a different episode
    other = _run(gym.make("UAVTrack-Maneuver-v0"), lambda obs, k: acts[k], 5, seed=43)
    assert not np.array_equal(other[0][4]["target_ned"], runs[0][0][4]["target_ned"])


def test_target_path_and_noise_do_not_depend_on_the_actions():
    # a manoeuvring target with missed detections, no delay, so obs pixel - true pixel is the noise
    n = 150
    trajs = []
    for k_phi, k_gamma, wiggle in ((0.8, 1.0, 0.0), (0.4, 0.6, 0.1)):
        env = gym.make("UAVTrack-Maneuver-v0", delay_frames=0)
        obs, info = env.reset(seed=7)
        tgt, noise, det, vis, uav = [info["target_ned"]], [], [], [], []
        for k in range(n):
            a = centring_action(obs, k_phi, k_gamma) + wiggle * math.sin(0.3 * k)
            obs, _, term, trunc, info = env.step(a)
            tgt.append(info["target_ned"])
            uav.append(info["uav_ned"])
            vis.append(info["visible"])
            det.append(obs[2] > 0.5)
            noise.append(obs[:2].astype(np.float64) * 320.0 - info["pixel_true"])
            assert not (term or trunc)
        trajs.append((np.array(tgt), np.array(noise), np.array(det), np.array(vis), np.array(uav)))
    (t1, n1, d1, v1, u1), (t2, n2, d2, v2, u2) = trajs
    assert np.abs(u1 - u2).max() > 1.0  # the UAVs flew differently
    np.testing.assert_array_equal(t1, t2)  # the target's path: bit-identical
    assert np.ptp(t1[:, 0]) > 10  # and it did move
    assert v1.all() and v2.all()
    np.testing.assert_array_equal(d1, d2)  # the same missed detections
    both = d1 & d2
    assert both.sum() > 100
    np.testing.assert_allclose(n1[both], n2[both], atol=2e-4)  # float32 obs: 320 * 2^-24 ~ 2e-5 px
    assert np.std(n1[both]) == pytest.approx(1.0, rel=0.25)  # it is the 1 px noise, not zero


def test_different_actions_fly_differently_but_share_the_seeded_streams():
    a = gym.make("UAVTrack-v0").unwrapped
    b = gym.make("UAVTrack-v0").unwrapped
    a.reset(seed=5)
    b.reset(seed=5)
    for _ in range(20):
        _, _, _, _, ia = a.step(np.array([0.3, 0.0]))
        _, _, _, _, ib = b.step(np.array([-0.3, 0.0]))
    assert np.linalg.norm(ia["uav_ned"] - ib["uav_ned"]) > 1.0
    np.testing.assert_array_equal(ia["target_ned"], ib["target_ned"])


def test_pickle_round_trip_mid_episode():
    env = gym.make("UAVTrack-Maneuver-v0")
    obs, _ = env.reset(seed=11)
    for _ in range(60):
        obs, *_ = env.step(centring_action(obs))
    clone = pickle.loads(pickle.dumps(env))
    rng = np.random.default_rng(1)
    o1 = o2 = obs
    for _ in range(200):
        wiggle = rng.normal(0, 0.05, 2)
        s1 = env.step(centring_action(o1) + wiggle)
        s2 = clone.step(centring_action(o2) + wiggle)
        o1, o2 = s1[0], s2[0]
        np.testing.assert_array_equal(o1, o2)
        assert s1[1:4] == s2[1:4]
        _assert_info_equal(s1[4], s2[4])
        if s1[2] or s1[3]:
            o1, _ = env.reset()
            o2, _ = clone.reset()
            np.testing.assert_array_equal(o1, o2)


# ---------------------------------------------------------------------------- integration accuracy


def test_default_step_matches_a_10ms_integration_over_a_full_paper_episode():
    # TaskParams.rk4_substeps = 1 at 20 Hz (one 50 ms RK4 step per frame) vs 5 substeps (dt = 10 ms),
    # closed loop, noise-free so both runs see the same inputs until they diverge
    pix, reasons = [], []
    for sub in (1, 5):
        env = gym.make("UAVTrack-Paper-v0", sigma_px=0.0, rk4_substeps=sub)
        obs, info = env.reset(seed=0)
        p = [info["pixel_true"]]
        while True:
            obs, _, term, trunc, info = env.step(centring_action(obs))
            p.append(info["pixel_true"])
            if term or trunc:
                break
        pix.append(np.array(p))
        reasons.append(info["end_reason"])
    assert reasons[0] == reasons[1]
    n = min(len(pix[0]), len(pix[1]))
    assert abs(len(pix[0]) - len(pix[1])) <= 1 and n > 1000  # a full (about a minute) episode
    err = np.abs(pix[0][:n] - pix[1][:n]).max()
    assert err < 0.1, f"max pixel difference {err:.3g} px"


# ---------------------------------------------------------------------------- episode ends


def _episode(env, policy, seed=0, max_steps=100_000):
    obs, info = env.reset(seed=seed)
    infos, rewards = [info], []
    for _ in range(max_steps):
        obs, r, term, trunc, info = env.step(policy(obs))
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            return infos, rewards, term, trunc
    raise AssertionError("episode did not end")


def test_end_crashed_diving_at_max_rate():
    env = gym.make("UAVTrack-v0", lost_frames=10**6, min_range=0.0)
    infos, rewards, term, trunc = _episode(env, lambda o: np.array([0.0, -0.5]))
    last = infos[-1]
    assert term and not trunc and last["end_reason"] == "crashed"
    assert -last["uav_ned"][2] < 0.0 <= -infos[-2]["uav_ned"][2]
    assert last["uav_attitude"][1] == pytest.approx(-math.radians(45))
    assert last["reward_terms"]["end"] == -20.0


def test_end_crashed_at_a_raised_floor():
    env = gym.make("UAVTrack-Paper-v0", altitude_floor=95.0)
    infos, *_ = _episode(env, lambda o: np.array([0.0, -0.1]))
    assert infos[-1]["end_reason"] == "crashed" and -infos[-1]["uav_ned"][2] < 95.0 <= -infos[-2]["uav_ned"][2]


def test_end_overflight_with_a_centring_law():
    env = gym.make("UAVTrack-Paper-v0")
    infos, rewards, term, trunc = _episode(env, centring_action)
    assert term and infos[-1]["end_reason"] == "overflight"
    assert infos[-1]["range"] < 20.0 <= infos[-2]["range"]
    assert all(i["visible"] for i in infos)
    assert infos[-1]["reward_terms"]["end"] == 0.0  # penalty_overflight defaults to 0


@pytest.mark.parametrize("lost_frames", [1, 7])
def test_end_target_lost_after_lost_frames(lost_frames):
    env = gym.make("UAVTrack-Paper-v0", lost_frames=lost_frames)
    infos, rewards, term, trunc = _episode(env, lambda o: np.array([0.785, 0.0]))  # hard right roll
    assert term and infos[-1]["end_reason"] == "target_lost"
    vis = np.array([i["visible"] for i in infos])
    first_out = int(np.argmin(vis))
    assert not vis[first_out:].any()
    assert len(infos) - 1 == first_out + lost_frames - 1
    assert rewards[-1] == pytest.approx(infos[-1]["reward_terms"]["effort"] - 10.0)


def test_end_time_limit_is_a_truncation():
    env = gym.make("UAVTrack-Paper-v0", time_limit_s=5.0)
    infos, rewards, term, trunc = _episode(env, centring_action)
    assert trunc and not term and infos[-1]["end_reason"] == "time_limit"
    assert len(rewards) == 100 and infos[-1]["time"] == pytest.approx(5.0)


def test_impossible_start_raises_a_clear_error():
    # a 0.5 deg field of view never sees a target 5-27 deg below the horizon at the start
    env = UAVTrackEnv(preset="random", camera={"fov_deg": 0.5})
    with pytest.raises(ValueError, match="in view"):
        env.reset(seed=0)


def test_make_by_module_path_in_a_fresh_interpreter():
    import subprocess
    import sys

    code = (
        "import gymnasium as gym; env = gym.make('uavtrack_env:UAVTrack-Maneuver-v0'); "
        "o, i = env.reset(seed=0); print(o.shape, type(env.unwrapped).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "(8,) UAVTrackEnv"


def test_end_priority_crash_over_lost():
    # both happen on the same frame: crashed wins (documented priority)
    codes = task.end_code_e(
        np.array([-1.0, 50.0, 50.0, -1.0]),
        np.array([100.0, 10.0, 100.0, 10.0]),
        np.array([5, 5, 5, 0]),
        np.array([10, 10, 10, 10]),
        parameter_vector(preset_config("paper")),
    )
    assert [task.END_REASONS[c] for c in codes] == ["crashed", "overflight", "target_lost", "crashed"]


# ---------------------------------------------------------------------------- reward


def test_reward_terms_follow_the_documentation():
    env = gym.make("UAVTrack-Maneuver-v0")
    rng = np.random.default_rng(2)
    obs, info = env.reset(seed=2)
    lo, hi = -20.0 - 0.05, 1.0
    n = 0
    while n < 600:
        a = centring_action(obs) + rng.normal(0, 0.2, 2)
        obs, r, term, trunc, info = env.step(a)
        n += 1
        t = info["reward_terms"]
        assert r == pytest.approx(sum(t.values()), abs=1e-12)
        assert set(t) == {"track", "effort", "end", "band"} and t["band"] == 0.0  # w_band = 0 on this id
        assert lo <= r <= hi
        e = np.hypot(*info["pixel_true"]) / 320.0
        expect = (1.0 - 0.5 * min(e, 1.0)) if info["visible"] else 0.0
        assert t["track"] == pytest.approx(expect, abs=1e-12)
        ac = np.clip(a, [-math.pi / 4, -0.5], [math.pi / 4, 0.5])
        assert t["effort"] == pytest.approx(-0.025 * ((ac[0] / (math.pi / 4)) ** 2 + (ac[1] / 0.5) ** 2), abs=1e-9)
        if term or trunc:
            obs, info = env.reset()


def test_band_term_warns_near_the_band_edges():
    """The band term against its closed form, while the aircraft dives from the ceiling region to the floor."""
    w, margin, floor, ceil = 0.7, 25.0, 40.0, 160.0
    env = gym.make("UAVTrack-Persistent-v0", w_band=w, band_margin=margin, altitude_ceiling=ceil)
    obs, info = env.reset(seed=4)
    seen = set()
    for _ in range(4000):
        gamma = obs[5]
        obs, r, term, trunc, info = env.step(np.array([0.3, np.clip(-0.35 - gamma, -0.5, 0.5)]))
        h = -info["uav_ned"][2]
        d = min(h - floor, ceil - h)
        expect = -w * min(max(1.0 - d / margin, 0.0), 1.0) ** 2
        assert info["reward_terms"]["band"] == pytest.approx(expect, abs=1e-12)
        assert r == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
        seen.add("near" if -w < expect < 0 else ("edge" if expect == -w else "far"))
        if term or trunc:
            break
    assert info.get("end_reason") == "crashed" and seen == {"near", "far", "edge"}


# ---------------------------------------------------------------------------- scenarios and target


@pytest.mark.parametrize("env_id", ["UAVTrack-v0", "UAVTrack-Maneuver-v0"])
def test_random_start_in_view_and_in_range(env_id):
    env = gym.make(env_id)
    p_miss = env.unwrapped.config.sensor.p_miss
    speeds, ranges, detected = [], [], []
    for seed in range(300):
        obs, info = env.reset(seed=seed)
        assert info["visible"]
        detected.append(obs[2])
        d = info["target_ned"] - info["uav_ned"]
        hr = math.hypot(d[0], d[1])
        assert 300.0 <= hr <= 700.0 and 60.0 <= d[2] <= 150.0
        eta = info["eta"]
        assert abs(eta) <= math.radians(20) + 1e-12
        ranges.append(hr)
        speeds.append(env.unwrapped.core.s[0, 11])
    assert np.ptp(ranges) > 300 and 0.0 <= min(speeds) and max(speeds) <= 12.0 and max(speeds) > 11
    assert np.mean(detected) == pytest.approx(1 - p_miss, abs=0.06)  # the first frame can be a miss too


def _never_ending(preset, **kw):
    return preset_config(preset).replace(
        task=preset_config(preset).task.replace(lost_frames=10**6, min_range=0.0, altitude_floor=0.0),
        **kw,
    )


def test_maneuvering_target_stays_within_bounds_and_turns():
    cfg = _never_ending("maneuver")
    tp = cfg.target
    core = BatchCore(cfg, 32)
    core.reset_envs(range(32), range(100, 132))
    dt = core.dt
    pos = [core.s[:, 7:9].copy()]
    for _ in range(int(120 / dt)):
        core.step(np.zeros((32, 2)))
        pos.append(core.s[:, 7:9].copy())
    pos = np.array(pos)  # (T, N, 2)
    vel = np.diff(pos, axis=0) / dt
    speed = np.linalg.norm(vel, axis=-1)
    assert speed.min() >= tp.speed_min - 1e-6 and speed.max() <= tp.speed_max + 1e-6
    assert np.ptp(speed, axis=0).min() > 1.0  # every target changes speed
    heading = np.unwrap(np.arctan2(vel[..., 1], vel[..., 0]), axis=0)
    moving = speed[1:] > 0.5
    turn = np.diff(heading, axis=0)[moving] / dt
    assert np.abs(turn).max() <= tp.turn_rate_max + 1e-3
    assert np.ptp(heading, axis=0).min() > math.radians(30)  # every target turns


def test_constant_velocity_target_keeps_its_velocity():
    env = gym.make("UAVTrack-v0")
    obs, info = env.reset(seed=9)
    p = [info["target_ned"]]
    for _ in range(100):
        obs, *_, info = env.step(centring_action(obs))
        p.append(info["target_ned"])
    v = np.diff(np.array(p), axis=0) / 0.05
    np.testing.assert_allclose(v, np.broadcast_to(v[0], v.shape), atol=1e-9)
    np.testing.assert_allclose(v[:, 2], 0.0)


# ---------------------------------------------------------------------------- sensor model


def test_missed_detection_rate_and_hold():
    p_miss = 0.3
    cfg = _never_ending("random").replace(
        sensor=preset_config("random").sensor.replace(p_miss=p_miss), task=preset_config("random").task
    )
    n = 64
    core = BatchCore(cfg, n)
    core.reset_envs(range(n), range(n))
    det, vis = [], []
    prev = core.obs.copy()
    for _ in range(150):
        obs, *_, code, _ = core.step(centring_action(core.obs))
        live = code == 0
        d = obs[:, 2] > 0.5
        det.append(d[live])
        vis.append(info_batch(core, stepped=False)["visible"][live])
        miss = live & ~d
        # a missed detection holds the last pixels and counts the time since the detection
        np.testing.assert_array_equal(obs[miss, :2], prev[miss, :2])
        np.testing.assert_allclose(obs[miss, 3], prev[miss, 3] + 0.05, atol=1e-5)
        np.testing.assert_array_equal(obs[live & d, 3], 0.0)
        done = np.flatnonzero(~live)
        if len(done):
            core.reset_envs(done, 1000 + done + len(det) * n)
        prev = core.obs.copy()
    det, vis = np.concatenate(det), np.concatenate(vis)
    assert not det[~vis].any()
    assert vis.sum() > 5000
    assert 1 - det[vis].mean() == pytest.approx(p_miss, abs=0.025)


@pytest.mark.parametrize("k", [1, 3])
def test_delay_of_k_frames_shifts_the_observation(k):
    # the k = 0 run is flown closed loop; the delayed run replays its actions on the same seed
    obs, acts = {}, []
    for delay in (0, k):
        env = gym.make("UAVTrack-Maneuver-v0", delay_frames=delay)
        o, _ = env.reset(seed=21)
        seq = [o]
        for j in range(200):
            if delay == 0:
                acts.append(centring_action(o))
            o, _, term, trunc, _ = env.step(acts[j])
            seq.append(o)
            assert not (term or trunc)
        obs[delay] = np.array(seq)
    assert (obs[0][:, 2] == 0).sum() > 5  # missed detections are shifted too
    # the reset frame's detection is handed over at once; frames 1..k bring no fresh detection
    np.testing.assert_array_equal(obs[k][0], obs[0][0])
    assert np.all(obs[k][1 : k + 1, 2] == 0.0)
    np.testing.assert_array_equal(obs[k][1 : k + 1, :2], np.repeat(obs[0][:1, :2], k, axis=0))
    np.testing.assert_allclose(obs[k][1 : k + 1, 3], 0.05 * np.arange(1, k + 1), rtol=1e-6)
    # from frame k+1 on, pixels and flag are those of k frames earlier; 4-7 are now
    np.testing.assert_array_equal(obs[k][k + 1 :, :3], obs[0][1:-k, :3])
    np.testing.assert_array_equal(obs[k][:, 4:], obs[0][:, 4:])
    assert not np.array_equal(obs[k][:, :2], obs[0][:, :2])


# ---------------------------------------------------------------------------- observation


def test_observation_is_onboard_quantities_only():
    env = gym.make("UAVTrack-Paper-v0", sigma_px=0.0)
    obs, info = env.reset(seed=0)
    for _ in range(200):
        o_prev = obs
        obs, _, term, trunc, info = env.step(centring_action(obs))
        assert obs.dtype == np.float32 and obs.shape == (8,)
        phi, gamma, chi = info["uav_attitude"]
        np.testing.assert_allclose(obs[:2], info["pixel_true"] / 320.0, rtol=1e-6)  # sigma 0, no delay
        assert obs[2] == 1.0 and obs[3] == 0.0
        np.testing.assert_allclose(obs[4:8], [phi, gamma, 15.0, -info["uav_ned"][2]], rtol=1e-6)
        assert env.observation_space.contains(obs) and o_prev is not obs
    # invariance: translating the whole world or changing the target's velocity changes nothing the UAV
    # senses at the start; translating it never does
    base = preset_config("paper")
    sc = base.scenario
    moved = base.replace(
        scenario=sc.replace(
            paper_uav_ne=(sc.paper_uav_ne[0] + 1234.0, sc.paper_uav_ne[1] - 777.0),
            paper_target_ne=(sc.paper_target_ne[0] + 1234.0, sc.paper_target_ne[1] - 777.0),
        )
    )
    fast = base.replace(scenario=sc.replace(paper_target_speed=0.0, paper_target_heading_deg=123.0))
    envs = [UAVTrackEnv(config=c) for c in (base, moved, fast)]
    obs = [e.reset(seed=4)[0] for e in envs]
    np.testing.assert_allclose(obs[1], obs[0], atol=1e-5)
    np.testing.assert_array_equal(obs[2], obs[0])
    for _ in range(100):
        a = centring_action(obs[0])
        obs = [e.step(a)[0] for e in envs]
        np.testing.assert_allclose(obs[1], obs[0], atol=2e-5)


# ---------------------------------------------------------------------------- fuzz


def test_fuzz_batch_core_100k_steps_finite():
    n, total = 64, 0
    rng = np.random.default_rng(2024)
    for j, env_id in enumerate(IDS):
        env = UAVTrackEnv(preset=uavtrack_env.ENV_IDS[env_id])
        space = env.observation_space
        core = BatchCore(env.config, n)
        seeds = iter(range(j * 10**6, (j + 1) * 10**6))
        core.reset_envs(range(n), [next(seeds) for _ in range(n)])
        high = env.action_space.high.astype(np.float64)
        for _ in range(521):
            # random actions, a third of them out of the bounds (clipped), half of the rest centring
            a = rng.uniform(-1.5, 1.5, (n, 2)) * high
            mix = rng.random(n) < 0.5
            a[mix] = centring_action(core.obs[mix]) + rng.normal(0, 0.1, (mix.sum(), 2))
            obs, reward, term, trunc, code, terms = core.step(a)
            total += n
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
            assert np.all(obs >= space.low) and np.all(obs <= space.high)
            tk = env.config.task
            low = -max(tk.penalty_crash, tk.penalty_lost, tk.penalty_overflight) - tk.w_effort - tk.w_band
            assert np.all(reward >= low) and np.all(reward <= tk.w_view)
            done = np.flatnonzero(term | trunc)
            if len(done):
                core.reset_envs(done, [next(seeds) for _ in done])
                assert np.all(np.isfinite(core.obs))
    assert total >= 100_000


def test_fuzz_single_env_finite():
    rng = np.random.default_rng(99)
    for env_id in IDS:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
        for _ in range(700):
            a = rng.uniform(-1.2, 1.2, 2) * env.action_space.high
            obs, r, term, trunc, info = env.step(a)
            assert np.all(np.isfinite(obs)) and math.isfinite(r) and env.observation_space.contains(obs)
            if term or trunc:
                obs, _ = env.reset(seed=int(rng.integers(1 << 30)))
