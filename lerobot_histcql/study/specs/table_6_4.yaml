# Thesis section 6.2.1, Table 6.4: mean ± std demonstration length of the 200 demos per task and
# demonstrator. A data-only study: it records the demos (shared with every study in the same folder
# that uses them) and trains nothing.
name: table_6_4
title: "Table 6.4: average trajectory length of demonstrations for gym-grasp tasks"
thesis: table_6_4
steps: 1
datasets:
  - task: [OpenDrawer-v0, OpenDoor-v0, PourCup-v0, LiftObject-v0]
    demonstrator: [machine, human]
    num_demos: 200
table: {rows: demonstrator, columns: task, metric: demo_length}
