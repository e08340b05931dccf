"""Conventions a Gymnasium/RL user relies on: registered time limits, the dependency range, license and
citation metadata, a changelog per id, and README code that runs as shown."""

from __future__ import annotations

import os
import re
import tomllib

import gymnasium as gym
import numpy as np
import pytest
import yaml

import uavtrack_env

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _read(name: str) -> str:
    with open(os.path.join(REPO, name)) as f:
        return f.read()


@pytest.mark.parametrize("env_id", sorted(uavtrack_env.ENV_IDS))
def test_the_time_limit_is_the_configs_for_every_front_end(env_id):
    """Issue 22 item 5: no registered cap; the config's time_limit_s x frame_rate is the episode length for
    gym.make, make_vec and the SB3 adapter alike, also past the preset (and an explicit cap still cuts)."""
    from uavtrack_env.sb3 import make_sb3_vec_env

    env = gym.make(env_id)
    assert env.spec.max_episode_steps is None and env.unwrapped.config.frame_steps > 0
    n = env.unwrapped.config.frame_steps
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.config.frame_steps == n
    long_s = 2 * env.unwrapped.config.task.time_limit_s
    longer = [
        gym.make(env_id, time_limit_s=long_s).unwrapped.config.frame_steps,
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", time_limit_s=long_s).config,
        make_sb3_vec_env(env_id, 2, 0, time_limit_s=long_s).config,
    ]
    assert longer[0] == longer[1].frame_steps == longer[2].frame_steps == 2 * n
    assert gym.make(env_id, time_limit_s=long_s).spec.max_episode_steps is None  # nothing cuts it earlier
    short = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", time_limit_s=6.0)
    assert short.config.frame_steps == 120
    capped = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=50)
    assert capped.config.frame_steps == 50  # an explicit cap cuts like TimeLimit would
    for e in (env, venv, short, capped):
        e.close()


def test_a_lengthened_episode_runs_to_the_configs_limit_with_its_end_reason():
    """Issue 22 item 5: time_limit_s past the preset through gym.make: the episode ends at the config's
    limit with end_reason time_limit (it was cut at the registered 6,000 steps with no end_reason)."""
    env = gym.make("UAVTrack-Persistent-v0", frame_rate=60.0)  # 300 s x 60 Hz, past the preset's 6,000
    env.reset(seed=1)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        steps, done = steps + 1, terminated or truncated
    assert truncated and info["end_reason"] == "time_limit" and steps == env.unwrapped.config.frame_steps > 6000


@pytest.mark.parametrize("kwargs", [{}, {"max_episode_steps": -1}])
def test_time_limit_wrapper_and_env_truncate_on_the_same_step(kwargs):
    """A full persistent episode (level flight never leaves the band, loss of view never ends it): with
    Gymnasium's TimeLimit (the registered spec) and without it, the last step is the same and is the env's
    own truncation (end_reason time_limit)."""
    env = gym.make("UAVTrack-Persistent-v0", **kwargs)
    env.reset(seed=1)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        steps, done = steps + 1, terminated or truncated
    assert truncated and not terminated and info["end_reason"] == "time_limit"
    assert steps == env.unwrapped.config.frame_steps == 6000


def test_the_gymnasium_range_holds_what_ci_installs_and_says_why():
    from packaging.requirements import Requirement

    deps = tomllib.loads(_read("pyproject.toml"))["project"]["dependencies"]
    (req,) = [Requirement(d) for d in deps if d.startswith("gymnasium")]
    assert req.specifier.contains(gym.__version__) and req.specifier.contains("1.4.0")
    assert req.specifier.contains("1.1.1") and not req.specifier.contains("1.0.0")  # no AutoresetMode in 1.0
    assert "1.4.0" in _read("pyproject.toml").split('"gymnasium')[0].rsplit("dependencies", 1)[1]  # the reason


def test_license_and_citation_metadata():
    meta = tomllib.loads(_read("pyproject.toml"))["project"]
    assert meta["license"] == "MIT" and meta["license-files"] == ["LICENSE"]
    assert _read("LICENSE").startswith("MIT License")
    cff = yaml.safe_load(_read("CITATION.cff"))
    assert cff["cff-version"] == "1.2.0" and cff["version"] == meta["version"] and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert [a["family-names"] for a in paper["authors"]] == ["Sun", "Pack"]
    assert paper["title"].startswith("Guidance Law Design for Tracking Mobile Ground Targets")
    assert uavtrack_env.__version__ == meta["version"]


def test_changelog_has_the_history_of_every_registered_id():
    text = _read("CHANGELOG.md")
    for env_id in uavtrack_env.ENV_IDS:
        (row,) = [line for line in text.splitlines() if line.startswith(f"| `{env_id}` |")]
        version = env_id.rsplit("-", 1)[1]
        assert f"| {version} |" in row
        if "Persistent" in env_id or "Wind" in env_id:
            assert "new in this release" in row
        else:
            assert 'reward_terms["band"]' in row
    for env_id in [k for k in uavtrack_env.ENV_IDS if "Persistent" not in k]:  # the band term is 0 there
        env = gym.make(env_id)
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.zeros(2, np.float32))
        assert info["reward_terms"]["band"] == 0.0


def test_every_package_is_typed():
    for pkg in ("uavtrack_env", "baselines", "agents"):
        assert os.path.isfile(os.path.join(REPO, pkg, "py.typed"))


def _python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_each_readme_python_block_runs_on_its_own(monkeypatch):
    """Every ```python block of the README runs in a fresh namespace (no names from an earlier block)."""
    monkeypatch.chdir(REPO)
    blocks = _python_blocks(_read("README.md"))
    assert len(blocks) >= 2
    for i, block in enumerate(blocks):
        block = block.replace("num_envs=256", "num_envs=4").replace("n_eval_episodes=8", "n_eval_episodes=2")
        try:
            exec(compile(block, f"README.md python block {i}", "exec"), {"__name__": f"readme_{i}"})
        except Exception as e:  # noqa: BLE001
            pytest.fail(f"README python block {i} fails on its own: {type(e).__name__}: {e}\n{block}")


def test_readme_resume_paths_match_the_checkpoint_folders_training_writes():
    """Checkpoint folders are step_<9-digit timesteps> (agents/training/callbacks.py, tests/test_safety.py's resume
    test)."""
    for name in ("README.md", "train.py"):
        paths = re.findall(r"checkpoints/(step_\w+)", _read(name))
        assert paths and all(re.fullmatch(r"step_\d{9}", p) for p in paths), (name, paths)
    assert 'format(step=f"{self.model.num_timesteps:09d}")' in _read("agents/training/callbacks.py")


def test_ci_runs_the_readmes_install_and_test_commands_exactly():
    """.ci/run's lines after ``# README-install`` and ``# README-test`` are the Install section's first two lines."""
    readme = _read("README.md")
    block = readme.split("## Install", 1)[1].split("```bash\n", 1)[1].split("```", 1)[0].splitlines()
    install, test = block[0], block[1]
    assert install.startswith("pip install ") and '-e ".[dev]"' in install and test == "python -m pytest -q"
    ci = _read(".ci/run").splitlines()
    assert ci[ci.index("# README-install") + 1] == install
    assert ci[ci.index("# README-test") + 1] == test
    assert "set -euo pipefail" in ci
