"""The learned turn-back rule (agents/turnback.py) and its policy search (agents/policysearch.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.episodes import run_episodes
from agents.policysearch import SearchOptions, evaluate_theta, search
from agents.turnback import PRETRAINED, TurnBackPolicy, load_theta
from baselines.supervised import SupervisedGLSliding
from baselines.supervisor import REACQUIRE, REPOSITION
from uavtrack_env.vector_env import UAVTrackVectorEnv

ENV_ID = "UAVTrack-Persistent-v0"


def _fly(policy, env, frames):
    obs, _ = env.reset(seed=11)
    out = []
    for t in range(frames):
        a, _ = policy.predict(obs, episode_start=np.full(env.num_envs, t == 0))
        out.append(np.array(a))
        obs, *_ = env.step(a)
    return np.array(out)


def test_never_turning_back_is_the_supervised_law_bitwise():
    env = UAVTrackVectorEnv(3, preset="persistent")
    a = _fly(TurnBackPolicy(env, -math.inf, 0.0), env, 400)
    b = _fly(SupervisedGLSliding(env), env, 400)
    np.testing.assert_array_equal(a, b)


def test_the_rule_ends_reposition_when_the_time_left_is_short():
    """a larger than the whole horizon: every REPOSITION frame turns back at once; the clock restarts."""
    env = UAVTrackVectorEnv(4, preset="persistent")
    pol = TurnBackPolicy(env, 1e6, 0.0)
    obs, _ = env.reset(seed=3)
    modes = []
    for t in range(2400):
        a, _ = pol.predict(obs, episode_start=np.full(4, t == 0))
        modes.append(pol.diagnostics()["mode"].copy())
        obs, *_ = env.step(a)
    modes = np.array(modes)
    # REPOSITION lasts at most one frame: the next frame's step sees turn_back and goes to REACQUIRE
    runs = (modes[:-1] == REPOSITION) & (modes[1:] == REPOSITION)
    assert not runs.any() and (modes == REACQUIRE).any()
    assert pol.t.tolist() == [2400] * 4
    pol.predict(obs, episode_start=np.array([True, False, False, False]))
    assert pol.t.tolist() == [1, 2401, 2401, 2401]
    with pytest.raises(ValueError, match="turn-back rule"):
        TurnBackPolicy(env, 0.0, -1.0)


def test_the_search_finds_a_rule_no_worse_than_the_law_on_its_episodes(tmp_path):
    kw = {"time_limit_s": 60.0}
    opts = SearchOptions(env_id=ENV_ID, out=str(tmp_path / "r.json"), episodes=4, population=3, elites=1,
                         generations=2, mean=[20.0, 1.0], std=[10.0, 0.5])  # fmt: skip
    r = search(opts, env_kwargs=kw)
    seeds = list(range(4))
    # the best score is what the harness gives those parameters on those episodes
    assert r["train_frac"] == evaluate_theta(ENV_ID, seeds, r["a"], r["b"], kw).mean()
    assert r["baseline_train_frac"] == np.mean(
        [x["frac_horizon_in_view"] for x in run_episodes("supervised_gl_sliding", ENV_ID, seeds, env_kwargs=kw)[0]]
    )
    scores = [s for h in r["history"] for s in h["scores"]]
    assert r["train_frac"] == max(scores) and len(scores) == 6 and r["b"] >= 0
    assert search(opts, env_kwargs=kw)["history"] == r["history"]  # seeded: reproducible
    with pytest.raises(ValueError, match="held-out"):
        SearchOptions(env_id=ENV_ID, out=str(tmp_path / "x.json"), seed_base=999_990, episodes=48).validate()


def test_the_pretrained_rules_load_and_run_in_the_harness():
    with open(PRETRAINED) as f:
        table = json.load(f)
    assert {"UAVTrack-Persistent-v0", "UAVTrack-Persistent-Maneuver-v0"} <= set(table)
    theta = load_theta(ENV_ID)
    assert theta["b"] >= 0 and theta["train_frac"] > theta["baseline_train_frac"]
    seeds = [1_000_000, 1_000_001]
    rows, _ = run_episodes("agents.turnback:pretrained", ENV_ID, seeds, env_kwargs={"time_limit_s": 30.0})
    assert len(rows) == 2
    with pytest.raises(ValueError, match="no turn-back rule for UAVTrack-v0"):
        load_theta("UAVTrack-v0")
    from agents.episodes import default_policies, policy_role

    assert "turnback=agents.turnback:pretrained" in default_policies(ENV_ID)  # python evaluate.py's rows
    assert not any(p.startswith("turnback=") for p in default_policies("UAVTrack-v0"))
    assert policy_role("agents.turnback:pretrained") == "agent"  # paired against the baselines
    from agents.episodes import is_baseline
    from baselines import POLICIES

    env = UAVTrackVectorEnv(1, preset="persistent")
    clock = POLICIES["supervised_gl_sliding_clock"](env)  # the hand-set rule, a baseline
    assert (clock.a, clock.b) == (0.0, 1.0) and is_baseline("supervised_gl_sliding_clock")


def test_a_new_batch_size_restarts_the_clock_and_the_rule():
    """The rule lives in the supervisor's step: a policy reused on a batch of another size restarts cleanly."""
    pol = TurnBackPolicy(UAVTrackVectorEnv(1, preset="persistent"), 1e6, 0.0)
    for n in (3, 2):
        env = UAVTrackVectorEnv(n, preset="persistent")
        a = _fly(pol, env, 50)
        assert a.shape == (50, n, 2) and pol.t.tolist() == [50] * n
