# ppo_team: ppo_small's policy (MLP 64x64, shared by every craft) fine-tuned on the mission as
# the benchmark now scores it: progress only up to the coordinated schedule, a stronger
# schedule term, a speed term and clearance shaping per kind (docs/rewards.md), with a
# clutter / team-size / traffic curriculum. It starts from the shipped ppo_small checkpoint
# (init_from; training/configs/ppo_small.yaml reproduces that one in about 30 minutes), so the
# two runs together stay within 90 minutes on 2 CPU cores (this one: 300k agent-steps, 16.5 min).
# One env process, torch on one thread (the machine is shared).
#
# NOT SHIPPED. It sails at the mission speed (speed ratio 1.04, time ratio 0.99 on the 48-episode
# held-out dev set, generator seeds 2900100-2900147), but collides in 71 % of those episodes
# against ppo_small's 35 % (ppo_small at twice the mission speed meets 2.1 risk encounters per
# episode, this one 3.4). Avoidance is not learnt within this budget.
name: ppo_team
algorithm: PPO
seed: 12
budget_agent_steps: 300000
n_envs: 8
n_processes: 1
max_agents: 6
torch_threads: 1
init_from:
  checkpoint: ppo_small
  # ppo_small's surge mean lies beyond +1 (full speed, twice the mission speed): every sample is
  # clipped to the same action, so PPO gets no signal to slow down. Zeroing the surge output row
  # starts it at half the speed limit (near the mission speed) for every state; the hidden layers
  # and the yaw output keep what ppo_small learnt.
  reset_action_rows: [0]
  # ppo_small's learned log std (-1.9 / -2.1) leaves PPO's clipped steps small; a wider
  # Gaussian lets the surge output be learnt again within this budget.
  log_std: -1.0
scenarios:
  # Generator and env seeds: disjoint from ppo_small's [1,000,000, 2,000,000), from the held-out
  # seeds (2,900,000 and up) and from the evaluation block range(10000, 30000).
  seed_range: [2000000, 2800000]
  generator:
    team_size: [1, 6]
    path_length: [400, 1000]
    static_count: [1, 4]
    static_lateral_extent: 20.0
  curriculum:
    # Clutter and team size grow with traffic: small teams and little traffic first, then the
    # full ranges (teams of 1-6, up to 4 polygons near the path, 0.5-8 vessels/km).
    - {until: 0.15, traffic_density: [0.0, 2.0], generator: {team_size: [1, 4], static_count: [0, 2]}}
    - {until: 0.4, traffic_density: [0.5, 5.0]}
    - {until: 1.0, traffic_density: [0.5, 8.0]}
env:
  collision_ends: agent
  near_miss_distance: 20.0
  clearance_distance: 30.0
  reward_weights:
    progress: 1.0
    cross_track: 0.2
    formation: 0.2
    # Stronger than the default 0.2: the inherited policy sails at twice the mission speed, and
    # the speed term tells it which way to change even when it is more than 50 m off the schedule.
    schedule: 0.5
    speed: 0.5
    collision: 100.0
    near_miss: 1.0
    control_effort: 0.05
    clearance_polygon: 0.3
    clearance_vessel: 0.5
    clearance_teammate: 0.2
normalize: {obs: true, reward: true, clip_obs: 10.0, clip_reward: 10.0}
ppo:
  learning_rate: 3.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
  # every slot in the loss, padding included, as the run this config records (training/active_buffer.py)
  padding_in_loss: true
checkpoint: {every_agent_steps: 50000, keep: 20}
evaluation:
  # Held-out generator seeds: outside the training range and the evaluation block.
  every_agent_steps: 100000
  seeds: [2900000, 2900001, 2900002, 2900003]
