# A navigator for the whole task, trained from scratch in one run:
#   python train.py --config navigate
# Relative observation (obstacles, destination and start in the base's heading
# frame). Every episode a new layout: the start turned anywhere within +-180 deg
# of the destination's bearing, the destination 1-4 m away, 0-4 obstacles of
# radius 0.08-0.20 m between and around start and destination (a quarter of the
# layouts close one side with a wall of them). The robot must arrive and stay:
# success is being inside 0.3 m of the destination from first arrival to the end.
# A curriculum (below) starts facing the destination with few, small obstacles.
env:
  episode_length: 600        # chosen: 15 s; turning round and walking 4 m round a wall takes up to ~10 s
  obs_mode: relative
  init_joint_noise: 0.02
  reward:
    goal_k: 0.5              # chosen: a pull that still matters 4 m away (0.07 per m there)
    arrival_weight: 0.5      # chosen: arrive and stay (e^-1 at 0.2 m)
    arrival_k: 5.0
    termination_penalty: -20.0  # chosen: near the start the paper's terms sum to about -0.1 per step, so falling
                               # early paid; with it the same episode lengths came 2.5x sooner (RESULTS.md)
    progress_weight: 0.5     # chosen as in paper.yaml: there, beside the penalty, the robot ended 1.77 m short at
                             # 13.8 M env steps against 2.62 m with the penalty alone (RESULTS.md); unmeasured here
    sideways: 0.2            # chosen: pays for walking where the base faces, exp(-(v_side / 0.25 m/s)^2); without it
                             # the navigator sidestepped to its right at 0.83 m/s, with it (and the symmetry loss)
                             # 0.14 m/s either way (RESULTS.md, the navigator's recipe)
  scenario:
    kind: random
    max_obstacles: 4
    obstacle_count: [0, 4]
    goal_distance: [1.0, 4.0]
    goal_bearing_deg: 180.0
    start_heading_deg: 180.0
    radius_range: [0.08, 0.20]
    lateral_range: 1.2       # obstacles up to 1.2 m beside the start-destination line
    first_lateral: 0.2       # the first one blocks the straight way
    clearance_start: 0.6
    clearance_goal: 0.5
    spread: 1.0              # the others also stand behind the start and beyond the destination
    keep_clear: 0.35         # nothing within 0.35 m of the start or the destination
    min_gap: 0.55
    wall_probability: 0.25
    wall_gap: [0.03, 0.2]
  termination:
    detection: distance
ppo:
  policy_hidden: [256, 256]
  value_hidden: [256, 256]
  activation: relu
  symmetry: loss             # chosen: a symmetry loss on the policy's mean (mjx_biped.symmetry); without it the navigator
                             # went round obstacles on the left in 4 % of 200 layouts, with it in 54 % (RESULTS.md)
train:
  num_envs: 8192
  num_timesteps: 400000000
  log_every_steps: 4000000
  checkpoint_every_steps: 20000000
  eval_every_steps: 8000000
  eval_episodes: 256
curriculum:
  stages:
    - name: facing the destination
      set:
        scenario.start_heading_deg: 30.0
        scenario.goal_distance: [1.0, 3.0]
        scenario.obstacle_count: [0, 2]
        scenario.radius_range: [0.08, 0.14]
        scenario.wall_probability: 0.0
      success: 0.6
      max_steps: 80000000
    - name: turning, more obstacles
      set:
        scenario.start_heading_deg: 90.0
        scenario.goal_distance: [1.0, 4.0]
        scenario.obstacle_count: [0, 4]
        scenario.radius_range: [0.08, 0.20]
        scenario.wall_probability: 0.15
      success: 0.7
      max_steps: 100000000
    - name: the whole task
      set:
        scenario.start_heading_deg: 180.0
        scenario.wall_probability: 0.25
