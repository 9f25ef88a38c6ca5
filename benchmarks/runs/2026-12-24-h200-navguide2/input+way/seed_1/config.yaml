env:
  episode_length: 600
  obs_mode: guided
  way_input: 1.0
  way_carrot: 0.0
  init_joint_noise: 0.02
  init_yaw_noise: 0.0
  sim:
    physics_dt: 0.005
    control_dt: 0.025
    solver_iterations: 4
    ls_iterations: 8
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
    impl: auto
    threads: 0
    naconmax: 0
    njmax: 0
    graph_mode: warp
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
    sideways: 0.2
    sideways_speed: 0.25
    goal_weight: 0.95
    obstacle_weight: -0.2
    start_weight: -0.5
    goal_k: 0.5
    obstacle_k: 4.0
    start_k: 1.5
    arrival_weight: 0.5
    arrival_k: 5.0
    termination_penalty: -20.0
    progress_weight: 0.5
    progress_max_speed: 0.5
    way_distance: 1.0
    progress_forfeit: 0.0
    stall_weight: 0.0
    stall_speed: 0.1
    stop_weight: 0.0
    stop_speed: 0.15
    stop_radius: 0.3
    late_weight: 0.0
    late_window_s: 1.0
    target_height: 0.8
    nominal_speed: 0.3
    max_foot_speed: 0.2
  scenario:
    kind: random
    max_obstacles: 4
    obstacle_count:
    - 0
    - 4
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
    goal_along:
    - 0.0
    - 0.0
    goal_side: 0.0
    goal_distance:
    - 1.0
    - 4.0
    goal_bearing_deg: 180.0
    start_heading_deg: 180.0
    radius_range:
    - 0.08
    - 0.2
    lateral_range: 1.2
    first_lateral: 0.2
    clearance_start: 0.6
    clearance_goal: 0.5
    spread: 1.0
    keep_clear: 0.35
    min_gap: 0.55
    wall_probability: 0.25
    wall_gap:
    - 0.03
    - 0.2
    success_radius: 0.3
  termination:
    min_height: 0.6
    max_height: 1.4
    self_collision: true
    obstacle_contact: true
    detection: distance
  perturb:
    friction:
    - 1.0
    - 1.0
    mass_scale:
    - 1.0
    - 1.0
    com_offset: 0.0
    kp_scale:
    - 1.0
    - 1.0
    kd_scale:
    - 1.0
    - 1.0
    damping_scale:
    - 1.0
    - 1.0
    armature_scale:
    - 1.0
    - 1.0
    action_delay:
    - 0
    - 0
    noise_orientation: 0.0
    noise_angular_velocity: 0.0
    noise_joint_pos: 0.0
    noise_joint_vel: 0.0
    noise_positions: 0.0
    push_impulse:
    - 0.0
    - 0.0
    push_interval_s:
    - 3.0
    - 5.0
    push_direction: any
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
  normalize_advantage: true
  normalize_observations: true
  obs_std_eps: 0.01
  max_grad_norm: 1.0
  policy_std_scale: 1.0
  symmetry: loss
  symmetry_coef: 1.0
train:
  num_envs: 2048
  num_timesteps: 100000000
  seed: 1
  log_every_steps: 4000000
  checkpoint_every_steps: 20000000
  checkpoint_every_s: 600.0
  keep_checkpoints: 3
  iterations_per_call: 0
  call_seconds: 30.0
  eval_every_steps: 8000000
  eval_episodes: 256
  stagger_episodes: true
curriculum:
  stages: []
  start_stage: 1
population:
  members: 1
  seed_stride: 1000
  cull_at:
  - 0.5
  - 0.75
  cull_margin: 0.3
  cull_on: progress
name: navigate
