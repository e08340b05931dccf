"""An asymmetric actor-critic: the critic sees the ground truth in training, the actor never does.

The persistent ids are partially observable: while the target is out of the image the agent knows only
what its memory (a stack, an LSTM, the onboard tracker of :mod:`agents.interface.onboard`) carries, and
the value of a state, the detectable frames still to come, depends on where the target really is. A
critic that guesses it has noisy advantages. With ``decision = {..., "critic_truth": True}``
(:mod:`agents.interface.decision`) the network's input gets the :data:`TRUTH_NAMES` entries of the true
state appended last, in training, and the policy is the algorithm's :data:`ASYMMETRIC_OF` network:

- its **actor** reads the input through :class:`TruthMask`, which sets those entries to zero: no weight
  of the actor ever sees a truth value (their gradient is zero too), so the actions are a function of the
  onboard observation alone, bitwise (tested);
- its **critic** reads the whole input (SB3's ``share_features_extractor=False``, the critic's extractor a
  plain flatten).

At evaluation there is no truth: :class:`~agents.interface.decision.DecisionMemory` fills the entries with
zeros, which the actor discards; the critic is not run. The deployed agent is an onboard agent.

Entries, in the frame of the aircraft's chi (``fwd`` along it, ``right`` 90 deg clockwise of it; chi is the
course, in wind the heading: the state's angle), from the core's joint state (:data:`uavtrack_env.dynamics`
order) and the target's inputs:

- ``true_fwd_km``, ``true_right_km``: the target's position minus the aircraft's, horizontal [km];
- ``true_v_fwd``, ``true_v_right``: the target's velocity ``v (cos(h - chi), sin(h - chi))`` [m/s];
- ``true_omega``: the target's commanded turn rate omega [rad/s] (0 for the constant-velocity target).
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from uavtrack_env.dynamics import CHI, PE, PN, TE, TH, TN, TV
from uavtrack_env.state import F

TRUTH_NAMES = ("true_fwd_km", "true_right_km", "true_v_fwd", "true_v_right", "true_omega")
"""The entries the critic gets beside the agent's observation, in order."""
N_TRUTH = len(TRUTH_NAMES)

ASYMMETRIC_OF = {"ppo": "AsymmetricMlpPolicy", "ppo_lstm": "AsymmetricMlpLstmPolicy"}
"""Per algorithm, the network of an agent whose critic sees the truth (``decision.critic_truth``)."""


def truth_features(s: np.ndarray, fs: np.ndarray) -> np.ndarray:
    """The :data:`TRUTH_NAMES` entries (n, :data:`N_TRUTH`) float64 of the joint states ``s`` (12, n) and the
    float rows ``fs`` (``BatchCore.sT`` and ``BatchCore.fsT``, row-major as the core keeps them)."""
    chi = s[CHI]
    c, sn = np.cos(chi), np.sin(chi)
    dn, de = s[TN] - s[PN], s[TE] - s[PE]  # target minus aircraft, north / east [m]
    rel = s[TH] - chi  # the target's heading relative to the course
    return np.stack(
        [
            (c * dn + sn * de) * 1e-3,
            (-sn * dn + c * de) * 1e-3,
            s[TV] * np.cos(rel),
            s[TV] * np.sin(rel),
            fs[F.W0],
        ],
        axis=1,
    )


def truth_space(box: spaces.Box) -> spaces.Box:
    """``box`` (the agent's observation) with the :data:`TRUTH_NAMES` entries appended (unbounded)."""
    low = np.concatenate([box.low, np.full(N_TRUTH, -np.inf)]).astype(box.dtype)
    high = np.concatenate([box.high, np.full(N_TRUTH, np.inf)]).astype(box.dtype)
    return spaces.Box(low, high, dtype=box.dtype)  # type: ignore[arg-type, unused-ignore]  # gymnasium 1.2 stub


class TruthMask(BaseFeaturesExtractor):
    """The actor's features: the flattened input with its last ``n_truth`` entries set to zero."""

    def __init__(self, observation_space: spaces.Space, n_truth: int) -> None:
        d = get_flattened_obs_dim(observation_space)
        if not 0 < n_truth < d:
            raise ValueError(f"n_truth = {n_truth} must be in [1, {d - 1}] for an input of {d} entries")
        super().__init__(observation_space, d)
        keep = torch.ones(d, dtype=torch.bool)
        keep[d - n_truth :] = False
        self.register_buffer("keep", keep, persistent=False)  # not a weight: not in the saved state
        self.keep: torch.Tensor
        self.n_truth = n_truth

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        x = torch.flatten(observations, start_dim=1)
        return torch.where(self.keep, x, torch.zeros((), dtype=x.dtype))  # where, not *: 0 * inf would be NaN


def _asymmetric(base: type) -> type:
    """``base`` (an SB3 actor-critic policy class) with the actor's extractor a :class:`TruthMask`."""

    class Asymmetric(base):
        def __init__(self, *args: Any, n_truth: int = N_TRUTH, **kwargs: Any) -> None:
            if kwargs.get("share_features_extractor"):
                raise ValueError("policy_kwargs share_features_extractor = True: the critic's input is not the actor's")
            kwargs["share_features_extractor"] = False
            super().__init__(*args, **kwargs)
            self.n_truth = int(n_truth)
            # the extractors hold no weights: replacing the actor's after the optimiser was built changes none
            self.pi_features_extractor = self.features_extractor = TruthMask(self.observation_space, self.n_truth)

        def _get_constructor_parameters(self) -> dict[str, Any]:
            return {**super()._get_constructor_parameters(), "n_truth": self.n_truth}

    return Asymmetric


AsymmetricMlpPolicy: type[ActorCriticPolicy] = _asymmetric(ActorCriticPolicy)
AsymmetricMlpPolicy.__name__ = AsymmetricMlpPolicy.__qualname__ = "AsymmetricMlpPolicy"
AsymmetricMlpPolicy.__doc__ = "SB3's MlpPolicy whose actor sees the input through :class:`TruthMask`."


@functools.cache
def _lstm_policy() -> type:
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy  # lazy: recurrent agents only

    cls = _asymmetric(RecurrentActorCriticPolicy)
    cls.__name__ = cls.__qualname__ = "AsymmetricMlpLstmPolicy"
    cls.__doc__ = "sb3-contrib's MlpLstmPolicy whose actor sees the input through :class:`TruthMask`."
    return cls


def policy_class(name: str) -> type | str:
    """The class of the network ``name`` when it is one of :data:`ASYMMETRIC_OF`, else ``name`` (SB3 resolves it)."""
    if name == ASYMMETRIC_OF["ppo"]:
        return AsymmetricMlpPolicy
    if name == ASYMMETRIC_OF["ppo_lstm"]:
        return _lstm_policy()
    return name
