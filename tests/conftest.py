"""Shared helpers of the tests."""

from __future__ import annotations

import numpy as np
import pytest


def centring_action(obs, k_phi=0.8, k_gamma=1.0):
    """A simple proportional pixel-centring law computed from the observation alone.

    Roll towards the side the target is on (``eps_x > 0``: roll right) and pitch towards
    it (``eps_y > 0``, below the centre: pitch down). Works on one observation (8,) or a
    batch (N, 8); the env clips the result to the action bounds.
    """
    obs = np.asarray(obs, dtype=np.float64)
    return np.stack([k_phi * obs[..., 0], -k_gamma * obs[..., 1]], axis=-1)


@pytest.fixture
def centre_law():
    return centring_action


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def tiny_hp(tmp_path):
    """The repo's UAVTrack-v0 and UAVTrack-Maneuver-v0 yaml entries with a tiny rollout (a yaml path), so
    in-process training runs take seconds."""
    import yaml

    from agents.files.hparams import load_hyperparams

    table = {}
    for env_id in ("UAVTrack-v0", "UAVTrack-Maneuver-v0"):
        hp = load_hyperparams(env_id)
        hp.update(n_envs=2, n_steps=64, batch_size=64, n_epochs=1)
        table[env_id] = hp
    path = tmp_path / "tiny.yml"
    path.write_text(yaml.safe_dump(table))
    return str(path)
