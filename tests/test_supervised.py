"""The supervised laws (baselines.supervised): state machine, altitude band, policy protocol."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401
from baselines import POLICIES, SupervisedGLRange, SupervisedGLSliding
from baselines.policy import Constants
from baselines.supervisor import BREAK_OFF, REACQUIRE, REPOSITION, SEARCH, TRACK, altitude_guard
from uavtrack_env.vector_env import UAVTrackVectorEnv

SUPERVISED = ("supervised_gl_sliding", "supervised_gl_range")
PERSISTENT = ("UAVTrack-Persistent-v0", "UAVTrack-Persistent-Maneuver-v0")


def _runs(modes):
    """The sequence of distinct consecutive modes."""
    return [int(m) for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]


def _handback(modes, after, source=REACQUIRE):
    """(first, end): the first TRACK stint entered from ``source`` after frame ``after``."""
    back = after + np.flatnonzero((modes[after + 1 :] == TRACK) & (modes[after:-1] == source))[0] + 1
    stint = modes[back:] == TRACK
    return back, back + (int(np.argmin(stint)) if not stint.all() else stint.size)


def _is_subsequence(pattern, seq):
    it = iter(seq)
    return all(any(x == p for x in it) for p in pattern)


# --------------------------------------------------------------------------- protocol
def test_registered_under_their_names():
    assert POLICIES["supervised_gl_sliding"] is SupervisedGLSliding
    assert POLICIES["supervised_gl_range"] is SupervisedGLRange


@pytest.mark.parametrize("name", SUPERVISED)
def test_predict_protocol_single_and_batched(name):
    env = gym.make("UAVTrack-Persistent-Maneuver-v0")
    policy = POLICIES[name](env)
    with pytest.raises(RuntimeError):
        policy.diagnostics()
    obs, _ = env.reset(seed=5)
    action, state = policy.predict(obs, state="s", episode_start=[True])
    assert state == "s"
    assert action.shape == (2,) and action.dtype == np.float32 and env.action_space.contains(action)
    d = policy.diagnostics()
    assert {"range_hat", "eta", "xi", "mode"} <= set(d)
    assert all(np.shape(v) == (1,) for v in d.values())
    assert d["mode"].dtype.kind == "i" and d["mode"][0] == TRACK  # the episode starts with a detection
    batch = np.stack([obs, obs, obs])
    actions, _ = policy.predict(batch)
    assert actions.shape == (3, 2) and actions.dtype == np.float32
    assert np.allclose(actions, actions[0])  # identical rows, identical commands
    assert policy.diagnostics()["mode"].shape == (3,)
    with pytest.raises(ValueError):
        policy.predict(batch, episode_start=np.ones(2, dtype=bool))
    with pytest.raises(ValueError):
        policy.predict(np.zeros((3, 9)))
    bad = batch.copy()
    bad[1, 9] = np.nan
    with pytest.raises(ValueError):
        policy.predict(bad)


@pytest.mark.parametrize("name", SUPERVISED)
def test_batched_policy_equals_one_policy_per_env(name):
    """Rows never leak into each other: a batch of 3 gives each env's own single-env commands."""
    seeds = (11, 12, 13)
    envs = [gym.make("UAVTrack-Persistent-Maneuver-v0") for _ in seeds]
    obs = np.stack([e.reset(seed=s)[0] for e, s in zip(envs, seeds, strict=True)])
    batch = POLICIES[name](envs[0])
    singles = [POLICIES[name](e) for e in envs]
    start = np.ones(3, dtype=bool)
    for _ in range(300):
        a_batch, _ = batch.predict(obs, episode_start=start)
        for i, e in enumerate(envs):
            a_i, _ = singles[i].predict(obs[i], episode_start=[start[i]])
            np.testing.assert_allclose(a_batch[i], a_i, rtol=1e-6, atol=1e-7)
            obs[i] = e.step(a_batch[i])[0]
        np.testing.assert_array_equal(batch.diagnostics()["mode"], [s.diagnostics()["mode"][0] for s in singles])
        start[:] = False


@pytest.mark.parametrize("env_id", PERSISTENT)
@pytest.mark.parametrize("name", ["gl_sliding", "gl_range"])
def test_plain_laws_run_on_the_persistent_ids(name, env_id):
    env = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    policy = POLICIES[name](env)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 11)
    for _ in range(200):
        action, _ = policy.predict(obs)
        assert action.shape == (4, 2) and np.all(np.isfinite(action))
        assert np.all(np.abs(action) <= env.single_action_space.high)
        obs, *_ = env.step(action)


