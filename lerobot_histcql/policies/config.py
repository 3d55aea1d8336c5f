"""`HistcqlConfig`: the base of this package's policy configs (not a policy type itself).

Inputs: every low-dimensional `observation.*` feature (FeatureType STATE or ENV), concatenated in the
order of `config.input_features` (the dataset's feature order, e.g. `observation.state` then
`observation.environment_state`), after the pre-processor normalised each by its mean and its std plus
`normalization_std_eps`. Other inputs (images) are dropped with one logged line. Actions are mapped from
the env's bounds `action_bounds` to [-1, 1] (the tanh actor's range) and back by the post-processor.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import torch
from lerobot.configs import FeatureType, NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamConfig, OptimizerConfig

from lerobot_histcql.feature_names import (
    FEATURE_NAMES_KEY,
    FeatureMismatchError,
    check_feature_names,
    names_list,
)

LOW_DIM_TYPES = (FeatureType.STATE, FeatureType.ENV)


class ConfigValueError(ValueError):
    """A config value out of its range; the message names the flag, its range and the value."""


def _value_problem(name: str, value: float) -> str | None:
    """What is wrong with the value of field `name`, by what the name says it is; None when nothing."""
    if name == "lr" or name.endswith("_lr"):
        return None if math.isfinite(value) and value >= 0 else "must be a learning rate >= 0"
    if name == "tau" or name.endswith("_tau"):
        return None if 0 < value <= 1 else "must be a rate in (0, 1]"
    if name == "sequence_length":
        return None if value >= 1 else "must be >= 1"
    if name == "discount":
        return None if 0 <= value <= 1 else "must be in [0, 1]"
    return None


class DatasetFeatureError(ValueError):
    """The dataset lacks a feature the policy type cannot train without (the message says what to do)."""


@OptimizerConfig.register_subclass("fused_adam")
@dataclass
class FusedAdamConfig(AdamConfig):
    """LeRobot's `adam` with PyTorch's fused kernel: one pass over each parameter instead of about ten
    elementwise ops per tensor, the same update up to float rounding. At the study's `cpu` preset on one
    CPU thread a whole CQL-family update ran 1.08-1.13x faster (`benchmarks/bench_cpu_preset.py`)."""

    def build(self, params) -> torch.optim.Optimizer:
        kwargs = asdict(self)
        kwargs.pop("grad_clip_norm")
        return torch.optim.Adam(params, fused=True, **kwargs)


@dataclass
class HistcqlConfig(PreTrainedConfig):
    """Base of this package's policy configs.

    Args:
        push_to_hub: False, so offline training needs no Hub flags (LeRobot's base default is True).
        normalization_mapping: observations by mean/std (the thesis' largest single gain), actions to
            [-1, 1] by min/max over `action_bounds`.
        normalization_std_eps: added to every observation dimension's std before dividing. robomimic's
            1e-3, not LeRobot's 1e-8: a dimension that is (nearly) constant in the data (a drawer that
            never moves, a cue that is zero after its first steps) must not turn a small deviation at
            rollout into a huge input.
        action_bounds: (low, high) of the env's action space, mapped to [-1, 1]; the uniform proposal
            actions of CQL's log-sum-exp and the tanh actor's range then cover the env's actions, as in
            robomimic. gym-grasp and robosuite actions are stored in [-1, 1]. None: the dataset's own
            per-dimension min/max instead (the range the demonstrations happened to use).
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
    normalization_std_eps: float = 1e-3
    action_bounds: tuple[float, float] | None = (-1.0, 1.0)
    input_feature_names: dict[str, list[str]] = field(default_factory=dict)
    grad_clip_norm: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        self.check_values()
        if self.action_bounds is not None and not self.action_bounds[0] < self.action_bounds[1]:
            raise ValueError(f"action_bounds must be (low, high) with low < high, got {self.action_bounds}")
        if self.normalization_std_eps < 0:
            raise ValueError(f"normalization_std_eps must be >= 0, got {self.normalization_std_eps}")

    def check_values(self) -> None:
        """Learning rates >= 0, target rates in (0, 1], sequence lengths >= 1, a discount in [0, 1], by
        field name for every policy type. The config parser hides the reason of an error raised while it
        builds the config, so the line is also logged before `ConfigValueError` is raised."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            problem = _value_problem(f.name, float(value))
            if problem:
                message = f"{self.type}: --policy.{f.name} {problem}, got {value}"
                logging.error(message)
                raise ConfigValueError(message)

    # ---- LeRobot hooks -------------------------------------------------------------------------------

    def set_dataset_feature_metadata(self, features: dict[str, dict]) -> None:
        """Called by LeRobot's `make_policy` with the dataset's features: check that the dataset has what
        this policy type needs, and keep the dimension names."""
        missing = {key: why for key, why in self.required_dataset_features().items() if key not in features}
        if missing:
            raise DatasetFeatureError(
                f"{self.type} cannot train on this dataset: it has no "
                + "; no ".join(f"'{key}' ({why})" for key, why in missing.items())
                + f". The dataset has: {', '.join(features)}."
            )
        self.input_feature_names = {
            key: names_list(features[key].get("names"), int(ft.shape[-1]))
            for key, ft in (self.input_features or {}).items()
            if key in features and ft.type in LOW_DIM_TYPES
        }

    def required_dataset_features(self) -> dict[str, str]:
        """Dataset features this policy type cannot train without, each with what to do about it."""
        return {}

    def validate_features(self) -> None:
        unused = [k for k, ft in (self.input_features or {}).items() if ft.type not in LOW_DIM_TYPES]
        if unused:
            self.input_features = {k: ft for k, ft in self.input_features.items() if k not in unused}
            logging.info(
                f"{self.type} reads the low-dimensional inputs {self.observation_keys} and ignores {unused}"
            )
        if not self.observation_keys:
            raise ValueError(f"{self.type} needs at least one low-dimensional `observation.*` input feature.")
        if self.action_feature is None:
            raise ValueError(f"{self.type} needs an `action` output feature.")

    def get_optimizer_preset(self) -> FusedAdamConfig:
        # Learning rates live in the parameter groups of `get_optim_params`; this lr is only a default.
        return FusedAdamConfig(lr=self.preset_lr, weight_decay=0.0, grad_clip_norm=self.grad_clip_norm)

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

    # ---- rollout checks ------------------------------------------------------------------------------

    def check_environment(self, env_feature_names: dict[str, list[str]]) -> None:
        """Fail clearly if an env's observation composition differs from the training data's."""
        if self.input_feature_names:
            check_feature_names(self.input_feature_names, env_feature_names)

    def check_observation_shapes(self, batch: dict[str, Any]) -> None:
        """Clear error when rollout observations do not match the features the policy was trained on.

        With the env's dimension names attached (`AttachFeatureNamesStep`) the names are compared too.
        """
        env_names = batch.get(FEATURE_NAMES_KEY)
        if isinstance(env_names, dict):
            self.check_environment(env_names)
        for key in self.observation_keys:
            if key not in batch:
                raise FeatureMismatchError(
                    f"the policy reads '{key}' but the observation has only {sorted(batch)}"
                )
            want = int(self.input_features[key].shape[-1])
            got = int(batch[key].shape[-1])
            if got != want:
                names = self.input_feature_names.get(key) or []
                first = min(want, got)
                where = f"#{first}" + (
                    f" '{names[first]}'" if first < len(names) else " (one past the trained ones)"
                )
                shown = ", ".join(names[:6]) + (", ..." if len(names) > 6 else "")
                raise FeatureMismatchError(
                    f"'{key}' has {got} dimensions at rollout but the policy was trained on {want} "
                    f"({shown}); the first missing or extra dimension is {where}"
                )
