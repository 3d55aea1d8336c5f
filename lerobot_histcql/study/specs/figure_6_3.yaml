# Thesis section 6.2.3, Figure 6.3: learning curves of every run on the human gym-grasp datasets. The
# runs are Table 6.5's (same settings, so in the same study folder they are trained once for both).
name: figure_6_3
title: "Figure 6.3: learning curves on human gym-grasp datasets"
thesis: figure_6_3
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - task: [OpenDrawer-v0, OpenDoor-v0, PourCup-v0, LiftObject-v0]
    demonstrator: human
    num_demos: 200
methods:
  - {name: CQL, policy: cql}
  - {name: CQL-EXT, policy: cql_ext, overrides: {policy.sequence_length: 2}}
  - {name: CQL-RNN, policy: cql_rnn, overrides: {policy.sequence_length: 2}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: runs, group: method, panel: task, smoothing: 0.0}
  - {kind: band, group: method, panel: task, smoothing: 0.6}
