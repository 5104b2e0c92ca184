# The README's learned policy: MaskablePPO on the table scenario, trained on 200 generated
# objects (procedural seed 1), evaluated during training on the 38 named objects (held out).
scenario: table
timesteps: 6000     # 17 min alone on the 2-core machine, ~30 min when shared (docs/evaluation.md)
n_envs: 2
vec_env: subproc
seed: 0
env:
  fast: true        # 0.6 s observation at 5 Hz; the trial (10 s hold) is the paper's
train_objects:
  procedural: 200
  procedural_seed: 1
eval_objects: {}    # all named objects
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
  ent_coef: 0.01
  net_arch: [64, 64]
