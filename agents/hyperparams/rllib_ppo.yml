# RLlib PPO settings per env id, read by `python -m agents.scale.rllib_train` (agents/scale/rllib.py:
# load_rllib_hyperparams; values given as strings go through agents.files.hparams.parse_literal, no eval).
# The new API stack (RLModule + Learner, torch). Keys (all optional but `iterations`):
#   lr, gamma, lambda, clip_param, entropy_coeff, vf_loss_coeff, grad_clip  PPO's loss and optimiser
#   train_batch_size     env steps per iteration (RLlib's train_batch_size_per_learner; one local learner)
#   minibatch_size       SGD minibatch;  num_epochs: passes over each batch
#   fcnet_hiddens        the policy and value MLPs (separate networks); fcnet_activation: tanh | relu | ...
#   num_env_runners      sampling processes (Ray actors; 0 = sample in the driver); --num-env-runners overrides
#   num_envs_per_env_runner   envs stepped together by each runner
#   vectorize_mode       sync (a gymnasium SyncVectorEnv of single envs) | vector_entry_point (uavtrack's
#                        batched vector env: one numpy/numba step for all the runner's envs)
#   env_kwargs           overrides of the registered env (RLlib's env_config)
#   iterations           training iterations (--iterations overrides)
# Observations are the env's raw ones (RLlib's default connectors, no filter) and the Gaussian acts in
# [-1, 1] (normalize_actions: RLlib unsquashes to the env's box [phi_max, gamma_dot_max]).
UAVTrack-v0:
  lr: !!float 3e-4
  gamma: 0.995
  lambda: 0.95
  train_batch_size: 4000
  minibatch_size: 500
  num_epochs: 10
  fcnet_hiddens: [64, 64]
  num_env_runners: 0
  num_envs_per_env_runner: 8
  vectorize_mode: vector_entry_point
  env_kwargs:
    w_effort: 0.5
    w_center_frac: 1.0
  iterations: 100

# Persistent tracking (300 s episodes, 6000 frames): gamma 0.998 (a 25 s horizon) and the training
# env's overrides of ppo.yml (penalty_crash 500, w_band 0; see its comments). Plain PPO on raw
# observations: a demonstration of the env in RLlib and of collection over many workers, not the
# tuned residual agent of ppo.yml.
UAVTrack-Persistent-v0:
  lr: !!float 1e-4
  gamma: 0.998
  lambda: 0.95
  clip_param: 0.2
  train_batch_size: 8192
  minibatch_size: 2048
  num_epochs: 4
  fcnet_hiddens: [128, 128]
  # 0: sample in the driver, fastest on this 2-core machine (3 iterations: 5,400 env steps/s with 0 runners,
  # 3,200 with 1, 4,400 with 2); on a cluster raise it with --num-env-runners (and --address auto)
  num_env_runners: 0
  num_envs_per_env_runner: 32
  vectorize_mode: vector_entry_point
  env_kwargs:
    penalty_crash: 500.0
    w_band: 0.0
  iterations: 300
