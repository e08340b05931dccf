"""rl-zoo3 trains on our env with our yaml, and its output loads with load_agent."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from agents.files.agentfiles import UntrustedFileError
from agents.files.loading import load_agent

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NEEDS_ZOO = 'needs the zoo extra: pip install -e ".[zoo]"'


@pytest.mark.slow
def test_rl_zoo3_train_command_runs_and_its_agent_loads(tmp_path):
    pytest.importorskip("rl_zoo3", reason=NEEDS_ZOO)
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "UAVTrack-v0"]
    cmd += ["--gym-packages", "uavtrack_env", "--conf-file", "agents/hyperparams/ppo.yml", "-n", "2048"]
    cmd += [
        "-f",
        str(tmp_path),
        "--eval-freq",
        "-1",
        "--seed",
        "3",
        "--hyperparams",
        "n_envs:2",
        "n_steps:512",
        "n_epochs:2",
    ]
    env = {**os.environ, "PYTHONPATH": REPO}
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=240, env=env)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    run = tmp_path / "ppo" / "UAVTrack-v0_1"
    assert (run / "UAVTrack-v0" / "vecnormalize.pkl").is_file()
    # rl-zoo3 pickles its statistics: refused unless trusted (we made them just now)
    with pytest.raises(UntrustedFileError, match=r"UAVTrack-v0/vecnormalize\.pkl is a pickle"):
        load_agent(str(run / "UAVTrack-v0.zip"), env_id="UAVTrack-v0")
    with pytest.warns(UserWarning, match="trust=True"):
        agent = load_agent(str(run / "UAVTrack-v0.zip"), env_id="UAVTrack-v0", trust=True)
    assert agent.num_timesteps >= 2048
    assert agent.vec_normalize is not None  # the yaml's normalize key took effect
    assert np.allclose(agent.model.action_space.high, 1.0)  # trained through the unit-action env_wrapper
    a, _ = agent.predict(np.zeros((3, 8), dtype=np.float32))
    assert a.shape == (3, 2) and np.all(np.isfinite(a))


# --------------------------------------------------------------------------- rl-zoo's layout
from agents.files.zoo import ZOO_DIR, export  # noqa: E402
from agents.harness.episodes import PRETRAINED_DIR  # noqa: E402

ZOO_IDS = ("UAVTrack-v0", "UAVTrack-Maneuver-v0")


def test_export_writes_rl_zoos_layout_and_keeps_the_actions(tmp_path):
    run = export(os.path.join(PRETRAINED_DIR, "UAVTrack-v0"), str(tmp_path))
    assert run == os.path.join(str(tmp_path), "ppo", "UAVTrack-v0_1")
    assert sorted(os.listdir(run)) == ["UAVTrack-v0", "UAVTrack-v0.zip"]
    assert sorted(os.listdir(os.path.join(run, "UAVTrack-v0"))) == ["config.yml", "vecnormalize.pkl"]
    with pytest.raises(FileExistsError, match="--overwrite"):
        export(os.path.join(PRETRAINED_DIR, "UAVTrack-v0"), str(tmp_path))
    # the statistics are rl-zoo's pickle: our loader refuses them unless trusted
    with pytest.raises(UntrustedFileError, match=r"vecnormalize\.pkl is a pickle"):
        load_agent(os.path.join(run, "UAVTrack-v0.zip"), env_id="UAVTrack-v0")
    with pytest.warns(UserWarning, match="trust=True"):
        zoo = load_agent(os.path.join(run, "UAVTrack-v0.zip"), env_id="UAVTrack-v0", trust=True)
    ours = load_agent(os.path.join(PRETRAINED_DIR, "UAVTrack-v0"))
    obs = np.random.default_rng(0).normal(size=(64, 8)).astype(np.float32) * [1, 1, 1, 10, 0.3, 0.3, 15, 100]
    assert np.array_equal(zoo.predict(obs)[0], ours.predict(obs)[0])


def _zip_contents(path: str) -> dict:
    """An SB3 zip's entries, its ``data`` JSON with each serialised object replaced by the readable fields SB3
    writes beside it (a space pickled by another gymnasium release has other bytes, the same meaning)."""
    import json
    import zipfile

    with zipfile.ZipFile(path) as z:
        out = {n: z.read(n) for n in z.namelist() if n != "data"}
        data = json.loads(z.read("data"))
    readable = (":type:", "_shape", "dtype", "low", "high")  # gymnasium's caches (low_repr ...) vary by release
    out["data"] = {
        k: {f: d.get(f) for f in readable} if isinstance(d, dict) and ":serialized:" in d else d
        for k, d in data.items()
    }
    return out


def test_the_committed_zoo_folders_are_exports_of_the_pretrained_agents(tmp_path):
    import yaml

    for env_id in ZOO_IDS:
        fresh = export(os.path.join(PRETRAINED_DIR, env_id), str(tmp_path))
        committed = os.path.join(ZOO_DIR, "ppo", f"{env_id}_1")
        with open(os.path.join(fresh, env_id, "config.yml"), "rb") as a:
            with open(os.path.join(committed, env_id, "config.yml"), "rb") as b:
                assert a.read() == b.read()
        assert _zip_contents(os.path.join(fresh, f"{env_id}.zip")) == _zip_contents(
            os.path.join(committed, f"{env_id}.zip")
        ), f"{env_id}.zip"
        with open(os.path.join(committed, env_id, "config.yml")) as f:
            config = yaml.load(f, Loader=yaml.UnsafeLoader)  # our own committed file, as rl-zoo reads it
        assert config["env_wrapper"] == ["agents.wrappers.UnitActionWrapper"] and config["normalize"]


@pytest.mark.slow
def test_rl_zoo_enjoy_runs_the_committed_agent(tmp_path):
    pytest.importorskip("rl_zoo3", reason=NEEDS_ZOO)
    pytest.importorskip("requests", reason=NEEDS_ZOO)  # rl_zoo3.enjoy imports it, rl_zoo3 does not require it
    cmd = [sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", "UAVTrack-v0"]
    cmd += ["--gym-packages", "uavtrack_env", "-f", ZOO_DIR, "--no-render", "-n", "500"]
    env = {**os.environ, "PYTHONPATH": REPO}
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=240, env=env)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert "Loading running average" in res.stdout and "UAVTrack-v0_1/UAVTrack-v0.zip" in res.stdout


@pytest.mark.slow
def test_record_video_through_agents_zoo(tmp_path):
    pytest.importorskip("rl_zoo3", reason=NEEDS_ZOO)
    pytest.importorskip("moviepy", reason=NEEDS_ZOO)
    cmd = [sys.executable, "-m", "agents.files.zoo", "record_video", "--algo", "ppo", "--env", "UAVTrack-Maneuver-v0"]
    cmd += ["-f", ZOO_DIR, "-n", "20", "-o", str(tmp_path / "videos")]
    env = {**os.environ, "PYTHONPATH": REPO}
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=240, env=env)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    (video,) = os.listdir(tmp_path / "videos")
    assert video.endswith(".mp4") and os.path.getsize(tmp_path / "videos" / video) > 1000


def test_rl_zoo_reads_our_yaml_through_the_module_form_of_conf_file(tmp_path):
    """``--conf-file agents.files.zoo``: rl-zoo3's exp_manager imports the module and reads its ``hyperparams``
    (the yaml's entries it can run; the ids whose entry has our own keys are not offered)."""
    import argparse

    pytest.importorskip("rl_zoo3", reason=NEEDS_ZOO)
    from rl_zoo3.exp_manager import ExperimentManager

    import uavtrack_env  # noqa: F401  (what --gym-packages does)
    from agents.files.hparams import UAVTRACK_KEYS, load_hyperparams

    def read(env_id):
        exp = ExperimentManager(argparse.Namespace(), "ppo", env_id, str(tmp_path), config="agents.files.zoo")
        return exp.read_hyperparameters()[0]

    hp = read("UAVTrack-v0")
    assert hp == load_hyperparams("UAVTrack-v0") and hp["env_wrapper"] == ["agents.wrappers.UnitActionWrapper"]
    ours = load_hyperparams("UAVTrack-Persistent-v1")
    assert set(ours) & set(UAVTRACK_KEYS)  # a decision agent: train.py's
    with pytest.raises(
        ValueError, match="Hyperparameters not found for ppo-UAVTrack-Persistent-v1 in agents.files.zoo"
    ):
        read("UAVTrack-Persistent-v1")
