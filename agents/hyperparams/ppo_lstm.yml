# RecurrentPPO (sb3-contrib; rl-zoo3's algo name ppo_lstm) on the v1 persistent ids: the memory is an
# LSTM (64 units, actor and critic) instead of an observation stack, with the levers of ppo_tracker.yml (the onboard
# tracker's entries, lin_3e-4, a training-only crash penalty of 500); otherwise the recipe of ppo.yml's
# UAVTrack-Persistent-v1 entry (a decision every 10 frames, gamma 0.992 per decision). The best neural recipe so far
# (docs/ppo_v1.md, "Session 9": three seeds, 0.645 each on 500 test episodes of Persistent-v1 after 6-7M decisions,
# 0.045 below supervised_gl_sliding_deviated):
#   python train.py --algo ppo_lstm --env-id UAVTrack-Persistent-v1 --timesteps 8000000
UAVTrack-Persistent-v1: &persistent_v1
  n_envs: 128
  n_timesteps: !!float 8e6
  policy: 'MlpLstmPolicy'
  decision: "{'frames': 10, 'stack': 1, 'tracker': True}"
  env_kwargs:
    penalty_crash: 500.0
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
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0, lstm_hidden_size=64)"
UAVTrack-Persistent-Maneuver-v1:
  <<: *persistent_v1
