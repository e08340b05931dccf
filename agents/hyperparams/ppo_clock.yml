# Ablation of the persistent ids' residual PPO (ppo.yml) with an onboard clock:
#   python train.py --env-id UAVTrack-Persistent-v0 --hyperparams agents/hyperparams/ppo_clock.yml
# The same settings as ppo.yml's persistent entries, plus
# - `clock`: the network also sees t / T, the elapsed share of the 300 s episode (agents/interface/residual.py), and
#   training treats the time limit as the task's end (no value bootstrapped past it): the score counts the
#   horizon only, so the last cycle's timing matters (the supervisor ends 1.1 % of the horizon out of view
#   on v0, 2.4 % on Maneuver: experiments/persistent_headroom.py);
# - w_center_frac 0: the in-view reward without the centring term (the score is the view alone).
UAVTrack-Persistent-v0: &persistent
  n_envs: 256
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  env_kwargs:
    penalty_crash: 500.0
    w_band: 0.0
    w_center_frac: 0.0
  residual: "{'base': 'supervised_gl_sliding', 'scale': 0.25, 'clock': True}"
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
