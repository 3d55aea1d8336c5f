"""Configuration of the `calql` policy type: Cal-QL (Nakamoto et al. 2023) on the current observation."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.cql.configuration_cql import CQLConfig

CALQL_DOC = """
    Cal-QL is CQL(H) with one change (`lerobot_histcql.cql_objective`, step 3'): in the log-sum-exp the
    values of the policy's actions at s are max(Q(s, a_pi), V_mu(s)), V_mu(s) the discounted Monte-Carlo
    return of the data from s (`lerobot_histcql.policies.calql.returns`, computed once per dataset with
    `discount` and the rewards of `reward_source`, looked up by each frame's `index`). The conservative
    penalty then cannot push the critics below a return the data itself earns, which is where CQL's
    actor hand-off after the BC warm start (`bc_start_steps`) met critics far below the Monte-Carlo
    return. The policy must be made with its dataset (`lerobot-train` and `lerobot-histcql-train` do);
    made without one (from an env's features, or loaded for evaluation) it has no returns and a forward
    pass applies no floor (with a warning).

    Defaults: every field is CQL's (the thesis' Table A.1), so that `calql` against `cql` isolates the
    calibration. The reference implementations' own choices, for comparison: CORL
    (`algorithms/finetune/cal_ql.py`, Adroit configs) a fixed CQL weight (`cql_lagrange: false`,
    `cql_alpha` 1 on door/pen/hammer-cloned, 5 on AntMaze; this package: `target_q_gap=-1`,
    `cql_weight`), 10 samples per proposal (`num_random_actions` 10, as here), critic / actor learning
    rates 3e-4 / 1e-4, target rate 5e-3, gamma 0.99; d3rlpy (`algos/qlearning/cal_ql.py`) the same
    learning rates, `conservative_weight` 5.0 with `alpha_threshold` 10.0 and 10 action samples. Both
    floor the samples at s and at s' with the return from s and leave the uniform samples alone.

    History variants are types of their own (`calql_ext`, `calql_rnn`), as `cql_ext` and `cql_rnn` are,
    rather than a `history: none|stack|recurrent` field: each config then holds only the fields its model
    uses (no RNN sizes on a memoryless policy), checkpoints and study specs name the model by its type,
    and each variant inherits its CQL twin's data windows, encoders and rollout history unchanged.
"""


@PreTrainedConfig.register_subclass("calql")
@dataclass
class CalQLConfig(CQLConfig):
    __doc__ = (
        "Cal-QL on the current observation: `CQLConfig`'s data window, networks and arguments.\n" + CALQL_DOC
    )
