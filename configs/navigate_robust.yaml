# The navigator trained for the real world, from scratch in one run:
#   python train.py --config navigate_robust
# navigate.yaml's task, recipe and curriculum, with the physics drawn anew every episode (mjx_biped.perturb):
# friction, masses, the base's centre of mass, PD gains, joint damping and armature, an action delay, noisy
# observations and pushes on the base. The ranges reach past the robustness table's middle settings
# (friction 0.5-1.2, mass +-10 %, gains +-20 %, a 1-step delay, side pushes of 10 N s) so that those lie
# inside what it trained on.
base: navigate
env:
  perturb:
    friction: [0.4, 1.25]
    mass_scale: [0.85, 1.15]
    com_offset: 0.02          # m, each axis
    kp_scale: [0.75, 1.25]
    kd_scale: [0.75, 1.25]
    damping_scale: [0.8, 1.2]
    armature_scale: [0.8, 1.2]
    action_delay: [0, 1]      # control steps (25 ms each)
    noise_orientation: 0.02   # rad
    noise_angular_velocity: 0.1   # rad/s
    noise_joint_pos: 0.01     # rad
    noise_joint_vel: 0.5      # rad/s
    noise_positions: 0.02     # m
    # 62.4 kg: 25 N s is 0.4 m/s of the whole robot; Yang et al. 2025 (arXiv 2505.11495) recover a walking
    # humanoid from 100 N for 0.2 s (20 N s) with model-predictive control
    push_impulse: [0.0, 25.0]
    push_interval_s: [3.0, 6.0]
    push_direction: any