@pytest.mark.parametrize("name", SUPERVISED)
def test_classic_ids_get_the_law_while_the_guard_is_idle(name):
    """Without the navigation entries: the plain law's commands, mode TRACK (high above the floor)."""
    env = gym.make("UAVTrack-v0", altitude_floor=20.0)
    sup, law = POLICIES[name](env), POLICIES[name.removeprefix("supervised_")](env)
    obs, _ = env.reset(seed=2)
    for k in range(100):
        a, _ = sup.predict(obs, episode_start=[k == 0])
        b, _ = law.predict(obs, episode_start=[k == 0])
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
        assert sup.diagnostics()["mode"][0] == TRACK
        obs, _, term, trunc, _ = env.step(a)
        assert not (term or trunc)


# --------------------------------------------------------------------------- altitude guard
def test_guard_pull_out_matches_the_kinematic_margin():
    """From the edge of the admissible set (gamma0, h = floor + margin + V/G (1 - cos gamma0)) the guard's
    pull-out levels off at the protected floor: its margin is the kinematics', not a larger one."""
    env = gym.make("UAVTrack-Persistent-v0")
    c = Constants.from_config(env.unwrapped.config)
    G = 0.9 * c.gamma_dot_max
    gamma, h, low = math.radians(-40.0), None, np.inf
    h = c.floor + c.guard_margin + c.V_g / G * (1.0 - math.cos(gamma))
    dt = c.dt
    for _ in range(200):  # the aircraft's vertical kinematics, RK-free (small dt): h' = V sin gamma
        gd, g_lo, _ = altitude_guard(-c.gamma_dot_max, h, gamma, c)
        gd = float(np.clip(gd, -c.gamma_dot_max, c.gamma_dot_max))
        h += c.V_g * math.sin(gamma + 0.5 * gd * dt) * dt
        gamma = max(gamma + gd * dt, -c.gamma_max)
        low = min(low, h)
    assert c.floor < low
    assert abs(low - (c.floor + c.guard_margin)) < 0.6  # it uses the margin, to within a frame's motion
    assert abs(gamma) < 1e-3  # level at the end


@pytest.mark.parametrize("push", [-1.0, 1.0])
def test_guard_keeps_a_diving_or_climbing_command_in_the_band(push):
    """A command stuck at full dive (or full climb), guarded, on 20 starts: never leaves the band but
    reaches its edge (within 2 m)."""
    env = UAVTrackVectorEnv(20, preset="persistent", time_limit_s=60.0)
    c = Constants.from_config(env.config)
    obs, _ = env.reset(seed=0)
    alt = []
    for _ in range(env.config.frame_steps - 1):
        gd, _, _ = altitude_guard(np.full(20, push * c.gamma_dot_max), obs[:, 7], obs[:, 5], c)
        obs, _, term, trunc, info = env.step(np.stack([np.zeros(20), gd], axis=-1))
        assert not term.any()
        alt.append(-info["uav_ned"][:, 2])
    alt = np.array(alt)
    assert alt.min() >= c.floor and alt.max() <= c.ceiling
    edge = alt.min(axis=0) - c.floor if push < 0 else c.ceiling - alt.max(axis=0)
    assert np.all(edge < 2.0), edge


@pytest.mark.parametrize(("name", "env_id"), [(SUPERVISED[0], PERSISTENT[0]), (SUPERVISED[1], PERSISTENT[1])])
def test_supervisor_never_leaves_the_band_on_50_seeds(name, env_id):
    """50 training seeds, 120 s (2400 frames): every episode has dived to the floor under the guard and
    nearly all have broken off, repositioned and come back (the first break-off comes at 15-50 s unless
    a fast target is followed from behind for longer), and none left the band."""
    n = 50
    env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", time_limit_s=120.0)
    policy = POLICIES[name](env)
    floor, ceiling = env.config.task.altitude_floor, env.config.task.altitude_ceiling
    obs, _ = env.reset(seed=0)
    low, high = np.full(n, np.inf), np.zeros(n)
    seen = np.zeros((n, 5), dtype=bool)
    start = np.ones(n, dtype=bool)
    for _ in range(env.config.frame_steps - 1):
        action, _ = policy.predict(obs, episode_start=start)
        start[:] = False
        seen[np.arange(n), policy.diagnostics()["mode"]] = True
        obs, _, term, _, info = env.step(action)
        assert not term.any(), info.get("end_reason")
        alt = -info["uav_ned"][:, 2]
        low, high = np.minimum(low, alt), np.maximum(high, alt)
    assert low.min() >= floor and high.max() <= ceiling
    assert np.all(low < floor + 3.0)  # the band logic was exercised: the guard held the floor
    cycled = seen[:, [TRACK, BREAK_OFF, REPOSITION, REACQUIRE]].all(axis=1)
    assert cycled.sum() >= 0.9 * n, seen.sum(axis=0)
    assert np.all(policy.diagnostics()["breakoffs"][cycled] >= 1)


