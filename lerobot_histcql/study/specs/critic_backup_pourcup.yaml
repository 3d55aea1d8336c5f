# Why the PourCup critics diverge (Table 6.5 at the `cpu` preset): their Q(data) falls to -500..-650
# (the reward's floor is -100) while they value the actor's sampled actions 17-24 below the data's, and
# the TD target backs up through one such sample at s'. Backing up at the policy's mean action instead
# (`policy.backup_action: mean`, d3rlpy's CQL default) removes the sampling noise from the target; if
# the gap is what drives the fall, Q(data) should stay near the data's Monte-Carlo return (-39). The
# sampled arm is Table 6.5's own CQL cell (the same runs, taken over by --reuse).
name: critic_backup_pourcup
title: "TD backup at a sampled or at the mean action: CQL on human PourCup"
preset: cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: PourCup-v0, demonstrator: human, num_demos: 200}
methods:
  - {name: CQL, policy: cql}
  - {name: CQL mean backup, policy: cql, overrides: {policy.backup_action: mean}}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
