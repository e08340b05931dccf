"""Target models as a registry, and the end conditions as flags.

The recipe of ``docs/developing.md`` ("Adding a target model") followed once: a test-only
model, a target that circles, registered here and stepped through every front end (the
single env from ``gym.make``, the Gymnasium vector env, the SB3 VecEnv), its motion
compared with the circle the model prescribes.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401 (registers the ids)
from agents.harness.metrics import is_persistent
from uavtrack_env import config_of, targets
from uavtrack_env.dynamics import TE, TH, TN, TV
from uavtrack_env.params import LOST_FRAMES_NEVER, TargetParams, TaskParams
from uavtrack_env.sb3 import make_sb3_vec_env

# --------------------------------------------------------------------------- the test-only model (recipe steps 1-4)
CIRCLING = "test_circling"


def _circle_data(target, rng):
    """Per-env data: the turn's direction, +1 (right) or -1 (left), one draw of the target stream."""
    return {"direction": 1.0 if rng.random() < 0.5 else -1.0}


def _circle(rng, target, frame_rate, x, data):
    """One segment for ever: turn at turn_rate_max in the env's direction, the start's speed held."""
    return targets.FOREVER, data["direction"] * target.turn_rate_max, x[targets.SPEED]


@pytest.fixture
def circling():
    model = targets.register(
        targets.TargetModel(
            name=CIRCLING,
            params=("turn_rate_max",),
            first=_circle,
            new_data=_circle_data,
            doc="test only: a circle at turn_rate_max, the direction drawn per episode",
        )
    )
    yield model
    targets.unregister(CIRCLING)


OMEGA = 0.15  # [rad/s]
SETTINGS = dict(model=CIRCLING, turn_rate_max=OMEGA, speed_min=4.0, speed_max=10.0, time_limit_s=10.0)
KEEP_GOING = dict(ends_on_target_lost=False, ends_on_overflight=False)  # level flight loses the target


def _circle_positions(start, direction, dt, frames):
    """The model's circle in closed form from the start (t_n, t_e, heading, speed): n, e (frames, 2)."""
    n0, e0, h0, v = start
    w = direction * OMEGA
    h = h0 + w * dt * np.arange(1, frames + 1)
    return np.stack([n0 + v / w * (np.sin(h) - np.sin(h0)), e0 - v / w * (np.cos(h) - np.cos(h0))], axis=-1)


def _check(core, starts, seen, dt):
    """Every env's target positions (frames, n, 2) on its model circle, the direction its per-env data's."""
    directions = np.array([core.target_data[i]["direction"] for i in range(core.n)])
    assert set(directions) <= {-1.0, 1.0}
    for i in range(core.n):
        want = _circle_positions(starts[i], directions[i], dt, len(seen))
        np.testing.assert_allclose(seen[:, i], want, rtol=0, atol=1e-6)
    return directions


def _start(core):
    s = core.sT
    return [(s[TN, i], s[TE, i], s[TH, i], s[TV, i]) for i in range(core.n)]


def test_the_circling_model_through_gym_make(circling):
    env = gym.make("UAVTrack-v0", **SETTINGS, **KEEP_GOING)
    core = env.unwrapped.core
    assert core.target_model is circling
    directions = []
    for seed in range(6):
        env.reset(seed=seed)
        starts, seen, done = _start(core), [], False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(2, np.float32))
            seen.append(info["target_ned"][:2])
            done = term or trunc
        assert info["end_reason"] == "time_limit" and len(seen) == env.unwrapped.config.frame_steps
        directions += list(_check(core, starts, np.array(seen)[:, None], env.unwrapped.frame_dt))
    assert set(directions) == {-1.0, 1.0}  # the per-env data varies with the episode


def test_the_circling_model_through_the_vector_env(circling):
    n = 8
    env = gym.make_vec("UAVTrack-v0", num_envs=n, vectorization_mode="vector_entry_point", **SETTINGS, **KEEP_GOING)
    core = env.unwrapped.core
    env.reset(seed=3)
    starts, seen = _start(core), []
    for _ in range(env.unwrapped.config.frame_steps):
        _, _, term, trunc, info = env.step(np.zeros((n, 2), np.float32))
        seen.append(np.array(info["target_ned"])[:, :2])
    assert trunc.all() and not term.any()
    directions = _check(core, starts, np.array(seen), env.unwrapped.frame_dt)
    assert set(directions) == {-1.0, 1.0}


