"""What every policy type of this package shares: the config base, input assembly and rollout history.

Inputs: every low-dimensional `observation.*` feature (FeatureType STATE or ENV), concatenated in the
order of `config.input_features` (the dataset's feature order, e.g. `observation.state` then
`observation.environment_state`), after the pre-processor normalised each by its mean and std. Actions
are mapped to [-1, 1] by MIN_MAX (the tanh actor's range) and back by the post-processor.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import torch
from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry, TransitionKey
from torch import Tensor

LOW_DIM_TYPES = (FeatureType.STATE, FeatureType.ENV)


class FeatureMismatchError(ValueError):
    """The observations offered to a policy are composed differently from the ones it was trained on."""


def _names_list(names: Any, size: int) -> list[str]:
    """Per-dimension names from a dataset feature's `names` (a list, or a dict holding one list)."""
    if isinstance(names, dict) and len(names) == 1:
        names = next(iter(names.values()))
    if isinstance(names, (list, tuple)) and len(names) == size and all(isinstance(n, str) for n in names):
        return list(names)
    return [str(i) for i in range(size)]


def check_feature_names(expected: dict[str, list[str]], actual: dict[str, list[str]]) -> None:
    """Raise `FeatureMismatchError` naming the first dimension where `actual` differs from `expected`.

    Both map a feature key (e.g. `observation.environment_state`) to its per-dimension names.
    """
    for key, want in expected.items():
        if key not in actual:
            raise FeatureMismatchError(f"the policy reads '{key}' but the environment does not provide it")
        got = actual[key]
        for i in range(max(len(want), len(got))):
            w = want[i] if i < len(want) else "<nothing>"
            g = got[i] if i < len(got) else "<nothing>"
            if w != g:
                raise FeatureMismatchError(
                    f"'{key}' dimension {i} differs: the policy was trained on '{w}' but the environment "
                    f"provides '{g}' (trained on {len(want)} dimensions, offered {len(got)})"
                )


@dataclass
class HistcqlConfig(PreTrainedConfig):
    """Base of this package's policy configs (not a policy type itself).

    Args:
        push_to_hub: False, so offline training needs no Hub flags (LeRobot's base default is True).
        normalization_mapping: observations by mean/std (the thesis' largest single gain), actions to
            [-1, 1] by min/max.
        input_feature_names: per-dimension names of each input feature, copied from the dataset when the
            policy is made; used to reject an env whose observation composition differs.
        grad_clip_norm: gradient clipping for `lerobot-train` (0: none, as in the thesis).
    """

    push_to_hub: bool = False
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "STATE": NormalizationMode.MEAN_STD,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MIN_MAX,
        }
    )
    input_feature_names: dict[str, list[str]] = field(default_factory=dict)
    grad_clip_norm: float = 0.0

    # ---- LeRobot hooks -------------------------------------------------------------------------------

    def set_dataset_feature_metadata(self, features: dict[str, dict]) -> None:
        """Called by LeRobot's `make_policy` with the dataset's features: keep the dimension names."""
        self.input_feature_names = {
            key: _names_list(features[key].get("names"), int(ft.shape[-1]))
            for key, ft in (self.input_features or {}).items()
            if key in features and ft.type in LOW_DIM_TYPES
        }

    def validate_features(self) -> None:
        if self.image_features:
            raise ValueError(
                f"{self.type} reads low-dimensional observations only; got images {list(self.image_features)}"
            )
        if not self.observation_keys:
            raise ValueError(f"{self.type} needs at least one low-dimensional `observation.*` input feature.")
        if self.action_feature is None:
            raise ValueError(f"{self.type} needs an `action` output feature.")

    def get_optimizer_preset(self) -> AdamConfig:
        # Learning rates live in the parameter groups of `get_optim_params`; this lr is only a default.
        return AdamConfig(lr=self.preset_lr, weight_decay=0.0, grad_clip_norm=self.grad_clip_norm)

    def get_scheduler_preset(self) -> None:
        return None

    @property
    def preset_lr(self) -> float:
        return 1e-4

    # Windows default to the current frame only; the history-aware types override what they read.
    @property
    def observation_delta_indices(self) -> list[int] | None:
        return None

    @property
    def action_delta_indices(self) -> list[int] | None:
        return None

    @property
    def reward_delta_indices(self) -> list[int] | None:
        return None

    # ---- shapes --------------------------------------------------------------------------------------

    @property
    def observation_keys(self) -> list[str]:
        """Low-dimensional observation features, in the order they are concatenated."""
        return [k for k, ft in (self.input_features or {}).items() if ft.type in LOW_DIM_TYPES]

    @property
    def observation_dim(self) -> int:
        return sum(int(self.input_features[k].shape[-1]) for k in self.observation_keys)

    @property
    def action_dim(self) -> int:
        return int(self.action_feature.shape[-1])

    def check_environment(self, env_feature_names: dict[str, list[str]]) -> None:
        """Fail clearly if an env's observation composition differs from the training data's."""
        if self.input_feature_names:
            check_feature_names(self.input_feature_names, env_feature_names)


