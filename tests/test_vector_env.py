"""UAVTrackVectorEnv: equivalence with N single envs, Gymnasium vector-env conventions,
and the two step back ends (numba, numpy) against each other."""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import uavtrack_env
from uavtrack_env import core, dynamics, seeding
from uavtrack_env.core import BatchCore
from uavtrack_env.env import UAVTrackEnv
from uavtrack_env.presets import preset_config
from uavtrack_env.state import REWARD_TERMS
from uavtrack_env.vector_env import UAVTrackVectorEnv

NEEDS_FAST = 'the numba back end needs the fast extra: pip install -e ".[fast]"'

IDS = list(uavtrack_env.ENV_IDS)
SHORT = {"time_limit_s": 4.0}  # 80 frames: time limits and autoresets come quickly


def hard_actions(rng, n, t):
    """Random actions with a few envs pinned to manoeuvres that lose the target or crash."""
    a = rng.uniform(-1.2, 1.2, (n, 2)) * np.array([0.8, 0.5])
    a[0] = (1.0, 0.0)  # hard roll: the target leaves the image
    if n > 1:
        a[1] = (0.0, -0.6 if t % 60 < 40 else 0.6)  # dive
    return a.astype(np.float32)


def assert_infos_equal(a, b, path="infos"):
    """``a`` our vector infos, ``b`` SyncVectorEnv's of single envs: the same keys, dtypes and values."""
    assert set(a) == set(b), f"{path}: keys differ {sorted(set(a) ^ set(b))}"
    for k in a:
        x, y = a[k], b[k]
        if isinstance(y, np.ndarray) and y.dtype == object and x.dtype == np.bool_:
            # SyncVectorEnv stacks np.bool_ values (the single env's) into an object array: np.bool_ is
            # no np.number; entries without an info stay None (ours: False)
            assert all(v is None or type(v) is np.bool_ for v in y), f"{path}[{k}]"
            y = np.array([False if v is None else v for v in y], dtype=np.bool_)
        if isinstance(x, dict):
            assert_infos_equal(x, y, f"{path}[{k}]")
        elif x.dtype == object:
            for u, v in zip(x, y, strict=True):
                if isinstance(u, np.ndarray) or isinstance(v, np.ndarray):
                    np.testing.assert_allclose(u, v, rtol=0, atol=1e-9, err_msg=f"{path}[{k}]")
                else:
                    assert u == v, f"{path}[{k}]: {u!r} != {v!r}"
        else:
            assert x.dtype == y.dtype, f"{path}[{k}]: dtype {x.dtype} != {y.dtype}"
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9, err_msg=f"{path}[{k}]")


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("env_id", IDS)
def test_equals_independent_single_envs_across_autoresets(env_id, mode):
    n, steps = 4, 170
    ours = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **SHORT)
    # reference: Gymnasium's SyncVectorEnv looping over n independent single envs
    ref = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **SHORT)
    o1, i1 = ours.reset(seed=11)
    o2, i2 = ref.reset(seed=11)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-9)
    assert_infos_equal(i1, i2)
    rng = np.random.default_rng(5)
    n_term = n_trunc = 0
    for t in range(steps):
        a = hard_actions(rng, n, t)
        r1, r2 = ours.step(a), ref.step(a)
        for x, y, name in zip(r1[:4], r2[:4], ("obs", "reward", "terminated", "truncated"), strict=True):
            assert x.shape == y.shape and x.dtype == y.dtype, name
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9, err_msg=f"{name} at step {t}")
        assert_infos_equal(r1[4], r2[4], f"infos at step {t}")
        n_term += int(r1[2].sum())
        n_trunc += int(r1[3].sum())
    # the comparison crossed autoresets (the persistent ids end only on leaving the altitude band)
    persistent = "Persistent" in env_id
    assert (n_term >= 3 or persistent) and n_trunc >= 2, (n_term, n_trunc)


def test_make_vec_returns_the_native_vector_env_and_spaces():
    for mode in (None, "vector_entry_point"):
        env = gym.make_vec("UAVTrack-v0", num_envs=3, vectorization_mode=mode)
        assert isinstance(env.unwrapped, UAVTrackVectorEnv)
    single = UAVTrackEnv(preset="random")
    assert env.num_envs == 3
    assert env.single_observation_space == single.observation_space
    assert env.single_action_space == single.action_space
    assert env.observation_space == batch_space(single.observation_space, 3)
    assert env.action_space == batch_space(single.action_space, 3)
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs, info = env.reset(seed=0)
    assert obs.shape == (3, 8) and obs.dtype == np.float32 and obs in env.observation_space
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    assert obs in env.observation_space and rew.shape == (3,) and rew.dtype == np.float64
    assert term.dtype == np.bool_ and trunc.dtype == np.bool_
    for key in ("uav_ned", "uav_attitude", "target_ned", "range", "rho", "eta", "xi", "pixel_true", "visible"):
        assert info[key].shape[0] == 3 and info["_" + key].all(), key
    assert info["uav_ned"].shape == (3, 3) and info["pixel_true"].shape == (3, 2)
    assert set(info["reward_terms"]) >= {"track", "effort", "end"}
    assert env.unwrapped.camera_f == single.camera_f and env.unwrapped.frame_dt == single.frame_dt


