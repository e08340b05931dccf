"""The decision interval, the observation stack and recurrent agents (agents.interface.decision, ppo_lstm)."""

from __future__ import annotations

import numpy as np
import pytest

from agents.interface.decision import DecisionMemory, DecisionVecWrapper, check_decision

ENV = "UAVTrack-Persistent-v1"


def _venv(n=4, seed=3, **kw):
    from uavtrack_env.sb3 import make_sb3_vec_env

    return make_sb3_vec_env(ENV, n, seed, monitor=False, **kw)


def test_k1_m1_is_the_plain_env_bitwise():
    a, b = _venv(), DecisionVecWrapper(_venv(), frames=1, stack=1)
    oa, ob = a.reset(), b.reset()
    assert np.array_equal(oa, ob)
    rng = np.random.default_rng(0)
    for _ in range(200):
        act = rng.uniform(-0.5, 0.5, (4, 2))
        oa, ra, da, _ = a.step(act)
        ob, rb, db, _ = b.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)


def test_actions_are_held_k_frames_and_rewards_summed_with_the_stack_newest_first():
    k, m = 4, 3
    plain, wrapped = _venv(), DecisionVecWrapper(_venv(), frames=k, stack=m)
    o0 = plain.reset()
    s0 = wrapped.reset()
    assert s0.shape == (4, m * o0.shape[1]) and np.array_equal(s0, np.tile(o0, (1, m)))  # the first obs repeated
    history = [o0]
    rng = np.random.default_rng(1)
    for _ in range(20):
        act = rng.uniform(-0.5, 0.5, (4, 2))
        total = np.zeros(4)
        for _ in range(k):  # the same action, k frames, on the plain env
            o, r, d, _ = plain.step(act)
            total += r
            assert not d.any()
        history.append(o)
        s, rw, dw, _ = wrapped.step(act)
        assert not dw.any()
        assert np.allclose(rw, total, rtol=1e-6)
        want = [history[max(len(history) - 1 - j, 0)] for j in range(m)]
        assert np.array_equal(s, np.concatenate(want, axis=1))


def test_an_episode_ending_inside_a_held_action_ends_the_transition():
    """A dive into the floor: the transition reports the end, its reward stops at the end frame, the
    terminal observation is stacked, the next stack is the fresh episode's observation repeated."""
    k, m = 10, 2
    w = DecisionVecWrapper(_venv(n=2, altitude_min=45.0, altitude_max=45.0), frames=k, stack=m)
    w.reset()
    for _ in range(30):
        s, r, d, infos = w.step(np.array([[0.0, -0.5], [0.0, -0.5]]))
        if d.any():
            break
    assert d.all() and all(i["end_reason"] == "crashed" for i in infos)
    assert all(i["terminal_observation"].shape == (m * 11,) for i in infos)
    assert np.array_equal(s[:, :11], s[:, 11:])  # fresh stacks
    assert (r < 0).all()  # the -100 of the crash is in the transition


def test_check_decision_names_the_field_and_range():
    assert check_decision(None) == {"frames": 1, "stack": 1}
    assert check_decision({"frames": 10}) == {"frames": 10, "stack": 1}
    for bad, text in (({"frames": 0}, "decision.frames"), ({"stack": 2.5}, "decision.stack"), ({"x": 1}, "x")):
        with pytest.raises(ValueError, match=text):
            check_decision(bad)


def test_the_memory_decides_every_k_frames_and_restarts_at_episode_start():
    mem = DecisionMemory({"frames": 3, "stack": 2}, n=2, dim=1)
    decide, start = mem.begin(np.array([[1.0], [1.0]]), None)
    assert decide.all() and start.all()
    pattern = []
    for t in range(2, 8):
        d, s = mem.begin(np.array([[float(t)], [float(t)]]), np.array([False, t == 3]))
        pattern.append(tuple(d))
    # row 0: decisions at frames 4 and 7 (every 3rd); row 1 restarts at frame 3: decisions at 3 and 6
    assert [p[0] for p in pattern] == [False, False, True, False, False, True]
    assert [p[1] for p in pattern] == [False, True, False, False, True, False]
    assert np.array_equal(mem.stack[0], [7.0, 4.0]) and np.array_equal(mem.stack[1], [6.0, 3.0])


def _train(tmp_path, algo, decision, steps=512):
    from agents.training.options import TrainOptions
    from agents.training.trainer import train

    hp = {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "decision": decision}
    opts = TrainOptions(
        env_id=ENV,
        algo=algo,
        timesteps=steps,
        n_envs=4,
        out=str(tmp_path / algo),
        eval_episodes=0,
        task_episodes=0,
        bench_episodes=0,
        progress_bar=False,
        hp=hp,
        env_kwargs={"time_limit_s": 20.0},
    )
    return train(opts)


