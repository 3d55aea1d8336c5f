"""LeRobot's own contracts for a policy type, for every type this package registers.

LeRobot's generic policy tests (`tests/policies/test_policies.py` at lerobot v0.6.1) check its own
types; the checks below are theirs, made for ours: parametrized over `POLICY_TYPES`, which is read
from the registry, so a type added later is checked without touching this file.

- `test_get_policy_and_config_classes`: the factory finds the class by name, and `__init__`'s
  `config` annotation is a class the type's config is an instance of (not a postponed string).
- `test_policy` (there: on LeRobot's datasets and envs; here: a tiny config, a random batch and the
  gym-grasp env): `make_policy` gives a `PreTrainedPolicy`; `forward` and `select_action` leave their
  batch as it was; `reset`; the action steps the env.
- `test_act_backbone_lr` (there: ACT's two groups): LeRobot's optimizer factory builds the policy's own
  parameter groups with their learning rates.
- `test_policy_defaults`, `test_save_and_load_pretrained`, `test_save_pretrained_with_state_dict`
  (there: ACT only): the default config on LeRobot's dummy features (a camera, a 6-D state and
  action), saved and loaded back parameter for parameter, also from a pre-gathered state dict.
- `test_multikey_construction`: `robot_state_feature` / `action_feature` are the whole
  `observation.state` / `action` when finer sub-keys of the same type sit beside them.

Not carried over: `test_backward_compatibility` (outputs pinned to artifacts LeRobot recorded for its
own policies on its Hub datasets) and the ACT / VQ-BeT internals (`ACTTemporalEnsembler`, `VQBeTHead`).
"""

from __future__ import annotations

import inspect
from copy import deepcopy

import pytest
import torch
from histcql_helpers import tiny_kwargs
from huggingface_hub.constants import SAFETENSORS_SINGLE_FILE
from lerobot.configs.default import DatasetConfig
from lerobot.configs.train import TrainPipelineConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import close_envs, preprocess_observation
from lerobot.optim.factory import make_optimizer_and_scheduler
from lerobot.policies.factory import get_policy_class, make_policy, make_policy_config
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE
from lerobot.utils.feature_utils import dataset_to_policy_features

import lerobot_policy_histcql  # noqa: F401  (registers the policy types and the grasp env, as LeRobot's plugin loader does)
from lerobot_histcql.policies import POLICY_TYPES

# LeRobot's `dummy_dataset_metadata` features: one square camera, a 6-D state and a 6-D action.
JOINTS = ["shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex", "wrist_roll", "gripper"]
DUMMY_FEATURES = {
    f"{OBS_IMAGES}.laptop": {
        "dtype": "video",
        "shape": (84, 84, 3),
        "names": ["height", "width", "channels"],
    },
    ACTION: {"dtype": "float32", "shape": (6,), "names": JOINTS},
    OBS_STATE: {"dtype": "float32", "shape": (6,), "names": JOINTS},
}


def small(policy_type: str) -> dict:
    """Small networks for the types `tiny_kwargs` knows; the defaults for a type added since."""
    try:
        return tiny_kwargs(policy_type)
    except KeyError:
        return {}


def config_on_dummy_features(policy_type: str):
    """The default config, features set as LeRobot's generic tests set them."""
    cfg = make_policy_config(policy_type)
    features = dataset_to_policy_features(DUMMY_FEATURES)
    cfg.output_features = {key: ft for key, ft in features.items() if ft.type is FeatureType.ACTION}
    cfg.input_features = {key: ft for key, ft in features.items() if key not in cfg.output_features}
    return cfg


def random_training_batch(cfg, batch_size: int = 2) -> dict[str, torch.Tensor]:
    """A batch shaped like LeRobot's windows for `cfg` (its delta indices and features), no padding."""
    g = torch.Generator().manual_seed(0)
    obs_t, act_t, rew_t = (
        None if idx is None else len(idx)
        for idx in (cfg.observation_delta_indices, cfg.action_delta_indices, cfg.reward_delta_indices)
    )

    def window(steps: int | None, *shape: int) -> tuple[int, ...]:
        return (batch_size, *(() if steps is None else (steps,)), *shape)

    batch = {
        key: torch.randn(*window(obs_t, *ft.shape), generator=g) for key, ft in cfg.input_features.items()
    }
    batch[ACTION] = torch.rand(*window(act_t, *cfg.action_feature.shape), generator=g) * 2 - 1
    batch["next.reward"] = -torch.ones(*window(rew_t))
    batch["next.done"] = torch.zeros(batch_size, dtype=torch.bool)
    batch["next.truncated"] = torch.zeros(batch_size, dtype=torch.bool)
    for key, steps in [*((k, obs_t) for k in cfg.input_features), (ACTION, act_t), ("next.reward", rew_t)]:
        if steps is not None:
            batch[f"{key}_is_pad"] = torch.zeros(batch_size, steps, dtype=torch.bool)
    return batch


