# The learned selector as DQN: SB3 DQN with the slot-shared masked Q network
# (policies/slot_network.py SlotSharedDQNPolicy), trained on a replayed trial collection
# like configs/train_replay.yaml (same data, same validation split). Compared with MaskablePPO
# on the held-out generated objects in docs/learning.md.
scenario: table
policy: slot
algorithm: dqn
data: null
val_fraction: 0.3
split_seed: 0
timesteps: 65536
n_envs: 32
seed: 0
eval_freq: 4096
checkpoint_freq: 100000
dqn:
  learning_rate: 0.0003
  buffer_size: 100000  # more than the 65,536 transitions: all kept (~0.8 GB resident)
  learning_starts: 2000
  batch_size: 256
  train_freq: 1
  gradient_steps: 2
  target_update_interval: 2000
  exploration_fraction: 0.05  # chosen over 0.1 and 0.3 on the validation split (docs/learning.md)
  exploration_final_eps: 0.05
  gamma: 0.99
  hidden: 64
