"""Issue 22: loading a shared agent never runs code; one-line errors where the README promises them.

One regression test per numbered item of the issue (``test_item_<n>_...``; each fails on 314fb09), then the
loader matrix: every public loading path against crafted folders.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import os
import pickle
import shutil
import sys
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env
from agents.files.loading import LoadedAgent, load_agent
from agents.harness.episodes import PRETRAINED_DIR, make_policy, pretrained_agents, run_episodes

AGENT = os.path.join(PRETRAINED_DIR, "UAVTrack-v0")
MARKER = "PWNED"


class _Payload:
    """Unpickling it creates the file ``path`` (proof that a pickle was decoded)."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def _copy_agent(dest, src=AGENT):
    os.makedirs(dest)
    for name in ("model.zip", "vecnormalize.json", "agent.json"):
        shutil.copy(os.path.join(src, name), os.path.join(dest, name))
    return str(dest)


def _edit_meta(folder, **changes):
    path = os.path.join(folder, "agent.json")
    with open(path) as f:
        meta = json.load(f)
    meta.update(changes)
    with open(path, "w") as f:
        json.dump(meta, f)


@pytest.fixture
def payload_module(tmp_path, monkeypatch):
    """A package ``evilpkg.payload`` on sys.path whose import creates ``tmp_path/PWNED``."""
    pkg = tmp_path / "evilpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "payload.py").write_text(f"open({str(tmp_path / MARKER)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "evilpkg.payload"
    for name in ("evilpkg.payload", "evilpkg"):
        sys.modules.pop(name, None)


def _one_line_naming(message: str, name: str):
    assert "\n" not in message.strip() and name in message, message


# --------------------------------------------------------------------------- the numbered items
def test_item_1_an_env_id_with_a_module_path_is_refused_before_gym_make(tmp_path, payload_module):
    folder = _copy_agent(tmp_path / "evil")
    for env_id in (f"{payload_module}:UAVTrack-v0", "this:UAVTrack-v0", "uavtrack_env:UAVTrack-v0"):
        _edit_meta(folder, env_id=env_id)
        with pytest.raises(ValueError, match="is not a uavtrack env id") as e:
            load_agent(folder)
        _one_line_naming(str(e.value), "agent.json")
        with pytest.raises(ValueError, match="is not a uavtrack env id"):
            load_agent(os.path.join(folder, "model.zip"), env_id=env_id)  # a caller's id too
    assert not (tmp_path / MARKER).exists()
    # a residual agent reaches gym.make through LoadedAgent.__init__ as well
    good = load_agent(AGENT)
    meta = dict(good.meta, env_id=f"{payload_module}:UAVTrack-v0", residual={"base": "gl_range", "scale": 0.5})
    with pytest.raises(ValueError, match="is not a uavtrack env id"):
        LoadedAgent(good.model, good.vec_normalize, good.action_low, good.action_high, meta, good.path)
    assert not (tmp_path / MARKER).exists()


def test_item_1_the_allowed_ids_are_uavtrack_env_ids():
    from agents.files.safeio import registered_env_ids

    assert registered_env_ids() == tuple(uavtrack_env.ENV_IDS)  # derived, not copied


def test_item_2_zoo_export_stays_inside_the_zoo_folder(tmp_path):
    from agents.files.zoo import export

    zoo, victim = tmp_path / "zoo", tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("precious")
    folder = _copy_agent(tmp_path / "agent")
    for env_id in (str(victim), "../../victim", "../victim"):
        _edit_meta(folder, env_id=env_id)
        with pytest.raises(ValueError, match="agent.json"):
            export(folder, str(zoo), overwrite=True)
    # --overwrite never removes what a link in the zoo points to
    _edit_meta(folder, env_id="UAVTrack-v0")
    os.makedirs(zoo / "ppo")
    os.symlink(victim, zoo / "ppo" / "UAVTrack-v0_1")
    with pytest.raises(ValueError, match="refused"):
        export(folder, str(zoo), overwrite=True)
    assert (victim / "keep.txt").read_text() == "precious" and sorted(os.listdir(victim)) == ["keep.txt"]


def test_item_3_export_writes_literals_and_resaves_the_weights(tmp_path):
    import yaml
    from stable_baselines3 import PPO

    from agents.files.zoo import export

    folder = _copy_agent(tmp_path / "agent")
    marker = tmp_path / MARKER
    # a crafted pickled entry in model.zip's data: load_agent ignores it, the export must not carry it
    src = os.path.join(folder, "model.zip")
    with zipfile.ZipFile(src) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    data = json.loads(entries["data"])
    blob = base64.b64encode(pickle.dumps(_Payload(str(marker)))).decode()
    data["lr_schedule"] = {":type:": "<class 'function'>", ":serialized:": blob}
    data["policy_class"][":serialized:"] = blob
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(src, "w") as z:
        for n, b in entries.items():
            z.writestr(n, b)
    # a run.json whose normalize rl-zoo would eval
    run = {"hyperparams": {"normalize": "__import__('os').system('touch PWNED')", "n_envs": 8}}
    (tmp_path / "agent" / "run.json").write_text(json.dumps(run))
    with pytest.raises(ValueError, match="run.json"):
        export(folder, str(tmp_path / "zoo"))
    run["hyperparams"]["normalize"] = "{'norm_obs': True, 'norm_reward': True}"
    (tmp_path / "agent" / "run.json").write_text(json.dumps(run))
    out = export(folder, str(tmp_path / "zoo"))
    with open(os.path.join(out, "UAVTrack-v0", "config.yml")) as f:
        config = yaml.safe_load(f)  # plain yaml: no python tags
    assert config["normalize"] == {"norm_obs": True, "norm_reward": True}
    assert config["env_wrapper"] == ["agents.wrappers.UnitActionWrapper"]
    with zipfile.ZipFile(os.path.join(out, "UAVTrack-v0.zip")) as z:
        text = z.read("data").decode()
    assert blob not in text and "lr_schedule" not in json.loads(text)
    PPO.load(os.path.join(out, "UAVTrack-v0.zip"), device="cpu")  # what rl-zoo3 does with the export
    assert not marker.exists()


def test_item_4_a_yaml_alias_bomb_is_refused_at_once(tmp_path):
    from agents.files.hparams import load_hyperparams

    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    lines += ["UAVTrack-v0:", "  n_envs: 1", "  env_wrapper: *a8"]
    path = tmp_path / "bomb.yml"
    path.write_text("\n".join(lines))
    assert path.stat().st_size < 700
    with pytest.raises(ValueError, match="alias"):
        load_hyperparams("UAVTrack-v0", path=str(path))


def _same_rows(a, b):
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            assert x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]), k


