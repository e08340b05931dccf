"""Safety: stable integration for every accepted config, loading that runs no code, protected run folders.

Each test here fails on the code before the safety branch (the issue's probes).
"""

from __future__ import annotations

import base64
import hashlib
import importlib.util
import json
import math
import os
import pickle
import shlex
import shutil
import signal
import subprocess
import sys
import time
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

import uavtrack_env  # noqa: F401  (registers the ids)
from agents.files.agentfiles import UntrustedFileError
from agents.files.hparams import load_hyperparams
from agents.files.loading import load_agent
from agents.files.normstats import convert_stats, load_vec_normalize, save_vec_normalize
from agents.files.saving import save_agent
from agents.training.options import TrainOptions
from agents.training.runfolder import LOCK_FILE, RunFolderError, RunLock
from agents.training.trainer import train
from agents.training.vecenvs import make_train_vec_env
from agents.wrappers import unit_to_physical
from uavtrack_env import core
from uavtrack_env.core import BatchCore
from uavtrack_env.overrides import make_config
from uavtrack_env.params import RK4_MAX_STEP_RATE, EnvConfig, ScenarioParams, TaskParams
from uavtrack_env.presets import preset_config

torch.set_num_threads(1)
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PRETRAINED = os.path.join(REPO, "agents", "pretrained")
PY = sys.executable


def _script(name):
    """train.py / evaluate.py as modules (their main() runs in-process)."""
    spec = importlib.util.spec_from_file_location(name.removesuffix(".py"), os.path.join(REPO, name))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _run_steps(env, steps, rng):
    """``steps`` random steps (resetting at episode ends); the observations must stay finite."""
    obs, _ = env.reset(seed=int(rng.integers(1000)))
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)), obs
        if term or trunc:
            obs, _ = env.reset()
    return obs


# --------------------------------------------------------------------------- numerics
@pytest.mark.parametrize(
    "env_id, kwargs, needed, names",
    [
        ("UAVTrack-v0", {"alpha_phi": 100.0}, 4, ["alpha_phi", "rk4_substeps"]),
        ("UAVTrack-v0", {"frame_rate": 0.5}, 5, ["alpha_phi", "frame_rate", "rk4_substeps"]),
        ("UAVTrack-Maneuver-v0", {"tau_speed": 1e-3}, 36, ["tau_speed", "rk4_substeps"]),
    ],
)
def test_unstable_rk4_steps_are_refused_and_the_suggested_substeps_run_finite(env_id, kwargs, needed, names):
    with pytest.raises(ValueError, match=rf"rk4_substeps >= {needed}\b") as err:
        gym.make(env_id, **kwargs)
    for name in names:
        assert name in str(err.value)
    assert "2.785" in str(err.value) and "safety factor" in str(err.value)
    with pytest.raises(ValueError, match="rk4_substeps"):
        gym.make(env_id, rk4_substeps=needed - 1, **kwargs)
    # the substeps the message asks for integrate stably: 10,000 random steps, finite throughout
    env = gym.make(env_id, rk4_substeps=needed, **kwargs)
    _run_steps(env, 10_000, np.random.default_rng(0))
    assert np.all(np.isfinite(env.unwrapped.core.s))


def test_a_lag_too_fast_for_any_substep_count_says_so():
    with pytest.raises(ValueError, match=r"it would take TaskParams\.rk4_substeps = \d+ \(> 10000\)"):
        gym.make("UAVTrack-Maneuver-v0", tau_speed=1e-7)
    # the constant-velocity target holds its speed (v_c = v): its tau_speed is no lag, so it is not limited
    _run_steps(gym.make("UAVTrack-v0", tau_speed=1e-7), 2000, np.random.default_rng(1))


def test_random_accepted_configs_at_the_stability_bound_stay_finite():
    """Configs drawn over the allowed ranges, each with the fewest substeps it accepts, on the vector env."""
    rng = np.random.default_rng(7)
    for _ in range(12):
        alpha = float(np.exp(rng.uniform(np.log(0.5), np.log(100.0))))
        fr = float(np.exp(rng.uniform(np.log(0.5), np.log(200.0))))
        tau = float(np.exp(rng.uniform(np.log(1e-3), np.log(10.0))))
        rate = max(alpha, 1.0 / tau)
        n = max(1, math.ceil(rate / fr / RK4_MAX_STEP_RATE))
        while rate / fr / n > RK4_MAX_STEP_RATE:
            n += 1
        kw = dict(alpha_phi=alpha, frame_rate=fr, tau_speed=tau, time_limit_s=max(30.0, 200 / fr))
        if n > 1:
            with pytest.raises(ValueError, match="rk4_substeps"):
                gym.make_vec("UAVTrack-Maneuver-v0", num_envs=4, rk4_substeps=n - 1, **kw)
        if n > 10_000:
            continue
        venv = gym.make_vec("UAVTrack-Maneuver-v0", num_envs=4, rk4_substeps=n, **kw)
        venv.reset(seed=0)
        for _ in range(300):
            obs, *_ = venv.step(venv.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(venv.unwrapped.core.s)), kw


