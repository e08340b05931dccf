# PPO on persistent tracking v1 with an onboard target tracker (docs/ppo_v1.md, "Session 6"):
#   python train.py --env-id UAVTrack-Persistent-Maneuver-v1 --hyperparams agents/hyperparams/ppo_tracker.yml
# The v1 recipe of ppo.yml (plain PPO, MLP 128x128, a decision every 10 frames, a stack of 4, gamma 0.992, 128 envs x
# 128 decisions, batch 8192, 4 epochs, VecNormalize) with two changes:
# - decision.tracker: each observation gets the six entries of agents/interface/onboard.py (a constant-velocity Kalman filter on
#   the camera's geolocation fixes: the predicted target position and velocity along and across the course, the
#   position's standard deviation, whether a track exists; no ground truth), fed every frame;
# - learning_rate lin_3e-4: a linear decay to 0 over n_timesteps.
# Measured (500 test episodes, paired against supervised_gl_sliding_deviated): on Maneuver-v1 seed 0 0.558 vs 0.562
# (p = 0.16, 2 crashes), seed 2 0.550 (-0.012, p = 0.0002), seed 1 learned to dive into the floor (every validation
# episode crashed at 7M decisions); without the tracker (ppo.yml) seed 0 scored 0.492. On Persistent-v1, with the
# registered crash penalty (100), two seeds crashed every validation episode at 2M decisions; with a training-only
# penalty of 500 (env_kwargs below; the agent is scored on the registered id) seed 0 learned the pull-out and scored
# 0.631 on 500 test episodes after 10M decisions (29 min), -0.059 against the deviated law (ppo.yml's seed 0: 0.626
# after 20M).
UAVTrack-Persistent-Maneuver-v1: &tracker
  n_envs: 128
  n_timesteps: !!float 1.6e7
  policy: 'MlpPolicy'
  decision: "{'frames': 10, 'stack': 4, 'tracker': True}"
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 128
  batch_size: 8192
  n_epochs: 4
  gamma: 0.992
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0)"
UAVTrack-Persistent-v1:
  <<: *tracker
  n_timesteps: !!float 1e7
  env_kwargs:
    penalty_crash: 500.0
# In wind (docs/wind.md) the tracker's navigator dead-reckons on the observed ground speed (ERRATA 18).
UAVTrack-Persistent-Wind-v1:
  <<: *tracker
  n_timesteps: !!float 1e7
  env_kwargs:
    penalty_crash: 500.0
