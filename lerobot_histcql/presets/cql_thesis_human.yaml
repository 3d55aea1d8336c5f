# CQL on human gym-grasp data as the thesis chose it (Table A.1; the `cql` config's defaults, written
# out so the choice can be read in one place). For cql, cql_ext and cql_rnn alike:
#   lerobot-histcql-train --config_path=<this file> --policy.type=cql_ext --dataset.repo_id=...
# Evaluation protocol of the thesis: 20 rollouts every 50 epochs of 100 updates, 1000 epochs.
# Batch size is not in the thesis; robomimic's CQL uses 1024. Sized for a GPU (about 3 updates/s on
# two CPU cores); `cql_cpu.yaml` is the CPU setting.
policy:
  actor_layer_dims: [256, 512, 256]
  critic_layer_dims: [256, 512, 256]
  actor_lr: 1.0e-4
  critic_lr: 3.0e-5
  target_tau: 5.0e-4
  num_action_samples: 1
  target_q_gap: 5.0
  normalization_std_eps: 1.0e-3
  action_bounds: [-1.0, 1.0]
batch_size: 1024
steps: 100000
env_eval_freq: 5000
eval:
  n_episodes: 20
