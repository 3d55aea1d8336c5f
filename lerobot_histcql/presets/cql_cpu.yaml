# CQL at a size two CPU cores train in minutes, chosen on 200 human-proxy OpenDoor demos
# (benchmarks/results/cql_opendoor_probe.json: max success 0.95, 0.95, 1.00 over seeds 0-2 within
# 10,000 updates, against 0.25-0.50 for (128, 128) actors):
# - a (1024, 1024) actor at lr 1e-4 (BC's network, which imitates the human proxy within 2,000 steps);
# - (128, 128) critics at lr 3e-4 with a fast target (tau 5e-3, the other value Table A.1 scanned);
# - the Lagrange CQL weight at the thesis' critic lr 3e-5: at 3e-4 it decays while the gap stays under
#   target_q_gap (1.0 -> 0.12 in 10,000 updates), Q(data) climbs above the Monte-Carlo return and the
#   policy stops succeeding.
# Batch 128, 20,000 updates with 20 rollouts every 2,000. Everything else as in cql_thesis_human.yaml.
# On the demos of the calibrated human proxy (Table 6.4) these settings alone stay below 0.8 within
# 20,000 updates (0.65, 0.65); with a 2,000-update BC warm start, --policy.bc_start_steps=2000, they
# reach 1.00, 0.95 and 0.90 after it (the cql_cpu_search study spec). That is cql_cpu_warm_start.yaml,
# the training preset of the study's `cpu` preset (what the README reports as `cpu`); the warm start
# is kept out of this file so that d3rlpy's CQL, which has none, can be run on exactly these settings
# (benchmarks/peer_d3rlpy.py).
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
steps: 20000
env_eval_freq: 2000
eval:
  n_episodes: 20
