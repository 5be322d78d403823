# ppo_dagger: one MLP policy shared by every craft, started by DAgger (training/imitation.py,
# docs/training.md) from the scripted velocity-obstacle expert on the random scenario generator,
# with a traffic curriculum over the rounds. The expert sails at the mission speed, so the
# student learns the benchmark's task (path following at the mission speed, with avoidance)
# instead of dodging encounters by sailing early. velocity_obstacle rather than sbmpc: SB-MPC
# holds a discrete behaviour for seconds (a state the observation does not show) and its yaw
# commands are bang-bang three times as often (docs/training.md §3.3).
#
# NOT SHIPPED (docs/training.md §3.5): the student keeps the mission speed and the formation
# but does not learn avoidance (93.8 % collision episodes on a 48-episode development set,
# ppo_small 35.4 % at twice the mission speed).
# One process, torch on one thread (the machine is shared).
name: ppo_dagger
algorithm: PPO
seed: 21
# PPO after the imitation stage, starting from its student (0 = ship the student as it is).
budget_agent_steps: 1500000
# The critic starts fresh: PPO first trains it alone, with the student's actor held.
critic_warmup_agent_steps: 150000
n_envs: 8
n_processes: 1
max_agents: 6
torch_threads: 1
imitation:
  expert: velocity_obstacle
  iterations: 8
  agent_steps_per_iteration: 40000
  # Round 0 is the expert alone; later rounds hand more and more of the steps to the student,
  # whose states the expert labels (the DAgger mixture).
  beta: [1.0, 0.6, 0.4, 0.3, 0.2, 0.1, 0.05, 0.0]
  epochs: 8
  batch_size: 256
  learning_rate: 1.0e-3
  log_std: -1.5
scenarios:
  # Generator and env seeds: disjoint from the other configs' ranges, the held-out seeds
  # (2,900,000 and up), the development seeds (3,100,000 and up) and the evaluation block
  # range(10000, 30000).
  seed_range: [4000000, 5000000]
  generator:
    team_size: [1, 6]
    path_length: [400, 1000]
    # More polygons, closer to the path than in the evaluation suites, so that static
    # avoidance is met often.
    static_count: [1, 4]
    static_lateral_extent: 20.0
  curriculum:
    - {until: 0.3, traffic_density: [0.5, 4.0]}
    - {until: 1.0, traffic_density: [0.5, 8.0]}
env:
  # Only the colliding craft ends (its teammates keep learning). The reward is the benchmark's
  # task (docs/rewards.md): progress only up to the coordinated schedule, a schedule and a speed
  # term, and clearance shaping per kind. Rewards do not change what the imitation stage
  # collects (observations and expert actions).
  collision_ends: agent
  near_miss_distance: 20.0
  clearance_distance: 30.0
  reward_weights:
    progress: 1.0
    cross_track: 0.2
    formation: 0.2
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
  learning_rate: 1.0e-4
  n_steps: 256
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.1
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: {net_arch: [256, 256, 256], activation_fn: relu, log_std_init: -1.5}
  # every slot in the loss, padding included, as the run this config records (training/active_buffer.py)
  padding_in_loss: true
checkpoint: {every_agent_steps: 250000, keep: 8}
evaluation:
  # Held-out generator seeds: outside the training range and the evaluation block.
  every_agent_steps: 250000
  seeds: [2900000, 2900001, 2900002, 2900003, 2900004, 2900005, 2900006, 2900007]
