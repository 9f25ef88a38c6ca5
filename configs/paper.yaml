# The paper's setup (Hamze et al.): fixed layout of 4 obstacles, world-frame
# obstacle and destination positions in the observation, 2 x 256 ReLU actor
# and critic with tanh actions, 400-step episodes, 96 M env steps.
# Values not given by the paper are ours and marked "chosen". Every episode is the layout jittered by
# +-0.25 m, the destination moved on its own and the start turned +-45 deg, so that one route learned by heart
# does not fit them all and only reading the destination pays.
# `python train.py --num-envs 2048` trains it from scratch in one run: a population of 4 seeds trained
# together, the best-evaluated one exported (population below).
env:
  episode_length: 400
  obs_mode: paper
  init_joint_noise: 0.02
  init_yaw_noise: 0.1        # chosen: +-6 deg start heading noise, so the policy closes the loop on its pose
  sim:
    physics_dt: 0.005        # chosen: 5 substeps per 25 ms control step (reference: 1 ms)
    control_dt: 0.025        # 40 Hz policy
    solver_iterations: 4     # chosen for MJX speed (Newton)
    ls_iterations: 8
    integrator: implicitfast
    kp: [200, 200, 200, 250, 80, 80]
    kd: [20, 20, 20, 25, 8, 8]
    target_smoothing: 0.5
    action_scale: 0.5        # chosen: tanh action * 0.5 rad; tames the initial exploration noise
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
    goal_weight: 0.95
    obstacle_weight: -0.2
    start_weight: -0.5
    goal_k: 0.6              # chosen: pull over the whole course, 0.57 per m near the goal (0.25 walks past it, RESULTS.md)
    obstacle_k: 4.0          # chosen: obstacle push is local (e^-1 at 0.25 m)
    start_k: 1.5             # chosen: leaving the start pays within ~1 m
    arrival_weight: 1.5      # chosen: a sharp second destination term (e^-1 at 0.2 m): arrive and stay there; 0.5
                             # left seeds 1 and 2 hovering just outside the success circle (RESULTS.md, screen 1)
    arrival_k: 5.0
    termination_penalty: -20.0  # chosen: near the start the paper's terms sum to about -0.1 per step, so falling
                               # early paid; with it the same episode lengths came 2.5x sooner (RESULTS.md)
    progress_weight: 1.0     # chosen: pays the closing speed on the destination (m/s, clipped at 0.5); with it the
                             # robot walked towards it from the start, 1.77 m short at 13.8 M env steps (2.62 with the penalty alone);
                             # 1.0 with the arrival at 1.5 ("+dest" of screen 1): 3 seeds of 3 arrive by 96 M (0.5: 1 of 3)
    stop_weight: 1.0         # chosen: standing still inside the success circle paid (stop_speed 0.15 m/s): with the
                             # destination moved, "reached and left" was a common failure (screen 4, RESULTS.md)
  scenario:
    kind: paper
    max_obstacles: 4
    # chosen layout: the straight start-goal line hits obstacle 0
    paper_obstacles: [[1.5, 0.0], [1.0, -0.7], [2.3, 0.5], [2.3, -0.6]]
    paper_destination: [3.0, 0.0]
    # chosen: every episode differs from the first step (screen 1 of 2026-12-23, RESULTS.md): the layout jittered
    # +-0.25 m, the start turned +-30 deg. On the fixed layout each seed learned one route by heart and 2 of 3 never
    # turned onto the destination; with the variation all 3 learn to steer onto it
    paper_jitter: 0.25
    # chosen: the destination moved on its own, up to 1.5 m along the course and 0.75 m across it (obstacles kept
    # 0.3 m clear of it), the start +-45 deg: without it a policy walks to where the paper's destination is
    # wherever the destination is (the moved-destination set, C MuJoCo: 0.35-0.45 without, screen 4; 0.85 with, pop8)
    goal_along: [-1.5, 1.5]
    goal_side: 0.75
    keep_clear: 0.3
    start_heading_deg: 45.0
    obstacle_radius: 0.1
    success_radius: 0.3
  termination:
    min_height: 0.6
    max_height: 1.4
    self_collision: true
    obstacle_contact: true   # chosen: touching an obstacle ends a training episode
    detection: distance      # chosen: touches from capsule distances, leg pairs out of the physics (1.5x faster, RESULTS.md)
ppo:
  policy_hidden: [256, 256]
  value_hidden: [256, 256]
  activation: relu
  learning_rate: 0.0003
  entropy_cost: 0.005       # chosen: 5x the reference's 0.001; with the destination moved it is the lever that held
                            # across seeds (screen 4: 3 seeds of 4 >= 0.85 on the paper layout, seed 8 1.00; RESULTS.md)
  discounting: 0.99
  gae_lambda: 0.95
  clipping_epsilon: 0.2
  unroll_length: 20
  batch_size: 256
  num_minibatches: 32
  num_updates_per_batch: 4
  normalize_observations: true
  obs_std_eps: 0.01        # constant inputs (the fixed layout) keep std >= 0.1
  policy_std_scale: 0.4    # chosen: the initial action noise the reference code starts from (RESULTS.md, 2026-12-20)
  symmetry: loss           # chosen: a mirror-symmetry loss on the policy's mean (mjx_biped.symmetry), as the navigator
train:
  num_envs: 2048
  num_timesteps: 130000000  # chosen: the paper's 96 M and more: with the destination moved every member was still
                            # climbing at 96 M (screen 4); a population of 4 at 128 M: 1.00 on the paper layout (pop8)
  seed: 0
  log_every_steps: 2000000
  checkpoint_every_steps: 10000000
  keep_checkpoints: 3
  eval_every_steps: 4000000
  eval_episodes: 128
population:
  members: 4               # chosen: seeds train.seed + 1000 k (k < 4) together in one process, the best last
                           # evaluation exported: on one seed a run stands before the first obstacle, on the next it
                           # arrives; replayed over the screens, keeping the best of 3-4 gave 0.88 on the paper layout
                           # where one run averages 0.52 (RESULTS.md); 4 x 2048 envs run at 1.07 M env steps/s together
                           # on one H200 (pop8: 615 s for 4 x 128 M)
# No curriculum: the jitter stages it had (+-0.05, 0.1, 0.25 m after 90 % success each) are on from the first
# step (env.scenario above); a jump to +-0.25 m from a fixed-layout policy had made it fall (RESULTS.md).
