"""experiments/persistent_headroom.py: its figures are the harness's, paired on the same episodes."""

from __future__ import annotations

import numpy as np
import pytest

from agents.harness.episodes import run_episodes
from experiments import persistent_headroom


@pytest.mark.slow
def test_persistent_headroom_measures_against_the_harness():
    """Short episodes: the base row is the harness's supervised law, the oracle bounds every variant."""
    env_id, seeds, kw = "UAVTrack-Persistent-v0", [3, 4, 5], {"time_limit_s": 40.0}
    r = persistent_headroom.headroom(env_id, seeds, kw)
    rows, _ = run_episodes("supervised_gl_sliding", env_id, seeds, env_kwargs=kw)
    assert r["supervised_gl_sliding"] == np.mean([x["frac_horizon_in_view"] for x in rows])
    variants = r["supervisor_parameters"]
    assert set(variants) == {f"{k}={v:g}" for k, vs in persistent_headroom.SUPERVISOR_GRID.items() for v in vs}
    oracle = r["per_episode_oracle"]["mean"]
    assert all(oracle >= v["mean"] - 1e-12 for v in variants.values()) and oracle >= r["supervised_gl_sliding"]
    for v in variants.values():
        assert abs(v["mean"] - v["diff"] - r["supervised_gl_sliding"]) < 1e-12
    priv, _ = run_episodes("privileged_racetrack", env_id, seeds, env_kwargs=kw)
    assert r["privileged_racetrack"]["mean"] == np.mean([x["frac_horizon_in_view"] for x in priv])
    assert 0.0 <= r["trailing_gap"]["mean"] <= 1.0