def test_the_circling_model_through_the_sb3_vecenv(circling):
    n = 8
    venv = make_sb3_vec_env("UAVTrack-v0", n_envs=n, seed=5, monitor=False, **SETTINGS, **KEEP_GOING)
    venv.reset()
    core = venv.core
    starts, seen = _start(core), []
    for _ in range(core.config.frame_steps - 1):  # the last step auto-resets
        _, _, dones, infos = venv.step(np.zeros((n, 2), np.float32))
        assert not dones.any()
        seen.append(np.array([info["target_ned"][:2] for info in infos]))
    directions = _check(core, starts, np.array(seen), venv.frame_dt)
    assert set(directions) == {-1.0, 1.0}


def test_the_registry_names_the_models_and_refuses_unknown_ones(circling):
    assert targets.names()[:2] == ("constant_velocity", "maneuvering")
    assert CIRCLING in targets.names() and TargetParams(model=CIRCLING).model == CIRCLING
    assert targets.get("maneuvering").speed_lag and not targets.get("constant_velocity").speed_lag
    with pytest.raises(ValueError, match=r"TargetParams.model = 'road_network' must be one of \(.*'test_circling'"):
        config_of("UAVTrack-v0", model="road_network")
    with pytest.raises(ValueError, match="already registered"):
        targets.register(circling)
    targets.unregister(CIRCLING)
    with pytest.raises(ValueError, match="TargetParams.model"):
        TargetParams(model=CIRCLING)


# --------------------------------------------------------------------------- end conditions as flags
def test_end_conditions_are_flags_and_the_former_sentinels_map_to_them():
    pursuit, persistent = config_of("UAVTrack-v0").task, config_of("UAVTrack-Persistent-v1").task
    assert pursuit.ends_on_target_lost and pursuit.ends_on_overflight
    assert not persistent.ends_on_target_lost and not persistent.ends_on_overflight
    assert (pursuit.lost_frames_limit, pursuit.overflight_range) == (1.0, 20.0)
    assert (persistent.lost_frames_limit, persistent.overflight_range) == (np.inf, 0.0)
    assert is_persistent(config_of("UAVTrack-Persistent-v0")) and not is_persistent(config_of("UAVTrack-v0"))
    # a saved config or an override with the former "off" values reads as the flags
    old = TaskParams(lost_frames=LOST_FRAMES_NEVER, min_range=0.0)
    assert not old.ends_on_target_lost and not old.ends_on_overflight
    assert TaskParams(lost_frames=7, min_range=5.0).ends_on_target_lost
    assert config_of("UAVTrack-v0", lost_frames=10**6, min_range=0.0) == config_of(
        "UAVTrack-v0", lost_frames=10**6, min_range=0.0, **KEEP_GOING
    )
    # a threshold given without its flag turns its end on (as the threshold alone did before the flags)
    on = config_of("UAVTrack-Persistent-v1", lost_frames=20).task
    assert on.ends_on_target_lost and on.lost_frames_limit == 20.0 and not on.ends_on_overflight
    on = persistent.replace(min_range=15.0)
    assert on.ends_on_overflight and on.overflight_range == 15.0 and not on.ends_on_target_lost
    assert not config_of("UAVTrack-Persistent-v1", lost_frames=20, ends_on_target_lost=False).task.ends_on_target_lost
    with pytest.raises(ValueError, match=r"TaskParams.ends_on_overflight = 0 must be True or False"):
        TaskParams(ends_on_overflight=0)


@pytest.mark.parametrize("flag, reason", [("ends_on_target_lost", "target_lost"), ("ends_on_overflight", "overflight")])
def test_a_flag_turns_its_end_off(flag, reason):
    """The paper's start under zero commands ends on loss of view; a dive at the target (GL_range's
    law) in an overflight. With the flag off, that end never comes."""
    from baselines import POLICIES

    def run(**kw):
        env = gym.make("UAVTrack-Paper-v0", sigma_px=0.0, **kw)
        policy = POLICIES["gl_range"](env) if reason == "overflight" else None
        obs, _ = env.reset(seed=0)
        reasons = []
        for _ in range(env.unwrapped.config.frame_steps):
            a = policy.predict(obs)[0] if policy else np.zeros(2, np.float32)
            obs, _, term, trunc, info = env.step(a)
            reasons.append(info["end_reason"])
            if term or trunc:
                break
        return reasons[-1]

    assert run() == reason
    assert run(**{flag: False}) != reason
