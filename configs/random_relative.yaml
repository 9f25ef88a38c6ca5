# Beyond the paper: one policy for layouts it has never seen. Obstacles and
# the destination are observed relative to the robot (heading frame), and
# every episode draws a new layout: 0..4 obstacles of random size and place,
# the first one on the straight line to a destination 2.5-3.5 m away.
env:
  obs_mode: relative
  sim:
    action_scale: 0.5
  reward:
    goal_k: 0.25
  scenario:
    kind: random
    max_obstacles: 4
    obstacle_count: [0, 4]
    goal_distance: [2.5, 3.5]
    goal_bearing_deg: 25.0
    radius_range: [0.08, 0.14]
    lateral_range: 0.8
    min_gap: 0.55
  termination:
    detection: distance   # leg pairs out of the physics, touches from capsule distances (RESULTS.md)
ppo:
  policy_hidden: [256, 256]
  value_hidden: [256, 256]
  activation: relu
train:
  num_envs: 8192
  num_timesteps: 96000000
  log_every_steps: 2000000
  checkpoint_every_steps: 10000000
  eval_every_steps: 8000000
  eval_episodes: 128
