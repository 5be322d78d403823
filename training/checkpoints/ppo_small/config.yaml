name: ppo_small
algorithm: PPO
seed: 7
budget_agent_steps: 2000000
n_envs: 8
n_processes: 1
max_agents: 6
torch_threads: 1
scenarios:
  seed_range:
  - 1000000
  - 2000000
  generator:
    team_size:
    - 1
    - 6
    path_length:
    - 400
    - 1000
    static_count:
    - 1
    - 4
    static_lateral_extent: 20.0
  curriculum:
  - until: 0.1
    traffic_density:
    - 0.0
    - 1.0
  - until: 0.3
    traffic_density:
    - 0.5
    - 4.0
  - until: 1.0
    traffic_density:
    - 0.5
    - 8.0
env:
  collision_ends: agent
  near_miss_distance: 20.0
  reward_weights:
    progress: 1.0
    cross_track: 0.2
    formation: 0.2
    collision: 100.0
    near_miss: 1.0
    control_effort: 0.05
normalize:
  obs: true
  reward: true
  clip_obs: 10.0
  clip_reward: 10.0
ppo:
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -0.5
  padding_in_loss: true  # added when the key came: this run trained on every slot
checkpoint:
  every_agent_steps: 100000
  keep: 3
evaluation:
  every_agent_steps: 250000
  seeds:
  - 2900000
  - 2900001
  - 2900002
  - 2900003
