"""Load a saved agent as a policy with the baselines' predict protocol.

``load_agent(path)`` takes a folder written by :func:`agents.training.trainer.save_agent`
(``model.zip`` + ``vecnormalize.json`` + ``agent.json``) or the path of the zip itself,
and returns a :class:`LoadedAgent` whose ``predict`` maps RAW env observations to
PHYSICAL-unit actions (phi^c [rad], gamma_dot [rad/s]): it normalises the observation
with the saved, frozen VecNormalize statistics, runs the network, and rescales its
[-1, 1] action to the env's box. rl-zoo3 run folders (``<env>.zip`` with
``<env>/vecnormalize.pkl`` beside it) load too, given ``env_id`` and ``trust=True``
(their statistics are a pickle).

What is safe to load
--------------------
By default nothing in an agent folder is unpickled, so a folder from someone else
cannot run code when loaded:

- ``agent.json`` and ``vecnormalize.json`` are plain JSON, read as data and validated;
- ``model.zip``: only the network weights are read (``torch.load(weights_only=True)``, through
  SB3's ``load_from_zip_file(load_data=False)``); the network is rebuilt from the
  architecture recorded in ``agent.json`` (or the zip's plain-JSON entries). The zip's
  cloudpickled entries (policy class, schedules, spaces) are never deserialised.

A pickle (``vecnormalize.pkl``: older runs, rl-zoo3) can run any code when loaded: it
is refused with :class:`UntrustedFileError` unless ``trust=True`` (which warns, and also
loads the zip with SB3's full ``load``). Only trust files you produced or whose origin you
have checked; convert them once with ``python -m agents.files.loading convert <folder>``.

Loading leaves process-wide state alone; the torch thread count is the entry point's
choice (:func:`agents.cli.set_torch_threads`).
"""

from __future__ import annotations

import argparse
import warnings
import zipfile
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.vec_env import VecNormalize

from uavtrack_env import EnvConfig, config_of
from uavtrack_env.frontend import action_space, observation_space

from ..interface.decision import SWITCHES, DecisionMemory, agent_space, check_decision, raw_dim
from ..interface.residual import Residual, residual_space
from ..wrappers import unit_to_physical
from .agentfiles import (
    AGENT_FILE,
    ALGOS,
    algo_class,
    box_of,
    check_observation,
    resolve_agent_files,
)
from .normstats import convert_stats, load_vec_normalize
from .safeio import check_env_id
from .weights import load_model_weights_only


