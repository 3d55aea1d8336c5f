# Thesis section 6.2.3, Table 6.6 (Q1): standard CQL with one added observation type on human data.
# velocity: the arm's and hand's joint velocities (jointVel); previous actions: previousAction;
# finger contacts: fingertipContactForces; fingertip positions: fingertipPos.
name: table_6_6
title: "Table 6.6: additional observation types on human gym-grasp datasets (CQL)"
thesis: table_6_6
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {label: velocity, extra_obs_types: [jointVel], task: &tasks [OpenDrawer-v0, OpenDoor-v0, PourCup-v0, LiftObject-v0], demonstrator: human, num_demos: 200}
  - {label: previous actions, extra_obs_types: [previousAction], task: *tasks, demonstrator: human, num_demos: 200}
  - {label: "velocity, previous actions", extra_obs_types: [jointVel, previousAction], task: *tasks, demonstrator: human, num_demos: 200}
  - {label: finger contacts, extra_obs_types: [fingertipContactForces], task: *tasks, demonstrator: human, num_demos: 200}
  - {label: fingertip positions, extra_obs_types: [fingertipPos], task: *tasks, demonstrator: human, num_demos: 200}
methods:
  - {name: CQL, policy: cql}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: dataset, columns: task, metric: max_success}
