"""IQL and Cal-QL end to end, as the CQL family is tested: demos -> converter -> `lerobot-train` -> checkpoint
-> `lerobot-eval` on gym_grasp/OpenDrawer-v0 (real subprocesses), and the fast trainer on every IQL and
Cal-QL type (in process, a few steps). The Cal-QL runs must log the floor's `calql_floor_rate`: the
Monte-Carlo returns reached the loss through each trainer's own data path."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import draccus
import pytest
from helpers import CONVERTED_TELEOP_REPO as REPO
from helpers import run_cli

from lerobot_histcql.policies import CQL_FAMILY, IQL_FAMILY

BIN = Path(sys.executable).parent
NEW_TYPES = sorted(IQL_FAMILY + tuple(t for t in CQL_FAMILY if t.startswith("calql")))
TINY = ["--policy.actor_layer_dims=[16]", "--policy.critic_layer_dims=[16]"]
TINY_EXTRA = {"iql": ["--policy.value_layer_dims=[16]"], "calql": ["--policy.num_random_actions=3"]}
TINY_RNN = ["--policy.critic_rnn_hidden_dim=8", "--policy.critic_rnn_num_layers=1"]


def tiny(policy_type: str) -> list[str]:
    return [
        *TINY,
        *TINY_EXTRA[policy_type.split("_")[0]],
        *(TINY_RNN if policy_type.endswith("_rnn") else []),
    ]


def own_metric(policy_type: str) -> str:
    """A metric only this family's loss logs: IQL's expectile loss, Cal-QL's floor (with returns)."""
    return "value_loss" if policy_type.startswith("iql") else "calql_floor_rate"


def test_new_types_are_the_six_of_issue_32():
    assert NEW_TYPES == ["calql", "calql_ext", "calql_rnn", "iql", "iql_ext", "iql_rnn"]


@pytest.mark.slow
@pytest.mark.parametrize("policy_type", ["iql", "calql"])
def test_lerobot_train_then_lerobot_eval(policy_type, converted, tmp_path):
    out = tmp_path / "run"
    args = [
        str(BIN / "lerobot-train"),
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={converted}",
        f"--policy.type={policy_type}",
        "--policy.device=cpu",
        *tiny(policy_type),
        "--batch_size=8",
        "--steps=6",
        "--save_freq=6",
        "--log_freq=3",
        "--num_workers=0",
        f"--output_dir={out}",
    ]
    proc = run_cli(args, tmp_path)
    log = proc.stdout + proc.stderr
    assert f"{own_metric(policy_type)}:" in log and "td_loss:" in log
    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((pretrained / "config.json").read_text())
    assert config["type"] == policy_type

    ev_out = tmp_path / "eval"
    args = [
        str(BIN / "lerobot-eval"),
        f"--policy.path={pretrained}",
        "--policy.device=cpu",
        "--env.type=grasp",
        "--env.task=OpenDrawer-v0",
        "--env.episode_length=10",
        "--eval.n_episodes=1",
        "--eval.batch_size=1",
        "--eval.use_async_envs=false",
        f"--output_dir={ev_out}",
    ]
    run_cli(args, tmp_path)
    overall = json.loads((ev_out / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1 and 0.0 <= overall["pc_success"] <= 100.0


@pytest.mark.slow
@pytest.mark.parametrize("policy_type", NEW_TYPES)
def test_fast_trainer_trains_each_type(policy_type, converted, tmp_path):
    from lerobot_histcql.training.config import FastTrainConfig
    from lerobot_histcql.training.fast_train import FastTrainer

    out = tmp_path / "run"
    args = [
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={converted}",
        f"--policy.type={policy_type}",
        "--policy.device=cpu",
        *tiny(policy_type),
        "--batch_size=16",
        "--steps=4",
        "--log_freq=2",
        "--save_freq=4",
        f"--output_dir={out}",
    ]
    summary = FastTrainer(draccus.parse(FastTrainConfig, args=args)).run()
    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records] == [2, 4]
    for r in records:
        # The family's own loss term, and the critic diagnostics (Q(data) against the Monte-Carlo return).
        assert f"train/{own_metric(policy_type)}" in r and "diag/q_minus_mc" in r
    if policy_type.startswith("calql"):
        assert all(0.0 <= r["train/calql_floor_rate"] <= 1.0 for r in records)
    assert summary["final"]["step"] == 4
    assert (out / "checkpoints" / "last" / "pretrained_model" / "model.safetensors").is_file()
