"""The `grasp` LeRobot env config builds vector envs of every task through LeRobot's factory."""

from __future__ import annotations

import gym_grasp
import numpy as np
import pytest
import torch
from gym_grasp.obs_spec import dimension_names
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env
from lerobot.envs.utils import env_to_policy_features, preprocess_observation
from lerobot.utils.constants import OBS_ENV_STATE, OBS_STATE

import lerobot_histcql.envs.grasp  # noqa: F401  (registers `grasp`)


def test_registered_choice_and_features() -> None:
    cls = EnvConfig.get_choice_class("grasp")
    cfg = cls(task="OpenDrawer-v0")
    assert cfg.type == "grasp" and cfg.gym_id == "gym_grasp/OpenDrawer-v0"
    assert cfg.episode_length == gym_grasp.TASKS["OpenDrawer-v0"].horizon
    feats = env_to_policy_features(cfg)
    assert feats[OBS_STATE].shape == (12,)  # handPose 7 + handDofPos 5
    assert feats[OBS_ENV_STATE].shape == (1,)  # drawerOpening
    assert cfg.feature_names[OBS_STATE] == dimension_names("handPose") + dimension_names("handDofPos")
    custom = cls(task="OpenDrawer-v0", obs_types=["handlePos", "jointPos", "previousAction"])
    assert env_to_policy_features(custom)[OBS_STATE].shape == (28,)
    assert env_to_policy_features(custom)[OBS_ENV_STATE].shape == (3,)
    with pytest.raises(ValueError, match="no observation type"):
        cls(task="OpenDrawer-v0", obs_types=["cue"])
    with pytest.raises(ValueError, match="unknown gym-grasp task"):
        cls(task="Nope-v0")


@pytest.mark.parametrize("task", sorted(gym_grasp.TASKS))
def test_make_env_vector_steps(task: str) -> None:
    cfg = EnvConfig.get_choice_class("grasp")(task=task)
    envs = make_env(cfg, n_envs=2)
    vec = envs["grasp"][0]
    obs, info = vec.reset(seed=[0, 1])
    batch = preprocess_observation(obs)
    for key, ft in env_to_policy_features(cfg).items():
        if key in batch:
            assert tuple(batch[key].shape) == (2, *ft.shape)
    assert isinstance(batch[OBS_STATE], torch.Tensor)
    assert vec.call("_max_episode_steps")[0] == cfg.episode_length
    assert list(vec.call("task")) == [task, task]
    for _ in range(3):
        obs, reward, terminated, truncated, info = vec.step(np.zeros((2, 11), dtype=np.float32))
    assert reward.shape == (2,) and np.all(reward == -1.0)
    assert "is_success" in info and not info["is_success"].any()
    frames = vec.call("render")
    assert frames[0].shape == (256, 256, 3) and frames[0].std() > 10
    vec.close()