def assert_unchanged(batch: dict, before: dict, what: str) -> None:
    assert set(batch) == set(before), f"{what} keys are not the same after a forward pass."
    assert all(
        torch.equal(batch[k], before[k]) if isinstance(batch[k], torch.Tensor) else batch[k] == before[k]
        for k in batch
    ), f"{what} values are not the same after a forward pass."


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_get_policy_and_config_classes(policy_type: str):
    policy_cls = get_policy_class(policy_type)
    policy_cfg = make_policy_config(policy_type)
    assert policy_cls.name == policy_type
    assert issubclass(
        policy_cfg.__class__, inspect.signature(policy_cls.__init__).parameters["config"].annotation
    )
    assert policy_cls.config_class is policy_cfg.__class__


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_policy(policy_type: str):
    env_cfg = make_env_config("grasp", task="OpenDrawer-v0")
    cfg = make_policy_config(policy_type, device="cpu", push_to_hub=False, **small(policy_type))
    policy = make_policy(cfg, env_cfg=env_cfg)
    assert isinstance(policy, PreTrainedPolicy)

    batch = random_training_batch(policy.config)
    before = deepcopy(batch)
    policy.forward(batch)
    assert_unchanged(batch, before, "Batch")

    policy.reset()
    envs = make_env(env_cfg, n_envs=2)
    try:
        env = next(iter(next(iter(envs.values())).values()))
        observation, _ = env.reset(seed=0)
        observation = preprocess_observation(observation)
        before = deepcopy(observation)
        with torch.inference_mode():
            action = policy.select_action(observation).cpu().numpy()
        assert_unchanged(observation, before, "Observation batch")
        assert action.shape == (2, *env.single_action_space.shape)
        env.step(action)
    finally:
        close_envs(envs)


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_optimizer_factory_builds_the_policys_parameter_groups(policy_type: str, tmp_path):
    cfg = TrainPipelineConfig(
        dataset=DatasetConfig(repo_id="test/none"),
        policy=make_policy_config(policy_type, device="cpu", push_to_hub=False, **small(policy_type)),
        output_dir=tmp_path / "out",
    )
    cfg.validate()  # sets the optimizer from the policy's preset, as lerobot-train does
    env_cfg = make_env_config("grasp", task="OpenDrawer-v0")
    policy = make_policy(cfg.policy, env_cfg=env_cfg)
    optimizer, _ = make_optimizer_and_scheduler(cfg, policy)
    groups = policy.get_optim_params()
    assert len(optimizer.param_groups) == len(groups)
    for built, asked in zip(optimizer.param_groups, groups, strict=True):
        assert built["lr"] == asked["lr"]
        assert [id(p) for p in built["params"]] == [id(p) for p in asked["params"]]
    in_groups = [id(p) for group in optimizer.param_groups for p in group["params"]]
    assert sorted(in_groups) == sorted(id(p) for p in policy.parameters() if p.requires_grad)


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_policy_defaults(policy_type: str):
    get_policy_class(policy_type)(config_on_dummy_features(policy_type))


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_save_and_load_pretrained(tmp_path, policy_type: str):
    policy_cls = get_policy_class(policy_type)
    policy_cfg = config_on_dummy_features(policy_type)
    policy = policy_cls(policy_cfg)
    policy.to(policy_cfg.device)
    save_dir = tmp_path / f"test_save_and_load_pretrained_{policy_cls.__name__}"
    policy.save_pretrained(save_dir)
    loaded_policy = policy_cls.from_pretrained(save_dir, config=policy_cfg)
    torch.testing.assert_close(list(policy.parameters()), list(loaded_policy.parameters()), rtol=0, atol=0)


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
def test_save_pretrained_with_state_dict(tmp_path, policy_type: str):
    """LeRobot's FSDP checkpoint path: `save_pretrained` with a pre-gathered state dict."""
    policy_cls = get_policy_class(policy_type)
    policy_cfg = config_on_dummy_features(policy_type)
    policy = policy_cls(policy_cfg)
    policy.to(policy_cfg.device)
    save_dir = tmp_path / "fsdp_state_dict"
    policy.save_pretrained(save_dir, state_dict=policy.state_dict())
    assert (save_dir / SAFETENSORS_SINGLE_FILE).is_file()
    assert not (save_dir / f"{SAFETENSORS_SINGLE_FILE}.index.json").exists()
    loaded_policy = policy_cls.from_pretrained(save_dir, config=policy_cfg)
    torch.testing.assert_close(list(policy.parameters()), list(loaded_policy.parameters()), rtol=0, atol=0)


@pytest.mark.parametrize("policy_type", POLICY_TYPES)
@pytest.mark.parametrize("multikey", [True, False])
def test_multikey_construction(policy_type: str, multikey: bool):
    input_features = {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,))}
    output_features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,))}
    if multikey:  # the whole state and action beside the finer keys they are made of
        input_features = {
            f"{OBS_STATE}.subset1": PolicyFeature(type=FeatureType.STATE, shape=(5,)),
            f"{OBS_STATE}.subset2": PolicyFeature(type=FeatureType.STATE, shape=(5,)),
            OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(10,)),
        }
        output_features = {
            "action.first_three_motors": PolicyFeature(type=FeatureType.ACTION, shape=(3,)),
            "action.last_two_motors": PolicyFeature(type=FeatureType.ACTION, shape=(2,)),
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(5,)),
        }
    config = make_policy_config(policy_type, input_features=input_features, output_features=output_features)
    assert config.robot_state_feature == input_features[OBS_STATE]
    assert config.action_feature == output_features[ACTION]
