# Table 6.5's CQL row on PourCup and LiftObject trained again, as the baseline of Table 6.6's cells
# there: Table 6.6 trains on this machine's recordings of the human demos, and for these two tasks
# they differ from the recordings Table 6.5's runs trained on (OpenDrawer's and OpenDoor's agree).
# Run into a fresh folder without --reuse (the run ids are Table 6.5's), beside Table 6.6's demos,
# and export to a store of its own.
name: table_6_5_cql_recording
title: "Table 6.5's CQL on the recordings Table 6.6 trained on (human PourCup, LiftObject)"
thesis: table_6_5
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: [PourCup-v0, LiftObject-v0], demonstrator: human, num_demos: 200}
methods:
  - {name: CQL, policy: cql}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
