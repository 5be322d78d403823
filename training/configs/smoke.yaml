# A few thousand agent-steps: exercises training, checkpoints, resume and evaluation in tests.
name: smoke
algorithm: PPO
seed: 3
budget_agent_steps: 2000
n_envs: 2
n_processes: 1
max_agents: 3
torch_threads: 1
scenarios:
  seed_range: [3000000, 3100000]
  generator:
    team_size: [1, 3]
    path_length: [200, 300]
    static_count: [0, 1]
  curriculum:
    - {until: 0.5, traffic_density: [0.0, 1.0]}
    - {until: 1.0, traffic_density: [1.0, 4.0]}
env:
  collision_ends: agent
  tracker: kf
  max_steps: 120
normalize: {obs: true, reward: true, clip_obs: 10.0, clip_reward: 10.0}
ppo:
  n_steps: 64
  batch_size: 128
  n_epochs: 2
  policy_kwargs: {net_arch: [32, 32], log_std_init: -0.5}
checkpoint: {every_agent_steps: 500, keep: 2}
evaluation:
  every_agent_steps: 1000
  seeds: [3900000]
  env: {max_steps: 60}
