"""The `calql` policy: CQL(H) with the Cal-QL floor, as a LeRobot `PreTrainedPolicy`.

`CalQLPolicy` adds one thing to `CQLPolicy`: each training batch's frames carry their Monte-Carlo return
(`CQLBatch.mc_return`), looked up in a table computed once from the dataset the policy was made with.
`calql_ext` and `calql_rnn` put it in front of `CQLExtPolicy` and `CQLRNNPolicy`.
"""

# No `from __future__ import annotations`: LeRobot reads the class in `__init__`'s `config` annotation.

import logging
from typing import Any

from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from torch import Tensor

from lerobot_histcql.cql_objective import CQLBatch
from lerobot_histcql.policies.calql.configuration_calql import CalQLConfig
from lerobot_histcql.policies.calql.returns import lookup, returns_to_go
from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
from lerobot_histcql.policies.cql.modeling_cql import CQLPolicy


class CalQLPolicy(CQLPolicy):
    config_class = CalQLConfig
    name = "calql"

    # `config: CQLConfig`: the calql_ext / calql_rnn configs are CQL configs, not `CalQLConfig`s.
    def __init__(self, config: CQLConfig, dataset_stats: Any = None, dataset_meta: Any = None, **kwargs: Any):
        super().__init__(config, dataset_stats, dataset_meta, **kwargs)
        # Not saved with the weights (persistent=False): only training reads it, and it is the dataset's.
        returns = None
        if isinstance(dataset_meta, LeRobotDatasetMetadata):
            returns = returns_to_go(dataset_meta, config.discount, config.reward_source)
        self.register_buffer("mc_returns", returns, persistent=False)
        self._warned_no_returns = False

    def _transitions(self, batch: dict[str, Tensor]) -> CQLBatch:
        b = super()._transitions(batch)
        if self.mc_returns is not None:
            b.mc_return = lookup(self.mc_returns, batch)
        elif not self._warned_no_returns:
            logging.warning(
                f"{self.config.type} was made without a dataset, so it has no Monte-Carlo returns: this "
                "forward pass applies no Cal-QL floor (lerobot-train and lerobot-histcql-train make the "
                "policy with its dataset)"
            )
            self._warned_no_returns = True
        return b
