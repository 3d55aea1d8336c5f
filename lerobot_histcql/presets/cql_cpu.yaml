# CQL at a size two CPU cores train in minutes: (128, 128) networks, learning rates 3e-4 and a faster
# target (tau 5e-3, the other value Table A.1 scanned), batch 128, 10,000 updates with 20 rollouts every
# 2,000. Everything else as in cql_thesis_human.yaml.
policy:
  actor_layer_dims: [128, 128]
  critic_layer_dims: [128, 128]
  actor_lr: 3.0e-4
  critic_lr: 3.0e-4
  target_tau: 5.0e-3
  num_action_samples: 1
  target_q_gap: 5.0
  normalization_std_eps: 1.0e-3
  action_bounds: [-1.0, 1.0]
batch_size: 128
steps: 10000
env_eval_freq: 2000
eval:
  n_episodes: 20
