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
notes:
  - >-
    OpenDrawer, machine cannot reach the thesis' 11 steps: curling the hook (0.6 -> 1.4 rad at most
    0.111 rad per step) and pulling the drawer 20 cm (at most 2.8 cm per step) take about 15 steps
    at this env's action caps, and the pull cannot start before the hook closes.
  - >-
    LiftObject, machine: first grasps lift in 22-32 steps, but about half the objects, nudged by the
    descending hand, need a second grasp (54-183 steps); a limit of the scripted grasp on this hand,
    not a demonstrator setting.
  - >-
    The spreads differ more than the means: the thesis' machine demos vary far more in length
    (OpenDoor 73 ± 62, PourCup 35 ± 50) than a scripted expert does, and the human proxy has a
    longer tail of slow demos than the thesis' operators on OpenDoor and LiftObject.
