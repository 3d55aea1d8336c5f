# Figure 6.2b's sequence length 2 trained again. Its runs are Table 6.5's CQL-EXT runs, made on an
# earlier machine whose recording of the human OpenDoor demos kept no digest; lengths 4, 10 and 30
# trained on recording 86bb6c7a. Run into a fresh folder without --reuse (the run ids are Table 6.5's),
# on a machine that records 86bb6c7a, and export to a store of its own.
name: figure_6_2b_seq2_recording
title: "Figure 6.2b, sequence length 2 on the recording lengths 4-30 trained on (human OpenDoor)"
thesis: figure_6_2b
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: sequence length 2, policy: cql_ext, overrides: {policy.sequence_length: 2}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
