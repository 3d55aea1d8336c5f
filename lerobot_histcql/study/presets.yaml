# Training flags per preset and policy type (`common` applies to every type first). Values are
# passed to lerobot-histcql-train as `--KEY=VALUE`; lists become `[a,b]`. `cql_family` names a
# training preset of lerobot_histcql/presets/ whose settings the CQL family (cql, cql_ext, cql_rnn) uses.

cpu:
  doc: >-
    Runs that fit a 2-core machine: the CQL family at lerobot_histcql/presets/cql_cpu.yaml; BC with
    robomimic's (1024, 1024) MLP at batch 256, BC-RNN at batch 64 (the learning-sanity settings).
  cql_family: cql_cpu
  bc: {batch_size: 256}
  bc_rnn: {batch_size: 64}
