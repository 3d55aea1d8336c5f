"""Configuration of the `cql_ext` policy type: CQL on the last t observations stacked (thesis 5.2)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.data.history import history_indices
from lerobot_histcql.policies.cql.configuration_cql import CQLConfig


@PreTrainedConfig.register_subclass("cql_ext")
@dataclass
class CQLExtConfig(CQLConfig):
    """CQL-EXT: actor and critics read (o_{t-T+1}, ..., o_t) concatenated, oldest first.

    Data window: `observation_delta_indices = [-(T-1), ..., 0, 1]` (T + 1 frames); s is frames
    [-(T-1)..0] and s' the same window shifted by one, [-(T-2)..1]. One action and one reward per sample.
    At an episode start LeRobot clamps the missing frames to the first one; at rollout the first
    observation fills the window in the same way.

    Args:
        sequence_length: T, the number of stacked observations (thesis: 2 on gym-grasp, 4 on robomimic).
        All other arguments: see `CQLConfig` (Table A.2 kept Table A.1's network sizes).
    """

    sequence_length: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sequence_length < 1:
            raise ValueError(f"sequence_length must be >= 1, got {self.sequence_length}")

    @property
    def observation_delta_indices(self) -> list[int]:
        return history_indices(self.sequence_length)  # s: the first T frames, s': shifted by one