@pytest.mark.parametrize("backend, n", [("numpy", 5), ("numba", 5), ("numba", 200)])  # numba: compiled check <= 128
def test_the_core_raises_on_a_non_finite_state_naming_the_env(backend, n):
    if backend == "numba":
        pytest.importorskip("numba")
    c = BatchCore(EnvConfig(), n, backend)
    c.reset_envs(range(n), range(n))
    c.advance(np.zeros((n, 2)))
    c.sT[5, 3] = np.inf  # roll of env 3, as a blow-up leaves it
    with pytest.raises(FloatingPointError, match=rf"env 3 of {n}: .*phi=(inf|nan)"):
        c.advance(np.zeros((n, 2)))
    c.reset_envs(range(n), range(n))
    c.sT[7, 0] = np.nan
    with pytest.raises(FloatingPointError, match=rf"env 0 of {n}: .*t_n=nan"):
        c.advance(np.zeros((n, 2)))
    c.reset_envs(range(n), range(n))
    c.sT[:, 1] = 1e100  # huge but finite: not the guard's business
    c.advance(np.zeros((n, 2)))


# --------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("name", ["paper_uav_ne", "paper_target_ne"])
@pytest.mark.parametrize("value", [None, (float("nan"), 0.0), (0.0, float("inf")), (1.0,), ("a", 1.0), "ab", (True, 0)])
def test_paper_positions_are_checked(name, value):
    with pytest.raises(ValueError, match=rf"ScenarioParams\.{name}"):
        ScenarioParams(**{name: value})
    with pytest.raises(ValueError, match=name):
        gym.make("UAVTrack-Paper-v0", **{name: value})


def test_paper_positions_from_json_lists_are_stored_as_tuples():
    sc = ScenarioParams(paper_uav_ne=[0, 400], paper_target_ne=np.array([100.0, 0.0]))
    assert sc.paper_uav_ne == (0.0, 400.0) and sc.paper_target_ne == (100.0, 0.0)
    assert hash(make_config(preset_config("paper"), paper_uav_ne=[0, 500])) == hash(preset_config("paper"))


def test_an_altitude_floor_above_the_start_names_the_field():
    with pytest.raises(ValueError, match="altitude_floor"):
        gym.make("UAVTrack-v0", altitude_floor=1e4)
    with pytest.raises(ValueError, match="altitude_floor"):
        gym.make("UAVTrack-Paper-v0", altitude_floor=150.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"alpha_phi": True},
        {"sigma_px": "2"},
        {"M": True},
        {"delay_frames": False},
        {"rk4_substeps": "4"},
        {"time_limit_s": np.bool_(True)},
        {"fov_deg": 60 + 0j},
    ],
)
def test_booleans_and_strings_are_not_numbers(kwargs):
    (name,) = kwargs
    with pytest.raises(ValueError, match=rf"{name} must be a number \(int or float\)"):
        gym.make("UAVTrack-v0", **kwargs)


def test_numpy_numbers_are_still_numbers():
    env = gym.make("UAVTrack-v0", sigma_px=np.float32(2.0), M=np.int64(320), rk4_substeps=np.int32(2))
    assert env.unwrapped.config.camera.M == 320 and env.unwrapped.config.task.rk4_substeps == 2
    assert TaskParams(lost_frames=3.0).lost_frames == 3.0


