# Issue 31: Table 6.8's methods on generated robosuite demos instead of robomimic's PH files: 200
# demos per task from the human proxy (`lerobot-histcql-robomimic-demos TASK --demonstrator human`,
# calibrated to PH's mean lengths, benchmarks/results/robomimic_demo_lengths.md) and from the machine
# expert (the robomimic analogue of Table 6.7). CQL, CQL-EXT and CQL-RNN as in table_6_8.yaml (sequence
# length 4, Tables A.4 / A.5), BC-RNN as robomimic's reference, at the study's `cpu` preset (20,000
# updates, the CQL family with its 2,000-update BC warm start), 3 seeds; every run evaluates in robosuite
# rebuilt from the converted file's env_args, 20 rollouts every 2,000 updates.
#   lerobot-histcql-study run table_6_8_generated --out DIR --jobs 2 && lerobot-histcql-study report DIR
# The human half alone: --set 'datasets=[{source: robomimic, task: [Lift, Can, Square], num_demos: 200,
#   demo_seed: 0, demonstrator: human, demo_args: {demonstrator: human}}]'.
name: table_6_8_generated
title: "Table 6.8's methods on generated robosuite demos: human proxy and machine expert"
thesis: table_6_8
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {source: robomimic, task: [Lift, Can, Square], num_demos: 200, demo_seed: 0, demonstrator: human, demo_args: {demonstrator: human}}
  - {source: robomimic, task: [Lift, Can, Square], num_demos: 200, demo_seed: 0, demonstrator: machine}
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
table: {rows: method, columns: dataset, metric: max_success}
