# Thesis appendix A, Table A.3: CQL-RNN's architecture scanned on human OpenDoor.
name: appendix_a_3_cql_rnn
title: "Appendix A, Table A.3: CQL-RNN hyperparameter scan (human OpenDoor)"
thesis: table_a_3
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: CQL-RNN, policy: cql_rnn, overrides: {policy.sequence_length: 2}}
scan:
  mode: one_at_a_time
  parameters:
    sequence_length: {flag: policy.sequence_length, values: [4, 10, 30]}
    recurrent_actor: {flag: policy.recurrent_actor, values: [true]}
    critic_rnn_hidden_dim: {flag: policy.critic_rnn_hidden_dim, values: [256, 512]}
    critic_rnn_num_layers: {flag: policy.critic_rnn_num_layers, values: [2, 3]}
    shared_critic_rnn: {flag: policy.shared_critic_rnn, values: [false]}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: scan, columns: method, metric: max_success}
figures:
  - {kind: band, group: scan, panel: method, smoothing: 0.6}
