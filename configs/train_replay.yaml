# The learned selector: MaskablePPO with the slot-shared network (policies/slot_network.py),
# trained on a replayed trial collection (scripts/collect.py on generated objects) instead of
# the simulator. `data` is the collection folder (or pass --data DIR); val_fraction of its
# objects are held out (split_seed) to choose hyper-parameters and the best model.
scenario: table
policy: slot
data: null
val_fraction: 0.3
split_seed: 0
timesteps: 122880     # validation success plateaus from ~85k steps (runs/sweep_v2, 600 episodes)
n_envs: 32            # replayed in numpy together (evaluation/replay_vec_env.py)
seed: 0
eval_freq: 2048        # total env steps between validations (every validation episode once)
checkpoint_freq: 100000
ppo:
  learning_rate: 0.0003 # chosen over 1e-3 on held-out generated objects (policies/models/README.md)
  n_steps: 64          # x 32 envs = 2048 steps per update
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0         # chosen over 0.01 (same sweep)
  vf_coef: 0.5
  hidden: 64
