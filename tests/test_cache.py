"""The fast extra's numba cache lives in a user cache directory, never inside the installed package."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import uavtrack_env
from uavtrack_env import cache

PKG = Path(uavtrack_env.__file__).parent


def _clean_env(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "UAVTRACK_CACHE_DIR")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    return env


def test_the_cache_directory_follows_the_documented_order(monkeypatch, tmp_path):
    for k in ("NUMBA_CACHE_DIR", "UAVTRACK_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(k, raising=False)
    assert cache.numba_cache_dir() == Path.home() / ".cache" / "uavtrack" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert cache.numba_cache_dir() == tmp_path / "x" / "uavtrack" / "numba"
    monkeypatch.setenv("UAVTRACK_CACHE_DIR", str(tmp_path / "u"))
    assert cache.numba_cache_dir() == tmp_path / "u" / "numba"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "n"))
    assert cache.numba_cache_dir() == tmp_path / "n"


def test_the_compiled_functions_cache_in_the_user_directory_and_numba_is_left_alone(tmp_path):
    pytest.importorskip("numba", reason="the numba back end needs the fast extra (numba)")
    from uavtrack_env import _numba

    for fn in (_numba._step_all, _numba._sense_all, _numba._view_all, _numba._spawn_words):
        path = Path(fn._cache._impl.locator.get_cache_path())
        assert path.is_relative_to(cache.numba_cache_dir()) and not path.is_relative_to(PKG), path
    # importing the back end changes no environment variable and no numba setting
    code = (
        "import os; before = dict(os.environ); import numba; dirs = numba.config.CACHE_DIR, "
        "numba.core.caching.CacheImpl._locator_classes[:]; import uavtrack_env._numba; "
        "assert dict(os.environ) == before; "
        "assert (numba.config.CACHE_DIR, numba.core.caching.CacheImpl._locator_classes) == dirs"
    )
    subprocess.run([sys.executable, "-c", code], env=_clean_env(tmp_path), check=True, timeout=120)


@pytest.mark.slow
def test_a_fresh_process_writes_its_cache_outside_the_package(tmp_path):
    pytest.importorskip("numba", reason="the numba back end needs the fast extra (numba)")
    env = _clean_env(tmp_path)
    before = sorted(PKG.rglob("*.nb[ic]"))
    code = "import gymnasium as gym, uavtrack_env; e = gym.make('UAVTrack-v0'); e.reset(seed=0); e.step([0.0, 0.0])"
    subprocess.run([sys.executable, "-c", code], env=env, check=True, timeout=300)
    written = list((tmp_path / "xdg" / "uavtrack" / "numba").rglob("*.nbi"))
    assert written, "nothing cached in the user cache directory"
    assert sorted(PKG.rglob("*.nb[ic]")) == before, "numba wrote into the package"
    out = subprocess.run(
        [sys.executable, "-m", "uavtrack_env.cache", "--clear"], env=env, capture_output=True, text=True, check=True
    )
    assert "removed" in out.stdout and not (tmp_path / "xdg" / "uavtrack" / "numba").exists()


def test_clear_refuses_numbas_own_directory(tmp_path):
    env = {**_clean_env(tmp_path), "NUMBA_CACHE_DIR": str(tmp_path / "shared")}
    (tmp_path / "shared").mkdir()
    cmd = [sys.executable, "-m", "uavtrack_env.cache", "--clear"]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "not removed" in out.stdout and (tmp_path / "shared").is_dir()
