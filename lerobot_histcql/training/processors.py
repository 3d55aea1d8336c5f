"""The policy's pre- and post-processors, built as `lerobot-train` builds them.

LeRobot keeps this set-up inline in `lerobot.scripts.lerobot_train.train` (no reusable function), so
`make_training_processors` calls the same building blocks (`make_pre_post_processors` with the same
overrides: fresh dataset statistics, or the checkpoint's on resume; the device, normalizer, rename and
relative-actions overrides when starting from a pretrained policy). `tests/test_train_processors.py`
runs `lerobot-train` and `lerobot-histcql-train` on the same data and compares the saved processors
file by file, so a LeRobot release that changes its set-up fails that test instead of drifting here.
"""

from __future__ import annotations

import torch
from lerobot.datasets.lerobot_dataset import LeRobotDatasetMetadata
from lerobot.policies import PreTrainedPolicy, make_pre_post_processors

from lerobot_histcql.training.config import FastTrainConfig


def processor_overrides(
    cfg: FastTrainConfig, policy: PreTrainedPolicy, dataset_meta: LeRobotDatasetMetadata, device: torch.device
) -> dict:
    """Keyword arguments of `make_pre_post_processors` for this run, as in `lerobot-train`."""
    policy_cfg = cfg.policy
    kwargs: dict = {}
    pretrained = policy_cfg.pretrained_path
    if not pretrained or not cfg.resume:
        kwargs["dataset_stats"] = dataset_meta.stats
    if pretrained is None:
        return kwargs
    pre = {
        "device_processor": {"device": device.type},
        "normalizer_processor": {
            "features": {**policy.config.input_features, **policy.config.output_features},
            "norm_map": policy.config.normalization_mapping,
        },
        "rename_observations_processor": {"rename_map": cfg.rename_map},
    }
    post = {
        "unnormalizer_processor": {
            "features": policy.config.output_features,
            "norm_map": policy.config.normalization_mapping,
        }
    }
    # On resume the checkpoint's statistics are authoritative (the policy may have adapted them).
    if not cfg.resume:
        pre["normalizer_processor"]["stats"] = dataset_meta.stats
        post["unnormalizer_processor"]["stats"] = dataset_meta.stats
    if getattr(policy_cfg, "use_relative_actions", False):
        pre["relative_actions_processor"] = {
            "enabled": True,
            "exclude_joints": getattr(policy_cfg, "relative_exclude_joints", []),
            "action_names": getattr(policy_cfg, "action_feature_names", None),
        }
        post["absolute_actions_processor"] = {"enabled": True}
    kwargs["preprocessor_overrides"] = pre
    kwargs["postprocessor_overrides"] = post
    return kwargs


def make_training_processors(
    cfg: FastTrainConfig, policy: PreTrainedPolicy, dataset_meta: LeRobotDatasetMetadata, device: torch.device
):
    """(preprocessor, postprocessor) of the policy being trained, as `lerobot-train` makes them."""
    return make_pre_post_processors(
        policy_cfg=cfg.policy,
        pretrained_path=cfg.policy.pretrained_path,
        pretrained_revision=getattr(cfg.policy, "pretrained_revision", None),
        **processor_overrides(cfg, policy, dataset_meta, device),
    )