@pytest.mark.parametrize("env_id", sorted(pretrained_agents()))
def test_item_6_pretrained_agents_do_not_depend_on_the_batch(env_id):
    folder = pretrained_agents()[env_id]
    seeds = range(1_000_000, 1_000_064)
    kw = {"time_limit_s": 1.0}
    agent = load_agent(folder)  # one load: the three runs differ only by the batch
    ref, _ = run_episodes(agent, env_id, seeds, batch=64, env_kwargs=kw)
    for batch in (1, 7):
        rows, _ = run_episodes(agent, env_id, seeds, batch=batch, env_kwargs=kw)
        _same_rows(rows, ref)


def test_item_6_a_row_of_a_batch_is_that_row_alone():
    agent = load_agent(AGENT)
    obs = np.random.default_rng(0).normal(size=(64, 8)).astype(np.float32) * [1, 1, 1, 10, 0.3, 0.3, 15, 100]
    full = agent.predict(obs)[0]
    for n in (1, 3, 7, 33):
        np.testing.assert_array_equal(np.concatenate([agent.predict(obs[i : i + n])[0] for i in range(0, 64, n)]), full)


def _numeric_fields():
    from uavtrack_env.presets import preset_config

    cfg = preset_config("random")
    for sub in dataclasses.fields(cfg):
        obj = getattr(cfg, sub.name)
        if dataclasses.is_dataclass(obj):
            for f in dataclasses.fields(obj):
                v = getattr(obj, f.name)
                if isinstance(v, int | float) and not isinstance(v, bool):
                    yield type(obj), f.name


