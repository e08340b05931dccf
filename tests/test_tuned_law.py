"""The tuned supervised law (agents/files/tuned_law.py, once ``turnback``), its policy search
(agents/search/policysearch.py), and the hand-set baselines it is measured against (baselines/supervised_clock.py)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.files.tuned_law import PRETRAINED, SPACE, load_theta, policy_kwargs
from agents.harness.episodes import run_episodes
from agents.search.policysearch import SearchOptions, evaluate_theta, search
from baselines.supervised import SupervisedGLSliding
from baselines.supervised_clock import SupervisedGLSlidingClock
from baselines.supervisor import REACQUIRE, REPOSITION, TRACK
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
    a = _fly(SupervisedGLSlidingClock(env, -math.inf, 0.0), env, 400)
    b = _fly(SupervisedGLSliding(env), env, 400)
    np.testing.assert_array_equal(a, b)


def test_the_rule_ends_reposition_when_the_time_left_is_short():
    """a larger than the whole horizon: every REPOSITION frame turns back at once; the clock restarts."""
    env = UAVTrackVectorEnv(4, preset="persistent")
    pol = SupervisedGLSlidingClock(env, 1e6, 0.0)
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
        SupervisedGLSlidingClock(env, 0.0, -1.0)


@pytest.mark.slow
def test_the_search_finds_a_rule_no_worse_than_the_law_on_its_episodes(tmp_path):
    kw = {"time_limit_s": 60.0}
    opts = SearchOptions(env_id=ENV_ID, out=str(tmp_path / "r.json"), episodes=4, population=3, elites=1,
                         generations=2, params=["a", "eta_ref_deg"], mean=[20.0, 10.0], std=[10.0, 5.0])  # fmt: skip
    r = search(opts, env_kwargs=kw)
    seeds = list(range(4))
    # the best score is what the harness gives those parameters on those episodes
    assert set(r["theta"]) == {"a", "eta_ref_deg"}
    assert r["train_frac"] == evaluate_theta(ENV_ID, seeds, r["theta"], kw).mean()
    assert r["start_train_frac"] == evaluate_theta(ENV_ID, seeds, {"a": 20.0, "eta_ref_deg": 10.0}, kw).mean()
    assert r["baseline_train_frac"] == np.mean(
        [x["frac_horizon_in_view"] for x in run_episodes("supervised_gl_sliding", ENV_ID, seeds, env_kwargs=kw)[0]]
    )
    scores = [s for h in r["history"] for s in h["scores"]]
    assert r["train_frac"] == max(scores + [r["start_train_frac"]]) and len(scores) == 6
    cands = np.array([c for h in r["history"] for c in h["candidates"]])
    assert (cands[:, 0] >= SPACE["a"].lo).all() and (np.abs(cands[:, 1]) <= SPACE["eta_ref_deg"].hi).all()  # clipped
    assert search(opts, env_kwargs=kw)["history"] == r["history"]  # seeded: reproducible
    with pytest.raises(ValueError, match="train seeds"):
        SearchOptions(env_id=ENV_ID, out=str(tmp_path / "x.json"), seed_base=999_990, episodes=48).validate()
    with pytest.raises(ValueError, match="2 values for 1 params"):
        SearchOptions(env_id=ENV_ID, out=str(tmp_path / "x.json"), params=["b"], mean=[1.0, 2.0]).validate()
    with pytest.raises(ValueError, match="outside its range"):
        SearchOptions(env_id=ENV_ID, out=str(tmp_path / "x.json"), params=["b"], mean=[-1.0]).validate()
    with pytest.raises(ValueError, match="noise"):
        SearchOptions(env_id=ENV_ID, out=str(tmp_path / "x.json"), noise=-0.1).validate()


def test_a_search_record_is_what_load_theta_reads(tmp_path):
    from agents.search.policysearch import record

    result = {"env_id": ENV_ID, "theta": {"a": 3.0, "eta_ref_deg": 15.0}, "train_frac": 0.7,
              "options": {"env_id": ENV_ID, "out": "f.json", "episodes": 4}}  # fmt: skip
    path = tmp_path / "f.json"
    path.write_text(json.dumps(record(result, ["--env-id", ENV_ID, "--out", "f.json"])))
    rec = load_theta(ENV_ID, str(path))
    assert rec["theta"] == result["theta"] and rec["search"] == {"episodes": 4}
    assert rec["command"] == f"python -m agents.search.policysearch --env-id {ENV_ID} --out f.json"
    pol = SupervisedGLSlidingClock(UAVTrackVectorEnv(1, preset="persistent"), **policy_kwargs(rec["theta"]))
    assert pol.a == 3.0 and pol.law.eta_ref == pytest.approx(math.radians(15.0))
    with pytest.raises(ValueError, match="must be finite"):
        SupervisedGLSlidingClock(UAVTrackVectorEnv(1, preset="persistent"), math.inf, 1.0)  # +inf is not "never"


def test_the_search_cli_refuses_bad_input_in_one_line(tmp_path, capsys):
    from agents.search.policysearch import main

    assert main(["--env-id", ENV_ID, "--out", str(tmp_path / "x.json"), "--params", "a", "foo"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "foo" in err[0] and "python -m agents.search.policysearch: error:" in err[0]
    (tmp_path / "y.json").write_text("{}")
    assert main(["--env-id", ENV_ID, "--out", str(tmp_path / "y.json")]) == 2
    assert "exists" in capsys.readouterr().err and (tmp_path / "y.json").read_text() == "{}"
    assert main(["--env-id", "UAVTrack-v0", "--out", str(tmp_path / "z.json")]) == 2
    assert "not a persistent id" in capsys.readouterr().err
    assert main(["--env-id", ENV_ID, "--out", str(tmp_path / "no" / "z.json")]) == 2
    assert "folder does not exist" in capsys.readouterr().err


def test_theta_maps_onto_the_policy_and_its_supervisor():
    kw = policy_kwargs({"eta_ref_deg": 20.0, "standoff": 500.0, "b": 1.5})
    assert kw == {"eta_ref": math.radians(20.0), "standoff": 500.0, "a": 0.0, "b": 1.5}
    pol = SupervisedGLSlidingClock(UAVTrackVectorEnv(1, preset="persistent"), **kw)
    assert pol.params.standoff == 500.0 and pol.params.clock and pol.params.turn_back_b == 1.5
    assert pol.law.eta_ref == math.radians(20.0) and pol.law.xi_ref == 0.0
    with pytest.raises(ValueError, match="unknown parameters"):
        policy_kwargs({"stand_off": 1.0})
    with pytest.raises(ValueError, match="come from a and b"):
        SupervisedGLSlidingClock(UAVTrackVectorEnv(1, preset="persistent"), 0.0, 1.0, clock=False)


def test_the_deviated_baseline_holds_the_target_off_the_course_in_track():
    """supervised_gl_sliding_deviated: in TRACK (after 3 s there) the law's eta sits at the setpoint, 20 deg."""
    from baselines import POLICIES

    env = UAVTrackVectorEnv(4, preset="persistent")
    pol = POLICIES["supervised_gl_sliding_deviated"](env)
    assert pol.law.eta_ref == pytest.approx(math.radians(20.0)) and (pol.a, pol.b) == (0.0, 1.0)
    obs, _ = env.reset(seed=5)
    etas, run = [], np.zeros(4, dtype=int)
    for t in range(1200):
        a, _ = pol.predict(obs, episode_start=np.full(4, t == 0))
        d = pol.diagnostics()
        run = np.where(d["mode"] == TRACK, run + 1, 0)
        etas.extend(d["eta"][run > 60].tolist())
        obs, *_ = env.step(a)
    assert len(etas) > 1000
    assert np.median(etas) == pytest.approx(math.radians(20.0), abs=math.radians(3.0))


