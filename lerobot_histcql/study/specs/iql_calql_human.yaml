# Issue 32: does Cal-QL's floor (the CQL push-down on policy actions stops at the data's Monte-Carlo
# return) remove the collapse CQL shows after the BC warm start, and does stacked history help IQL and
# Cal-QL where it helped CQL (PourCup)? IQL, Cal-QL and CQL at the same budget on human OpenDoor,
# PourCup and LiftObject, each memoryless and with a stacked window of 2, with and without a 2,000-update
# BC warm start of the actor, 3 seeds. Every method starts from `cql_cpu` (no warm start; the CQL types
# take its settings from the preset) and sets the rest itself: Cal-QL repeats cql_cpu's settings (its
# flags are CQL's), IQL takes cql_cpu's networks, batch and actor learning rate, its critics' and
# value's rates at the critics' 3e-4 and its own defaults otherwise (expectile 0.7, temperature 3.0).
# The warm-start hand-off is read from each run's `diag/q_minus_mc` and success at the first
# evaluations after step 2,000.
name: iql_calql_human
title: "IQL, Cal-QL and CQL on human gym-grasp data: memoryless and stacked, with and without the BC warm start"
preset: cql_cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - task: [OpenDoor-v0, PourCup-v0, LiftObject-v0]
    demonstrator: human
    num_demos: 200
methods:
  - {name: CQL, policy: cql}
  - {name: CQL-EXT, policy: cql_ext, overrides: {policy.sequence_length: 2}}
  - {name: CQL + BC start, policy: cql, overrides: {policy.bc_start_steps: 2000}}
  - {name: CQL-EXT + BC start, policy: cql_ext, overrides: {policy.sequence_length: 2, policy.bc_start_steps: 2000}}
  - name: Cal-QL
    policy: calql
    overrides: &calql
      policy.actor_layer_dims: [1024, 1024]
      policy.critic_layer_dims: [128, 128]
      policy.actor_lr: 1.0e-4
      policy.critic_lr: 3.0e-4
      policy.cql_weight_lr: 3.0e-5
      policy.target_tau: 5.0e-3
      policy.num_action_samples: 1
      policy.target_q_gap: 5.0
      batch_size: 128
  - name: Cal-QL-EXT
    policy: calql_ext
    overrides: {<<: *calql, policy.sequence_length: 2}
  - name: Cal-QL + BC start
    policy: calql
    overrides: {<<: *calql, policy.bc_start_steps: 2000}
  - name: Cal-QL-EXT + BC start
    policy: calql_ext
    overrides: {<<: *calql, policy.sequence_length: 2, policy.bc_start_steps: 2000}
  - name: IQL
    policy: iql
    overrides: &iql
      policy.actor_layer_dims: [1024, 1024]
      policy.critic_layer_dims: [128, 128]
      policy.value_layer_dims: [128, 128]
      policy.actor_lr: 1.0e-4
      policy.critic_lr: 3.0e-4
      policy.value_lr: 3.0e-4
      policy.target_tau: 5.0e-3
      batch_size: 128
  - name: IQL-EXT
    policy: iql_ext
    overrides: {<<: *iql, policy.sequence_length: 2}
  - name: IQL + BC start
    policy: iql
    overrides: {<<: *iql, policy.bc_start_steps: 2000}
  - name: IQL-EXT + BC start
    policy: iql_ext
    overrides: {<<: *iql, policy.sequence_length: 2, policy.bc_start_steps: 2000}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