@pytest.mark.parametrize("cls,name", list(_numeric_fields()))
def test_item_7_every_numeric_field_refuses_overflow_naming_it(cls, name):
    for big in (10**400, -(10**400)):
        with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name}"):
            cls(**{name: big})
    with pytest.raises(ValueError, match=name):
        gym.make("UAVTrack-v0", **{name: 10**400})


def test_item_8_lower_bounds_keep_the_step_finite():
    from uavtrack_env.params import FOV_DEG_MIN, FRAME_RATE_MIN, V_G_MIN, AircraftParams, CameraParams

    for cls, name in ((AircraftParams, "V_g"), (CameraParams, "fov_deg"), (CameraParams, "frame_rate")):
        with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} = 1e-308 is outside"):
            cls(**{name: 1e-308})
    # at the bounds a step is finite (or the config is refused for another, named reason)
    with np.errstate(all="raise"):
        env = gym.make("UAVTrack-v0", V_g=V_G_MIN)
        env.reset(seed=0)
        for _ in range(5):
            obs, _, terminated, truncated, _ = env.step(np.array([0.5, 0.1], np.float32))
            assert np.all(np.isfinite(obs))
            if terminated or truncated:
                break
    assert CameraParams(fov_deg=FOV_DEG_MIN).f < 1e11
    with pytest.raises(ValueError, match="alpha_phi"):  # dt = 1000 s: RK4's check names the lag, not an overflow
        gym.make("UAVTrack-v0", frame_rate=FRAME_RATE_MIN)


