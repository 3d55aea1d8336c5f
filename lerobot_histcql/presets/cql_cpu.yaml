# CQL at a size two CPU cores train in minutes, chosen on 200 human-proxy OpenDoor demos
# (benchmarks/results/cql_opendoor_probe.json: max success 0.95, 0.95, 1.00 over seeds 0-2 within
# 10,000 updates, against 0.25-0.50 for (128, 128) actors):
# - a (1024, 1024) actor at lr 1e-4 (BC's network, which imitates the human proxy within 2,000 steps);
# - (128, 128) critics at lr 3e-4 with a fast target (tau 5e-3, the other value Table A.1 scanned);
# - the Lagrange CQL weight at the thesis' critic lr 3e-5: at 3e-4 it decays while the gap stays under
#   target_q_gap (1.0 -> 0.12 in 10,000 updates), Q(data) climbs above the Monte-Carlo return and the
#   policy stops succeeding.
# Batch 128, 10,000 updates with 20 rollouts every 2,000. Everything else as in cql_thesis_human.yaml.
policy:
  actor_layer_dims: [1024, 1024]
  critic_layer_dims: [128, 128]
  actor_lr: 1.0e-4
  critic_lr: 3.0e-4
  cql_weight_lr: 3.0e-5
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
