# Thesis appendix A, Table A.1: hyperparameters of standard CQL scanned on human OpenDoor data, each
# varied alone around the preset (`scan.mode: grid` runs every combination instead), with BC beside
# it at the same budget. The thesis also scanned learning-rate decay and L2 regularization, which
# the policies do not expose; its gradient clipping is one norm for actor and critics here.
name: appendix_a_1_cql
title: "Appendix A, Table A.1: CQL hyperparameter scan (human OpenDoor)"
thesis: table_a_1
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: CQL, policy: cql}
  - {name: BC, policy: bc}
scan:
  mode: one_at_a_time
  parameters:
    actor_layer_dims: {flag: policy.actor_layer_dims, values: [[256, 256], [512, 512], [256, 512, 256]], methods: [CQL]}
    critic_layer_dims: {flag: policy.critic_layer_dims, values: [[256, 256], [512, 512], [256, 512, 256]], methods: [CQL]}
    num_action_samples: {flag: policy.num_action_samples, values: [1, 2, 4, 10, 30], methods: [CQL]}
    target_q_gap: {flag: policy.target_q_gap, values: [1, 5, 10], methods: [CQL]}
    actor_lr: {flag: policy.actor_lr, values: [1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2], methods: [CQL]}
    critic_lr: {flag: policy.critic_lr, values: [1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2], methods: [CQL]}
    target_tau: {flag: policy.target_tau, values: [5e-3, 5e-4], methods: [CQL]}
    grad_clip_norm: {flag: policy.grad_clip_norm, values: [0.0, 1.0], methods: [CQL]}
    normalization: {flag: policy.normalization_mapping, values: [{STATE: IDENTITY, ENV: IDENTITY, ACTION: MIN_MAX}], methods: [CQL]}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: scan, columns: method, metric: max_success}
figures:
  - {kind: band, group: scan, panel: method, smoothing: 0.6}
