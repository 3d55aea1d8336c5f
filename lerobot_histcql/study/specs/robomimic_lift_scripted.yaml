# The robomimic loop closed on generated data (robomimic HDF5 -> converter -> lerobot-histcql-train ->
# lerobot-eval in robosuite): 200 scripted Lift demos (`lerobot-histcql-robomimic-demos`, written in
# robomimic's own layout), BC-RNN and CQL-EXT (sequence length 4, thesis Table A.4) at the CPU preset,
# three seeds. BC-RNN's goal: a maximum success of at least 0.8 on every seed. The thesis has no
# Table for scripted Lift demos; Table 6.8's PH Lift numbers (BC-RNN 1.00, CQL-EXT 1.00) are the closest.
#   lerobot-histcql-study run robomimic_lift_scripted --out DIR --jobs 2 && lerobot-histcql-study report DIR
name: robomimic_lift_scripted
title: "robomimic Lift, 200 scripted demos: BC-RNN and CQL-EXT"
preset: cpu
seeds: [0, 1, 2]
steps: 10000
datasets:
  - {source: robomimic, task: Lift, num_demos: 200, demo_seed: 0}
methods:
  - {name: BC-RNN, policy: bc_rnn, goal: ">= 0.8"}
  # Run before the study's `cpu` preset gained its BC warm start: the CQL family as in cql_cpu.yaml.
  - {name: CQL-EXT, policy: cql_ext, preset: cql_cpu, overrides: {policy.sequence_length: 4}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
