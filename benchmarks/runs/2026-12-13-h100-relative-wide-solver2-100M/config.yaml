env:
  episode_length: 400
  obs_mode: relative
  init_joint_noise: 0.02
  init_yaw_noise: 0.0
  sim:
    physics_dt: 0.005
    control_dt: 0.025
    solver_iterations: 2
    ls_iterations: 2
    integrator: implicitfast
    kp:
    - 200.0
    - 200.0
    - 200.0
    - 250.0
    - 80.0
    - 80.0
    kd:
    - 20.0
    - 20.0
    - 20.0
    - 25.0
    - 8.0
    - 8.0
    action_scale: 0.5
    target_smoothing: 0.5
  clock:
    swing_s: 0.75
    stance_s: 0.35
    shrink: 0.1
  reward:
    w_locomotion: 1.0
    w_distance: 1.0
    foot_force: 0.15
    foot_velocity: 0.15
    orientation: 0.05
    height: 0.05
    upper_body: 0.05
    action_rate: 0.0
    torque: 0.0
    base_acceleration: 0.0
    goal_weight: 0.95
    obstacle_weight: -0.2
    start_weight: -0.5
    goal_k: 0.6
    obstacle_k: 4.0
    start_k: 1.5
    termination_penalty: 0.0
    target_height: 0.8
    nominal_speed: 0.3
    max_foot_speed: 0.2
  scenario:
    kind: random
    max_obstacles: 4
    min_obstacles: 3
    paper_obstacles:
    - - 1.5
      - 0.0
    - - 1.0
      - -0.7
    - - 2.3
      - 0.5
    - - 2.3
      - -0.6
    paper_destination:
    - 3.0
    - 0.0
    obstacle_radius: 0.1
    paper_jitter: 0.0
    goal_distance:
    - 2.5
    - 3.5
    goal_bearing_deg: 25.0
    radius_range:
    - 0.08
    - 0.14
    lateral_range: 1.2
    clearance_start: 0.8
    clearance_goal: 0.5
    min_gap: 0.55
    success_radius: 0.3
  termination:
    min_height: 0.6
    max_height: 1.4
    self_collision: true
    obstacle_contact: true
    on_success: false
    detection: distance
ppo:
  policy_hidden:
  - 256
  - 256
  value_hidden:
  - 256
  - 256
  activation: relu
  learning_rate: 0.0003
  entropy_cost: 0.001
  discounting: 0.99
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  unroll_length: 20
  batch_size: 256
  num_minibatches: 32
  num_updates_per_batch: 4
  reward_scaling: 1.0
  normalize_observations: true
  obs_std_eps: 0.01
  max_grad_norm: 1.0
train:
  num_envs: 8192
  num_timesteps: 100000000
  seed: 0
  log_every_steps: 1600000
  checkpoint_every_steps: 10000000
  keep_checkpoints: 3
  iterations_per_call: 0
  eval_every_steps: 8000000
  eval_episodes: 128
  stagger_episodes: true
name: random_relative
