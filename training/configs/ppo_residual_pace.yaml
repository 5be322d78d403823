# ppo_residual_pace: ppo_residual.yaml with the surge of the executed action capped at the
# coordinated speed (action_prior.surge_gain_max_mps: 0.0; training/action_prior.py): the policy
# may slow down and turn as it likes but never sail faster than path following's u_d, which
# already speeds up a craft behind its schedule. ppo_residual's three seeds sailed at 1.12-1.17
# times the mission speed and arrived at 0.91-0.96 of the nominal time (docs/training.md §4.6).
# Nothing else differs.
# NOT SHIPPED (yet). Seed 22 only (5 M agent-steps, 41 min on a shared 2-core machine): 14.6 %
# (average) and 18.2 % (raw) collision episodes on dev96d/dev96e (ppo_risk_pace: 16.7 %) at
# 0.93-0.95 times the mission speed, formation error 6 m. Seeds 24 and 26 and the fresh sets of
# docs/training.md §4.6's rule decide.
name: ppo_residual_pace
algorithm: PPO
seed: 22
budget_agent_steps: 5000000
n_envs: 32
n_processes: 1
max_agents: 6
torch_threads: 1
action_prior: {kind: los_follower, residual_scale: 2.0, surge_gain_max_mps: 0.0}
observation_features:
  heading_risk: {n_headings: 16, horizon_s: 90.0, margin_m: 5.0}
scenarios:
  # Generator and env seeds: disjoint from ppo_small's [1,000,000, 2,000,000), ppo_team's
  # [2,000,000, 2,800,000), the held-out seeds (2,900,000 and up), the development sets
  # (3,300,000 and up) and the evaluation block range(10000, 30000).
  seed_range: [4000000, 5000000]
  generator:
    team_size: [1, 6]
    path_length: [400, 1000]
    static_count: [1, 4]
    static_lateral_extent: 20.0
  curriculum:
    - {until: 0.1, traffic_density: [0.0, 2.0], generator: {team_size: [1, 3], static_count: [0, 2]}}
    - {until: 0.3, traffic_density: [0.5, 5.0], generator: {team_size: [1, 4]}}
    - {until: 1.0, traffic_density: [0.5, 8.0]}
env:
  # Nothing ends at a collision (it is penalised once per contact). With "agent", a craft that
  # had fallen behind the schedule gained by colliding: the -100 ended a stream of per-step
  # schedule penalties (a first run's collision rate rose from 19 % to 83 % as its return rose).
  collision_ends: none
  near_miss_distance: 20.0
  clearance_distance: 30.0
  reward_weights:
    progress: 1.0
    cross_track: 0.2
    formation: 0.2
    schedule: 0.15
    speed: 2.0
    collision: 200.0
    near_miss: 1.0
    control_effort: 0.05
    clearance_polygon: 0.3
    clearance_vessel: 0.5
    clearance_teammate: 0.2
normalize: {obs: true, reward: true, clip_obs: 10.0, clip_reward: 10.0}
ppo:
  learning_rate: 3.0e-4
  learning_rate_final: 3.0e-5
  n_steps: 128
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [128, 128], log_std_init: -1.0}
  padding_in_loss: false
checkpoint: {every_agent_steps: 250000, keep: 4}
evaluation:
  # Held-out generator seeds: outside the training range and the evaluation block.
  every_agent_steps: 1000000
  seeds: [2900000, 2900001, 2900002, 2900003]
weight_average:
  half_life_agent_steps: 250000
