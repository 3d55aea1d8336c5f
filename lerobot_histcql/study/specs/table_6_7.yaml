# Thesis section 6.2.3, Table 6.7 (Q3): CQL and its history-aware variants on machine-generated data.
name: table_6_7
title: "Table 6.7: CQL variants on machine-generated gym-grasp datasets"
thesis: table_6_7
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - task: [OpenDrawer-v0, OpenDoor-v0, PourCup-v0, LiftObject-v0]
    demonstrator: machine
    num_demos: 200
methods:
  - {name: CQL, policy: cql}
  - {name: CQL-EXT, policy: cql_ext, overrides: {policy.sequence_length: 2}}
  - {name: CQL-RNN, policy: cql_rnn, overrides: {policy.sequence_length: 2}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
