batch_size: 256
clip_range: 0.2
ent_coef: 0.0
env_kwargs:
  w_center_frac: 1.0
  w_effort: 0.5
env_wrapper:
- agents.wrappers.UnitActionWrapper
gae_lambda: 0.95
gamma: 0.995
learning_rate: 0.0003
max_grad_norm: 0.5
n_envs: 8
n_epochs: 10
n_steps: 1024
n_timesteps: 400000.0
normalize:
  norm_obs: true
  norm_reward: true
policy: MlpPolicy
policy_kwargs: dict(net_arch=[64, 64], log_std_init=-0.5)
vf_coef: 0.5
