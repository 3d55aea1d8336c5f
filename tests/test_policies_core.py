"""The five policy types on a real (tiny) LeRobotDataset: windows, a training step, rollout history,
save / load with processors, and the dimension-name check."""

from __future__ import annotations

import copy
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest
import torch
from histcql_helpers import ENV_NAMES, STATE_NAMES, make_synthetic_dataset, tiny_kwargs
from lerobot.configs import PreTrainedConfig
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.optim import AdamConfig
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.processor import TransitionKey

import lerobot_histcql.policies  # noqa: F401
from lerobot_histcql.feature_names import FeatureMismatchError

TYPES = ["bc", "bc_rnn", "cql", "cql_ext", "cql_rnn"]
REPO = "test/synthetic"


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("ds") / "synthetic"
    make_synthetic_dataset(root, repo_id=REPO)
    return root


def _setup(policy_type, root, **overrides):
    """Policy, processors and a windowed dataset exactly as lerobot-train builds them."""
    meta = LeRobotDataset(REPO, root=root).meta
    cfg = PreTrainedConfig.get_choice_class(policy_type)(
        device="cpu", **(tiny_kwargs(policy_type) | overrides)
    )
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    windows = LeRobotDataset(REPO, root=root, delta_timestamps=resolve_delta_timestamps(cfg, meta))
    return policy, pre, post, windows


def _collate(ds, indices):
    return torch.utils.data.default_collate([ds[i] for i in indices])


def _frame(ds, i):
    """One raw frame as the env would hand it (observations only, batch of one)."""
    item = ds[i]
    return {k: v.unsqueeze(0) for k, v in item.items() if k.startswith("observation.") and "_is_pad" not in k}


def test_delta_indices_of_the_defaults():
    get = PreTrainedConfig.get_choice_class
    cql, ext, rnn = get("cql")(device="cpu"), get("cql_ext")(device="cpu"), get("cql_rnn")(device="cpu")
    assert (cql.observation_delta_indices, cql.action_delta_indices, cql.reward_delta_indices) == (
        [0, 1],
        None,
        None,
    )
    assert ext.observation_delta_indices == [-1, 0, 1] and ext.action_delta_indices is None
    assert get("cql_ext")(device="cpu", sequence_length=4).observation_delta_indices == [-3, -2, -1, 0, 1]
    assert rnn.observation_delta_indices == [-1, 0, 1]
    assert rnn.action_delta_indices == [-2, -1, 0] and rnn.reward_delta_indices == [-2, -1, 0]
    bc_rnn = get("bc_rnn")(device="cpu")
    assert bc_rnn.observation_delta_indices == list(range(10)) == bc_rnn.action_delta_indices
    assert get("bc")(device="cpu").observation_delta_indices is None
    for t in TYPES:
        assert get(t)(device="cpu").push_to_hub is False


@pytest.mark.parametrize("policy_type", ["bc", "cql_rnn"])
def test_optimizer_preset_is_fused_adam_taking_plain_adams_steps(policy_type, dataset_root):
    """Both trainers build the policy's preset: PyTorch's fused Adam, the same update as LeRobot's `adam`."""
    torch.manual_seed(0)
    policy, pre, _, windows = _setup(policy_type, dataset_root)
    preset = policy.config.get_optimizer_preset()
    assert preset.type == "fused_adam"
    plain_policy = copy.deepcopy(policy)
    initial = [p.detach().clone() for p in policy.parameters()]
    fused = preset.build(policy.get_optim_params())
    plain = AdamConfig(**asdict(preset)).build(plain_policy.get_optim_params())
    assert fused.defaults["fused"] and not plain.defaults["fused"]
    batch = pre(_collate(windows, range(0, windows.num_frames, 2)))
    for step in range(3):
        for p, opt in ((policy, fused), (plain_policy, plain)):
            torch.manual_seed(step)  # the same CQL action samples for both
            p.forward(batch)[0].backward()
            opt.step()
            opt.zero_grad()
    for (name, a), b in zip(policy.named_parameters(), plain_policy.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6, msg=name)
    assert any(not torch.equal(a, b) for a, b in zip(policy.parameters(), initial, strict=True))


@pytest.mark.parametrize("policy_type", TYPES)
def test_training_step_and_action(policy_type, dataset_root):
    torch.manual_seed(0)
    policy, pre, post, windows = _setup(policy_type, dataset_root)
    # The config keeps the dataset's per-dimension names of its inputs.
    assert policy.config.input_feature_names == {
        "observation.state": STATE_NAMES,
        "observation.environment_state": ENV_NAMES,
    }
    opt = torch.optim.Adam(policy.get_optim_params())
    batch = pre(_collate(windows, range(0, windows.num_frames, 2)))
    losses = []
    for _ in range(3):
        loss, info = policy.forward(batch)
        assert torch.isfinite(loss) and all(isinstance(v, float) for v in info.values())
        opt.zero_grad()
        loss.backward()
        opt.step()
        if hasattr(policy, "update"):
            policy.update()
        losses.append(loss.item())
    assert len(set(losses)) > 1  # the parameters moved

    policy.eval()
    policy.reset()
    raw = policy.select_action(pre(_frame(LeRobotDataset(REPO, root=dataset_root), 0)))
    action = post(raw)
    assert action.shape == (1, 4)
    # The policy acts in [-1, 1], which is the env's action range (`action_bounds`), not the dataset's.
    torch.testing.assert_close(action, raw.cpu())


