"""The envs in RLlib (agents.scale.rllib): registration, the yaml, training, the safe export, the harness.

The tests that need Ray skip when the extra is not installed (CI installs it); the tests of the
missing-extra message and of the yaml run without it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

from agents.files.agentfiles import UntrustedFileError
from agents.scale import rllib, rllib_policy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

TINY = """
UAVTrack-v0:
  lr: !!float 3e-4
  gamma: 0.99
  lambda: 0.95
  train_batch_size: 256
  minibatch_size: 128
  num_epochs: 2
  fcnet_hiddens: "[16, 16]"
  num_env_runners: 0
  num_envs_per_env_runner: 4
  vectorize_mode: vector_entry_point
  iterations: 2
"""

BLOCK_RAY = textwrap.dedent(
    """
    import importlib.abc, sys

    class BlockRay(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name == "ray" or name.startswith("ray."):
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, BlockRay())
    """
)


def _run_without_ray(code: str, cwd: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=ROOT)
    return subprocess.run(
        [sys.executable, "-c", BLOCK_RAY + textwrap.dedent(code)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


# --------------------------------------------------------------------------- without Ray
def test_command_without_ray_says_how_to_install_it_in_one_line(tmp_path):
    out = tmp_path / "run"
    res = _run_without_ray(
        f"""
        import runpy
        import agents.scale.rllib  # imports without Ray
        import agents.scale.rllib_policy
        assert not agents.scale.rllib_policy.is_rllib_target({str(tmp_path)!r})
        sys.argv = ["x", "--env-id", "UAVTrack-v0", "--iterations", "1", "--out", {str(out)!r}]
        runpy.run_module("agents.scale.rllib_train", run_name="__main__")
        """,
        str(tmp_path),
    )
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert 'pip install -e ".[ray]"' in lines[0] and "needs Ray" in lines[0]
    assert not out.exists()


def test_shipped_yaml_entries_load():
    for env_id in ("UAVTrack-v0", "UAVTrack-Persistent-v0"):
        hp = rllib.load_rllib_hyperparams(env_id)
        assert hp["iterations"] >= 1 and hp["fcnet_hiddens"] and isinstance(hp["env_kwargs"], dict)
        assert env_id in rllib.uavtrack_env_ids()


@pytest.mark.parametrize(
    "entry, message",
    [
        ("  iterations: 2\n  learning_rate: 0.1\n", "unknown key 'learning_rate'"),
        ("  iterations: 2\n  vectorize_mode: fast\n", "vectorize_mode = 'fast' must be one of sync"),
        ("  iterations: 2\n  fcnet_hiddens: \"[16, __import__('os')]\"\n", "fcnet_hiddens"),
        ("  iterations: 0\n", "iterations = 0 must be >= 1"),
        ("  lr: 0.1\n", "missing key 'iterations'"),
    ],
)
def test_bad_yaml_names_file_and_key(tmp_path, entry, message):
    path = tmp_path / "hp.yml"
    path.write_text("UAVTrack-v0:\n" + entry)
    with pytest.raises(ValueError, match="hp.yml") as e:
        rllib.load_rllib_hyperparams("UAVTrack-v0", str(path))
    assert message in str(e.value)


# --------------------------------------------------------------------------- with Ray
@pytest.fixture(scope="module")
def ray_local():
    pytest.importorskip("ray.rllib", reason='needs the ray extra: pip install -e ".[ray]"')
    from agents.rayutil import init_ray

    ray = init_ray(num_cpus=2)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def tiny_yaml(tmp_path_factory):
    path = tmp_path_factory.mktemp("hp") / "tiny.yml"
    path.write_text(TINY)
    return str(path)


@pytest.fixture(scope="module")
def run_dir(ray_local, tiny_yaml, tmp_path_factory):
    out = str(tmp_path_factory.mktemp("rllib") / "run")
    opts = rllib.RLlibTrainOptions(env_id="UAVTrack-v0", iterations=2, hyperparams=tiny_yaml, out=out, progress=False)
    summary = rllib.train_rllib(opts)
    assert summary["run_dir"] == out
    return out


def test_register_envs_follows_the_gymnasium_registry(ray_local):
    import gymnasium as gym
    from ray.tune.registry import ENV_CREATOR, _global_registry

    extra = "UAVTrack-RLlibTestOnly-v9"
    gym.register(extra, entry_point="uavtrack_env.env:UAVTrackEnv", kwargs={"preset": "random"})
    try:
        ids = rllib.register_envs()
        assert extra in ids and "UAVTrack-Persistent-v0" in ids and "CartPole-v1" not in ids
        assert all(_global_registry.contains(ENV_CREATOR, i) for i in ids)
        env = _global_registry.get(ENV_CREATOR, "UAVTrack-Persistent-v0")({"w_band": 0.0})
        assert env.observation_space.shape == (11,) and env.unwrapped.config.task.w_band == 0.0
        env.close()
    finally:
        del gym.registry[extra]


def test_trains_two_iterations_and_the_harness_evaluates_the_checkpoint(run_dir, tmp_path):
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    with open(os.path.join(run_dir, "run.json")) as f:
        record = json.load(f)
    assert [it["iteration"] for it in record["iterations"]] == [1, 2]
    assert record["env_steps"] >= 2 * 256 and record["fps"] > 0 and record["wall_time_s"] > 0
    assert record["hyperparams"]["fcnet_hiddens"] == [16, 16] and record["packages"]["ray"]
    assert "git_commit" in record and record["options"]["seed"] == 0
    assert os.path.isfile(os.path.join(run_dir, "checkpoint", "rllib_checkpoint.json"))
    assert sorted(os.listdir(os.path.join(run_dir, "policy"))) == ["policy.json", "weights.pt"]

    opts = BenchmarkOptions(
        policies=[f"rllib={run_dir}", "gl_sliding"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        plots=False,
        progress_bar=False,
        out=str(tmp_path / "bench"),
        n_boot=200,
        n_perm=200,
    )
    result = run_benchmark(opts)
    rows = result["episodes"]["UAVTrack-v0"]["rllib"]
    assert len(rows) == 2 and all(r["length_s"] > 0 and np.isfinite(r["return"]) for r in rows)
    assert result["paired"]["UAVTrack-v0"]["rllib - gl_sliding"]  # an agent, paired with the baseline
    origin = result["provenance"]["policies"]["UAVTrack-v0"]["rllib"]
    assert (
        origin["kind"] == "rllib-agent"
        and origin["run"]["seed"] == 0
        and set(origin["files"])
        == {
            "policy.json",
            "weights.pt",
        }
    )


def test_out_not_empty_is_refused(run_dir, tiny_yaml):
    opts = rllib.RLlibTrainOptions(env_id="UAVTrack-v0", iterations=1, hyperparams=tiny_yaml, out=run_dir)
    with pytest.raises(ValueError, match=f"--out {run_dir} is not empty"):
        rllib.train_rllib(opts)


def test_adapter_matches_rllibs_env_runner_and_reloads_bitwise(ray_local, tiny_yaml, tmp_path):
    hp = rllib.load_rllib_hyperparams("UAVTrack-v0", tiny_yaml)
    rllib.register_envs()
    config = rllib.build_config("UAVTrack-v0", hp, num_env_runners=0, seed=3)
    assert config.enable_rl_module_and_learner and config.enable_env_runner_and_connector_v2
    algo = config.build_algo()
    try:
        algo.train()
        module = algo.get_module()
        folder = rllib_policy.export_policy(module, str(tmp_path / "policy"), "UAVTrack-v0", config.normalize_actions)
        loaded = rllib_policy.load_rllib_policy(folder)
        assert loaded.normalize_actions is True

        # what RLlib's own env runner sends to the env (forward_inference + its module-to-env connectors)
        runner = algo.env_runner
        env = runner.env
        seen, sent = [], []
        reset, step = env.reset, env.step

        def rec_reset(*a, **k):
            obs, info = reset(*a, **k)
            seen.append(np.array(obs))
            return obs, info

        def rec_step(actions):
            sent.append(np.array(actions))
            out = step(actions)
            seen.append(np.array(out[0]))
            return out

        env.reset, env.step = rec_reset, rec_step
        try:
            runner.sample(num_timesteps=40, explore=False, force_reset=True)
        finally:
            env.reset, env.step = reset, step
        assert len(sent) >= 10
        for obs, action in zip(seen, sent, strict=False):
            a, _ = loaded.predict(obs, deterministic=True)
            np.testing.assert_array_equal(a, np.asarray(action, np.float32))
        assert np.ptp(np.concatenate(sent), axis=0).max() > 0  # not a constant

        # saved and reloaded (three ways in) == the Algorithm's module, bitwise
        obs = np.random.default_rng(0).uniform(-2, 2, (64, 8)).astype(np.float32)
        direct, _ = rllib_policy.RLlibPolicy(module, config.normalize_actions).predict(obs)
        again, _ = rllib_policy.load_rllib_policy(folder).predict(obs)
        np.testing.assert_array_equal(loaded.predict(obs)[0], direct)
        np.testing.assert_array_equal(again, direct)
        high = np.array([np.pi / 4, 0.5], np.float32)
        assert direct.shape == (64, 2) and np.all(np.abs(direct) <= high + 1e-7)
        single, _ = loaded.predict(obs[0])
        assert single.shape == (2,)
        sampled, _ = loaded.predict(obs, deterministic=False)
        assert sampled.shape == (64, 2) and np.all(np.abs(sampled) <= high + 1e-7)
        assert not np.array_equal(sampled, direct)
        with pytest.raises(ValueError, match="observation must have shape"):
            loaded.predict(obs[:, :5])
    finally:
        algo.stop()
        from agents.scale.rllib import _remove_empty_logdir

        _remove_empty_logdir(algo.logdir)  # the ~/ray_results/<time> folder an Algorithm outside Tune makes


def test_run_policy_and_checkpoint_folders_load_the_same_export(run_dir):
    obs = np.random.default_rng(1).uniform(-1, 1, (16, 8)).astype(np.float32)
    folders = (run_dir, f"{run_dir}/policy", f"{run_dir}/checkpoint")
    acts = [rllib_policy.load_rllib_policy(p).predict(obs)[0] for p in folders]
    for a in acts[1:]:
        np.testing.assert_array_equal(a, acts[0])


def test_bare_checkpoint_is_refused_without_trust(run_dir, tmp_path):
    from agents.commands import evaluate_main
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    bare = str(tmp_path / "bare")
    shutil.copytree(os.path.join(run_dir, "checkpoint"), bare)
    assert rllib_policy.is_rllib_target(bare)
    with pytest.raises(UntrustedFileError, match=f"RLlib checkpoint {bare} has no policy/policy.json"):
        rllib_policy.load_rllib_policy(bare)
    opts = BenchmarkOptions(policies=[bare], env_ids=["UAVTrack-v0"], episodes=1, plots=False, progress_bar=False)
    opts.out = str(tmp_path / "bench")
    with pytest.raises(UntrustedFileError, match=bare):
        run_benchmark(opts)
    assert evaluate_main(["--policies", bare, "--env-ids", "UAVTrack-v0", "--out", str(tmp_path / "e")]) == 2
    assert not (tmp_path / "e").exists()

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trusted = rllib_policy.load_rllib_policy(bare, trust=True)
    assert any("can run code" in str(w.message) for w in caught)
    obs = np.random.default_rng(2).uniform(-1, 1, (8, 8)).astype(np.float32)
    again = rllib_policy.load_rllib_policy(run_dir).predict(obs)[0]
    np.testing.assert_allclose(trusted.predict(obs)[0], again, atol=1e-6)


def test_corrupt_export_is_a_clear_error(run_dir, tmp_path):
    bad = str(tmp_path / "policy")
    shutil.copytree(os.path.join(run_dir, "policy"), bad)
    meta = json.loads(open(os.path.join(bad, "policy.json")).read())
    meta["module_class"] = "os.system"
    with open(os.path.join(bad, "policy.json"), "w") as f:
        json.dump(meta, f)
    with pytest.raises(ValueError, match="module_class 'os.system' is not one of"):
        rllib_policy.load_rllib_policy(bad)
