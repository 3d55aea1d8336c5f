# Thesis section 6.2.2, Figure 6.2b: CQL-EXT with sequence lengths 2, 4, 10 and 30 on human OpenDoor
# data; smoothed mean success over three seeds with the smoothed min/max band. Evaluated as Table 6.5
# (20 episodes every 2,000 steps), so sequence length 2 is Table 6.5's CQL-EXT run, trained once.
name: figure_6_2b
title: "Figure 6.2b: effect of the sequence length for CQL-EXT (human OpenDoor)"
thesis: figure_6_2b
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: sequence length 2, policy: cql_ext, overrides: {policy.sequence_length: 2}}
  - {name: sequence length 4, policy: cql_ext, overrides: {policy.sequence_length: 4}}
  - {name: sequence length 10, policy: cql_ext, overrides: {policy.sequence_length: 10}}
  - {name: sequence length 30, policy: cql_ext, overrides: {policy.sequence_length: 30}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
