scenario: table
timesteps: 6000
n_envs: 2
vec_env: subproc
seed: 0
env:
  fast: true
train_objects:
  procedural: 200
  procedural_seed: 1
eval_objects: {}
eval_freq: 2000
eval_episodes: 20
eval_seed: 10000
checkpoint_freq: 2000
ppo:
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  net_arch:
  - 64
  - 64