class LoadedAgent:
    """A trained SB3 model as a policy on raw observations with physical-unit actions.

    Attributes ``env_id``, ``algo``, ``path``, ``num_timesteps``; ``model`` is the SB3
    model and ``vec_normalize`` the frozen statistics (or None).
    """

    def __init__(
        self,
        model: BaseAlgorithm,
        vec_normalize: VecNormalize | None,
        action_low: npt.ArrayLike,
        action_high: npt.ArrayLike,
        meta: dict[str, Any],
        path: str,
        unit: bool = True,
    ) -> None:
        self.model = model
        self.unit = unit
        self.vec_normalize = vec_normalize
        self.action_low = np.asarray(action_low, dtype=np.float64)
        self.action_high = np.asarray(action_high, dtype=np.float64)
        self.meta = dict(meta)
        self.env_id = meta.get("env_id")
        self.algo = meta.get("algo")
        self.num_timesteps = int(getattr(model, "num_timesteps", 0))
        self.path = path
        self.observation_space = box_of(model.observation_space, f"agent {path}: observation space")
        self.action_box = box_of(model.action_space, f"agent {path}: action space")
        self.decision = check_decision(meta.get("decision"), f"{path}: decision")
        self.recurrent = self.algo == "ppo_lstm" or hasattr(getattr(model, "policy", None), "lstm_actor")
        self.stateful = self.recurrent or self.decision != check_decision(None)
        self.config: EnvConfig | None = None  # the env's config, for an agent whose memory runs the onboard tracker
        if self.decision["stack"] > 1 or any(self.decision.get(k) for k in SWITCHES):
            # the agent takes the raw observation; it appends the tracker's entries and stacks them itself
            # (and zeros for the critic's truth entries, which its actor does not read)
            box = self.observation_space
            dim = raw_dim(self.decision, box.shape[0], path)

            # gymnasium 1.2's stub types Box(dtype=) as a scalar type, 1.4's as a dtype: the ignore serves the older one
            self.observation_space = spaces.Box(box.low[:dim], box.high[:dim], dtype=box.dtype)  # type: ignore[arg-type, unused-ignore]
        self.residual: Residual | None = None
        if meta.get("residual") is not None and self.stateful:
            raise ValueError(f"{path}: a residual agent with a decision interval, stack or memory is not supported")
        if self.decision.get("tracker") or meta.get("residual") is not None:  # both rebuild from the env's config
            check_env_id(meta.get("env_id"), f"agent {path}")
            self.config = config = config_of(meta["env_id"], **dict(meta.get("env_kwargs") or {}))
            if meta.get("residual") is not None:  # a residual agent: rebuild its baseline (agents.interface.residual)
                self.residual = Residual(config, meta["residual"])
                self.observation_space = observation_space(config)  # the raw observation the agent takes

    def normalize(self, observation: npt.ArrayLike) -> np.ndarray:
        """The observation the network sees (VecNormalize's frozen transform, or unchanged)."""
        obs = np.asarray(observation, dtype=np.float32)
        if self.vec_normalize is None:
            return obs
        return np.asarray(self.vec_normalize.normalize_obs(obs))  # (an array in, an array out)

    def _network(self, obs, state, episode_start, deterministic):
        """The network's actions for the rows of ``obs`` (normalised), as SB3's ``predict`` gives them.

        Deterministic actions are computed ROW BY ROW (a (1, d) forward pass each): the result of a row
        is then a function of that row alone, never of the batch size (torch's matmul of a (B, d) batch
        sums in an order that depends on B, which moved PPO's returns by ~1e-3 between ``--batch``
        values). Sampled actions (``deterministic=False``) use SB3's batched ``predict``.
        """
        if not deterministic or state is not None or obs.ndim != 2:
            return self.model.predict(obs, state, episode_start, deterministic)

        policy = self.model.policy
        policy.set_training_mode(False)
        box = self.action_box
        out = np.empty((len(obs), *box.shape), dtype=np.float32)

        if isinstance(policy, ActorCriticPolicy) and isinstance(policy.action_dist, DiagGaussianDistribution):
            # PPO's deterministic action, the Gaussian's mean (what _predict returns), minus the critic
            def forward(x: torch.Tensor) -> torch.Tensor:
                # the actor's features, as SB3's get_distribution takes them: ActorCriticPolicy.extract_features
                # returns a (pi, vf) pair when the extractor is not shared (share_features_extractor=False)
                features = BasePolicy.extract_features(policy, x, policy.pi_features_extractor)
                return policy.action_net(policy.mlp_extractor.forward_actor(features))
        else:

            def forward(x: torch.Tensor) -> torch.Tensor:
                return policy._predict(x, deterministic=True)

        rows = torch.as_tensor(np.ascontiguousarray(obs, dtype=np.float32))
        with torch.no_grad():
            for i in range(len(obs)):
                out[i] = forward(rows[i : i + 1]).numpy().reshape(box.shape)
        if isinstance(box, spaces.Box):
            out = policy.unscale_action(out) if policy.squash_output else np.clip(out, box.low, box.high)
        return out, None

    def _act(self, x, lstm, starts, deterministic):
        """The network's physical actions on the network inputs ``x`` (B, n_in) (and the new LSTM state)."""
        x = self.normalize(x)
        if self.recurrent:  # row by row too (batch-independent), each row with its own LSTM state
            n = len(x)
            model: Any = self.model  # sb3-contrib's RecurrentPPO (untyped): predict takes and returns the LSTM state
            if lstm is None:  # every row starts from the zero state (SB3's, of the policy's LSTM shape)
                layers, _, hidden = model.policy.lstm_hidden_state_shape
                lstm = (np.zeros((layers, n, hidden), np.float32), np.zeros((layers, n, hidden), np.float32))
            us, hs, cs = [], [], []
            for i in range(n):
                ui, (hi, ci) = model.predict(
                    x[i : i + 1], (lstm[0][:, i : i + 1], lstm[1][:, i : i + 1]), starts[i : i + 1], deterministic
                )
                us.append(ui)
                hs.append(hi)
                cs.append(ci)
            u, lstm = np.concatenate(us), (np.concatenate(hs, axis=1), np.concatenate(cs, axis=1))
        else:
            u, _ = self._network(x, None, None, deterministic)
        if self.unit:
            return unit_to_physical(u, self.action_low, self.action_high), lstm
        return np.clip(u, self.action_low, self.action_high), lstm

    def _predict_stateful(self, obs, state, episode_start, deterministic):
        """The decision interval, stack and recurrent memory of :mod:`agents.interface.decision`: ``state`` is the
        :class:`~agents.interface.decision.DecisionMemory` of the previous call (None: every row starts afresh)."""
        dim = self.observation_space.shape[0]
        batch = obs.reshape(-1, dim).astype(np.float64)
        n = len(batch)
        mem = state if isinstance(state, DecisionMemory) and state.n == n and state.dim == dim else None
        if mem is None:
            mem, episode_start = DecisionMemory(self.decision, n, dim, self.config), None
        decide, start = mem.begin(batch, episode_start)
        if mem.held is None:
            mem.held = np.zeros((n, 2))
        idx = np.flatnonzero(decide)
        if idx.size:
            lstm = None
            if self.recurrent and mem.recurrent is not None:
                lstm = (mem.recurrent[0][:, idx], mem.recurrent[1][:, idx])
            a, lstm = self._act(mem.inputs(idx), lstm, start[idx], deterministic)
            if self.recurrent:
                if mem.recurrent is None:
                    mem.recurrent = tuple(np.zeros((h.shape[0], n, h.shape[2]), h.dtype) for h in lstm)
                mem.recurrent[0][:, idx], mem.recurrent[1][:, idx] = lstm
            mem.held[idx] = a
        return mem.held.reshape(obs.shape[:-1] + (2,)).astype(np.float32), mem

    def predict(
        self,
        observation: npt.ArrayLike,
        state: Any = None,
        episode_start: npt.ArrayLike | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's predict protocol; ``observation`` (8,) or (B, 8) raw; returns physical actions.

        An agent with a decision interval, an observation stack or a recurrent network returns its
        memory (:class:`~agents.interface.decision.DecisionMemory`) as ``state``: pass it back on the next call,
        with ``episode_start`` True for the rows whose episode starts (``state=None``: all rows do).
        A row's action depends on that row only (never on the batch size: :meth:`_network`).
        Raises ValueError on a wrong shape, a NaN/inf observation or one that is not numbers
        (strings, even numeric ones, are refused, not converted).
        """
        dim = self.observation_space.shape[0]
        obs = check_observation(observation, dim)
        if self.stateful:
            return self._predict_stateful(obs, state, episode_start, deterministic)
        if self.residual is not None:
            batch = obs.reshape(-1, dim)
            starts = None if episode_start is None else np.asarray(episode_start, bool).reshape(len(batch))
            feats, a_b = self.residual.features(batch, starts)
            u, state = self._network(self.normalize(feats), state, episode_start, deterministic)
            a = self.residual.combine(a_b, u).reshape(obs.shape[:-1] + (2,))
            return a.astype(np.float32), state
        norm = self.normalize(obs)
        u, state = self._network(norm.reshape(-1, dim), state, episode_start, deterministic)
        u = np.asarray(u).reshape(obs.shape[:-1] + np.shape(u)[-1:])
        if self.unit:
            a = unit_to_physical(u, self.action_low, self.action_high)
        else:
            a = np.clip(u, self.action_low, self.action_high)
        return a.astype(np.float32), state

    def __repr__(self) -> str:
        return f"LoadedAgent({self.algo}, env_id={self.env_id!r}, steps={self.num_timesteps}, path={self.path!r})"


def _env_spaces(env_id: str, env_kwargs: dict, who: str):
    check_env_id(env_id, who)
    try:
        config = config_of(env_id, **env_kwargs)
    except (TypeError, OverflowError) as e:
        raise ValueError(f"{who}: env id {env_id!r} with env_kwargs {env_kwargs}: {e}") from None
    return observation_space(config), action_space(config)


def load_agent(path: str, env_id: str | None = None, trust: bool = False) -> LoadedAgent:
    """Load the agent saved at ``path`` (folder or zip); see the module docstring.

    Safe by default: nothing is unpickled (weights via ``torch.load(weights_only=True)``,
    statistics and metadata as JSON), so an agent folder from someone else runs no code.
    ``trust=True`` also accepts pickles (``vecnormalize.pkl`` of older runs and rl-zoo3,
    SB3's full zip ``load``), which CAN run code: only for files you made or trust.

    The model's observation and action spaces are checked against the env's (``env_id``
    built with the training ``env_kwargs`` recorded in agent.json), the statistics' shape
    against the model's, and agent.json's action bounds (two finite, increasing pairs).

    Raises FileNotFoundError (missing model, or statistics agent.json says it had),
    :class:`UntrustedFileError` (a pickle without ``trust``) or ValueError (a file that is
    not a valid model / statistics / metadata file, or spaces that do not match), each
    naming the path.
    """
    model_zip, stats, meta = resolve_agent_files(path, trust=trust)
    if env_id is not None:
        meta.setdefault("env_id", env_id)
    if not zipfile.is_zipfile(model_zip):
        raise ValueError(f"corrupt model file {model_zip}: not a zip archive written by stable-baselines3")
    env_spaces = None
    if meta.get("env_id") is not None:
        env_spaces = _env_spaces(meta["env_id"], meta.get("env_kwargs") or {}, f"agent {model_zip}")

    if trust:
        warnings.warn(
            f"loading {model_zip} with SB3's full load (trust=True): its pickled entries can run code", stacklevel=2
        )
        order = [meta["algo"]] if meta.get("algo") in ALGOS else ["ppo", "sac"]
        model: BaseAlgorithm | None = None
        errors = []
        for name in order:
            try:
                model = algo_class(name).load(model_zip, device="cpu")
                meta.setdefault("algo", name)
                break
            except Exception as e:  # noqa: BLE001  (SB3 raises many types on a bad archive)
                errors.append(f"{name}: {type(e).__name__}: {e}")
        if model is None:
            raise ValueError(f"corrupt model file {model_zip}: could not load it ({'; '.join(errors)})")
    else:
        model, algo = load_model_weights_only(model_zip, meta, env_spaces[0] if env_spaces else None)
        meta.setdefault("algo", algo)
    obs_box = box_of(model.observation_space, f"agent {model_zip}: observation space")
    box = box_of(model.action_space, f"agent {model_zip}: action space")

    if env_spaces is not None:
        obs_space, act_space = env_spaces
        if meta.get("residual") is not None:  # the network sees the observation + the baseline's command and mode
            obs_space = residual_space(obs_space, meta["residual"])
        obs_space = agent_space(obs_space, check_decision(meta.get("decision")))
        if tuple(obs_box.shape) != tuple(obs_space.shape):
            raise ValueError(
                f"agent {model_zip} observes shape {tuple(obs_box.shape)} but {meta['env_id']} "
                f"(env_kwargs {meta.get('env_kwargs') or {}}) gives {tuple(obs_space.shape)}"
            )
        if tuple(box.shape) != tuple(act_space.shape):
            raise ValueError(
                f"agent {model_zip} acts with shape {tuple(box.shape)} but {meta['env_id']} "
                f"takes {tuple(act_space.shape)}"
            )

    vec_normalize = None
    if stats is not None:
        vec_normalize = load_vec_normalize(stats, trust=trust)
        obs_rms = vec_normalize.obs_rms
        if isinstance(obs_rms, dict):  # (a pickle's: the JSON statistics hold one Box's)
            raise ValueError(f"normalisation statistics {stats} are of a dict observation space, not a Box")
        if tuple(obs_rms.mean.shape) != tuple(obs_box.shape):
            raise ValueError(
                f"normalisation statistics {stats} have shape {tuple(obs_rms.mean.shape)}, "
                f"the model observes {tuple(obs_box.shape)}"
            )

    if "action_low" in meta:
        low, high = meta["action_low"], meta["action_high"]
    else:
        if env_spaces is None:
            raise ValueError(f"agent {model_zip} has no {AGENT_FILE}: pass env_id to know its action bounds")
        low, high = env_spaces[1].low, env_spaces[1].high
    unit = bool(np.allclose(box.low, -1.0) and np.allclose(box.high, 1.0))
    if not unit:  # trained on physical actions directly: no rescaling
        low, high = box.low, box.high
    if np.shape(low) != tuple(box.shape):
        raise ValueError(f"agent {model_zip}: action bounds of length {len(low)} for a model acting with {box.shape}")
    return LoadedAgent(model, vec_normalize, low, high, meta, model_zip, unit=unit)


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.files.loading convert <folder>...``: pickled statistics -> vecnormalize.json."""

    p = argparse.ArgumentParser(
        prog="python -m agents.files.loading",
        description="Convert agent folders' vecnormalize.pkl to vecnormalize.json. This UNPICKLES the files: "
        "run it only on folders you made or whose origin you trust.",
    )
    p.add_argument("command", choices=["convert"])
    p.add_argument("folders", nargs="+")
    p.add_argument("--remove-pickle", action="store_true", help="delete each vecnormalize.pkl once converted")
    args = p.parse_args(argv)
    for folder in args.folders:
        try:
            print(f"wrote {convert_stats(folder, remove_pickle=args.remove_pickle)}")
        except (OSError, ValueError) as e:
            print(f"python -m agents.files.loading: error: {e}")
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
