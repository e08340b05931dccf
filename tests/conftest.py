"""Shared helpers for the environment tests."""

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