def concat_observations(batch: dict[str, Tensor], keys: list[str]) -> Tensor:
    """The policy's observation vector: the features in `keys` concatenated on the last dimension."""
    return torch.cat([batch[k] for k in keys], dim=-1)


# Observation entry an env's pre-processor may attach (see `AttachFeatureNamesStep`): the env's
# per-dimension names, which the policies compare with their training data's before acting.
FEATURE_NAMES_KEY = "observation.histcql_feature_names"


@dataclass
@ProcessorStepRegistry.register(name="histcql_attach_feature_names")
class AttachFeatureNamesStep(ObservationProcessorStep):
    """Env-side step: attach the env's per-dimension observation names to every observation.

    An env config returns it from `get_env_processors()` (e.g. with its `feature_names`); the policies of
    this package then refuse to act on an observation composed differently from their training data,
    naming the first differing dimension, even where the sizes happen to agree.
    """

    feature_names: dict[str, list[str]] = field(default_factory=dict)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        observation[FEATURE_NAMES_KEY] = self.feature_names
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"feature_names": {k: list(v) for k, v in self.feature_names.items()}}

    def transform_features(self, features):
        return features


def check_observation_shapes(config: HistcqlConfig, batch: dict[str, Any]) -> None:
    """Clear error when rollout observations do not match the features the policy was trained on.

    With the env's dimension names attached (`AttachFeatureNamesStep`) the names are compared too.
    """
    env_names = batch.get(FEATURE_NAMES_KEY)
    if isinstance(env_names, dict):
        config.check_environment(env_names)
    for key in config.observation_keys:
        if key not in batch:
            raise FeatureMismatchError(
                f"the policy reads '{key}' but the observation has only {sorted(batch)}"
            )
        want = int(config.input_features[key].shape[-1])
        got = int(batch[key].shape[-1])
        if got != want:
            names = config.input_feature_names.get(key) or []
            first = min(want, got)
            where = f"#{first}" + (
                f" '{names[first]}'" if first < len(names) else " (one past the trained ones)"
            )
            shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
            raise FeatureMismatchError(
                f"'{key}' has {got} dimensions at rollout but the policy was trained on {want} "
                f"({shown}); the first missing or extra dimension is {where}"
            )


class HistoryBuffer:
    """The last `length` per-step inputs of each env in a batch, for rollouts.

    At an episode start the window is filled with the first input, which is exactly what LeRobot's
    dataset does with the out-of-episode frames of a training window (clamped to the first frame).
    """

    def __init__(self, length: int) -> None:
        self.length = length
        self.window: Tensor | None = None

    def reset(self) -> None:
        self.window = None

    def push(self, x: Tensor) -> Tensor:
        """Append x [B, D]; return the window [B, length, D], oldest first."""
        if self.window is None or self.window.shape[0] != x.shape[0]:
            self.window = x.unsqueeze(1).expand(-1, self.length, -1).clone()
        else:
            self.window = torch.cat([self.window[:, 1:], x.unsqueeze(1)], dim=1)
        return self.window


def single_param_group(module: torch.nn.Module, lr: float, weight_decay: float) -> list[dict]:
    """`get_optim_params` of a policy trained by one loss (bc, bc_rnn): every parameter, one learning rate."""
    return [{"params": list(module.parameters()), "lr": lr, "weight_decay": weight_decay}]


def metrics(info: dict[str, Tensor], as_floats: bool) -> dict[str, Any]:
    """Policy outputs for logging: Python floats for `lerobot-train` (one host sync for all of them), or
    the device tensors as they are for the fast trainer, which syncs only when it logs."""
    if not as_floats or not info:
        return info
    values = torch.stack([v.detach().float().reshape(()) for v in info.values()]).tolist()
    return dict(zip(info.keys(), values, strict=True))


__all__ = [
    "FEATURE_NAMES_KEY",
    "AttachFeatureNamesStep",
    "FeatureMismatchError",
    "HistcqlConfig",
    "HistoryBuffer",
    "RestoreFeatureDimsStep",
    "check_feature_names",
    "check_observation_shapes",
    "concat_observations",
    "metrics",
]


def batch_scalar(batch: dict[str, Tensor], key: str, batch_size: int, like: Tensor) -> Tensor:
    """A per-sample scalar (reward, done, truncated, a pad flag) as float [B]; zeros if `key` is absent."""
    if key not in batch:
        return torch.zeros(batch_size, device=like.device, dtype=like.dtype)
    return batch[key].reshape(batch_size, -1)[:, 0].to(like.dtype)


def batch_window(batch: dict[str, Tensor], key: str, batch_size: int, length: int, like: Tensor) -> Tensor:
    """A windowed per-step scalar (rewards, pad flags) as float [B, T]; zeros if `key` is absent."""
    if key not in batch:
        return torch.zeros(batch_size, length, device=like.device, dtype=like.dtype)
    return batch[key].reshape(batch_size, length).to(like.dtype)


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
