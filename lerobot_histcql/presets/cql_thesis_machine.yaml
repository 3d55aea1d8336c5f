# CQL on machine-generated gym-grasp data as the thesis chose it (Table A.1 "mg"): the human-data
# setting with a (256, 256) actor. See cql_thesis_human.yaml for usage and the protocol.
policy:
  actor_layer_dims: [256, 256]
  critic_layer_dims: [256, 512, 256]
  actor_lr: 1.0e-4
  critic_lr: 3.0e-5
  target_tau: 5.0e-4
  num_action_samples: 1
  target_q_gap: 5.0
  normalization_std_eps: 1.0e-3
  action_bounds: [-1.0, 1.0]
batch_size: 1024
steps: 100000
env_eval_freq: 5000
eval:
  n_episodes: 20
