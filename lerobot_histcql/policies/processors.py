"""The policies' pre- and post-processing pipelines (LeRobot's standard steps plus one axis fix)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from lerobot.processor import (
    NormalizerProcessorStep,
    ObservationProcessorStep,
    ProcessorStepRegistry,
    TransitionKey,
)
from lerobot.utils.constants import ACTION
from torch import Tensor

from lerobot_histcql.policies.config import LOW_DIM_TYPES, HistcqlConfig


@dataclass
@ProcessorStepRegistry.register(name="histcql_restore_feature_dims")
class RestoreFeatureDimsStep(ObservationProcessorStep):
    """Give one-dimensional observation features their feature axis back.

    LeRobotDataset returns a feature of shape (1,) (e.g. `drawerOpening` alone as the environment state)
    as a scalar, so a batch holds [B] or a window [B, T] (shaped like its `<key>_is_pad` flags) instead of
    [B, 1] / [B, T, 1]; LeRobot's batch step would then mistake [B] for one unbatched frame. Env
    observations ([B, d]) are left alone, so a wrong size still fails the policy's shape check.
    """

    feature_dims: dict[str, int] = field(default_factory=dict)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        transition = getattr(self, "_current_transition", None) or {}
        extras = transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}
        for key, dim in self.feature_dims.items():
            x = observation.get(key)
            if dim != 1 or not isinstance(x, Tensor):
                continue
            pad = extras.get(f"{key}_is_pad")
            if x.dim() <= 1 or (isinstance(pad, Tensor) and tuple(x.shape) == tuple(pad.shape)):
                observation[key] = x.unsqueeze(-1)
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"feature_dims": dict(self.feature_dims)}

    def transform_features(self, features):
        return features


def policy_stats(
    config: HistcqlConfig, dataset_stats: dict[str, dict[str, Any]] | None
) -> dict[str, dict[str, Any]] | None:
    """The dataset's statistics with the action range replaced by the env's `action_bounds`."""
    if dataset_stats is None or config.action_bounds is None or ACTION not in dataset_stats:
        return dataset_stats
    low, high = config.action_bounds
    shape = (config.action_dim,)
    action = {
        **dataset_stats[ACTION],
        "min": torch.full(shape, float(low)),
        "max": torch.full(shape, float(high)),
    }
    return {**dataset_stats, ACTION: action}


def make_histcql_pre_post_processors(
    config: HistcqlConfig, dataset_stats: dict[str, dict[str, Tensor]] | None = None
):
    """LeRobot's standard policy pipelines plus the feature-axis fix for one-dimensional features:
    rename -> restore feature dims -> batch -> device -> normalise, and unnormalise -> cpu.

    With this package's `normalization_mapping` that is: observations by mean and std (+
    `normalization_std_eps`), actions from `action_bounds` to [-1, 1] on the way in, and back to the
    env's range on the way out.
    """
    from lerobot.processor import make_default_policy_processor_steps, make_policy_processor_pipelines

    stats = policy_stats(config, dataset_stats)
    s = make_default_policy_processor_steps(config, stats)
    normalize = NormalizerProcessorStep(
        features=s.normalize.features,
        norm_map=s.normalize.norm_map,
        stats=stats,
        eps=config.normalization_std_eps,
    )
    dims = {
        k: int(ft.shape[-1]) for k, ft in (config.input_features or {}).items() if ft.type in LOW_DIM_TYPES
    }
    return make_policy_processor_pipelines(
        input_steps=[
            s.rename_observations,
            RestoreFeatureDimsStep(dims),
            s.add_batch_dim,
            s.to_device,
            normalize,
        ],
        output_steps=[s.unnormalize, s.to_cpu],
    )