def test_the_pretrained_rules_load_and_run_in_the_harness():
    with open(PRETRAINED) as f:
        table = json.load(f)
    assert {"UAVTrack-Persistent-v0", "UAVTrack-Persistent-Maneuver-v0"} <= set(table)
    rec = load_theta(ENV_ID)
    assert set(rec["theta"]) <= set(SPACE) and rec["train_frac"] > rec["start_train_frac"] > rec["baseline_train_frac"]
    seeds = [1_000_000, 1_000_001]
    rows, _ = run_episodes("agents.files.tuned_law:pretrained", ENV_ID, seeds, env_kwargs={"time_limit_s": 30.0})
    assert len(rows) == 2
    with pytest.raises(ValueError, match="no turn-back rule for UAVTrack-v0"):
        load_theta("UAVTrack-v0")
    from agents.harness.episodes import TUNED_LAW, default_policies, parse_spec, policy_role

    assert f"{TUNED_LAW}=agents.files.tuned_law:pretrained" in default_policies(ENV_ID)  # python evaluate.py's rows
    assert not any(p.startswith(f"{TUNED_LAW}=") for p in default_policies("UAVTrack-v0"))
    assert policy_role("agents.files.tuned_law:pretrained") == "agent"  # paired against the baselines
    assert parse_spec(TUNED_LAW) == (TUNED_LAW, "agents.files.tuned_law:pretrained")
    # the old names (results files and commands written before the rename) still work, with a note
    with pytest.warns(FutureWarning, match="now called 'supervised_gl_sliding_tuned'"):
        assert parse_spec("turnback") == (TUNED_LAW, "agents.files.tuned_law:pretrained")
    with pytest.warns(FutureWarning, match="now called 'agents.files.tuned_law:pretrained'"):
        assert parse_spec("turnback=agents.turnback:pretrained") == ("turnback", "agents.files.tuned_law:pretrained")
    with pytest.warns(FutureWarning, match="now called 'agents.files.tuned_law:pretrained'"):
        assert parse_spec("t=agents.tuned_law:pretrained") == ("t", "agents.files.tuned_law:pretrained")
    with pytest.warns(FutureWarning):
        old, _ = run_episodes("agents.turnback:pretrained", ENV_ID, seeds, env_kwargs={"time_limit_s": 30.0})
    assert old == rows
    from agents.harness.episodes import is_baseline
    from baselines import POLICIES

    env = UAVTrackVectorEnv(1, preset="persistent")
    clock = POLICIES["supervised_gl_sliding_clock"](env)  # the hand-set rule, a baseline
    assert (clock.a, clock.b) == (0.0, 1.0) and is_baseline("supervised_gl_sliding_clock")
    assert is_baseline("supervised_gl_sliding_deviated")


def test_a_new_batch_size_restarts_the_clock_and_the_rule():
    """The rule lives in the supervisor's step: a policy reused on a batch of another size restarts cleanly."""
    pol = SupervisedGLSlidingClock(UAVTrackVectorEnv(1, preset="persistent"), 1e6, 0.0)
    for n in (3, 2):
        env = UAVTrackVectorEnv(n, preset="persistent")
        a = _fly(pol, env, 50)
        assert a.shape == (50, n, 2) and pol.t.tolist() == [50] * n
