"""The policies' pre- and post-processing pipelines (LeRobot's standard steps plus one axis fix)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry, TransitionKey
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


def make_histcql_pre_post_processors(
    config: HistcqlConfig, dataset_stats: dict[str, dict[str, Tensor]] | None = None
):
    """LeRobot's standard policy pipelines plus the feature-axis fix for one-dimensional features:
    rename -> restore feature dims -> batch -> device -> normalise, and unnormalise -> cpu.

    With this package's `normalization_mapping` that is: observations by mean/std, actions to [-1, 1]
    by min/max on the way in, and actions back to the dataset's range on the way out.
    """
    from lerobot.processor import make_default_policy_processor_steps, make_policy_processor_pipelines

    s = make_default_policy_processor_steps(config, dataset_stats)
    dims = {
        k: int(ft.shape[-1]) for k, ft in (config.input_features or {}).items() if ft.type in LOW_DIM_TYPES
    }
    return make_policy_processor_pipelines(
        input_steps=[
            s.rename_observations,
            RestoreFeatureDimsStep(dims),
            s.add_batch_dim,
            s.to_device,
            s.normalize,
        ],
        output_steps=[s.unnormalize, s.to_cpu],
    )
