# CPU small-batch run: a few thousand steps through the whole pipeline
# (compile, rollouts, PPO updates, checkpoints, logs). Not meant to learn.
env:
  episode_length: 100
  obs_mode: paper
  termination:
    detection: distance
ppo:
  policy_hidden: [64, 64]
  value_hidden: [64, 64]
  unroll_length: 10
  batch_size: 16
  num_minibatches: 4
  num_updates_per_batch: 2
train:
  num_envs: 16
  num_timesteps: 12800
  log_every_steps: 1280
  checkpoint_every_steps: 3840
  keep_checkpoints: 2
  eval_every_steps: 0
