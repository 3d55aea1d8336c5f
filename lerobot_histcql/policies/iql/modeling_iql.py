"""The `iql` policy: IQL on the current observation, as a LeRobot `PreTrainedPolicy`.

The CQL family's data plumbing (`CQLPolicy`: transitions, encoders, TD masks, rollout) with another
learner: `_make_agent` builds `lerobot_histcql.iql_objective.IQLAgent`, which has `CQLAgent`'s interface
(`loss`, `param_groups`, `soft_update_targets`, `act`, `critic` / `critic_encoder` for `q_values` and the
critic diagnostics). `iql_ext` and `iql_rnn` put `IQLPolicy` in front of `CQLExtPolicy` / `CQLRNNPolicy`.
"""

# No `from __future__ import annotations`: LeRobot reads the class in `__init__`'s `config` annotation.

from typing import Any

from torch import nn

from lerobot_histcql.iql_objective import IQLAgent
from lerobot_histcql.policies.cql.modeling_cql import CQLPolicy
from lerobot_histcql.policies.iql.configuration_iql import IQLConfig


class IQLPolicy(CQLPolicy):
    config_class = IQLConfig
    name = "iql"

    def __init__(self, config: IQLConfig, dataset_stats: Any = None, dataset_meta: Any = None, **kwargs: Any):
        super().__init__(config, dataset_stats, dataset_meta, **kwargs)

    def _make_agent(self, actor_encoder: nn.Module, critic_encoder: nn.Module) -> nn.Module:
        return IQLAgent(self.config, actor_encoder, critic_encoder, self.config.action_dim)
