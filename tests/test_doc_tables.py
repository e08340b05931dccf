"""The env's docstring tables (cartpole style) against the one table they describe (uavtrack_env.state).

A key, term, entry or end reason added to the state table without its line in the docstring fails here
(the Info section once missed ``detectable``)."""

from __future__ import annotations

import re

from uavtrack_env import state, task
from uavtrack_env.env import UAVTrackEnv


def _section(title: str) -> str:
    doc = UAVTrackEnv.__doc__
    start = doc.index(f"## {title}")
    end = doc.find("\n    ## ", start + 1)
    return doc[start : end if end > 0 else None]


def _names(text: str) -> set[str]:
    return set(re.findall(r"``(\w+)``", text))


def test_every_info_key_is_documented():
    documented = _names(_section("Info"))
    assert set(state.TRUTH_KEYS) | {"reward_terms", "end_reason"} <= documented, set(state.TRUTH_KEYS) - documented


def test_the_reward_table_has_one_row_per_term():
    rows = re.findall(r"^\s*\|\s*(\w+)\s*\|", _section("Rewards"), flags=re.M)
    assert [r for r in rows if r != "term"] == list(state.REWARD_TERMS)


def test_the_observation_tables_number_every_entry():
    nums = [int(n) for n in re.findall(r"^\s*\|\s*(\d+)\s*\|", _section("Observation Space"), flags=re.M)]
    assert nums == list(range(task.OBS_DIM))


def test_every_end_reason_is_documented():
    documented = set(re.findall(r'"(\w+)"', _section("Episode End")))
    assert set(task.END_REASONS) - {""} <= documented