def test_seeding_is_reproducible_and_per_env():
    def run(seed):
        env = UAVTrackVectorEnv(4, preset="maneuver")
        out = [env.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for t in range(60):
            out.append(env.step(hard_actions(rng, 4, t))[0])
        return np.array(out)

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    # env i of seed s is env 0 of seed s + i: seeds are per env, s + i
    env = UAVTrackVectorEnv(2, preset="random")
    first = env.reset(seed=[7, 8])[0]
    np.testing.assert_array_equal(first, UAVTrackVectorEnv(2, preset="random").reset(seed=7)[0])
    assert not np.allclose(first[0], first[1])


def _run_until_done(env, rng, max_steps=400):
    for t in range(max_steps):
        out = env.step(hard_actions(rng, env.num_envs, t))
        if (out[2] | out[3]).any():
            return out
    raise AssertionError("no episode ended")


def test_next_step_autoreset():
    env = UAVTrackVectorEnv(3, preset="random", autoreset_mode=AutoresetMode.NEXT_STEP, **SHORT)
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    _, _, term, trunc, info = _run_until_done(env, rng)
    done = term | trunc
    assert info["_end_reason"].all()  # every env carries every key; "" where the episode runs
    assert all(r in ("target_lost", "crashed", "overflight", "time_limit") for r in info["end_reason"][done])
    assert all(r == "" for r in info["end_reason"][~done])
    obs, rew, term2, trunc2, info2 = env.step(hard_actions(rng, 3, 0))
    # the ended envs start over: reward 0, not done, the first observation of a new episode
    assert np.all(rew[done] == 0.0) and not term2[done].any() and not trunc2[done].any()
    assert np.all(info2["time"][done] == 0.0) and info2["_reward_terms"].all()
    assert all(np.all(info2["reward_terms"][k][done] == 0.0) for k in REWARD_TERMS)  # a reset's terms
    assert all(r == "" for r in info2["end_reason"][done])
    assert np.all(info2["time"][~done] > 0.0)
    assert np.all(obs[done, 3] == 0.0)  # time since detection restarts


def test_same_step_autoreset():
    env = UAVTrackVectorEnv(3, preset="random", autoreset_mode="SameStep", **SHORT)
    assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    obs, _, term, trunc, info = _run_until_done(env, rng)
    done = term | trunc
    assert info["_final_obs"].tolist() == done.tolist() and info["_final_info"].tolist() == done.tolist()
    for i in np.flatnonzero(done):
        assert info["final_obs"][i].shape == (8,)
        assert info["final_info"]["end_reason"][i] in ("target_lost", "crashed", "overflight", "time_limit")
        assert info["final_info"]["time"][i] > 0.0
        assert info["time"][i] == 0.0  # the returned observation already starts the next episode
    assert all(info["final_obs"][i] is None for i in np.flatnonzero(~done))


def test_bad_actions_raise_and_change_nothing():
    env = UAVTrackVectorEnv(2, preset="random")
    env.reset(seed=0)
    s0 = env.core.s.copy()
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([[0.1, np.nan], [0.0, 0.0]]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 2)))
    np.testing.assert_array_equal(env.core.s, s0)
    with pytest.raises(ValueError, match="render_mode"):
        UAVTrackVectorEnv(2, render_mode="human")
    with pytest.raises(ValueError, match="autoreset_mode"):
        UAVTrackVectorEnv(2, autoreset_mode="sometimes")


