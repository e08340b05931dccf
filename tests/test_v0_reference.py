"""The v0 ids' observations, rewards, terminated and truncated are bitwise those of the reference rollouts
in ``tests/data/v0_reference.npz`` (written by main 314fb09's code; regenerate only for an intended change:
``python tests/data/make_v0_reference.py``). Info-only changes must leave them alone."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import uavtrack_env

_DATA = Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("make_v0_reference", _DATA / "make_v0_reference.py")
ref = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ref)
REFERENCE = np.load(ref.PATH)


V0_IDS = [e for e in uavtrack_env.ENV_IDS if f"{e}/actions" in REFERENCE]
"""The ids the reference was written for (main 314fb09: the still-air v0 ids); later ones have their own tests."""


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("short", [False, True], ids=["full", "short"])
@pytest.mark.parametrize("env_id", V0_IDS)
def test_v0_rollouts_are_bitwise_the_reference(env_id, short, backend):
    if backend == "numba":
        pytest.importorskip("numba", reason="the numba back end needs the fast extra (numba)")
    key = f"{env_id}@short" if short else env_id
    got = ref.rollout(env_id, REFERENCE[f"{env_id}/actions"], backend, **(ref.SHORT if short else {}))
    for k, v in got.items():
        want = REFERENCE[f"{key}/{k}"]
        assert v.dtype == want.dtype and v.shape == want.shape, (k, v.dtype, v.shape, want.dtype, want.shape)
        assert np.array_equal(v, want), f"{key} {k}: first difference at {np.flatnonzero(v != want)[:1]}"


def test_the_reference_covers_every_still_air_v0_id():
    assert V0_IDS == [
        e for e in uavtrack_env.ENV_IDS if e.endswith("-v0") and not uavtrack_env.config_of(e).wind.enabled
    ]


def test_the_reference_covers_terminations_and_truncations():
    assert sum(REFERENCE[f"{e}/terminated"].sum() for e in V0_IDS) > 0
    assert all(REFERENCE[f"{e}@short/truncated"].sum() > 0 for e in V0_IDS)
