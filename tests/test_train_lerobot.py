"""End to end through LeRobot's own CLI: demos -> converter -> `lerobot-train` (each type) -> checkpoint
-> load with processors -> `lerobot-eval` on gym_grasp/OpenDrawer-v0; `--resume=true` continues a run.
Real subprocesses, tiny settings. The demo file is the teleop-format fixture (its last demo is truncated,
so `next.truncated` goes through the whole chain)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from helpers import CONVERTED_TELEOP_REPO as REPO
from helpers import run_cli

BIN = Path(sys.executable).parent
TYPES = ["bc", "bc_rnn", "cql", "cql_ext", "cql_rnn"]
TINY = {
    "bc": ["--policy.actor_layer_dims=[16,16]", "--policy.head=gmm", "--policy.gmm_num_modes=2"],
    "bc_rnn": ["--policy.rnn_hidden_dim=8", "--policy.sequence_length=3"],
    "cql": ["--policy.actor_layer_dims=[16,16]", "--policy.critic_layer_dims=[16,16]"],
    "cql_ext": [
        "--policy.actor_layer_dims=[16]",
        "--policy.critic_layer_dims=[16]",
        "--policy.sequence_length=3",
    ],
    "cql_rnn": [
        "--policy.actor_layer_dims=[16]",
        "--policy.critic_layer_dims=[16]",
        "--policy.critic_rnn_hidden_dim=8",
        "--policy.critic_rnn_num_layers=1",
    ],
}


def _train(policy_type: str, root: Path, out: Path, steps: int, save_freq: int, extra=()) -> str:
    args = [
        str(BIN / "lerobot-train"),
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={root}",
        f"--policy.type={policy_type}",
        "--policy.device=cpu",
        *TINY[policy_type],
        "--batch_size=8",
        f"--steps={steps}",
        f"--save_freq={save_freq}",
        "--log_freq=4",
        "--num_workers=0",
        f"--output_dir={out}",
        *extra,
    ]
    proc = run_cli(args, out.parent)
    return proc.stdout + proc.stderr


def _load(pretrained: Path):
    from lerobot.configs import PreTrainedConfig
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors

    import lerobot_histcql.policies  # noqa: F401

    cfg = PreTrainedConfig.from_pretrained(pretrained)
    cfg.device = "cpu"
    policy = get_policy_class(cfg.type).from_pretrained(pretrained, config=cfg)
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(pretrained))
    return policy, pre, post


@pytest.mark.slow
@pytest.mark.parametrize("policy_type", TYPES)
def test_lerobot_train_each_type(policy_type, converted, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    out = tmp_path / "run"
    log = _train(policy_type, converted, out, steps=12, save_freq=6)
    # The policy's own metrics reach LeRobot's log.
    assert (
        ("td_loss:" in log and "cql_weight:" in log) if policy_type.startswith("cql") else "bc_loss:" in log
    )
    for step in ("000006", "000012"):
        assert (out / "checkpoints" / step / "pretrained_model" / "model.safetensors").is_file()
    policy, pre, post = _load(out / "checkpoints" / "last" / "pretrained_model")
    assert policy.config.type == policy_type and policy.config.push_to_hub is False
    assert policy.config.input_feature_names["observation.environment_state"] == ["drawerOpening.0"]
    frame = LeRobotDataset(REPO, root=converted)[0]
    obs = {k: v.unsqueeze(0) for k, v in frame.items() if k.startswith("observation.")}
    policy.reset()
    action = post(policy.select_action(pre(obs)))
    assert action.shape == (1, 11) and torch.isfinite(action).all()

    # lerobot-eval on the gym-grasp env, no extra flags: the plugin registers policy and env types.
    ev_out = tmp_path / "eval"
    args = [
        str(BIN / "lerobot-eval"),
        f"--policy.path={out / 'checkpoints' / 'last' / 'pretrained_model'}",
        "--policy.device=cpu",
        "--env.type=grasp",
        "--env.task=OpenDrawer-v0",
        "--env.episode_length=30",
        "--eval.n_episodes=2",
        "--eval.batch_size=2",
        "--eval.use_async_envs=false",
        f"--output_dir={ev_out}",
    ]
    run_cli(args, tmp_path)
    overall = json.loads((ev_out / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 2 and 0.0 <= overall["pc_success"] <= 100.0


@pytest.mark.slow
def test_lerobot_train_resume(converted, tmp_path):
    out = tmp_path / "run"
    _train("cql_rnn", converted, out, steps=8, save_freq=4)
    config = out / "checkpoints" / "000004" / "pretrained_model" / "train_config.json"
    args = [str(BIN / "lerobot-train"), f"--config_path={config}", "--resume=true", "--steps=12"]
    log = run_cli(args, tmp_path).stderr
    assert "Resuming" in log
    state = json.loads((out / "checkpoints" / "last" / "training_state" / "training_step.json").read_text())
    assert state["step"] == 12
    # The weights continued from step 4: the policy's own update counter went 4 -> 12 (a fresh start
    # would have counted 8).
    from safetensors.torch import load_file

    weights = load_file(out / "checkpoints" / "000012" / "pretrained_model" / "model.safetensors")
    assert int(weights["agent.num_updates"]) == 12
