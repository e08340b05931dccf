"""Unit-action wrappers, save -> load round trips, and clear errors for missing or corrupt agents."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecNormalize

import uavtrack_env  # noqa: F401
from agents.cli import TORCH_THREADS_ENV, set_torch_threads
from agents.files.loading import LoadedAgent, load_agent
from agents.files.saving import save_agent
from agents.wrappers import UnitActionWrapper, physical_to_unit, unit_to_physical

torch.set_num_threads(1)


def test_unit_action_map_hits_the_physical_bounds():
    env = gym.make("UAVTrack-v0")
    low, high = env.action_space.low, env.action_space.high
    cfg = env.unwrapped.config.aircraft
    np.testing.assert_allclose(
        unit_to_physical([[-1, -1], [1, 1], [0, 0]], low, high)[0], [-cfg.phi_max, -cfg.gamma_dot_max], rtol=1e-6
    )
    np.testing.assert_allclose(unit_to_physical([1, 1], low, high), [cfg.phi_max, cfg.gamma_dot_max], rtol=1e-6)
    np.testing.assert_allclose(unit_to_physical([0, 0], low, high), [0, 0], atol=1e-12)
    np.testing.assert_allclose(unit_to_physical([5, -7], low, high), unit_to_physical([1, -1], low, high))
    u = np.random.default_rng(0).uniform(-1, 1, (50, 2))
    np.testing.assert_allclose(physical_to_unit(unit_to_physical(u, low, high), low, high), u, atol=1e-12)


def test_unit_action_wrapper_steps_the_env_with_physical_actions():
    raw, wrapped = gym.make("UAVTrack-v0"), UnitActionWrapper(gym.make("UAVTrack-v0"))
    assert np.all(wrapped.action_space.low == -1) and np.all(wrapped.action_space.high == 1)
    raw.reset(seed=3)
    wrapped.reset(seed=3)
    u = np.array([0.5, -0.25], dtype=np.float32)
    o1 = raw.step(unit_to_physical(u, raw.action_space.low, raw.action_space.high).astype(np.float32))[0]
    o2 = wrapped.step(u)[0]
    np.testing.assert_array_equal(o1, o2)
    with pytest.raises(ValueError):
        wrapped.step(np.array([np.nan, 0.0], dtype=np.float32))


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A briefly trained PPO agent with VecNormalize statistics, saved to a folder."""
    venv = VecNormalize(make_vec_env("UAVTrack-v0", n_envs=2, seed=7, wrapper_class=UnitActionWrapper), gamma=0.99)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=7, device="cpu")
    model.learn(128)
    folder = str(tmp_path_factory.mktemp("agent") / "a")
    save_agent(folder, model, "UAVTrack-v0", "ppo", venv)
    return folder, model, venv


