"""Configuration of the `iql_ext` policy type: IQL on the last T observations stacked (as `cql_ext`)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig
from lerobot_histcql.policies.iql.configuration_iql import IQLConfig


@PreTrainedConfig.register_subclass("iql_ext")
@dataclass
class IQLExtConfig(IQLConfig):
    """IQL whose actor, critics and value function read (o_{t-T+1}, ..., o_t) concatenated, oldest first.

    Data window: `cql_ext`'s, `[-(T-1), ..., 0, 1]`; s is the first T frames, s' the window shifted by one.

    Args:
        sequence_length: T, the number of stacked observations (2, as `cql_ext` on gym-grasp).
        All other arguments: see `IQLConfig`.
    """

    sequence_length: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sequence_length < 1:
            raise ValueError(f"sequence_length must be >= 1, got {self.sequence_length}")

    observation_delta_indices = CQLExtConfig.observation_delta_indices
