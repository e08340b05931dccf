# A sweep spec for uavtrack-sweep (python -m agents.scale.sweep --config agents/hyperparams/sweep_persistent.yml):
# seeds x learning rates of the residual PPO on UAVTrack-Persistent-v0 (its entry in ppo.yml, with each
# learning rate as a --hp override). 3 seeds x 2 rates = 6 trials of 2M timesteps (a third of the
# pretrained agent's 6M budget): 12M timesteps in all. The yaml entry trains at ~11k env-steps/s with
# its evaluations on one core (6M in ~9 min), so on a 2-core machine (two trials at a time, one core
# each) expect about 40 min of training plus the final benchmark (100 held-out episodes of 300 s for
# the best agent, the pretrained one, the baselines and the privileged references: a few minutes);
# on a cluster the trials spread over its CPUs (--address auto).
# The best trial is chosen on its final agent's 8 evaluation episodes (seeds 500000 + 100 seed + i),
# not on the held-out benchmark episodes.
env_ids: [UAVTrack-Persistent-v0]
seeds: [0, 1, 2]
timesteps: 2000000
hyperparams:
  learning_rate: [3.0e-4, 1.0e-4]
train: {eval_episodes: 4, task_episodes: 8, bench_episodes: 20}
metric: frac_horizon_detectable
mode: max
