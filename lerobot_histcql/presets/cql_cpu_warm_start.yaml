# What the README reports as the `cpu` preset, for the CQL family (cql, cql_ext, cql_rnn):
# cql_cpu.yaml's settings with a 2,000-update BC warm start of the actor (bc_start_steps), chosen by
# the cql_cpu_search study spec: on the calibrated human proxy's OpenDoor demos (Table 6.4) cql_cpu
# alone stays below 0.8 within 20,000 updates (0.65, 0.65); with the warm start it reaches 1.00, 0.95
# and 0.90 after it. The study's `cpu` preset trains the CQL family with exactly this file:
#   lerobot-histcql-train --config_path=$(python -m lerobot_histcql.presets cql_cpu_warm_start) \
#       --policy.type=cql_ext --dataset.repo_id=... --dataset.root=...
# Every other value is cql_cpu.yaml's (see there why); tests/test_study_presets.py checks that the two
# files differ in bc_start_steps only. cql_cpu.yaml stays without the warm start, so that d3rlpy's
# CQL, which has none, runs on exactly its settings (benchmarks/peer_d3rlpy.py).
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
  bc_start_steps: 2000
batch_size: 128
steps: 20000
env_eval_freq: 2000
eval:
  n_episodes: 20
