# PPO hyper-parameters per env id, in rl-zoo3's format:
#   python -m rl_zoo3.train --algo ppo --env UAVTrack-v0 --gym-packages uavtrack_env --conf-file agents.files.zoo
# (agents.files.zoo.hyperparams: this file's entries without our residual/decision keys, from any folder; or
# --conf-file agents/hyperparams/ppo.yml from a checkout). Without --conf-file rl-zoo3 uses its own defaults.
# train.py reads the same file (agents/training/trainer.py: load_hyperparams).
# The learner acts in [-1, 1] (env_wrapper maps it to phi^c [rad], gamma_dot [rad/s]);
# observations and rewards are normalised by VecNormalize (gamma taken from `gamma`).
# An episode is up to 120 s = 2400 frames, so gamma = 0.995 (a 10 s horizon).
# env_kwargs (training and evaluation envs only; the benchmark uses the registered env):
# w_effort 0.05 -> 0.5, because with the env's default the deterministic policy drifts to
# high-gain, chattering control as training goes on (effort 0.013 -> 0.050, RMS pixel error
# 35 -> 58 px from 300k to 1.1M steps on 100 validation episodes); 0.5 keeps it smooth.
# w_center_frac 0.5 -> 1.0, because with 0.5 the agent holds a steady ~25 px offset (RMS
# 36 px vs GL_range's 23 px at 300k steps); with 1.0 it centres better than GL_range
# (RMS 20-28 px). n_timesteps: the pretrained agents' budgets; PPO trains at ~4,600 env-steps/s
# on the batched vector env (~3,800 with DummyVecEnv), so `python train.py` takes a few minutes.
UAVTrack-v0: &uavtrack
  n_envs: 8
  n_timesteps: !!float 7e5
  policy: 'MlpPolicy'
  env_kwargs:
    w_effort: 0.5
    w_center_frac: 1.0
  env_wrapper:
    - agents.wrappers.UnitActionWrapper
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 1024
  batch_size: 256
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-0.5)"

UAVTrack-Maneuver-v0:
  <<: *uavtrack
  n_timesteps: !!float 4e5

UAVTrack-Paper-v0:
  <<: *uavtrack

# Persistent tracking (300 s episodes, 6000 frames): residual PPO on supervised_gl_sliding
# (agents/interface/residual.py): the learner's unit action, times `scale` half-ranges, is added to the
# supervisor's command, and it sees the observation + that command + the supervisor's mode. The
# supervisor carries the memory (its target tracker on the geolocation fixes) and the structure;
# plain PPO from scratch with the same budget stayed below the supervisor (see ppo_plain.yml and
# docs/training.md). Chosen for wall-clock time on 2 CPU cores: 256 envs on the
# batched vector env, large minibatches (the learner's per-minibatch cost limits PPO here).
# gamma 0.998 (a 25 s horizon: one approach-break-off-return cycle). penalty_crash 500 in
# training (the registered ids use 100; see ppo_plain.yml for why). Conservative residuals:
# scale 0.25, log_std_init -2, learning rate 1e-4, so that training starts at the supervisor
# (u = 0 is the supervisor exactly) and stays near it: with scale 0.5, log_std_init -1.5 and
# 3e-4 the agents drifted below the supervisor (0.71 -> 0.51-0.68 of the horizon in view on 16
# evaluation episodes over 1-6M steps) and learned to leave the band on the Maneuver id.
# w_band 0 in training: the supervisor cruises at 60 m and dives to ~40 m, inside the band term's
# 30 m margin, so with the registered w_band = 1 the training reward rose (eval return 63 -> 1337
# over 0.5-6M steps) while the fraction in view fell (0.71 -> 0.48): the agent learned to fly
# higher, away from the band term, at the cost of the view. The crash penalty keeps the band.
# `residual` is uavtrack's key (train.py), not rl-zoo3's.
UAVTrack-Persistent-v0: &persistent
  n_envs: 256
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  env_kwargs:
    penalty_crash: 500.0
    w_band: 0.0
  residual: "{'base': 'supervised_gl_sliding', 'scale': 0.25}"
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 64
  batch_size: 8192
  n_epochs: 4
  gamma: 0.998
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-2.0)"

UAVTrack-Persistent-Maneuver-v0:
  <<: *persistent
# Persistent tracking v1 (docs/persistent_v1.md): the registered reward is the score (+1 per frame
# detectable, -100 on leaving the band), so training uses it unchanged (no env_kwargs). Plain PPO, no
# baseline inside: the policy acts every 10 frames (2 decisions per second; `decision` is uavtrack's key,
# agents/interface/decision.py) on a stack of its last 4 decision-time observations (2 s of memory), gamma 0.992 per
# decision (1 / (1 - gamma) = 125 decisions = 62.5 s, one approach / break-off / return cycle). 128 envs x
# 128 decisions per rollout, large minibatches (the learner limits PPO on 2 cores). n_timesteps counts
# decisions (10 frames each).
UAVTrack-Persistent-v1: &persistent_v1
  n_envs: 128
  n_timesteps: !!float 2e7
  policy: 'MlpPolicy'
  decision: "{'frames': 10, 'stack': 4}"
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 128
  batch_size: 8192
  n_epochs: 4
  gamma: 0.992
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"
UAVTrack-Persistent-Maneuver-v1:
  <<: *persistent_v1
# The wind ids (docs/wind.md): the same recipes as their still-air ids. The persistent one is trained on the
# registered reward with the crash penalty raised to 500 for training (env_kwargs; the agent is scored on
# the registered id), as the tracker recipe needed on Persistent-v1 (ppo_tracker.yml).
UAVTrack-Wind-v0:
  <<: *uavtrack
UAVTrack-Persistent-Wind-v1:
  <<: *persistent_v1
  env_kwargs:
    penalty_crash: 500.0