def _raw_obs(n=64):
    env = gym.make("UAVTrack-v0")
    obs = [env.reset(seed=s)[0] for s in range(n // 2)]
    for s in range(n // 2):
        env.reset(seed=100 + s)
        obs.append(env.step(env.action_space.sample())[0])
    return np.array(obs)


def test_save_load_gives_identical_deterministic_physical_actions(saved):
    folder, model, venv = saved
    agent = load_agent(folder)
    assert isinstance(agent, LoadedAgent) and agent.env_id == "UAVTrack-v0" and agent.num_timesteps == 128
    obs = _raw_obs()
    # the in-memory pipeline of training, one env at a time: normalise, network, unit -> physical (a loaded
    # agent computes each row alone, so its actions never depend on the batch: issue 22 item 6)
    u = np.concatenate(
        [model.predict(venv.normalize_obs(obs[i : i + 1]), deterministic=True)[0] for i in range(len(obs))]
    )
    box = gym.make("UAVTrack-v0").action_space
    expected = unit_to_physical(u, box.low, box.high).astype(np.float32)
    a, state = agent.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a, expected)
    assert state is None
    # a single observation gives exactly its batch row; a second load the same actions
    np.testing.assert_array_equal(agent.predict(obs[5])[0], a[5])
    np.testing.assert_array_equal(load_agent(os.path.join(folder, "model.zip")).predict(obs)[0], a)
    assert np.all(np.abs(a) <= box.high + 1e-6)
    # the statistics matter: without them the actions differ
    assert not np.array_equal(LoadedAgent(agent.model, None, box.low, box.high, {}, folder).predict(obs)[0], a)


def test_load_agent_leaves_torch_threads_alone(saved):
    before = torch.get_num_threads()
    torch.set_num_threads(3)
    try:
        load_agent(saved[0]).predict(_raw_obs(4))
        assert torch.get_num_threads() == 3
    finally:
        torch.set_num_threads(before)


def test_set_torch_threads_is_the_entry_points_choice(monkeypatch):
    before = torch.get_num_threads()
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    try:
        monkeypatch.delenv(TORCH_THREADS_ENV, raising=False)
        assert set_torch_threads() == 1 and torch.get_num_threads() == 1
        monkeypatch.setenv(TORCH_THREADS_ENV, "2")
        assert set_torch_threads() == 2 and torch.get_num_threads() == 2
        monkeypatch.setenv(TORCH_THREADS_ENV, "many")
        with pytest.raises(ValueError, match=TORCH_THREADS_ENV):
            set_torch_threads()
    finally:
        torch.set_num_threads(before)


def test_loaded_agent_rejects_bad_observations(saved):
    agent = load_agent(saved[0])
    with pytest.raises(ValueError, match="finite"):
        agent.predict(np.full(8, np.nan, dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        agent.predict(np.zeros(5, dtype=np.float32))


def test_missing_model_names_the_path(tmp_path):
    path = str(tmp_path / "nope" / "model.zip")
    with pytest.raises(FileNotFoundError, match="nope"):
        load_agent(path)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="empty"):
        load_agent(str(empty))


def test_corrupt_files_name_the_path(saved, tmp_path):
    import shutil

    folder = str(tmp_path / "bad")
    shutil.copytree(saved[0], folder)
    with open(os.path.join(folder, "vecnormalize.json"), "w") as f:
        f.write("not json")
    with pytest.raises(ValueError, match="vecnormalize.json"):
        load_agent(folder)
    os.remove(os.path.join(folder, "vecnormalize.json"))
    with pytest.raises(FileNotFoundError, match="vecnormalize.json"):
        load_agent(folder)
    shutil.copy(os.path.join(saved[0], "vecnormalize.json"), folder)
    zip_path = os.path.join(folder, "model.zip")
    with open(zip_path, "wb") as f:
        f.write(b"\x00garbage" * 10)
    with pytest.raises(ValueError, match="corrupt model file .*model.zip"):
        load_agent(folder)
    # a valid zip that is not an SB3 model
    import zipfile

    with zipfile.ZipFile(zip_path, "w") as z:
        z.writestr("hello.txt", "hi")
    with pytest.raises(ValueError, match="model.zip"):
        load_agent(folder)


@pytest.mark.parametrize(
    "script, text",
    [
        ("evaluate.py", "--n-boot N_BOOT bootstrap resamples for the 95 % confidence intervals (default: 10000)"),
        ("train.py", "--bench-episodes BENCH_EPISODES episodes of the final benchmark against both baselines; 0: skip"),
    ],
)
def test_cli_help_shows_the_help_text_of_the_fields(script, text):
    """The scripts' --help carries each field's metadata["help"] (argparse %-formatting applied)."""
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    res = subprocess.run([sys.executable, script, "--help"], cwd=root, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert text in " ".join(res.stdout.split())  # whitespace-normalised: argparse wraps to the terminal width


def test_cli_refuses_a_field_without_help_text():
    import dataclasses

    from agents.cli import build_parser

    @dataclasses.dataclass
    class Opts:
        documented: int = dataclasses.field(default=1, metadata={"help": "has help"})
        bare: int = 2

    with pytest.raises(TypeError, match="Opts.bare has no help text"):
        build_parser(Opts, "x")


def test_env_package_imports_nothing_from_baselines_or_agents():
    import ast
    import glob

    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "uavtrack_env")
    for path in glob.glob(os.path.join(root, "*.py")):
        with open(path) as f:
            tree = ast.parse(f.read())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            for name in names:
                assert name.split(".")[0] not in ("baselines", "agents"), f"{path} imports {name}"