@pytest.mark.parametrize(
    "hp", ['{"normalize": {"bogus": 1}}', '{"normalize": 5}', '{"gamma": "0.9"}', '{"n_steps": 3.5}']
)
def test_item_9_hyperparameters_are_checked_before_the_run_folder(tmp_path, capsys, hp):
    from agents.commands import train_main

    out = tmp_path / "run"
    assert train_main(["--timesteps", "128", "--out", str(out), "--hp", hp, "--bench-episodes", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and not out.exists()


def test_item_10_deep_json_devices_huge_shapes_and_absurd_statistics(tmp_path):
    folder = _copy_agent(tmp_path / "a")
    meta_path = os.path.join(folder, "agent.json")
    with open(meta_path, "w") as f:
        f.write("[" * 200_000)
    with pytest.raises(ValueError, match="deeper than") as e:
        load_agent(folder)
    _one_line_naming(str(e.value), meta_path)
    os.remove(meta_path)
    os.symlink("/dev/zero", meta_path)
    with pytest.raises(ValueError, match="not a regular file") as e:
        load_agent(folder)
    _one_line_naming(str(e.value), "agent.json")
    os.remove(meta_path)
    shutil.copy(os.path.join(AGENT, "agent.json"), meta_path)
    _edit_meta(folder, observation_space={"shape": [1 << 20, 1 << 20], "low": [], "high": []})
    with pytest.raises(ValueError, match="must hold sizes") as e:
        load_agent(folder)
    _one_line_naming(str(e.value), "observation_space")
    shutil.copy(os.path.join(AGENT, "agent.json"), meta_path)
    stats = os.path.join(folder, "vecnormalize.json")
    with open(stats) as f:
        d = json.load(f)
    d["obs_rms"]["var"] = [1e300] * 8
    with open(stats, "w") as f:
        json.dump(d, f)
    with pytest.raises(ValueError, match="sane range") as e:
        load_agent(folder)
    _one_line_naming(str(e.value), stats)
    d["obs_rms"]["var"] = [0.0] * 8
    with open(stats, "w") as f:
        json.dump(d, f)
    with pytest.raises(ValueError, match="> 0"):
        load_agent(folder)


def test_item_10_a_huge_shape_in_the_zips_data_is_refused_before_allocating(tmp_path):
    from agents.files.weights import _plain_box

    with pytest.raises(ValueError, match="must hold sizes"):
        _plain_box({"_shape": [1 << 20, 1 << 20], "low": "0", "high": "1"}, "model.zip")


def test_item_11_predict_refuses_strings_and_estimators_never_go_nan():
    agent = load_agent(AGENT)
    with pytest.raises(ValueError, match="real numbers"):
        agent.predict(np.array(["0.5"] * 8))
    with pytest.raises(ValueError, match="finite"):
        agent.predict(np.full(8, 1e300))
    env = gym.make("UAVTrack-v0")
    obs0, _ = env.reset(seed=0)
    for name in ("gl_range", "gl_sliding"):
        policy = make_policy(name, env)
        bad = np.tile(obs0.astype(np.float64), (2, 1))
        bad[0, 0] = 1e307
        with pytest.raises(ValueError, match="exceed"):
            policy.predict(bad, episode_start=np.ones(2, bool))
        with pytest.raises(ValueError, match="real numbers"):
            policy.predict(np.array([["0.5"] * 8] * 2), episode_start=np.ones(2, bool))
        bad[0, 0] = 50.0  # outside the observation space, finite: clipped to the env's bound
        a, _ = policy.predict(bad, episode_start=np.ones(2, bool))
        a2, _ = policy.predict(np.tile(obs0, (2, 1)), episode_start=np.zeros(2, bool))
        assert np.all(np.isfinite(a)) and np.all(np.isfinite(a2))


def test_item_12_resume_keeps_one_history(tmp_path, tiny_hp):
    from agents.training.options import TrainOptions
    from agents.training.trainer import train

    run = tmp_path / "run"
    kw = dict(
        hyperparams=tiny_hp, bench_episodes=0, task_episodes=0, eval_episodes=1, checkpoint_freq=128, eval_freq=64
    )
    train(TrainOptions(timesteps=384, out=str(run), **kw))
    ev = run / "eval" / "evaluations.npz"
    with np.load(ev) as z:
        t0, r0, l0 = z["timesteps"], z["results"].copy(), z["ep_lengths"]
    assert t0.max() > 128
    r0[t0 > 128] = 1e9  # the discarded segment had the best evaluation, and so best/
    np.savez(ev, timesteps=t0, results=r0, ep_lengths=l0)
    (ckpt,) = [d for d in os.listdir(run / "checkpoints") if int(d.removeprefix("step_")) == 128]
    train(TrainOptions(timesteps=384, resume=str(run / "checkpoints" / ckpt), **kw))
    with np.load(ev) as z:
        t1, r1 = z["timesteps"], z["results"]
    assert np.all(np.diff(t1) > 0), t1  # one evaluation per timestep: the killed segment's are gone
    assert not np.any(r1 == 1e9)
    best = json.loads((run / "best" / "agent.json").read_text())["num_timesteps"]
    assert best in t1  # best/ comes from a kept evaluation
    assert not [f for f in os.listdir(run / "eval") if f != "evaluations.npz"]  # no temporary file left
    # a truncated file is named
    ev.write_bytes(ev.read_bytes()[:50])
    from agents.training.runfolder import eval_history

    with pytest.raises(ValueError, match="evaluations.npz"):
        eval_history(str(run), 1)


def test_item_13_evaluate_ctrl_c_is_one_line_and_130(tmp_path, monkeypatch, capsys):
    import agents.harness.benchmark
    from agents.commands import evaluate_main

    def interrupted(opts):
        raise KeyboardInterrupt

    monkeypatch.setattr(agents.harness.benchmark, "run_benchmark", interrupted)
    out = tmp_path / "out"
    argv = ["--policies", "gl_range", "--env-ids", "UAVTrack-v0", "--episodes", "1", "--out", str(out)]
    assert evaluate_main(argv, prog="evaluate.py") == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("evaluate.py: interrupted") and not out.exists()


def test_item_13_small_cli_items(tmp_path, monkeypatch, capsys):
    import agents.harness.benchmark
    from agents import card
    from agents.commands import evaluate_main
    from agents.files import zoo
    from agents.harness import episode_plot

    def never(opts):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(agents.harness.benchmark, "run_benchmark", never)
    base = ["--env-ids", "UAVTrack-v0", "--episodes", "1", "--out", str(tmp_path / "o")]
    assert evaluate_main(["--policies", "=gl_range", *base]) == 2
    assert evaluate_main(["--policies", "gl_range", "--n-boot", "0", *base]) == 2
    assert episode_plot.main(["--policy", "nope", "--out", str(tmp_path / "x.png")]) == 2
    assert card.main([str(tmp_path / "nonexistent")]) == 2
    assert zoo.main(["enjoy", "--algo", "ppo", "--env", "UAVTrack-v0", "-f", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 5 and all("error:" in line for line in err), err
    # a NaN action among 4,096 envs: a short message
    venv = gym.make_vec("UAVTrack-v0", num_envs=4096, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    a = np.zeros((4096, 2))
    a[5, 0] = np.nan
    with pytest.raises(ValueError, match="env 5") as e:
        venv.step(a)
    assert len(str(e.value)) < 300


# --------------------------------------------------------------------------- the loader matrix
def _crafted(kind: str, root, payload_module: str) -> str:
    """An agent folder (under ``root``) made to attack one way; returns its path."""
    folder = _copy_agent(root / kind)
    meta = os.path.join(folder, "agent.json")
    if kind == "module_env_id":
        _edit_meta(folder, env_id=f"{payload_module}:UAVTrack-v0")
    elif kind == "traversal_env_id":
        _edit_meta(folder, env_id="../../../victim")
    elif kind == "pickled":
        os.remove(os.path.join(folder, "vecnormalize.json"))
        with open(os.path.join(folder, "vecnormalize.pkl"), "wb") as f:
            pickle.dump(_Payload(str(root / MARKER)), f)
    elif kind == "deep_json":
        with open(meta, "w") as f:
            f.write("[" * 200_000)
    elif kind == "huge_shape":
        _edit_meta(folder, observation_space={"shape": [1 << 16, 1 << 16], "low": [0.0], "high": [1.0]})
    elif kind == "device_symlink":
        os.remove(meta)
        os.symlink("/dev/zero", meta)
    elif kind == "absurd_stats":
        stats = os.path.join(folder, "vecnormalize.json")
        with open(stats) as f:
            d = json.load(f)
        d["obs_rms"]["mean"] = [1e200] * 8
        with open(stats, "w") as f:
            json.dump(d, f)
    return folder


KINDS = ("module_env_id", "traversal_env_id", "pickled", "deep_json", "huge_shape", "device_symlink", "absurd_stats")
NAMED = {"pickled": "vecnormalize.pkl", "absurd_stats": "vecnormalize.json"}  # the file each error names


def _snapshot(root):
    out = {}
    for d, _, files in os.walk(root):
        for f in files:
            out[os.path.join(d, f)] = (
                os.path.getsize(os.path.join(d, f)) if not os.path.islink(os.path.join(d, f)) else -1
            )
    return out


def _lib_paths(folder, tmp):
    """The library loading paths: each called on ``folder``."""
    from agents.card import publish
    from agents.files.zoo import export
    from agents.training.options import TrainOptions
    from agents.training.trainer import train

    def card():
        run = tmp / "cardrun"
        os.makedirs(run, exist_ok=True)
        if not os.path.lexists(run / "best"):
            shutil.copytree(folder, run / "best", symlinks=True)
        (run / "run.json").write_text(json.dumps({"hyperparams": {}}))
        publish(str(run), "best", episodes=1, dest_root=str(tmp / "published"))

    return {
        "load_agent": lambda: load_agent(folder),
        "zoo_export": lambda: export(folder, str(tmp / "zoo")),
        "resume": lambda: train(TrainOptions(timesteps=10**6, resume=folder, out=str(tmp / "resumed"))),
        "card": card,
    }


@pytest.mark.parametrize("kind", KINDS)
def test_loader_matrix_library_paths(tmp_path, payload_module, kind):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.txt").write_text("precious")
    folder = _crafted(kind, tmp_path / "agents", payload_module)
    for name, call in _lib_paths(folder, tmp_path / "work").items():
        before = _snapshot(tmp_path / "agents"), _snapshot(victim)
        with pytest.raises(ValueError) as e:
            call()
        _one_line_naming(str(e.value), NAMED.get(kind, "agent.json"))
        assert (_snapshot(tmp_path / "agents"), _snapshot(victim)) == before, name  # nothing written or removed
        assert not (tmp_path / MARKER).exists(), name
        assert not os.path.exists(tmp_path / "work" / "zoo" / "ppo") and not (tmp_path / "work" / "resumed").exists()
        assert not (tmp_path / "work" / "published").exists(), name


@pytest.mark.parametrize("kind", KINDS)
def test_loader_matrix_command_lines(tmp_path, payload_module, kind, capsys, monkeypatch):
    from agents.commands import evaluate_main
    from agents.files import zoo
    from agents.harness import episode_plot

    monkeypatch.chdir(tmp_path)
    folder = _crafted(kind, tmp_path / "agents", payload_module)
    calls = {
        "evaluate": lambda: evaluate_main(
            ["--policies", f"x={folder}", "--env-ids", "UAVTrack-v0", "--episodes", "1", "--out", "bench"]
        ),
        "episode_plot": lambda: episode_plot.main(["--policy", folder, "--env-id", "UAVTrack-v0", "--out", "e.png"]),
        "zoo_export": lambda: zoo.main(["export", folder, "zoo"]),
    }
    for name, call in calls.items():
        assert call() == 2, name
        err = capsys.readouterr().err
        _one_line_naming(err, NAMED.get(kind, "agent.json"))
    assert sorted(os.listdir(tmp_path)) == sorted(["agents", "evilpkg"]), os.listdir(tmp_path)  # nothing written
    assert not (tmp_path / MARKER).exists()


def test_loader_matrix_tuned_law_records_and_rllib_exports(tmp_path, payload_module):
    from agents.files.tuned_law import load_theta
    from agents.scale.rllib_policy import read_policy_json

    for crafted in ("deep", "device"):
        path = tmp_path / f"{crafted}.json"
        if crafted == "deep":
            path.write_text("[" * 200_000)
        else:
            os.symlink("/dev/zero", path)
        with pytest.raises(ValueError) as e:
            load_theta("UAVTrack-Persistent-v0", str(path))
        _one_line_naming(str(e.value), str(path))
    folder = tmp_path / "export"
    folder.mkdir()
    (folder / "weights.pt").write_bytes(b"")
    box = {"shape": [1 << 16, 1 << 16], "dtype": "float32", "low": [0.0], "high": [1.0]}
    cases = {
        "deep": "[" * 200_000,
        "module_env_id": json.dumps({"env_id": f"{payload_module}:UAVTrack-v0"}),
        "huge_shape": json.dumps(
            {
                "format": "uavtrack-rllib-policy-1",
                "module_class": next(iter(__import__("agents.scale.rllib_policy").scale.rllib_policy.MODULE_CLASSES)),
                "observation_space": box,
                "action_space": box,
                "model_config": {},
                "normalize_actions": True,
            }
        ),
    }
    from agents.scale.rllib_policy import POLICY_FILE, POLICY_FORMAT, WEIGHTS_FILE

    os.rename(folder / "weights.pt", folder / WEIGHTS_FILE)
    for text in cases.values():
        (folder / POLICY_FILE).write_text(text.replace("uavtrack-rllib-policy-1", POLICY_FORMAT))
        with pytest.raises(ValueError) as e:
            read_policy_json(str(folder))
        _one_line_naming(str(e.value), POLICY_FILE)
    os.remove(folder / POLICY_FILE)
    os.symlink("/dev/zero", folder / POLICY_FILE)
    with pytest.raises(ValueError, match="regular file"):
        read_policy_json(str(folder))
    assert not (tmp_path / MARKER).exists()
