# A few hundred steps on the fast configuration with a 1 s hold: checks that training runs
# end to end (tests/test_train.py); not a useful policy.
scenario: table
timesteps: 256
n_envs: 2
vec_env: subproc
seed: 0
env:
  fast: true
  hold_s: 1.0
train_objects:
  procedural: 8
  procedural_seed: 3
eval_objects:
  objects: [tennis_ball, soda_can, tea_box]
eval_freq: 128
eval_episodes: 2
checkpoint_freq: 128
ppo:
  n_steps: 64
  batch_size: 32
  n_epochs: 2
