# Plain PPO on the persistent ids (no residual): the ablation behind the residual agents of
# ppo.yml.   python train.py --env-id UAVTrack-Persistent-v0 --hyperparams agents/hyperparams/ppo_plain.yml
# Persistent tracking (300 s episodes, 6000 frames): chosen for wall-clock time to a good policy
# on 2 CPU cores: many envs on the batched vector env and large minibatches (the learner's
# per-minibatch cost, not the env, limits PPO here; see docs/speed.md).
# gamma 0.998 (a 25 s horizon: one approach-break-off-return cycle). penalty_crash 500 in
# training (the registered ids use 100): with 100, leaving the band after a long dive toward the
# target is worth it under a 0.998 discount (about 500 frames of view, then -100), and every agent
# trained so learned to fly into the floor (32 of 32 validation episodes at 6M steps); 500
# (about the discounted value 1/(1 - gamma) of the frames the crash forfeits) gave 0 crashes.
# The registered reward's centring term stays (w_center_frac 0.5): a run without it (0.0) still
# left the band in 16 of 16 evaluation episodes at 4.5M steps, where this one had none at 2M.
# Memory: the observation's own navigation entries (the latest fix, dead-reckoned, and the time
# since it); a target-tracker feature memory learned slower in one trial and was dropped (docs/training.md).
UAVTrack-Persistent-v0: &persistent
  n_envs: 256
  n_timesteps: !!float 3e7
  policy: 'MlpPolicy'
  env_kwargs:
    penalty_crash: 500.0
  env_wrapper:
    - agents.wrappers.UnitActionWrapper
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 64
  batch_size: 8192
  n_epochs: 4
  gamma: 0.998
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-0.5)"

UAVTrack-Persistent-Maneuver-v0:
  <<: *persistent
