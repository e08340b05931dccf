"""The installed package: what the wheel ships, the console scripts, outputs in the working directory,
and the supported way around the ``agents``/``baselines`` name clash (docs/packaging.md)."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = sys.executable


def _pyproject() -> dict:
    with open(os.path.join(REPO, "pyproject.toml"), "rb") as f:
        return tomllib.load(f)


def _source_tree(dst) -> str:
    """A copy of the files a checkout tracks (so building leaves no build/ or egg-info in the repo)."""
    try:
        files = subprocess.run(
            ["git", "-C", REPO, "ls-files", "-co", "--exclude-standard"], capture_output=True, text=True, check=True
        ).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    for rel in filter(None, files):
        src = os.path.join(REPO, rel)
        if rel.startswith(".venv") or not os.path.isfile(src):
            continue
        os.makedirs(os.path.dirname(os.path.join(dst, rel)), exist_ok=True)
        shutil.copy2(src, os.path.join(dst, rel))
    return str(dst)


def test_wheel_ships_the_agents_the_hyperparameters_the_scripts_and_the_license(tmp_path):
    src = _source_tree(tmp_path / "src")
    res = subprocess.run(
        [PY, "-m", "pip", "wheel", "--no-deps", "-v", "-w", str(tmp_path / "dist"), src],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    # setuptools' build output (shown with -v): no warning, e.g. no "Package would be ignored"
    build_log = res.stdout + res.stderr
    assert "would be ignored" not in build_log and "Warning:" not in build_log, build_log[-3000:]
    (wheel,) = glob.glob(str(tmp_path / "dist" / "uavtrack-*.whl"))
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        entry_points = z.read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    for env_id in ("UAVTrack-v0", "UAVTrack-Maneuver-v0"):
        for f in ("model.zip", "vecnormalize.json", "agent.json", "README.md"):
            assert f"agents/pretrained/{env_id}/{f}" in names
        run = f"agents/pretrained/zoo/ppo/{env_id}_1"
        assert {f"{run}/{env_id}.zip", f"{run}/{env_id}/config.yml", f"{run}/{env_id}/vecnormalize.pkl"} <= names
    assert "agents/hyperparams/ppo.yml" in names
    assert {"agents/py.typed", "baselines/py.typed", "uavtrack_env/py.typed"} <= names
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.startswith(("tests/", "docs/", "examples/")) or n in ("train.py", "evaluate.py") for n in names)
    # the checkout's examples/ as uavtrack_examples (README: mine=uavtrack_examples.custom_policy:...)
    examples = {os.path.basename(f) for f in glob.glob(os.path.join(REPO, "examples", "*.py"))}
    assert examples and {f"uavtrack_examples/{f}" for f in examples} <= names
    # and experiments/ as uavtrack_experiments (uavtrack-paper runs its paper reproduction)
    experiments = {os.path.basename(f) for f in glob.glob(os.path.join(REPO, "experiments", "*.py"))}
    assert "paper_reproduction.py" in experiments and {f"uavtrack_experiments/{f}" for f in experiments} <= names
    assert not any(n.startswith("experiments/") for n in names)
    for script, target in _pyproject()["project"]["scripts"].items():
        assert f"{script} = {target}" in entry_points
    # the wheel's examples import from the installed files alone (outside any checkout)
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site, [n for n in names if n.startswith("uavtrack_examples/")])
    code = "import uavtrack_examples.custom_policy as m; print(m.__file__, m.ProportionalPolicy.__name__)"
    out = subprocess.run([PY, "-c", code], cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith(str(site)) and "ProportionalPolicy" in out.stdout
    # uavtrack-paper from the wheel's files alone: its script is the installed uavtrack_experiments copy
    with zipfile.ZipFile(wheel) as z:
        z.extractall(site)
    code = "from agents.commands import paper_reproduction as p; print(p().__file__)"
    out = subprocess.run([PY, "-c", code], cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(site)},
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == str(site / "uavtrack_experiments" / "paper_reproduction.py")


def test_console_scripts_name_functions_that_exist():
    import importlib

    scripts = _pyproject()["project"]["scripts"]
    assert set(scripts) == {"uavtrack-train", "uavtrack-evaluate", "uavtrack-paper", "uavtrack-sweep", "uavtrack-rllib"}
    for target in scripts.values():
        module, func = target.split(":")
        assert callable(getattr(importlib.import_module(module), func))


@pytest.mark.parametrize(
    "main, text",
    [
        ("train_main", "--env-id ENV_ID"),
        ("evaluate_main", "--append-results APPEND_RESULTS"),
        ("paper_main", "./figures/ under the working directory"),
    ],
)
def test_console_script_help(main, text, capsys):
    from agents import commands

    with pytest.raises(SystemExit) as e:
        getattr(commands, main)(["--help"])
    assert e.value.code == 0
    assert text in " ".join(capsys.readouterr().out.split())


def test_paper_command_writes_into_the_working_directory(tmp_path, monkeypatch):
    """uavtrack-paper gives the paper reproduction an --out under the cwd (./figures), or the user's."""
    import experiments.paper_reproduction
    from agents.commands import paper_main

    seen = []
    monkeypatch.setattr(experiments.paper_reproduction, "main", lambda argv: seen.append(list(argv)) or {"rows": 1})
    monkeypatch.chdir(tmp_path)
    assert paper_main(["--seed", "3"]) == 0  # main returns the table's rows: the command returns 0
    assert paper_main(["--out", "elsewhere"]) == 0
    assert seen == [["--out", "figures", "--seed", "3"], ["--out", "elsewhere"]]