@pytest.mark.parametrize("preset", ["paper", "random", "maneuver"])
def test_numba_and_numpy_back_ends_agree(preset, monkeypatch):
    pytest.importorskip("numba", reason=NEEDS_FAST)
    monkeypatch.delenv("UAVTRACK_NO_NUMBA", raising=False)  # this test wants both back ends
    n, cfg = 6, preset_config(preset).replace(task=preset_config(preset).task.replace(time_limit_s=5.0))
    a, b = BatchCore(cfg, n, "numba"), BatchCore(cfg, n, "numpy")
    assert (a.backend_name, b.backend_name) == ("numba", "numpy")
    seeds = iter(range(1000, 2000))
    first = [next(seeds) for _ in range(n)]
    a.reset_envs(range(n), first)
    b.reset_envs(range(n), first)
    rng = np.random.default_rng(9)
    resets = 0
    for t in range(250):
        u = hard_actions(rng, n, t).astype(np.float64)
        ra, rb = a.step(u), b.step(u)
        for x, y in zip(ra[:5], rb[:5], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
        for arr in ("sT", "fsT", "intsT", "obsT", "buf", "noise"):
            np.testing.assert_allclose(getattr(a, arr), getattr(b, arr), rtol=0, atol=1e-9, err_msg=f"{arr} t={t}")
        done = np.flatnonzero(ra[4] > 0)
        if len(done):
            s = [next(seeds) for _ in done]
            a.reset_envs(done, s)
            b.reset_envs(done, s)
            resets += len(done)
    assert resets >= 5


def test_no_numba_env_var_forces_numpy():
    code = "from uavtrack_env.core import backend; import uavtrack_env.env as e; print(backend().name)"
    env = {**os.environ, "UAVTRACK_NO_NUMBA": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "numpy"
    assert core.backend("numpy").name == "numpy"
    with pytest.raises(ValueError, match="backend"):
        core.backend("cuda")


def test_compiled_seed_hash_equals_numpy_seedsequence(monkeypatch):
    """The episode streams: numpy's own SeedSequence(seed).spawn(3) is the truth."""
    pytest.importorskip("numba", reason=NEEDS_FAST)
    monkeypatch.delenv("UAVTRACK_NO_NUMBA", raising=False)
    from uavtrack_env import _numba

    rng = np.random.default_rng(0)
    seeds = [0, 1, 2**32 - 1, 2**32, 2**63 - 2] + [int(x) for x in rng.integers(0, 2**63 - 1, 300)]
    words = np.zeros((3, 8), dtype=np.int64)
    gens = [np.random.default_rng(1) for _ in range(3)]
    for seed in seeds:
        truth = [np.random.PCG64(c).state for c in np.random.SeedSequence(seed).spawn(3)]
        with np.errstate(over="ignore"):
            for spawn in (seeding.spawn_words, _numba.Kernels.spawn_words):
                seeding.set_streams(gens, spawn(seed, words))
                assert [g.bit_generator.state for g in gens] == truth, seed


def test_huge_angles_step_the_same_on_both_back_ends(monkeypatch):
    """Courses and headings of 6e11 rad (many turns on the clock): numba equals numpy."""
    pytest.importorskip("numba", reason=NEEDS_FAST)
    monkeypatch.delenv("UAVTRACK_NO_NUMBA", raising=False)
    cfg = preset_config("maneuver")
    a, b = BatchCore(cfg, 4, "numba"), BatchCore(cfg, 4, "numpy")
    for c in (a, b):
        c.reset_envs(range(4), [5, 6, 7, 8])
        c.sT[dynamics.CHI, 1] += 2 * np.pi * 1e11  # same course, 6e11 rad on the clock
        c.sT[dynamics.TH, 2] -= 2 * np.pi * 1e11
    rng = np.random.default_rng(1)
    for _ in range(20):
        u = np.stack([rng.uniform(-0.5, 0.5, 4), rng.uniform(-0.2, 0.2, 4)], axis=1)
        ra, rb = a.step(u), b.step(u)
        for x, y in zip(ra[:5], rb[:5], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.sT, b.sT, rtol=0, atol=1e-9)


@pytest.mark.parametrize("substeps", [1, 2])
def test_a_batch_equals_one_env_at_a_time(substeps, monkeypatch):
    """A core of N envs gives the same numbers as N cores of one env."""
    monkeypatch.delenv("UAVTRACK_NO_NUMBA", raising=False)
    n = 37
    base = preset_config("maneuver")
    cfg = base.replace(task=base.task.replace(time_limit_s=3.0, rk4_substeps=substeps))
    big = BatchCore(cfg, n)
    ones = [BatchCore(cfg, 1) for _ in range(n)]
    seeds = iter(range(50, 5000))
    first = [next(seeds) for _ in range(n)]
    big.reset_envs(range(n), first)
    for c, sd in zip(ones, first, strict=True):
        c.reset_envs([0], [sd])
    rng = np.random.default_rng(4)
    resets = 0
    for t in range(80):
        u = hard_actions(rng, n, t).astype(np.float64)
        rb = big.step(u)
        for i, c in enumerate(ones):
            r1 = c.step(u[i : i + 1])
            for x, y in zip(rb[:5], r1[:5], strict=True):
                np.testing.assert_allclose(x[i], y[0], rtol=0, atol=1e-9)
            np.testing.assert_allclose(big.sT[:, i], c.sT[:, 0], rtol=0, atol=1e-9)
        done = np.flatnonzero(rb[4] > 0)
        for i in done:
            sd = next(seeds)
            big.reset_envs([i], [sd])
            ones[i].reset_envs([0], [sd])
            resets += 1
    assert resets >= 3
