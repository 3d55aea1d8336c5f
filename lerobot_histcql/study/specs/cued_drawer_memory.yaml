# The memory check: on CuedDrawer a cue shown for the first 5 steps says which of two drawers to
# open, so only a policy that remembers it can succeed every time. Recurrent learners (bc_rnn with its
# hidden state kept over the episode, cql_rnn with a recurrent actor over 24 steps) should reach
# >= 0.9; the memoryless cql can only guess (<= 0.6). Settings from benchmarks/bench_learning.py; the
# CQL family without the `cpu` preset's BC warm start, which would take 2,000 of the 3,000 updates.
name: cued_drawer_memory
title: "Memory check: CuedDrawer (cue visible for 5 steps only), machine demos"
preset: cpu
seeds: [0, 1, 2]
steps: 3000
datasets:
  - {task: CuedDrawer-v0, demonstrator: machine, num_demos: 60}
methods:
  - name: BC-RNN
    policy: bc_rnn
    goal: ">= 0.9"
    overrides:
      policy.rnn_hidden_dim: 128
      policy.rnn_num_layers: 2
      policy.sequence_length: 24
      policy.rnn_horizon: 0
      policy.actor_layer_dims: []
      policy.lr: 1e-3
      batch_size: 64
  - name: CQL-RNN
    policy: cql_rnn
    preset: cql_cpu
    goal: ">= 0.9"
    overrides:
      policy.sequence_length: 24
      policy.recurrent_actor: true
      policy.critic_rnn_hidden_dim: 64
      policy.critic_rnn_num_layers: 1
      policy.actor_rnn_hidden_dim: 64
      policy.actor_rnn_num_layers: 1
      batch_size: 64
  - {name: CQL, policy: cql, preset: cql_cpu, goal: "<= 0.6", overrides: {batch_size: 64}}
evaluation: {every: 500, episodes: 50, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