@pytest.mark.slow
def test_paper_reproduction_writes_its_figures_under_the_cwd(tmp_path, monkeypatch):
    from agents.commands import paper_main

    monkeypatch.chdir(tmp_path)
    assert paper_main([]) == 0
    figs = sorted(os.listdir(tmp_path / "figures"))
    assert "fig04_gl_range_topdown.png" in figs and "observability.png" in figs and len(figs) == 8


def test_python_m_agents_benchmark_says_what_to_run():
    """The harness module is a library (the commands import it); run as a module it names the command."""
    cmd = [PY, "-m", "agents.harness.benchmark", "--help"]
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "uavtrack-evaluate" in res.stdout and "python evaluate.py" in res.stdout


# --------------------------------------------------------------------------- the name clash
FOREIGN = "FOREIGN = True  # stands in for openai-agents' agents / OpenAI's baselines\n"


def _foreign_site(tmp_path) -> str:
    site = tmp_path / "site"
    for name in ("agents", "baselines"):
        (site / name).mkdir(parents=True)
        (site / name / "__init__.py").write_text(FOREIGN)
    return str(site)


def test_from_the_repo_root_the_checkout_shadows_foreign_agents_and_baselines(tmp_path):
    """The supported way beside openai-agents / OpenAI baselines: run from the repository root (the
    checkout comes first on sys.path, before PYTHONPATH and site-packages); elsewhere the other wins."""
    env = {**os.environ, "PYTHONPATH": _foreign_site(tmp_path)}
    probe = "import agents, baselines; print(agents.__file__); print(baselines.__file__)"
    here = subprocess.run([PY, "-c", probe], cwd=REPO, env=env, capture_output=True, text=True, timeout=60)
    assert here.returncode == 0, here.stderr
    assert all(line.startswith(REPO) for line in here.stdout.split()), here.stdout
    elsewhere = subprocess.run([PY, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert all(line.startswith(str(tmp_path / "site")) for line in elsewhere.stdout.split()), elsewhere.stdout
    res = subprocess.run(
        [PY, "evaluate.py", "--help"], cwd=REPO, env=env, capture_output=True, text=True, timeout=120
    )  # the scripts too (their folder is sys.path[0])
    assert res.returncode == 0 and "--policies" in res.stdout, res.stderr
