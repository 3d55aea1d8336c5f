# Thesis section 6.2.2, Figure 6.2a: standard CQL with and without observation normalization on
# human OpenDoor data; smoothed mean success over three seeds with the smoothed min/max band. Evaluated
# as Table 6.5 (20 episodes every 2,000 steps), so `normalized` is Table 6.5's CQL run, trained once.
name: figure_6_2a
title: "Figure 6.2a: effect of normalizing observations in standard CQL (human OpenDoor)"
thesis: figure_6_2a
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: normalized, policy: cql}
  - name: not normalized
    policy: cql
    overrides:
      policy.normalization_mapping: {STATE: IDENTITY, ENV: IDENTITY, ACTION: MIN_MAX}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