@pytest.mark.parametrize(
    "action",
    [np.array([0.1 + 1j, 0.0]), np.array(["0.1", "0.2"]), ["0.1", "0.2"], np.array([True, False]), [None, 0.1]],
    ids=["complex", "str-array", "str-list", "bool", "object"],
)
def test_complex_string_and_bool_actions_raise(action):
    env = gym.make("UAVTrack-v0").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers"):
        env.step(action)
    venv = gym.make_vec("UAVTrack-v0", num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers"):
        venv.step(np.stack([np.asarray(action)] * 2))
    from uavtrack_env.sb3 import make_sb3_vec_env

    sb3 = make_sb3_vec_env("UAVTrack-v0", 2, seed=0)
    sb3.reset()
    with pytest.raises(ValueError, match="action must be real numbers"):
        sb3.step(np.stack([np.asarray(action)] * 2))
    env.step(np.array([0, 0]))  # integers are numbers


def test_vector_env_seeds_must_be_integers():
    venv = gym.make_vec("UAVTrack-v0", num_envs=3)
    for seed in (1.5, True, -1, "3", [0, 1.5, 2], [0, None]):
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=seed)
    venv.reset(seed=[0, None, np.int64(5)])
    venv.reset(seed=np.int64(4))


def test_vector_env_first_reset_must_reset_every_env():
    venv = gym.make_vec("UAVTrack-v0", num_envs=3)
    with pytest.raises(ValueError, match=r"envs \[1\] unreset, but they were never reset"):
        venv.reset(seed=0, options={"reset_mask": np.array([True, False, True])})
    venv.reset(seed=0)
    obs, _ = venv.reset(options={"reset_mask": np.array([False, True, False])})  # fine once all started
    assert np.all(np.isfinite(obs))


@pytest.mark.parametrize(
    "value, numpy_path", [("", False), ("0", False), ("false", False), ("no", False), ("1", True), ("true", True)]
)
def test_uavtrack_no_numba_false_does_not_disable_numba(monkeypatch, value, numpy_path):
    pytest.importorskip("numba")
    monkeypatch.setenv("UAVTRACK_NO_NUMBA", value)
    assert core.backend().name == ("numpy" if numpy_path else "numba")