@pytest.mark.parametrize(
    "algo, spec",
    [
        ("ppo", {"frames": 5, "stack": 2}),
        ("ppo_lstm", {"frames": 5, "stack": 2}),
        ("ppo", {"frames": 5, "stack": 2, "tracker": True}),
        ("ppo", {"frames": 5, "stack": 2, "critic_truth": True}),
        ("ppo_lstm", {"frames": 5, "stack": 1, "tracker": True, "critic_truth": True}),
    ],
)
def test_a_saved_agent_flies_as_it_trained_and_reloads_bitwise(tmp_path, algo, spec):
    """train.py end to end (a few hundred decisions), then: a second load acts bitwise the same; the loaded
    agent's actions are SB3's own predictions on the training wrapper's stacked observations (to float32
    rounding), held for k frames. With the onboard tracker, the training wrapper's tracker (fed every
    frame) and the loaded agent's (in its memory) must agree for the actions to. With the critic's truth, the
    training wrapper's inputs carry the true state and the loaded agent's zeros: the actions agree because the
    actor never reads those entries."""
    pytest.importorskip("sb3_contrib") if algo == "ppo_lstm" else None
    from agents.files.loading import load_agent

    summary = _train(tmp_path, algo, spec)
    final = summary["final"]
    a, b = load_agent(final), load_agent(final)
    assert a.decision == spec and a.recurrent == (algo == "ppo_lstm")
    assert a.observation_space.shape == (11,)  # it takes the raw observation
    import gymnasium as gym

    env = gym.make(ENV, time_limit_s=20.0)
    actions = {}
    for name, agent in (("a", a), ("b", b)):
        obs, _ = env.reset(seed=9)
        state, start, acts = None, True, []
        for _ in range(60):
            act, state = agent.predict(obs[None], state=state, episode_start=np.array([start]))
            start = False
            acts.append(act[0].copy())
            obs, *_ = env.step(act[0])
        actions[name] = np.array(acts)
    assert np.array_equal(actions["a"], actions["b"])
    # the training side, built independently of DecisionMemory: the training wrapper's stacked observations,
    # the saved statistics and SB3's own predict, on the SB3 adapter's episode of the same seed
    from agents.wrappers import UnitActionVecWrapper, unit_to_physical
    from uavtrack_env.sb3 import make_sb3_vec_env

    venv = DecisionVecWrapper(
        UnitActionVecWrapper(make_sb3_vec_env(ENV, 1, 9, monitor=False, time_limit_s=20.0)), **spec
    )
    o, lstm, start = venv.reset(), None, np.array([True])
    for d in range(12):
        u, lstm = a.model.predict(a.vec_normalize.normalize_obs(o.astype(np.float32)), lstm, start, deterministic=True)
        start = np.array([False])
        # float32 actions in the harness, float64 in the wrapper: the same decisions to rounding
        np.testing.assert_allclose(unit_to_physical(u, a.action_low, a.action_high)[0], actions["a"][5 * d], atol=1e-5)
        o, *_ = venv.step(u)
    held = actions["a"].reshape(12, 5, 2)
    assert (held == held[:, :1]).all()  # one decision per 5 frames
    assert not (held[1:, 0] == held[:-1, 0]).all()  # and the decisions differ


def test_a_recurrent_agent_resets_its_memory_at_episode_start(tmp_path):
    pytest.importorskip("sb3_contrib")
    import gymnasium as gym

    from agents.files.loading import load_agent

    agent = load_agent(_train(tmp_path, "ppo_lstm", {"frames": 1, "stack": 1})["final"])
    env = gym.make(ENV, time_limit_s=20.0)

    def run(state, start):
        obs, _ = env.reset(seed=4)
        out = []
        for _ in range(30):
            a, state = agent.predict(obs[None], state=state, episode_start=np.array([start]))
            start = False
            out.append(a[0].copy())
            obs, *_ = env.step(a[0])
        return np.array(out), state

    first, state = run(None, True)
    again, _ = run(state, True)  # a used memory, but episode_start: as from scratch
    assert np.array_equal(first, again)
    carried, _ = run(state, False)  # the memory carried over: other actions
    assert not np.array_equal(first, carried)


def _same_infos(a, b):
    assert a.keys() == b.keys()
    for key in a.keys() - {"t"}:  # VecMonitor's episode["t"] is wall time
        va, vb = a[key], b[key]
        if isinstance(va, dict):
            _same_infos(va, vb)
        else:
            assert np.array_equal(np.asarray(va), np.asarray(vb)), key


@pytest.mark.parametrize("tracker", [False, True])
def test_skipping_unread_infos_changes_nothing(tracker):
    """The fast path (the adapter builds only the ended rows' infos before a decision's last frame) gives
    the transitions of the reference (every frame's infos built), bitwise, over band exits and resets."""
    from agents.wrappers import UnitActionVecWrapper
    from uavtrack_env.sb3 import make_sb3_vec_env

    def make(sparse):
        venv = make_sb3_vec_env(ENV, 6, 11, monitor=True, time_limit_s=6.0)
        w = DecisionVecWrapper(UnitActionVecWrapper(venv), frames=7, stack=3, tracker=tracker)
        w.sparse_infos = sparse
        return w

    fast, ref = make(True), make(False)
    assert np.array_equal(fast.reset(), ref.reset())
    rng = np.random.default_rng(2)
    ends = 0
    for _ in range(60):
        act = rng.uniform(-1, 1, (6, 2)).astype(np.float32)
        act[:, 1] = -1.0  # dive: band exits inside held actions
        fast.step_async(act)
        ref.step_async(act)
        of, rf, df, inf_f = fast.step_wait()
        orf, rr, dr, inf_r = ref.step_wait()
        assert np.array_equal(of, orf) and np.array_equal(rf, rr) and np.array_equal(df, dr)
        for a, b in zip(inf_f, inf_r, strict=True):
            _same_infos(a, b)
        ends += int(df.sum())
        assert fast.venv.unwrapped.info_rows == "all"  # the protocol restored after each decision
    assert ends >= 6  # episodes did end inside held actions