# --------------------------------------------------------------------------- the state machine
def _episode(name, script, frames, seed=3, env_id="UAVTrack-Persistent-v0", **overrides):
    """Run ``name`` for ``frames``; ``script(k, policy, action) -> action`` may override it."""
    env = gym.make(env_id, **overrides)
    policy = POLICIES[name](env)
    obs, info = env.reset(seed=seed)
    modes, detected, visible = [], [], []
    for k in range(frames):
        action, _ = policy.predict(obs, episode_start=[k == 0])
        modes.append(int(policy.diagnostics()["mode"][0]))
        obs, _, term, trunc, info = env.step(script(k, policy, action))
        assert not term
        detected.append(obs[2] > 0.5)
        visible.append(bool(info["visible"]))
    return np.array(modes), np.array(detected), np.array(visible), policy


@pytest.mark.parametrize("name", SUPERVISED)
def test_a_full_racetrack_breaks_off_repositions_and_reacquires(name):
    """A 4 m/s target: the law tracks it, the supervisor breaks off, goes back behind it, turns and finds it."""
    modes, detected, visible, policy = _episode(
        name, lambda k, p, a: a, 2400, target={"speed_min": 4.0, "speed_max": 4.0}
    )
    assert _is_subsequence([TRACK, BREAK_OFF, REPOSITION, REACQUIRE, TRACK], _runs(modes)), _runs(modes)
    back, end = _handback(modes, 0)
    assert end - back > 5 * 20  # tracked again after the reacquisition, for more than 5 s
    assert detected[back:end].mean() > 0.9 and visible[back:end].mean() > 0.9
    assert policy.diagnostics()["reacquisitions"][0] >= 1
    assert visible.mean() > 0.5
    env = gym.make("UAVTrack-Persistent-v0")
    policy.predict(env.reset(seed=4)[0], episode_start=[True])  # a new episode: its counts start at 0
    d = policy.diagnostics()
    assert d["reacquisitions"][0] == d["breakoffs"][0] == d["searches"][0] == 0
    assert d["mode"][0] == TRACK


@pytest.mark.parametrize("name", SUPERVISED)
def test_scripted_loss_is_reacquired(name):
    """Frames 100-220 fly a hard turn (the target leaves the image); after it the supervisor turns back
    to the predicted target (REACQUIRE) and hands back to TRACK on the detection."""

    def turn_away(k, policy, action):
        return np.array([0.78, 0.0], dtype=np.float32) if 100 <= k < 220 else action

    modes, detected, visible, _ = _episode(name, turn_away, 700)
    assert modes[:100].tolist() == [TRACK] * 100
    assert not visible[150:220].any()  # lost for real
    assert modes[219] == REACQUIRE
    after = _runs(modes[100:])
    assert after[:3] == [TRACK, REACQUIRE, TRACK], after
    back, end = _handback(modes, 100)
    assert detected[back] and end - back > 5 * 20 and visible[back:end].mean() > 0.9
    assert back < 220 + 10 * 20  # within 10 s of the end of the scripted turn


@pytest.mark.parametrize("name", SUPERVISED)
def test_a_wrong_track_is_searched_for(name):
    """The track is moved 300 m to the side while the target is out of view: REACQUIRE points the camera
    at an empty spot, finds nothing, SEARCH turns a full circle and finds the target (TRACK)."""

    def turn_away_and_corrupt(k, policy, action):
        if k == 219:
            policy.supervisor.nav.tracker.x[:, :2] += 300.0 * np.array([[0.6, 0.8]])
        return np.array([0.78, 0.0], dtype=np.float32) if 100 <= k < 220 else action

    modes, detected, visible, _ = _episode(name, turn_away_and_corrupt, 1200)
    after = _runs(modes[220:])
    assert _is_subsequence([REACQUIRE, SEARCH, TRACK], after), after
    back, end = _handback(modes, 220, source=SEARCH)
    assert detected[back] and end - back > 5 * 20 and visible[back:end].mean() > 0.9


@pytest.mark.parametrize("name", SUPERVISED)
def test_range_estimate_is_the_tracked_slant_range(name):
    """``range_hat`` (dead reckoning + geolocation fixes + tracker) against the true range, 30 s of TRACK."""
    env = gym.make("UAVTrack-Persistent-v0")
    policy = POLICIES[name](env)
    obs, info = env.reset(seed=8)
    err = []
    for k in range(600):
        action, _ = policy.predict(obs, episode_start=[k == 0])
        err.append(policy.diagnostics()["range_hat"][0] / info["range"] - 1.0)  # info: the state obs is of
        obs, _, _, _, info = env.step(action)
    err = np.abs(err[20:])
    assert np.all(np.isfinite(err)) and err.max() < 0.03, err.max()