# --------------------------------------------------------------------------- loading runs no code
class _Evil:
    """Unpickling this runs ``touch <marker>``."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {shlex.quote(self.marker)}",))


@pytest.fixture
def agent_copy(tmp_path):
    """A copy of the committed UAVTrack-v0 agent folder."""
    folder = tmp_path / "agent"
    shutil.copytree(os.path.join(PRETRAINED, "UAVTrack-v0"), folder)
    return folder


def _obs(n=16, env_id="UAVTrack-v0"):
    env = gym.make(env_id)
    return np.array([env.reset(seed=s)[0] for s in range(n)])


def test_a_crafted_pickle_in_an_agent_folder_runs_nothing(agent_copy, tmp_path):
    marker = tmp_path / "MARKER"
    (agent_copy / "vecnormalize.json").unlink()
    (agent_copy / "vecnormalize.pkl").write_bytes(pickle.dumps(_Evil(str(marker))))
    with pytest.raises(UntrustedFileError, match=r"agent/vecnormalize\.pkl is a pickle"):
        load_agent(str(agent_copy))
    assert not marker.exists()
    # evaluate.py refuses the folder in one line, exit 2, before making any output folder
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    cmd = [PY, os.path.join(REPO, "evaluate.py"), "--policies", f"x={agent_copy}", "--env-ids", "UAVTrack-v0"]
    cmd += ["--episodes", "1", "--no-plots", "--no-progress-bar"]
    res = subprocess.run(
        cmd, cwd=cwd, capture_output=True, text=True, timeout=240, env={**os.environ, "PYTHONPATH": REPO}
    )
    assert res.returncode == 2, res.stderr
    assert res.stderr.strip().count("\n") == 0 and "vecnormalize.pkl is a pickle" in res.stderr
    assert "Traceback" not in res.stderr and not marker.exists() and not os.listdir(cwd)
    # the payload is real: trusting the file runs it (which is why it is refused by default)
    with pytest.warns(UserWarning, match="trust=True"), pytest.raises(ValueError, match="not a VecNormalize"):
        load_agent(str(agent_copy), trust=True)
    assert marker.exists()


def test_a_pickle_beside_the_json_statistics_is_never_opened(agent_copy, tmp_path):
    marker = tmp_path / "MARKER"
    (agent_copy / "vecnormalize.pkl").write_bytes(pickle.dumps(_Evil(str(marker))))
    agent = load_agent(str(agent_copy))
    assert agent.vec_normalize is not None and not marker.exists()


def _rewrite_zip(path, change):
    with zipfile.ZipFile(path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    change(entries)
    with zipfile.ZipFile(path, "w") as z:
        for n, b in entries.items():
            z.writestr(n, b)


def test_a_crafted_model_zip_runs_nothing(agent_copy, tmp_path):
    marker = tmp_path / "MARKER"
    evil = base64.b64encode(pickle.dumps(_Evil(str(marker)))).decode()
    obs = _obs()
    before = load_agent(str(agent_copy)).predict(obs)[0]

    def poison_data(entries):
        data = json.loads(entries["data"])
        for key in ("policy_class", "observation_space", "action_space", "lr_schedule", "clip_range"):
            data[key] = {":type:": "<class 'type'>", ":serialized:": evil}
        entries["data"] = json.dumps(data).encode()

    _rewrite_zip(agent_copy / "model.zip", poison_data)
    after = load_agent(str(agent_copy)).predict(obs)[0]  # the weights only: the pickled entries are never decoded
    assert not marker.exists()
    np.testing.assert_array_equal(after, before)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError):  # SB3's full load decodes them: the payload runs
            load_agent(str(agent_copy), trust=True)
    assert marker.exists()
    marker.unlink()

    def poison_weights(entries):
        entries["policy.pth"] = pickle.dumps(_Evil(str(marker)))

    _rewrite_zip(agent_copy / "model.zip", poison_weights)
    with pytest.raises(ValueError, match=r"corrupt model file .*model\.zip"):
        load_agent(str(agent_copy))
    assert not marker.exists()


def test_a_crafted_yaml_runs_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    marker = tmp_path / "MARKER"
    path = tmp_path / "evil.yml"
    path.write_text(f"UAVTrack-v0: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ValueError, match=r"evil\.yml is not valid YAML"):
        load_hyperparams("UAVTrack-v0", path=str(path))
    hp = load_hyperparams("UAVTrack-v0")
    hp["policy_kwargs"] = f"__import__('os').system('touch {marker}')"
    path.write_text(yaml.safe_dump({"UAVTrack-v0": hp}))
    with pytest.raises(ValueError, match=r"evil\.yml: UAVTrack-v0: policy_kwargs"):
        train(TrainOptions(hyperparams=str(path), bench_episodes=0, progress_bar=False))
    assert not marker.exists() and not (tmp_path / "runs").exists()


def test_pretrained_agents_are_in_the_safe_format_and_act_as_before():
    """The committed agents' actions on fixed observations equal those recorded from their original
    pickles (SB3's full load, before the conversion; bitwise on the machine that converted them)."""
    with open(os.path.join(REPO, "tests", "data", "pretrained_actions.json")) as f:
        ref = json.load(f)
    for env_id in ("UAVTrack-v0", "UAVTrack-Maneuver-v0"):
        folder = os.path.join(PRETRAINED, env_id)
        assert not [f for f in os.listdir(folder) if f.endswith(".pkl")]
        agent = load_agent(folder)
        obs = np.array(ref[env_id]["obs"], dtype=np.float32)
        np.testing.assert_allclose(agent.predict(obs)[0], np.array(ref[env_id]["actions"]), rtol=1e-6, atol=1e-7)


def test_statistics_round_trip_exactly_and_legacy_pickles_convert(agent_copy):
    vn = load_vec_normalize(str(agent_copy / "vecnormalize.json"))
    vn.obs_rms.mean = vn.obs_rms.mean + np.random.default_rng(0).normal(size=8) * 1e-3  # arbitrary float64s
    obs = _obs(32)
    save_vec_normalize(vn, str(agent_copy / "vecnormalize.json"))
    again = load_vec_normalize(str(agent_copy / "vecnormalize.json"))
    np.testing.assert_array_equal(again.normalize_obs(obs), vn.normalize_obs(obs))
    assert again.obs_rms.count == vn.obs_rms.count and again.ret_rms.var == vn.ret_rms.var
    # an old folder: its statistics pickled (trusted here: we wrote it), converted once
    attached = load_vec_normalize(str(agent_copy / "vecnormalize.json"), make_train_vec_env("UAVTrack-v0", 1, 0))
    attached.save(str(agent_copy / "vecnormalize.pkl"))  # as SB3 and older runs write it
    (agent_copy / "vecnormalize.json").unlink()
    with pytest.warns(UserWarning, match="trust=True"):
        trusted = load_agent(str(agent_copy), trust=True).predict(obs)[0]
    convert_stats(str(agent_copy))
    assert (agent_copy / "vecnormalize.pkl").exists()
    (agent_copy / "vecnormalize.json").unlink()
    from agents.files.loading import main as loading_main

    assert loading_main(["convert", str(agent_copy), "--remove-pickle"]) == 0  # python -m agents.files.loading convert
    assert not (agent_copy / "vecnormalize.pkl").exists()
    np.testing.assert_array_equal(load_agent(str(agent_copy)).predict(obs)[0], trusted)


def test_load_agent_checks_spaces_bounds_and_statistics(agent_copy):
    meta_path = agent_copy / "agent.json"
    meta = json.loads(meta_path.read_text())
    bad = dict(meta, action_low=meta["action_low"] + [-1.0], action_high=meta["action_high"] + [1.0])
    meta_path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match=r"agent\.json: action_low/action_high have lengths 3/3"):
        load_agent(str(agent_copy))
    meta_path.write_text(json.dumps(dict(meta, action_low=[-0.1])))
    with pytest.raises(ValueError, match=r"agent\.json: action_low/action_high have lengths 1/2"):
        load_agent(str(agent_copy))
    # an env whose observation has another shape (nav_obs adds three entries)
    meta_path.write_text(json.dumps(dict(meta, env_kwargs={"nav_obs": True})))
    with pytest.raises(ValueError, match=r"observes shape \(8,\) but UAVTrack-v0 .* gives \(11,\)"):
        load_agent(str(agent_copy))
    meta_path.write_text(json.dumps(meta))
    stats = json.loads((agent_copy / "vecnormalize.json").read_text())
    stats["obs_rms"]["mean"] = stats["obs_rms"]["mean"][:5]
    (agent_copy / "vecnormalize.json").write_text(json.dumps(stats))
    with pytest.raises(ValueError, match=r"vecnormalize\.json: obs_rms\.mean must be a list of 8"):
        load_agent(str(agent_copy))
    (agent_copy / "vecnormalize.json").unlink()
    with pytest.raises(FileNotFoundError, match="trained with VecNormalize but .*vecnormalize.json is missing"):
        load_agent(str(agent_copy))


