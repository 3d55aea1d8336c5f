"""Small shared helpers for the policy / CQL / trainer tests: tiny configs and synthetic batches."""

from __future__ import annotations

import torch
from lerobot.configs import FeatureType, PolicyFeature

STATE_DIM, ENV_DIM, ACTION_DIM = 5, 3, 4

FEATURES = {
    "observation.state": PolicyFeature(FeatureType.STATE, (STATE_DIM,)),
    "observation.environment_state": PolicyFeature(FeatureType.ENV, (ENV_DIM,)),
}
OUTPUTS = {"action": PolicyFeature(FeatureType.ACTION, (ACTION_DIM,))}


def tiny_kwargs(policy_type: str) -> dict:
    """Small networks so that every test runs in well under a second on two cores."""
    if policy_type in ("cql", "cql_ext", "cql_rnn", "calql", "calql_ext", "calql_rnn"):
        kw = {"actor_layer_dims": (16, 16), "critic_layer_dims": (16, 16), "num_random_actions": 3}
        if policy_type.endswith("_rnn"):
            kw |= {"critic_rnn_hidden_dim": 8, "actor_rnn_hidden_dim": 8}
        return kw
    if policy_type in ("iql", "iql_ext", "iql_rnn"):
        kw = {"actor_layer_dims": (16, 16), "critic_layer_dims": (16, 16), "value_layer_dims": (16, 16)}
        if policy_type == "iql_rnn":
            kw |= {"critic_rnn_hidden_dim": 8, "actor_rnn_hidden_dim": 8}
        return kw
    if policy_type == "bc":
        return {"actor_layer_dims": (16, 16)}
    if policy_type == "bc_rnn":
        return {"rnn_hidden_dim": 8, "sequence_length": 4}
    raise KeyError(policy_type)


def make_config(policy_type: str, **overrides):
    from lerobot.configs import PreTrainedConfig

    import lerobot_histcql.policies  # noqa: F401  (registers the configs)

    cls = PreTrainedConfig.get_choice_class(policy_type)
    kwargs = {"device": "cpu", "input_features": dict(FEATURES), "output_features": dict(OUTPUTS)}
    kwargs |= tiny_kwargs(policy_type) | overrides
    return cls(**kwargs)


def make_policy(policy_type: str, **overrides):
    from lerobot.policies.factory import get_policy_class

    cfg = make_config(policy_type, **overrides)
    return get_policy_class(policy_type)(cfg)


def window_batch(cfg, batch_size: int = 8, seed: int = 0) -> dict[str, torch.Tensor]:
    """A random batch shaped like LeRobot's windows for `cfg`'s delta indices (no padding)."""
    g = torch.Generator().manual_seed(seed)
    obs_t = len(cfg.observation_delta_indices) if cfg.observation_delta_indices is not None else None
    act_t = len(cfg.action_delta_indices) if cfg.action_delta_indices is not None else None
    rew_t = len(cfg.reward_delta_indices) if cfg.reward_delta_indices is not None else None

    def shaped(t, d):
        return (batch_size, t, d) if t is not None else (batch_size, d)

    batch = {
        "observation.state": torch.randn(*shaped(obs_t, STATE_DIM), generator=g),
        "observation.environment_state": torch.randn(*shaped(obs_t, ENV_DIM), generator=g),
        "action": torch.rand(*shaped(act_t, ACTION_DIM), generator=g) * 2 - 1,
        "next.reward": -(
            torch.rand(*((batch_size, rew_t) if rew_t else (batch_size,)), generator=g) < 0.5
        ).float(),
        "next.done": torch.zeros(batch_size, dtype=torch.bool),
        "next.truncated": torch.zeros(batch_size, dtype=torch.bool),
    }
    for key, t in (
        ("observation.state", obs_t),
        ("observation.environment_state", obs_t),
        ("action", act_t),
        ("next.reward", rew_t),
    ):
        if t is not None:
            batch[f"{key}_is_pad"] = torch.zeros(batch_size, t, dtype=torch.bool)
    return batch


STATE_NAMES = [f"hand.{i}" for i in range(STATE_DIM)]
ENV_NAMES = ["handlePos.x", "handlePos.y", "drawerOpening.0"]


def make_synthetic_dataset(
    root,
    lengths=(9, 6, 7),
    seed: int = 0,
    repo_id: str = "test/synthetic",
    rewards: bool = True,
    image: bool = False,
    corrupt: dict[tuple[int, int], dict[str, float]] | None = None,
):
    """A tiny LeRobotDataset v3 written by LeRobot's own writer: named state/env/action features, sparse
    rewards, done and truncated.

    Observations follow a smooth random walk; every episode but the last ends with done and reward 0,
    the last one is truncated (`next.truncated` on its last frame). `rewards=False` leaves out reward,
    done and truncated (as most datasets on the Hub); `image=True` adds a small camera image.
    """
    import numpy as np
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        "observation.state": {"dtype": "float32", "shape": (STATE_DIM,), "names": STATE_NAMES},
        "observation.environment_state": {"dtype": "float32", "shape": (ENV_DIM,), "names": ENV_NAMES},
        "action": {"dtype": "float32", "shape": (ACTION_DIM,), "names": [f"a{i}" for i in range(ACTION_DIM)]},
        "next.reward": {"dtype": "float32", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
        "next.truncated": {"dtype": "bool", "shape": (1,), "names": None},
    }
    if not rewards:
        features = {k: v for k, v in features.items() if not k.startswith("next.")}
    if image:
        features["observation.images.cam"] = {
            "dtype": "image",
            "shape": (8, 8, 3),
            "names": ["height", "width", "channels"],
        }
    ds = LeRobotDataset.create(repo_id, fps=10, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(seed)
    for e, length in enumerate(lengths):
        state = np.cumsum(rng.normal(scale=0.3, size=(length, STATE_DIM)), axis=0).astype(np.float32)
        env = np.cumsum(rng.normal(scale=0.3, size=(length, ENV_DIM)), axis=0).astype(np.float32)
        last_ep = e == len(lengths) - 1
        for t in range(length):
            end = t == length - 1
            frame = {
                "observation.state": state[t],
                "observation.environment_state": env[t],
                "action": rng.uniform(-0.8, 0.8, size=ACTION_DIM).astype(np.float32),
                "next.reward": np.array([0.0 if end and not last_ep else -1.0], dtype=np.float32),
                "next.done": np.array([end and not last_ep]),
                "next.truncated": np.array([end and last_ep]),
                "observation.images.cam": rng.integers(0, 255, size=(8, 8, 3), dtype=np.uint8),
                "task": "synthetic",
            }
            for key, value in (corrupt or {}).get((e, t), {}).items():
                frame[key] = frame[key].copy()
                frame[key][0] = value
            ds.add_frame({k: v for k, v in frame.items() if k in features or k == "task"})
        ds.save_episode()
    ds.finalize()
    return LeRobotDataset(repo_id, root=root)
