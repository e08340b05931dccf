"""Your own policy as module:factory, provenance in summary.json, the shared results files, IQM and profiles."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import textwrap

import gymnasium as gym
import numpy as np
import pytest

from agents.commands import evaluate_main
from agents.harness.episodes import PRETRAINED_DIR, is_import_spec, parse_spec
from agents.harness.results import results_columns
from agents.harness.stats import iqm, iqm_ci, performance_profile

SHORT = '{"time_limit_s": 6.0}'
FAST = ["--n-boot", "200", "--n-perm", "200", "--no-plots", "--no-progress-bar"]

MODULE = '''
import gymnasium as gym
import numpy as np

SEEN = []


class Centre:
    """A proportional centring law; records what the harness built it from."""

    def __init__(self, env, gain=0.8):
        SEEN.append(env)
        assert isinstance(env, gym.Env) and env.unwrapped.config is not None
        self.low, self.high, self.gain = env.action_space.low, env.action_space.high, gain

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation, dtype=np.float64)
        a = np.stack([self.gain * obs[..., 0], -obs[..., 1]], axis=-1)
        return np.clip(a, self.low, self.high), state


def make(env):
    return Centre(env, gain=0.5)


def not_a_policy(env):
    return 42
'''


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    """A module ``myplug_<n>`` in the working directory (how a researcher's policy lives)."""
    name = f"myplug_{abs(hash(str(tmp_path))) % 10**8}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(MODULE))
    monkeypatch.chdir(tmp_path)
    yield name


def test_a_module_factory_policy_is_in_the_table_with_cis_and_paired_comparisons(plugin, capsys):
    argv = ["--policies", "gl_range", "gl_sliding", f"mine={plugin}:make", f"{plugin}:Centre"]
    argv += ["--env-ids", "UAVTrack-v0", "--episodes", "4", "--env-kwargs", SHORT, "--out", "out", *FAST]
    assert evaluate_main([*argv, "--format", "markdown"]) == 0, capsys.readouterr().err
    table = capsys.readouterr().out
    rows = {line.split("|")[1].strip(): line for line in table.splitlines() if line.startswith("| ")}
    for label in ("mine", "Centre"):  # labelled, and unlabelled (the attribute's name)
        assert rows[label].count("[") >= 5, rows[label]  # mean [CI] cells
        for base in ("gl_range", "gl_sliding"):
            assert f"{label} - {base}" in rows and "p=" in rows[f"{label} - {base}"]
    import importlib

    assert all(isinstance(e, gym.Env) for e in importlib.import_module(plugin).SEEN)  # built from a gymnasium env
    summary = json.load(open("out/summary.json"))
    origin = summary["provenance"]["policies"]["UAVTrack-v0"]["mine"]
    assert origin == {"kind": "factory", "spec": f"{plugin}:make", "factory": f"{plugin}.make"}
    assert summary["roles"]["mine"] == "agent" and "mine - gl_range" in summary["paired"]["UAVTrack-v0"]


def test_bad_module_factory_specs_are_one_line_errors(plugin, capsys):
    base = ["--env-ids", "UAVTrack-v0", "--episodes", "1", "--env-kwargs", SHORT, *FAST]
    cases = [
        ("x=no_such_module_zz:make", "cannot import 'no_such_module_zz'"),
        (f"x={plugin}:missing", "has no attribute 'missing'"),
        (f"x={plugin}:SEEN", "not a factory"),
    ]
    for spec, text in cases:
        assert evaluate_main(["--policies", spec, *base]) == 2
        err = capsys.readouterr().err
        assert text in err and len(err.strip().splitlines()) == 1, err
    assert not os.path.exists("runs")
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    opts = BenchmarkOptions(policies=[f"x={plugin}:not_a_policy"], env_ids=["UAVTrack-v0"], episodes=1, out="o")
    with pytest.raises(ValueError, match="without a predict method"):
        run_benchmark(opts)


def test_import_specs_are_told_from_names_and_paths(tmp_path, monkeypatch):
    assert parse_spec("pkg.mod:Factory") == ("Factory", "pkg.mod:Factory")
    assert parse_spec("me=pkg.mod:make.policy") == ("me", "pkg.mod:make.policy")
    assert is_import_spec("pkg.mod:f") and not is_import_spec("gl_range") and not is_import_spec("runs/x/best")
    monkeypatch.chdir(tmp_path)
    os.makedirs("a:b")  # an existing folder of that name is a path, not a factory
    assert not is_import_spec("a:b")


def test_summary_json_records_provenance(tmp_path):
    from agents.harness.benchmark import BenchmarkOptions, run_benchmark

    agent = os.path.join(PRETRAINED_DIR, "UAVTrack-v0")
    opts = BenchmarkOptions(
        policies=["gl_range", f"ppo={agent}"],
        env_ids=["UAVTrack-v0"],
        episodes=2,
        out=str(tmp_path),
        plots=False,
        progress_bar=False,
        n_boot=100,
        n_perm=100,
        env_kwargs={"time_limit_s": 6.0},
    )
    run_benchmark(opts)
    prov = json.load(open(tmp_path / "summary.json"))["provenance"]
    assert prov["schema"] == "uavtrack-benchmark-summary-1"
    assert prov["packages"]["gymnasium"] == gym.__version__ and "torch" in prov["packages"]
    env = prov["envs"]["UAVTrack-v0"]
    assert env["spec"]["max_episode_steps"] is None and env["frame_steps"] == 120  # the override is what ran
    assert env["config"]["task"]["time_limit_s"] == 6.0 and env["env_kwargs"] == {"time_limit_s": 6.0}
    ppo = prov["policies"]["UAVTrack-v0"]["ppo"]
    assert ppo["kind"] == "agent" and ppo["agent"]["env_id"] == "UAVTrack-v0" and ppo["run"]["seed"] == 0
    with open(os.path.join(agent, "model.zip"), "rb") as f:
        assert ppo["files"]["model.zip"] == hashlib.sha256(f.read()).hexdigest()
    assert prov["policies"]["UAVTrack-v0"]["gl_range"]["class"] == "baselines.backstepping.BacksteppingPolicy"


def test_git_commit_only_from_a_checkout(tmp_path):
    from agents.files.saving import git_commit

    assert git_commit(str(tmp_path)) is None  # e.g. site-packages of an installed wheel
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    assert git_commit(os.path.join(repo, "agents")) is None  # inside a work tree, but not its top


def test_append_results_adds_comparable_rows(tmp_path, plugin, capsys):
    results = tmp_path / "results"
    argv = ["--policies", "gl_range", f"mine={plugin}:make", "--env-ids", "UAVTrack-v0", "--episodes", "2"]
    argv += ["--seed-base", "1000000"]  # the v0 tables' seeds (agents.harness.splits.LEGACY_HELDOUT)
    argv += ["--append-results", str(results), "--results-note", "test row", *FAST]
    for _ in range(2):
        assert evaluate_main(argv) == 0, capsys.readouterr().err
    with open(results / "UAVTrack-v0.csv", newline="") as f:
        rows = list(csv.DictReader(f))
        f.seek(0)
        assert next(csv.reader(f)) == results_columns("pursuit")
    assert [r["policy"] for r in rows] == ["gl_range", "mine"] * 2
    assert {r["source"] for r in rows} == {"baselines.backstepping.BacksteppingPolicy", f"{plugin}:make"}
    r = rows[1]
    assert r["episodes"] == "2" and r["seed_base"] == "1000000" and r["note"] == "test row"
    assert float(r["time_in_view_s_lo"]) <= float(r["time_in_view_s_mean"]) <= float(r["time_in_view_s_hi"])
    assert r["schema"] == "uavtrack-results-1" and r["time_in_view_s_iqm"]
    assert sum(int(r[f"end_{e}"]) for e in ("crashed", "overflight", "target_lost", "time_limit", "ceiling")) == 2
    # only comparable runs: the registered env and the held-out seeds
    for extra, text in ((["--env-kwargs", SHORT], "registered envs"), (["--seed-base", "0"], "first test seed")):
        assert evaluate_main([*argv, *extra]) == 2
        assert text in capsys.readouterr().err
    # a file with other columns is refused, not mixed
    (results / "UAVTrack-v0.csv").write_text("schema,other\n")
    assert evaluate_main(argv) == 2 and "other columns" in capsys.readouterr().err


V0_TABLES = {"UAVTrack-v0.csv", "UAVTrack-Maneuver-v0.csv"}
"""The results files written before the seed protocol (their episodes start at the v0 tables' seed 1,000,000)."""


def test_the_repository_results_files_have_this_versions_columns():
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    files = sorted(f for f in os.listdir(os.path.join(repo, "results")) if f.endswith(".csv"))
    assert {"UAVTrack-v0.csv", "UAVTrack-Maneuver-v0.csv"} <= set(files)
    for name in files:
        with open(os.path.join(repo, "results", name), newline="") as f:
            rows = list(csv.DictReader(f))
            f.seek(0)
            header = next(csv.reader(f))
        kind = "persistent" if "Persistent" in name else "pursuit"
        assert header == results_columns(kind), name
        # the v0 tables' seeds for the ids published before the seed protocol; the test split for the others
        first = "1000000" if name in V0_TABLES else "2000000"
        assert rows and all(r["env_id"] == name.removesuffix(".csv") and r["seed_base"] == first for r in rows)


def test_iqm_and_performance_profiles_against_hand_computed_values():
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert iqm([1.0, 2.0, 3.0, 1000.0]) == pytest.approx(2.5)  # the outlier is trimmed
    rng = np.random.default_rng(2)
    x = rng.normal(5.0, 1.0, 1000)
    q, lo, hi = iqm_ci(x, n_boot=2000)
    assert lo < 5.0 < hi and hi - lo < 0.3 and q == pytest.approx(iqm(x))
    assert iqm_ci([np.nan, 2.0, 2.0]) == (2.0, 2.0, 2.0)
    prof = performance_profile([1.0, 2.0, 3.0, 4.0], [0.0, 2.5, 5.0], n_boot=200)
    assert np.allclose(prof["frac"], [1.0, 0.5, 0.0])
    assert np.all(prof["lo"] <= prof["frac"]) and np.all(prof["frac"] <= prof["hi"])
    low = performance_profile([1.0, 2.0, 3.0, 4.0], [0.0, 2.5, 5.0], higher_is_better=False, n_boot=50)
    assert np.allclose(low["frac"], [0.0, 0.5, 1.0])


def test_results_schema_documents_every_column_and_provenance_key(tmp_path):
    from agents.harness.metrics import METRICS
    from agents.harness.results import provenance

    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with open(os.path.join(repo, "docs", "results_schema.md")) as f:
        doc = f.read()
    for m in METRICS:
        assert f"| `{m}` |" in doc, m
    prov = provenance([("UAVTrack-v0", "gl_range", "gl_range")], ["UAVTrack-v0"], {})
    for key in prov:
        assert f"`{key}`" in doc or f"`{key}`," in doc, key
    for key in prov["envs"]["UAVTrack-v0"]:
        assert f"`envs.<env_id>.{key}`" in doc, key
    for col in ("schema", "date_utc", "source", "episodes", "seed_base", "uavtrack", "git_commit", "agent_sha256"):
        assert f"`{col}`" in doc, col