DENORMAL_PROBE = """
import sys, torch
sys.path.insert(0, sys.argv[1])
from histcql_helpers import make_policy
make_policy("cql_ext", flush_denormal=sys.argv[2] == "true")
print((torch.tensor([1e-39]) * 1.0).item())  # 1e-39 is a denormal float32
"""


@pytest.mark.parametrize("flush", ["true", "false"])
def test_cql_policy_on_cpu_flushes_denormals_unless_told_not_to(flush):
    """The log-sum-exp's underflowing weights halved a trained CQL-EXT update's rate (`flush_denormal`)."""
    tests_dir = str(Path(__file__).parent)
    out = subprocess.run(
        [sys.executable, "-c", DENORMAL_PROBE, tests_dir, flush], capture_output=True, text=True, check=True
    )
    value = float(out.stdout.split()[-1])
    assert (value == 0.0) if flush == "true" else (value > 0.0)


def test_cql_rnn_step_inputs_zero_before_the_episode_start(dataset_root):
    policy, pre, _, windows = _setup("cql_rnn", dataset_root, sequence_length=2)
    b = policy._transitions(pre(_collate(windows, [0, 1, 2])))
    d = policy.config.observation_dim
    steps = b.critic_obs  # [B, T, D + A + 1] = (o_k, a_{k-1}, r_{k-1})
    # Frame 0: both window positions lie at or before the start -> previous action and reward are zero.
    assert torch.all(steps[0, :, d:] == 0)
    # Frame 2: position 0 is frame 1, whose previous action is frame 0's action.
    frame0_action = pre(_collate(LeRobotDataset(REPO, root=dataset_root), [0]))["action"][0]
    torch.testing.assert_close(steps[2, 0, d : d + 4], frame0_action)
    assert steps[2, 0, -1] == -1.0  # r_0 of the synthetic data


@pytest.mark.parametrize("policy_type", ["cql_ext", "cql_rnn"])
def test_rollout_history_equals_training_window(policy_type, dataset_root):
    """At an episode start the rollout window is exactly the dataset's padded training window."""
    torch.manual_seed(0)
    overrides = {"sequence_length": 3} | ({"recurrent_actor": True} if policy_type == "cql_rnn" else {})
    policy, pre, _, windows = _setup(policy_type, dataset_root, **overrides)
    policy.eval()
    plain = LeRobotDataset(REPO, root=dataset_root)
    d = policy.config.observation_dim
    policy.reset()
    prev_actions = []
    for k in range(4):  # the first 4 frames of episode 0, the first ones padded in the training window
        action = policy.select_action(pre(_frame(plain, k)))
        train = policy._transitions(pre(_collate(windows, [k])))
        rollout_window = policy._history.window
        torch.testing.assert_close(rollout_window[..., :d], train.actor_obs[..., :d])
        if policy_type == "cql_ext":
            torch.testing.assert_close(action, policy.agent.act(train.actor_obs))
        else:
            # The actor's previous-action channel: zeros before the start, then its own actions.
            expected = torch.stack([torch.zeros(4)] * 3 + prev_actions)[-3:]
            torch.testing.assert_close(rollout_window[0, :, d:], expected)
            if k == 0:
                torch.testing.assert_close(action, policy.agent.act(train.actor_obs))
        prev_actions.append(action[0])
    # reset() starts the next episode from a fresh window.
    policy.reset()
    policy.select_action(pre(_frame(plain, 9)))  # first frame of episode 1
    first = policy._history.window[0, :, :d]
    assert torch.all(first == first[:1])


def test_bc_rnn_rollout_matches_training_windows_and_resets(dataset_root):
    torch.manual_seed(0)
    policy, pre, _, windows = _setup("bc_rnn", dataset_root, sequence_length=4, rnn_horizon=4)
    policy.eval()
    plain = LeRobotDataset(REPO, root=dataset_root)

    def train_actions(start):
        batch = pre(_collate(windows, [start]))
        obs = torch.cat([batch[k] for k in policy.obs_keys], dim=-1)
        out, _ = policy.rnn.forward_sequence(obs)
        return policy.head.act(policy.trunk(out))[0]  # [T, A]

    policy.reset()
    rollout = torch.cat([policy.select_action(pre(_frame(plain, k))) for k in range(8)])
    # Steps 0-3 see the window starting at frame 0; the hidden state resets at step 4.
    torch.testing.assert_close(rollout[:4], train_actions(0))
    torch.testing.assert_close(rollout[4:8], train_actions(4))
    # With the state kept for the whole episode, step 4 differs from a fresh start.
    policy.config.rnn_horizon = 0
    policy.reset()
    kept = torch.cat([policy.select_action(pre(_frame(plain, k))) for k in range(5)])
    torch.testing.assert_close(kept[:4], rollout[:4])
    assert not torch.allclose(kept[4], rollout[4])


