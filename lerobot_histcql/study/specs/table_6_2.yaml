# Thesis section 6.1.1, Table 6.2: behaviour cloning on 200 human demonstrations per task, split
# 90% / 10% into training and validation episodes; the checkpoint with the lowest validation loss is
# tested on 100 episodes. The thesis trained 1000 epochs of 100 steps (100,000 steps) with 10
# validation steps per epoch; this CPU budget is 10,000 steps with a validation loss every 500.
name: table_6_2
title: "Table 6.2: behaviour cloning on human gym-grasp datasets (best checkpoint by validation loss)"
thesis: table_6_2
preset: cpu
seeds: [0, 1, 2]
steps: 10000
datasets:
  - task: [OpenDrawer-v0, OpenDoor-v0, PourCup-v0, LiftObject-v0]
    demonstrator: human
    num_demos: 200
methods:
  - {name: BC, policy: bc}
evaluation:
  every: 2000
  episodes: 20
  final_episodes: 100
  validation_split: 0.1
  validation_every: 500
table: {rows: method, columns: task, metric: best_success}
