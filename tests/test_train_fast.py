"""`lerobot-histcql-train` end to end: machine demos -> converter -> fast trainer (validation split, env
evaluation on OpenDrawer, best checkpoint, log and learning curve) -> `lerobot-eval` on its checkpoint;
`--resume=true`; the in-process pieces (validation loss, no per-step metrics sync)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from helpers import cli_env, run_cli

BIN = Path(sys.executable).parent
REPO = "test/open_drawer_machine"


@pytest.fixture(scope="module")
def machine_dataset(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("fast")
    demos = work / "demos.hdf5"
    run_cli(
        [
            str(BIN / "lerobot-histcql-demos"),
            "--task",
            "OpenDrawer-v0",
            "--demonstrator",
            "machine",
            "--num-demos",
            "4",
            "--out",
            str(demos),
            "--no-progress",
        ],
        work,
    )
    root = work / "dataset"
    run_cli(
        [str(BIN / "lerobot-histcql-convert"), "teleop", str(demos), "--repo-id", REPO, "--root", str(root)],
        work,
    )
    return root


TINY_CQL_EXT = [
    "--policy.type=cql_ext",
    "--policy.actor_layer_dims=[32,32]",
    "--policy.critic_layer_dims=[32,32]",
]
ENV = [
    "--env.type=grasp",
    "--env.task=OpenDrawer-v0",
    "--eval.n_episodes=2",
    "--eval.batch_size=2",
    "--eval.use_async_envs=false",
]


def _fast(
    root: Path, out: Path, *extra: str, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    return run_cli(
        [
            str(BIN / "lerobot-histcql-train"),
            f"--dataset.repo_id={REPO}",
            f"--dataset.root={root}",
            "--policy.device=cpu",
            f"--output_dir={out}",
            *extra,
        ],
        out.parent,
        env=env,
    )


@pytest.mark.slow
def test_fast_trainer_end_to_end(machine_dataset, tmp_path):
    out = tmp_path / "run"
    _fast(
        machine_dataset,
        out,
        *TINY_CQL_EXT,
        *ENV,
        "--steps=40",
        "--log_freq=10",
        "--save_freq=20",
        "--env_eval_freq=20",
        "--dataset.eval_split=0.25",
        "--eval_steps=20",
    )
    # lerobot-train's checkpoint layout.
    for step in ("000020", "000040", "last", "best"):
        pm = out / "checkpoints" / step / "pretrained_model"
        for name in (
            "config.json",
            "model.safetensors",
            "train_config.json",
            "policy_preprocessor.json",
            "policy_postprocessor.json",
        ):
            assert (pm / name).is_file(), pm / name
        assert (out / "checkpoints" / step / "training_state" / "training_step.json").is_file()
    train_cfg = json.loads(
        (out / "checkpoints" / "last" / "pretrained_model" / "train_config.json").read_text()
    )
    assert train_cfg["batch_size"] == 256  # the fast trainer's default without --batch_size

    records = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in records if "train/loss" in r] == [10, 20, 30, 40]
    assert all(r["train/updates_per_s"] > 0 and "train/td_loss" in r for r in records if "train/loss" in r)
    val = [r for r in records if "val/loss" in r]
    evals = [r for r in records if "eval/success_rate" in r]
    assert [r["step"] for r in val] == [20, 40] and [r["step"] for r in evals] == [20, 40]
    # The maximum success rate is the running maximum of the evaluations.
    assert evals[-1]["eval/max_success_rate"] == max(r["eval/success_rate"] for r in evals)
    # Best by validation loss (there is a held-out split): the step of the lowest one.
    best = json.loads((out / "checkpoints" / "best" / "best.json").read_text())
    assert best["metric"] == "val/loss"
    assert best["value"] == min(r["val/loss"] for r in val)
    assert best["step"] == min(val, key=lambda r: r["val/loss"])["step"]
    assert (out / "learning_curve.png").stat().st_size > 10_000

    # lerobot-eval loads the fast trainer's checkpoint with no extra flags.
    ev_out = tmp_path / "eval"
    run_cli(
        [
            str(BIN / "lerobot-eval"),
            f"--policy.path={out / 'checkpoints' / 'best' / 'pretrained_model'}",
            "--policy.device=cpu",
            f"--output_dir={ev_out}",
            *ENV,
        ],
        tmp_path,
    )
    info = json.loads((ev_out / "eval_info.json").read_text())
    assert 0.0 <= info["overall"]["pc_success"] <= 100.0 and info["overall"]["n_episodes"] == 2

    # The same checkpoint on an env composed differently fails clearly, naming the first differing
    # dimension: handlePos instead of drawerOpening (another size), and the robot types swapped (same size).
    for obs_types, message in [
        ("[handPose,handDofPos,handlePos]",
         "'observation.environment_state' dimension 0 differs: the policy was trained on 'drawerOpening.0' "
         "but the environment provides 'handlePos.x' (trained on 1 dimensions, offered 3)"),
        ("[handDofPos,handPose,drawerOpening]",
         "'observation.state' dimension 0 differs: the policy was trained on 'handPose.x' "
         "but the environment provides 'handDofPos.thumb_rotation' (trained on 12 dimensions, offered 12)"),
    ]:  # fmt: skip
        bad = subprocess.run(
            [str(BIN / "lerobot-eval"), f"--policy.path={out / 'checkpoints' / 'best' / 'pretrained_model'}",
             "--policy.device=cpu", f"--output_dir={tmp_path / 'eval_bad'}", *ENV, f"--env.obs_types={obs_types}"],
            cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        assert bad.returncode != 0
        assert f"FeatureMismatchError: {message}" in bad.stderr, bad.stderr[-2000:]


@pytest.mark.slow
def test_fast_trainer_resume(machine_dataset, tmp_path):
    out = tmp_path / "run"
    _fast(
        machine_dataset,
        out,
        "--policy.type=bc",
        "--policy.actor_layer_dims=[32]",
        "--batch_size=16",
        "--steps=20",
        "--save_freq=10",
        "--log_freq=10",
    )
    config = out / "checkpoints" / "000010" / "pretrained_model" / "train_config.json"
    run_cli(
        [str(BIN / "lerobot-histcql-train"), f"--config_path={config}", "--resume=true", "--steps=30"],
        tmp_path,
    )
    state = json.loads((out / "checkpoints" / "last" / "training_state" / "training_step.json").read_text())
    assert state["step"] == 30 and state["batch_size"] == 16  # the resumed run keeps its batch size
    steps = [json.loads(line)["step"] for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert steps == [10, 20, 20, 30]  # first run to 20, then resumed at 10 -> 20, 30


def test_validation_loss_is_deterministic_and_leaves_training_rng(tmp_path):
    from histcql_helpers import make_synthetic_dataset
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_histcql.data.in_memory import InMemoryWindowDataset
    from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
    from lerobot_histcql.training.fast_train import validation_loss

    ds = make_synthetic_dataset(tmp_path / "ds", repo_id="test/val")
    cfg = CQLConfig(device="cpu", actor_layer_dims=(8,), critic_layer_dims=(8,))
    policy = make_policy(cfg, ds_meta=ds.meta)
    policy.metrics_as_floats = False
    pre, _ = make_pre_post_processors(cfg, dataset_stats=ds.meta.stats)
    data = InMemoryWindowDataset(ds, resolve_delta_timestamps(cfg, ds.meta))
    torch.manual_seed(123)
    a = validation_loss(policy, pre, data, batch_size=5)
    after = torch.rand(1)
    torch.manual_seed(123)
    b = validation_loss(policy, pre, data, batch_size=5)
    assert a == b  # the loss's own sampling runs under a fixed seed
    torch.manual_seed(123)
    assert torch.equal(torch.rand(1), after)  # the training RNG stream is untouched
    # Metrics stay tensors for the fast trainer (no host sync in forward).
    _, info = policy.forward(pre(data[torch.arange(4)]))
    assert all(isinstance(v, torch.Tensor) for v in info.values())


@pytest.mark.slow
def test_env_with_another_composition_fails_naming_the_dimension(machine_dataset, tmp_path):
    """Demos recorded with (handPose, handDofPos, drawerOpening), evaluated with handlePos instead."""
    args = [
        str(BIN / "lerobot-histcql-train"),
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={machine_dataset}",
        "--policy.device=cpu",
        f"--output_dir={tmp_path / 'run'}",
        *TINY_CQL_EXT,
        *ENV,
        "--env.obs_types=[handPose,handDofPos,handlePos]",
        "--steps=2",
    ]
    proc = subprocess.run(args, cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "FeatureMismatchError" in proc.stderr
    assert "'observation.environment_state' dimension 0 differs" in proc.stderr
    assert "'drawerOpening.0'" in proc.stderr and "'handlePos.x'" in proc.stderr


def test_fast_trainer_logs_to_wandb_when_asked(machine_dataset, tmp_path):
    """`--wandb.enable=true` (offline here): the run's metrics reach wandb's own run log."""
    out = tmp_path / "wandb_run"
    _fast(
        machine_dataset,
        out,
        *TINY_CQL_EXT,
        "--steps=4",
        "--log_freq=2",
        "--save_freq=4",
        "--batch_size=16",
        "--wandb.enable=true",
        "--wandb.mode=offline",
        "--wandb.project=histcql-test",
        env={"WANDB_MODE": "offline", "WANDB_DIR": str(tmp_path)},
    )
    logs = list(out.glob("wandb/offline-run-*/run-*.wandb"))
    assert len(logs) == 1, f"no offline wandb run under {out}: {sorted(p.name for p in out.rglob('*'))[:20]}"
    assert b"train/td_loss" in logs[0].read_bytes()