@pytest.mark.parametrize("policy_type", TYPES)
def test_save_and_load_with_processors(policy_type, dataset_root, tmp_path):
    torch.manual_seed(0)
    policy, pre, post, windows = _setup(policy_type, dataset_root)
    policy.eval()
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)

    cfg = PreTrainedConfig.from_pretrained(tmp_path)
    cfg.device = "cpu"
    loaded = get_policy_class(policy_type).from_pretrained(tmp_path, config=cfg)
    pre2, post2 = make_pre_post_processors(cfg, pretrained_path=str(tmp_path))
    assert loaded.config.input_feature_names == policy.config.input_feature_names
    assert loaded.config.push_to_hub is False
    for p, q in zip(policy.state_dict().values(), loaded.state_dict().values(), strict=True):
        torch.testing.assert_close(p, q)
    frame = _frame(LeRobotDataset(REPO, root=dataset_root), 3)
    policy.reset()
    loaded.reset()
    torch.testing.assert_close(
        post2(loaded.select_action(pre2(frame))), post(policy.select_action(pre(frame)))
    )


def test_env_composition_mismatch_names_the_first_differing_dimension(dataset_root):
    policy, pre, _, windows = _setup("cql", dataset_root)
    cfg = policy.config
    cfg.check_environment({"observation.state": STATE_NAMES, "observation.environment_state": ENV_NAMES})
    other = ["handlePos.x", "objectPos.y", "drawerOpening.0"]
    with pytest.raises(
        FeatureMismatchError, match=r"environment_state' dimension 1 .*'handlePos.y'.*'objectPos.y'"
    ):
        cfg.check_environment({"observation.state": STATE_NAMES, "observation.environment_state": other})
    with pytest.raises(FeatureMismatchError, match="dimension 2 .*'drawerOpening.0'.*'<nothing>'"):
        cfg.check_environment(
            {"observation.state": STATE_NAMES, "observation.environment_state": ENV_NAMES[:2]}
        )
    # At rollout, an observation with another size fails clearly instead of a matmul shape error.
    frame = pre(_frame(LeRobotDataset(REPO, root=dataset_root), 0))
    frame["observation.environment_state"] = frame["observation.environment_state"][:, :2]
    with pytest.raises(
        FeatureMismatchError, match="environment_state' has 2 dimensions .* trained on 3.*drawerOpening.0"
    ):
        policy.select_action(frame)


def test_one_dimensional_features_keep_their_axis():
    from lerobot.processor import create_transition

    from lerobot_histcql.policies.processors import RestoreFeatureDimsStep

    step = RestoreFeatureDimsStep({"observation.environment_state": 1, "observation.state": 5})

    def run(obs, extras=None):
        return step(create_transition(observation=obs, complementary_data=extras))[TransitionKey.OBSERVATION]

    out = run({"observation.environment_state": torch.zeros(8), "observation.state": torch.zeros(8, 5)})
    assert out["observation.environment_state"].shape == (8, 1) and out["observation.state"].shape == (8, 5)
    # A window [B, T] of the scalar feature, recognised by its padding flags.
    window = run(
        {"observation.environment_state": torch.zeros(8, 3)},
        {"observation.environment_state_is_pad": torch.zeros(8, 3, dtype=torch.bool)},
    )
    assert window["observation.environment_state"].shape == (8, 3, 1)
    # Env observations keep their shape: [B, 1], and a wrong [B, 3] that the policy must then reject.
    assert run({"observation.environment_state": torch.zeros(2, 1)})[
        "observation.environment_state"
    ].shape == (2, 1)
    assert run({"observation.environment_state": torch.zeros(2, 3)})[
        "observation.environment_state"
    ].shape == (2, 3)
    assert RestoreFeatureDimsStep(**step.get_config()).feature_dims == step.feature_dims


@pytest.mark.parametrize("policy_type", ["bc", "cql_ext"])
def test_env_attached_names_are_checked_at_rollout(policy_type, dataset_root):
    """Same sizes, other composition: the env's pre-processor attaches its names, the policy refuses."""
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_histcql.feature_names import AttachFeatureNamesStep

    policy, pre, post, _ = _setup(policy_type, dataset_root)
    frame = _frame(LeRobotDataset(REPO, root=dataset_root), 0)
    same = {"observation.state": STATE_NAMES, "observation.environment_state": ENV_NAMES}
    env_pre = PolicyProcessorPipeline(steps=[AttachFeatureNamesStep(same)])
    policy.reset()
    assert torch.isfinite(post(policy.select_action(pre(env_pre(dict(frame)))))).all()

    other = {
        "observation.state": STATE_NAMES,
        "observation.environment_state": ["handlePos.x", "objectPos.y", "z"],
    }
    env_pre = PolicyProcessorPipeline(steps=[AttachFeatureNamesStep(other)])
    policy.reset()
    with pytest.raises(
        FeatureMismatchError, match=r"environment_state' dimension 1 differs: .*'handlePos.y'.*'objectPos.y'"
    ):
        policy.select_action(pre(env_pre(dict(frame))))
