# Our side of the d3rlpy peer row (benchmarks/peer_d3rlpy.py): our CQL at `cql_cpu` exactly, without the
# `cpu` preset's BC warm start, which d3rlpy's CQL has no counterpart for, on the human data of the two
# tasks the study compares on. d3rlpy trains on the converted datasets these runs use (DIR/datasets/),
# with the same settings, steps and evaluation seeds:
#   OMP_NUM_THREADS=1 /tmp/bench-venv/bin/python benchmarks/peer_d3rlpy.py \
#     --dataset DIR/datasets/<Task>_human200_demoseed0__obs-<hash> --seed S --out <json>
name: peer_d3rlpy
title: "Peer row: our CQL at cql_cpu (no warm start) on human data, beside d3rlpy's"
preset: cql_cpu
seeds: [0, 1, 2]
steps: 20000
datasets:
  - task: [OpenDrawer-v0, LiftObject-v0]
    demonstrator: human
    num_demos: 200
methods:
  - {name: CQL, policy: cql}
evaluation: {every: 2000, episodes: 20, final_episodes: 100}
table: {rows: method, columns: task, metric: max_success}
