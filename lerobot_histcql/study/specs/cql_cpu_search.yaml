# The CPU preset re-checked on the calibrated human OpenDoor demos (Table 6.4's demonstrator), the
# fidelity gate of the study: CQL must reach >= 0.8 maximum success over three seeds before other
# tables are worth running. At 10,000 updates `cql_cpu` reached only 0.62 ± 0.05 there (successes
# from step 8,000 on); on the pre-calibration demos it reached 1.00 within 20,000
# (benchmarks/results/cql_opendoor_probe.json). Candidates: the preset at 20,000 updates, a fixed and
# stronger CQL weight (the CQL paper's 5 for Adroit's human data), and a BC warm start of the actor;
# BC beside them at the same budget.
name: cql_cpu_search
title: "CPU preset search: CQL on human OpenDoor, 20,000 updates"
preset: cql_cpu                 # the CQL family's settings before the search; the study's `cpu` is the outcome
seeds: [0, 1, 2]
steps: 20000
datasets:
  - {task: OpenDoor-v0, demonstrator: human, num_demos: 200}
methods:
  # Screened on one or two seeds; the chosen candidate and BC on all three.
  - {name: CQL, policy: cql, seeds: [0, 1]}
  - {name: CQL weight 5, policy: cql, seeds: [0], overrides: {policy.target_q_gap: -1.0, policy.cql_weight: 5.0}}
  - {name: CQL BC start 2000, policy: cql, goal: ">= 0.8", overrides: {policy.bc_start_steps: 2000}}
  - {name: BC, policy: bc, preset: cpu}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
figures:
  - {kind: band, group: method, panel: task, smoothing: 0.6}
