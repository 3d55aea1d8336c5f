# Thesis section 6.2.3, Table 6.8 (Q1, Q2): CQL and its history-aware variants on robomimic's
# proficient-human (PH) low-dim datasets, BC-RNN beside them; the maximum success over the periodic
# evaluations, mean ± std over three seeds, next to the thesis' numbers (its CQL and BC-RNN rows are
# those Mandlekar et al. report). The PH files are not downloaded by the harness: give each by path,
#
#   lerobot-histcql-study run table_6_8 --out DIR \
#     --dataset-file Lift=/data/robomimic/lift/ph/low_dim_v141.hdf5 \
#     --dataset-file Can=/data/robomimic/can/ph/low_dim_v141.hdf5 \
#     --dataset-file Square=/data/robomimic/square/ph/low_dim_v141.hdf5 \
#     --dataset-file Transport=/data/robomimic/transport/ph/low_dim_v141.hdf5 \
#     --dataset-file ToolHang=/data/robomimic/tool_hang/ph/low_dim_v141.hdf5
#
# A task left without its file stops the study before anything runs, naming the task and the flag
# (a table with silently missing columns would read as a result). For a subset of the tasks, narrow
# the datasets: --set 'datasets=[{source: robomimic, task: [Lift, Can], demonstrator: proficient-human}]'.
# Each file is converted once per study folder and known by its content (SHA-256). Every run evaluates
# in robosuite rebuilt from the file's env_args (`--env.type=robomimic --env.dataset_root=...`) at
# robomimic's rollout horizons (400 steps; 700 for Transport and ToolHang).
# Hyperparameters: CQL-EXT with sequence length 4 (thesis Table A.4), CQL-RNN as Table A.5 (sequence
# length 4, no recurrent actor, a shared (256, 256) critic LSTM). The thesis trained 1000 epochs of 100
# updates with 20 rollouts every 50 epochs (`--set steps=100000 --set evaluation.every=5000`); this CPU
# budget evaluates every 2,000 of 20,000 steps, as Table 6.5.
name: table_6_8
title: "Table 6.8: CQL variants on robomimic PH datasets"
thesis: table_6_8
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - source: robomimic
    task: [Lift, Can, Square, Transport, ToolHang]
    demonstrator: proficient-human
methods:
  - {name: CQL, policy: cql}
  - {name: CQL-EXT, policy: cql_ext, overrides: {policy.sequence_length: 4}}
  - name: CQL-RNN
    policy: cql_rnn
    overrides:
      policy.sequence_length: 4
      policy.recurrent_actor: false
      policy.critic_rnn_hidden_dim: 256
      policy.critic_rnn_num_layers: 2
      policy.shared_critic_rnn: true
  - {name: BC-RNN, policy: bc_rnn}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
