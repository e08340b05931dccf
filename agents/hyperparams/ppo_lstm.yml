# RecurrentPPO (sb3-contrib; rl-zoo3's algo name ppo_lstm) on the v1 persistent ids: the memory is an
# LSTM (64 units, actor and critic) instead of an observation stack; otherwise the recipe of ppo.yml's
# UAVTrack-Persistent-v1 entry (a decision every 10 frames, gamma 0.992 per decision).
#   python train.py --algo ppo_lstm --env-id UAVTrack-Persistent-v1
UAVTrack-Persistent-v1: &persistent_v1
  n_envs: 128
  n_timesteps: !!float 2e7
  policy: 'MlpLstmPolicy'
  decision: "{'frames': 10, 'stack': 1}"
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
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-1.0, lstm_hidden_size=64)"
UAVTrack-Persistent-Maneuver-v1:
  <<: *persistent_v1
