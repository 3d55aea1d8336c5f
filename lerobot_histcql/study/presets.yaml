# Study presets: per policy type, the `lerobot-histcql-train` flags a method starts from (`common`
# applies to every type first). Values are passed as `--KEY=VALUE`; lists become `[a,b]`.
# `cql_family` names a training preset of lerobot_histcql/presets/ (a `--config_path` file) whose
# settings the CQL family (cql, cql_ext, cql_rnn) uses; flags given to a CQL-family type here follow
# them. A study preset names training presets rather than repeating their values, so
# `--config_path=<that file>` alone trains what the study trains.

cpu:
  doc: >-
    Runs that fit a 2-core machine: the CQL family at lerobot_histcql/presets/cql_cpu_warm_start.yaml
    (cql_cpu.yaml with a 2,000-update BC warm start of the actor, chosen by the cql_cpu_search spec:
    without it CQL stays below 0.8 on human OpenDoor within 20,000 updates); BC with robomimic's
    (1024, 1024) MLP at batch 256, BC-RNN at batch 64 (the learning-sanity settings).
  cql_family: cql_cpu_warm_start
  bc: {batch_size: 256}
  bc_rnn: {batch_size: 64}