@pytest.mark.parametrize(
    "algo, kwargs",
    [
        # SB3 then hands the actor a (pi, vf) pair of features: the row-by-row forward pass took the pair whole
        ("ppo", {"n_steps": 64, "batch_size": 64, "policy_kwargs": {"share_features_extractor": False}}),
        # SB3's target_entropy="auto" reads env.action_space, and the weights-only rebuild has no env
        ("sac", {"learning_starts": 100, "buffer_size": 1000}),
        ("sac", {"learning_starts": 100, "buffer_size": 1000, "ent_coef": 0.05, "target_entropy": -1.5}),
    ],
)
def test_the_safe_loader_rebuilds_ppo_without_a_shared_extractor_and_sac(tmp_path, algo, kwargs):
    from stable_baselines3 import PPO, SAC

    venv = make_train_vec_env("UAVTrack-v0", 1, 0, env_kwargs={"time_limit_s": 5.0})
    cls = {"ppo": PPO, "sac": SAC}[algo]
    policy_kwargs = {"net_arch": [16, 16], **kwargs.pop("policy_kwargs", {})}
    model = cls("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs=policy_kwargs, **kwargs)
    model.learn(200 if algo == "sac" else 128)
    save_agent(str(tmp_path / "agent"), model, "UAVTrack-v0", algo, env_kwargs={"time_limit_s": 5.0})

    agent = load_agent(str(tmp_path / "agent"))  # weights only: nothing unpickled
    assert agent.algo == algo and agent.num_timesteps == model.num_timesteps
    if algo == "sac":  # what further training reads: the entropy target and coefficient, as trained
        assert agent.model.target_entropy == model.target_entropy
        assert agent.model.ent_coef == model.ent_coef
        for name in ("log_ent_coef", "ent_coef_tensor"):  # the learnt (auto) or fixed coefficient
            if getattr(model, name, None) is not None:
                assert getattr(agent.model, name).item() == getattr(model, name).item()
    obs = np.stack([venv.observation_space.sample() for _ in range(16)])
    unit = np.concatenate([model.predict(row[None], deterministic=True)[0] for row in obs])
    expected = unit_to_physical(unit, agent.meta["action_low"], agent.meta["action_high"]).astype(np.float32)
    np.testing.assert_array_equal(agent.predict(obs)[0], expected)


# --------------------------------------------------------------------------- run folders


def _tiny(tiny_hp, **kw):
    base = dict(hyperparams=tiny_hp, n_envs=2, eval_episodes=0, bench_episodes=0, progress_bar=False)
    base["env_kwargs"] = {"time_limit_s": 5.0}
    return TrainOptions(**{**base, **kw})


def _snapshot(folder):
    out = {}
    for root, _, files in os.walk(folder):
        for f in files:
            p = os.path.join(root, f)
            with open(p, "rb") as fh:
                out[os.path.relpath(p, folder)] = (os.stat(p).st_mtime_ns, hashlib.sha256(fh.read()).hexdigest())
    return out


def test_a_second_train_on_a_non_empty_out_changes_nothing(tmp_path, tiny_hp):
    run = tmp_path / "run"
    train(_tiny(tiny_hp, timesteps=128, out=str(run), checkpoint_freq=64))
    before = _snapshot(run)
    cmd = [PY, os.path.join(REPO, "train.py"), "--out", str(run), "--hyperparams", tiny_hp, "--timesteps", "128"]
    cmd += ["--bench-episodes", "0", "--eval-episodes", "0", "--no-progress-bar"]
    res = subprocess.run(
        cmd, cwd=tmp_path, capture_output=True, text=True, timeout=240, env={**os.environ, "PYTHONPATH": REPO}
    )
    assert res.returncode == 2, res.stderr[-2000:]
    assert "is not empty" in res.stderr and "--overwrite" in res.stderr and res.stderr.strip().count("\n") == 0
    assert _snapshot(run) == before
    with pytest.raises(RunFolderError, match="is not empty"):
        train(_tiny(tiny_hp, timesteps=128, out=str(run)))
    assert _snapshot(run) == before
    # --overwrite replaces it
    train(_tiny(tiny_hp, timesteps=128, out=str(run), overwrite=True))
    assert not (run / "checkpoints").exists() and json.loads((run / "run.json").read_text())["final_timesteps"] == 128


def test_a_run_folder_is_locked_while_training(tmp_path, tiny_hp):
    run = tmp_path / "run"
    run.mkdir()
    lock = RunLock(str(run))
    lock.acquire()  # as another train.py would hold it
    try:
        with pytest.raises(RunFolderError, match=rf"is in use by another train\.py \(pid {os.getpid()}\)"):
            train(_tiny(tiny_hp, timesteps=64, out=str(run)))
        assert os.listdir(run) == [LOCK_FILE]
        code = (
            "import sys, fcntl, os; sys.path.insert(0, sys.argv[2]); from agents.training.runfolder import RunLock; "
            "l = RunLock(sys.argv[1])\ntry:\n l.acquire()\nexcept Exception as e:\n print(e); sys.exit(3)"
        )
        res = subprocess.run([PY, "-c", code, str(run), REPO], capture_output=True, text=True, timeout=60)
        assert res.returncode == 3 and "in use by another train.py" in res.stdout
    finally:
        lock.release()
    summary = train(_tiny(tiny_hp, timesteps=128, out=str(run)))  # free again; released when train returns
    assert summary["timesteps"] == 128
    lock.acquire()
    lock.release()


def test_failed_invocations_leave_no_folder(tmp_path, tiny_hp, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    tp, ev = _script("train.py"), _script("evaluate.py")
    trunc = tmp_path / "trunc"
    shutil.copytree(os.path.join(PRETRAINED, "UAVTrack-v0"), trunc)
    data = (trunc / "model.zip").read_bytes()
    (trunc / "model.zip").write_bytes(data[: len(data) // 2])
    empty = tmp_path / "empty.yml"
    empty.write_text("")
    cases = [
        (tp, ["--env-kwargs", "{bad"], "not valid JSON"),
        (tp, ["--env-kwargs", "[1]"], "not a JSON object"),
        (tp, ["--hyperparams", str(empty)], "empty or not a mapping"),
        (tp, ["--env-id", "CartPole-v1"], "not a uavtrack env"),
        (tp, ["--env-kwargs", '{"gust": 3}'], "unknown environment parameter 'gust'"),
        (tp, ["--env-kwargs", '{"alpha_phi": 100}'], "rk4_substeps >= 4"),
        (tp, ["--hyperparams", tiny_hp, "--resume", str(trunc), "--timesteps", "800000"], r"trunc/model\.zip"),
        (tp, ["--timesteps", "zero"], "invalid int value"),
        (ev, ["--env-kwargs", "{bad"], "not valid JSON"),
        (ev, ["--env-ids", "CartPole-v1", "--episodes", "1"], "not a uavtrack env"),
        (ev, ["--env-kwargs", '{"gust": 3}', "--episodes", "1"], "unknown environment parameter 'gust'"),
        (ev, ["--policies", "x=/nonexistent/agent", "--episodes", "1"], "no agent at /nonexistent/agent"),
        (ev, ["--policies", f"x={trunc}", "--env-ids", "UAVTrack-v0", "--episodes", "1"], r"trunc/model\.zip"),
    ]
    for mod, argv, text in cases:
        try:
            code = mod.main(argv)
        except SystemExit as e:  # argparse
            code = e.code
        err = capsys.readouterr().err
        assert code == 2, (argv, err)
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, (argv, err)
        assert __import__("re").search(text, err), (argv, err)
        assert not os.path.exists(tmp_path / "runs"), argv

    # a benchmark that fails once started removes the (still empty) output folder it made
    import agents.harness.benchmark

    def failing(opts):
        os.makedirs(os.path.join("runs", "benchmark", "20990101-000000"))
        raise ValueError("the harness failed")

    monkeypatch.setattr(agents.harness.benchmark, "run_benchmark", failing)
    assert ev.main(["--policies", "gl_range", "--env-ids", "UAVTrack-v0", "--episodes", "1"]) == 2
    assert "evaluate.py: error: the harness failed" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "runs")


def test_resume_into_the_run_keeps_its_history(tmp_path, tiny_hp):
    run = tmp_path / "run"
    kw = dict(out=str(run), checkpoint_freq=96, eval_freq=64, eval_episodes=1)
    train(_tiny(tiny_hp, timesteps=256, **kw))  # (PPO rollouts here are 128 steps: budgets are multiples of 128)
    # make the first segment's best unbeatable, so best/ must survive the resume
    ev = run / "eval" / "evaluations.npz"
    with np.load(ev) as z:
        t0, r0, l0 = z["timesteps"], z["results"].copy(), z["ep_lengths"]
    r0[0] = 1e9
    np.savez(ev, timesteps=t0, results=r0, ep_lengths=l0)
    best = _snapshot(run / "best")
    # another env id, or a budget already reached, are refused with a clear message
    with pytest.raises(ValueError, match="is an agent of UAVTrack-v0, not --env-id UAVTrack-Maneuver-v0"):
        train(_tiny(tiny_hp, env_id="UAVTrack-Maneuver-v0", timesteps=400, resume=str(run / "final")))
    with pytest.raises(ValueError, match="has 256 timesteps, already at the run's budget --timesteps 256"):
        train(_tiny(tiny_hp, timesteps=256, resume=str(run / "final")))
    # resume without --out: continues the run the checkpoint belongs to
    kw.pop("out")
    summary = train(_tiny(tiny_hp, timesteps=512, resume=str(run / "final"), **kw))
    assert os.path.samefile(summary["run_dir"], run) and load_agent(summary["final"]).num_timesteps == 512
    with np.load(ev) as z:
        t1, r1 = z["timesteps"], z["results"]
    assert len(t1) > len(t0) and np.array_equal(t1[: len(t0)], t0) and np.array_equal(r1[: len(t0)], r0)
    assert np.all(t1[len(t0) :] > 256)
    assert _snapshot(run / "best") == best  # not beaten
    # the checkpoint schedule continues on the multiples of 96: no extra checkpoint at resume + n_envs
    steps = sorted(int(d.removeprefix("step_")) for d in os.listdir(run / "checkpoints"))
    assert steps == [96, 192, 288, 384, 480], steps
    rec = json.loads((run / "run.json").read_text())
    segs = rec["segments"]
    assert [s["status"] for s in segs] == ["finished", "finished"]
    assert (segs[0]["start_timesteps"], segs[0]["end_timesteps"]) == (0, 256)
    assert (segs[1]["start_timesteps"], segs[1]["end_timesteps"]) == (256, 512)
    assert segs[1]["resumed_from"].endswith("final/model.zip") and rec["final_timesteps"] == 512


@pytest.mark.slow
def test_sigint_saves_an_interrupted_checkpoint_that_resumes(tmp_path, tiny_hp):
    run = tmp_path / "run"
    cmd = [PY, os.path.join(REPO, "train.py"), "--out", str(run), "--hyperparams", tiny_hp, "--timesteps", "500000"]
    cmd += ["--n-envs", "2", "--checkpoint-freq", "128", "--eval-episodes", "0", "--bench-episodes", "0"]
    cmd += ["--no-progress-bar", "--env-kwargs", '{"time_limit_s": 5.0}']
    env = {**os.environ, "PYTHONPATH": REPO}
    proc = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.time() + 180
        while not (run / "checkpoints" / "step_000000128" / "agent.json").exists():
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "no checkpoint appeared"
            time.sleep(0.1)
        os.kill(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-3000:]
    assert "Traceback" not in err
    line = next(ln for ln in out.splitlines() if ln.startswith("resume with: "))
    args = shlex.split(line.removeprefix("resume with: "))
    assert args[args.index("--resume") + 1] == str(run / "interrupted") and args[args.index("--out") + 1] == str(run)
    meta = json.loads((run / "interrupted" / "agent.json").read_text())
    stopped = meta["num_timesteps"]
    assert 128 <= stopped < 500_000 and (run / "interrupted" / "vecnormalize.json").is_file()
    rec = json.loads((run / "run.json").read_text())
    assert rec["segments"][-1]["status"] == "interrupted" and rec["segments"][-1]["end_timesteps"] == stopped
    # the printed command resumes it (with a smaller budget, to keep the test short)
    args[args.index("--timesteps") + 1] = str(stopped + 128)
    res = subprocess.run([PY, *args[1:]], cwd=REPO, capture_output=True, text=True, timeout=240, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    assert load_agent(str(run / "final")).num_timesteps == stopped + 128
    rec = json.loads((run / "run.json").read_text())
    assert [s["status"] for s in rec["segments"]] == ["interrupted", "finished"]


@pytest.mark.slow
def test_subproc_vec_env_trains(tmp_path, tiny_hp):
    venv = make_train_vec_env("UAVTrack-v0", 2, 0, "subproc", {"time_limit_s": 5.0})
    try:
        obs = venv.reset()
        obs, rew, done, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert obs.shape == (2, 8) and np.all(np.isfinite(rew))
    finally:
        venv.close()
    summary = train(_tiny(tiny_hp, timesteps=128, out=str(tmp_path / "run"), vec_env="subproc", checkpoint_freq=0))
    assert summary["timesteps"] == 128
    assert json.loads((tmp_path / "run" / "run.json").read_text())["vec_env"] == "subproc"


def test_saves_are_atomic(tmp_path, agent_copy):
    agent = load_agent(str(agent_copy))
    folder = tmp_path / "saved"
    save_agent(str(folder), agent.model, "UAVTrack-v0", "ppo", agent.vec_normalize)
    before = _snapshot(folder)

    class Broken:
        def __getattr__(self, name):
            return getattr(agent.model, name)

        def save(self, path):
            with open(path, "wb") as f:
                f.write(b"half a zip")
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        save_agent(str(folder), Broken(), "UAVTrack-v0", "ppo", agent.vec_normalize)
    assert _snapshot(folder) == before  # the old agent is intact
    assert sorted(os.listdir(tmp_path)) == sorted(["agent", "saved"])  # no temporary folder left
    save_agent(str(folder), agent.model, "UAVTrack-v0", "ppo", agent.vec_normalize)  # replaces it whole
    assert sorted(os.listdir(folder)) == ["agent.json", "model.zip", "vecnormalize.json"]
    assert sorted(os.listdir(tmp_path)) == sorted(["agent", "saved"])


@pytest.mark.slow
def test_evaluate_refuses_a_non_empty_out_and_changes_nothing(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "bench"
    out.mkdir()
    (out / "summary.json").write_text('{"mine": 1}')
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cmd = [sys.executable, "evaluate.py", "--policies", "gl_sliding", "--env-ids", "UAVTrack-v0", "--episodes", "1",
           "--no-plots", "--no-progress-bar", "--out", str(out)]  # fmt: skip
    res = subprocess.run(cmd, cwd=repo, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "not empty" in res.stderr + res.stdout, res.stderr
    assert (out / "summary.json").read_text() == '{"mine": 1}' and os.listdir(out) == ["summary.json"]
    res = subprocess.run(cmd + ["--overwrite"], cwd=repo, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (out / "summary.json").read_text() != '{"mine": 1}'
