"""Third-party RL clients on the registered ids, unmodified and without wrappers, as their docs use them.

Each test skips (with the reason) when its client is not installed; ``.ci/run`` installs them
(``pip install torchrl tianshou``) and runs this file.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import uavtrack_env  # noqa: F401  (registers the ids)
from uavtrack_env.state import INFO_KEYS

TRUTH = ["range", "rho", "eta", "xi", "time", "visible", "detected"]


@pytest.mark.slow
def test_torchrl_gymenv_persistent_passes_check_env_specs_with_info_readers():
    pytest.importorskip("torchrl", reason="TorchRL is not installed (pip install torchrl)")
    import torch
    from torchrl.data import Unbounded
    from torchrl.envs import GymEnv
    from torchrl.envs.gym_like import default_info_dict_reader
    from torchrl.envs.utils import check_env_specs

    # GymEnv passes frameskip= and retries without it on Python's "unexpected keyword argument" TypeError
    env = GymEnv("UAVTrack-Persistent-v0")
    check_env_specs(env)
    # TorchRL's info reader reads val.dtype (numpy values; Python floats and bools have none); specs as
    # its docs say for non-float32 entries
    kinds = {k.name: k.kind for k in INFO_KEYS}
    spec = {k: Unbounded((), dtype=torch.bool if kinds[k] is bool else torch.float64) for k in TRUTH}
    env.set_info_dict_reader(default_info_dict_reader(TRUTH, spec=spec))
    check_env_specs(env)
    env.set_seed(0)
    td = env.rollout(40)
    assert td["next", "observation"].shape == (40, 11)
    assert td["next", "range"].dtype == torch.float64 and td["next", "visible"].dtype == torch.bool
    assert torch.all(td["next", "range"] > 0) and torch.all(td["next", "time"][1:] > td["next", "time"][:-1])
    env.close()


@pytest.mark.slow
def test_tianshou_ppo_trains_on_the_plain_env():
    pytest.importorskip("tianshou", reason="Tianshou is not installed (pip install tianshou)")
    import torch
    from tianshou.algorithm import PPO
    from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, CollectStats, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.trainer import OnPolicyTrainerParams
    from tianshou.utils.net.common import Net
    from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic

    torch.manual_seed(0)
    make = lambda: gym.make("UAVTrack-v0")  # noqa: E731  (no wrapper: the registered env as it is)
    train_envs, test_envs = DummyVectorEnv([make, make]), DummyVectorEnv([make])
    train_envs.seed(0)
    test_envs.seed(100)
    space = make()
    obs_dim, act_dim = space.observation_space.shape, space.action_space.shape
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_dim, hidden_sizes=[32, 32]), action_shape=act_dim, unbounded=True
    )
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_dim, hidden_sizes=[32, 32]))

    def dist(loc_scale):
        loc, scale = loc_scale
        return torch.distributions.Independent(torch.distributions.Normal(loc, scale), 1)

    policy = ProbabilisticActorPolicy(
        actor=actor, dist_fn=dist, action_space=space.action_space, action_scaling=True, action_bound_method="clip"
    )
    algo = PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=3e-4))
    # the buffer stores every info of every step: the same keys at reset and at each step, else
    # MalformedBufferError
    buffer = VectorReplayBuffer(2048, len(train_envs))
    train_collector = Collector[CollectStats](algo, train_envs, buffer, exploration_noise=True)
    test_collector = Collector[CollectStats](algo, test_envs)
    result = algo.run_training(
        OnPolicyTrainerParams(
            training_collector=train_collector,
            test_collector=test_collector,
            max_epochs=1,
            epoch_num_steps=1024,
            collection_step_num_env_steps=512,
            update_step_num_repetitions=1,
            test_step_num_episodes=1,
            batch_size=256,
            show_progress=False,
            test_in_training=False,
        )
    )
    assert result.timing.total_time > 0 and buffer.info is not None
    assert set(buffer.info.keys()) >= {*TRUTH, "reward_terms", "end_reason"}
    assert np.isfinite(buffer.info["range"][: len(buffer)]).all()
