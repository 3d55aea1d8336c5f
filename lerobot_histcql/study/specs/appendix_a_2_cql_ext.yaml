# Thesis appendix A, Table A.2: CQL-EXT's network sizes and sequence length scanned on human OpenDoor.
name: appendix_a_2_cql_ext
title: "Appendix A, Table A.2: CQL-EXT hyperparameter scan (human OpenDoor)"
thesis: table_a_2
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: CQL-EXT, policy: cql_ext, overrides: {policy.sequence_length: 2}}
scan:
  mode: one_at_a_time
  parameters:
    actor_layer_dims: {flag: policy.actor_layer_dims, values: [[256, 256], [512, 512], [256, 512, 256]]}
    critic_layer_dims: {flag: policy.critic_layer_dims, values: [[256, 256], [512, 512], [256, 512, 256]]}
    sequence_length: {flag: policy.sequence_length, values: [4, 10, 30]}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: scan, columns: method, metric: max_success}
figures:
  - {kind: band, group: scan, panel: method, smoothing: 0.6}
