"""The loader registry (agents/files/loaders.py): a back end's saved agents plug into the harness by registering a
loader; the harness names none of them. RLlib's registers itself, and recognises its folders without Ray."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents.files.loaders import PLUGINS, Loader, loader_for, register_loader
from agents.harness.benchmark import BenchmarkOptions, run_benchmark
from agents.harness.episodes import make_policy, run_episodes
from agents.harness.results import policy_origin

MARK = "test_loader.json"


class Level:
    """Wings level, a fixed climb: a policy with the predict protocol."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(np.array([0.0, 0.0], np.float32), (len(obs), 1)), state


def _claims(path) -> bool:
    return isinstance(path, str) and os.path.isfile(os.path.join(path, MARK))


def _check(path) -> None:
    with open(os.path.join(path, MARK)) as f:
        json.load(f)  # fails early, naming the file


TEST_LOADER = Loader(
    kind="test", claims=_claims, load=lambda p: Level(), check=_check, origin=lambda p: {"kind": "test", "path": p}
)


def test_a_registered_loader_plugs_into_the_harness(tmp_path):
    register_loader(TEST_LOADER)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / MARK).write_text("{}")
    assert loader_for(str(folder)) is TEST_LOADER and loader_for(str(tmp_path)) is None
    assert isinstance(make_policy(str(folder), env=None), Level)
    rows, _ = run_episodes(str(folder), "UAVTrack-v0", [0, 1], env_kwargs={"time_limit_s": 2.0})
    assert len(rows) == 2
    assert policy_origin(str(folder)) == {"kind": "test", "path": str(folder)}
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / MARK).write_text("{")
    opts = BenchmarkOptions(policies=[str(bad)], env_ids=["UAVTrack-v0"], episodes=1, out=str(tmp_path / "out"))
    with pytest.raises(json.JSONDecodeError):  # the loader's check, before any episode
        run_benchmark(opts)


def test_the_rllib_loader_registers_and_claims_without_ray(tmp_path):
    code = (
        "import sys; sys.modules['ray'] = None\n"
        "import os, json\n"
        "from agents.files.loaders import loader_for\n"
        f"d = {str(tmp_path)!r}; os.makedirs(os.path.join(d, 'policy'))\n"
        "open(os.path.join(d, 'policy', 'policy.json'), 'w').write('{}')\n"
        "print(loader_for(d).kind, loader_for(os.path.dirname(d)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["rllib", "None"] and set(PLUGINS) == {"rllib"}
