"""The fast trainer under faults, each with a real process, real files and the real fault: SIGTERM and
SIGINT (a clean stop with a checkpoint of the current step, exit 143 / 130, resumable), and a broken
`checkpoints/last` (resumed from the newest complete checkpoint, or refused in one line)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import cli_env, run_cli, run_main

BIN = Path(sys.executable).parent
REPO = "test/synthetic"
TINY_BC = ["--policy.type=bc", "--policy.actor_layer_dims=[16]", "--batch_size=8", "--policy.device=cpu"]


@pytest.fixture(autouse=True)
def _restore_logging():
    """`main` replaces the root logger's handlers (LeRobot's `init_logging`) with ones writing to this
    test's captured stderr; the next test must not log into that closed stream."""
    import logging

    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    from histcql_helpers import make_synthetic_dataset

    root = tmp_path_factory.mktemp("faults") / "dataset"
    make_synthetic_dataset(root, repo_id=REPO)
    return root


def _train_args(dataset: Path, out: Path, *extra: str) -> list[str]:
    return [
        str(BIN / "lerobot-histcql-train"),
        f"--dataset.repo_id={REPO}",
        f"--dataset.root={dataset}",
        f"--output_dir={out}",
        *TINY_BC,
        *extra,
    ]


def _resume_args(out: Path, *extra: str) -> list[str]:
    config = out / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    return [str(BIN / "lerobot-histcql-train"), f"--config_path={config}", "--resume=true",
            f"--output_dir={out}", *extra]  # fmt: skip


GRACE_S = 30  # SIGTERM to exit: Kubernetes' default termination grace period


def _step(checkpoint: Path) -> int:
    return json.loads((checkpoint / "training_state" / "training_step.json").read_text())["step"]


def _stop_while_training(args: list[str], cwd: Path, metrics: Path, signum: int, after_step: int):
    """Start the trainer, wait until it has logged a step past `after_step`, send `signum`."""
    proc = subprocess.Popen(args, cwd=cwd, env=cli_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while True:
        assert proc.poll() is None, f"the trainer ended before the signal: {proc.stderr.read()[-3000:]}"
        assert time.monotonic() < deadline, "the trainer never logged a step"
        steps = (
            [json.loads(line)["step"] for line in metrics.read_text().splitlines()]
            if metrics.is_file()
            else []
        )
        if steps and steps[-1] > after_step:
            break
        time.sleep(0.1)
    sent = time.monotonic()
    proc.send_signal(signum)
    _, stderr = proc.communicate(timeout=60)
    return proc.returncode, time.monotonic() - sent, stderr


def test_sigterm_then_sigint_stop_with_a_checkpoint_and_resume_continues(dataset, tmp_path):
    """SIGTERM mid-training: exit 143 within seconds, one line, a complete checkpoint of the step it
    stopped at (between two saves); the resumed run starts there, and SIGINT stops it the same way."""
    from lerobot_histcql.training.checkpoints import checkpoint_problem

    out = tmp_path / "run"
    metrics = out / "metrics.jsonl"
    args = _train_args(dataset, out, "--steps=1000000", "--save_freq=1000000", "--log_freq=10")
    code, took, stderr = _stop_while_training(args, tmp_path, metrics, signal.SIGTERM, 0)
    assert code == 143, stderr[-3000:]
    # a save and the exit, not the million steps; within a cluster's usual 30 s grace period even on
    # a loaded 2-core machine (14 s measured at a load average of 6)
    assert took < GRACE_S
    assert "Traceback" not in stderr
    [line] = [x for x in stderr.splitlines() if "interrupted" in x]
    assert line.startswith("lerobot-histcql-train: interrupted by SIGTERM at step ")
    assert "--resume=true" in line
    last = out / "checkpoints" / "last"
    stopped_at = _step(last)
    assert f"step {stopped_at}:" in line
    assert stopped_at > 0 and int(os.readlink(last)) == stopped_at  # saved on the signal, not by save_freq
    assert checkpoint_problem(last) is None

    code, took, stderr = _stop_while_training(_resume_args(out), tmp_path, metrics, signal.SIGINT, stopped_at)
    assert code == 130, stderr[-3000:]
    assert took < GRACE_S
    assert "Traceback" not in stderr
    assert "interrupted by SIGINT at step" in stderr
    resumed_to = _step(last)
    assert resumed_to > stopped_at
    assert checkpoint_problem(last) is None
    steps = [json.loads(line)["step"] for line in metrics.read_text().splitlines()]
    # The resumed run continued from the checkpoint: its first record follows the stopped step.
    first_resumed = next(i for i, s in enumerate(steps) if s > stopped_at)
    assert steps[first_resumed - 1] <= stopped_at and steps[first_resumed] == (stopped_at // 10 + 1) * 10


@pytest.fixture(scope="module")
def two_checkpoints(dataset, tmp_path_factory) -> Path:
    """A finished run with checkpoints at steps 5 and 10 (`last` -> 000010)."""
    out = tmp_path_factory.mktemp("two") / "run"
    run_cli(_train_args(dataset, out, "--steps=10", "--save_freq=5", "--log_freq=5"), out.parent)
    return out


def _copy(run: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(run, out, symlinks=True)
    return out


def _truncate(path: Path, keep: int = 10) -> None:
    path.write_bytes(path.read_bytes()[:keep])


BROKEN_FILES = [
    "pretrained_model/model.safetensors",
    "pretrained_model/config.json",
    "pretrained_model/train_config.json",
    "training_state/optimizer_state.safetensors",
    "training_state/optimizer_param_groups.json",
    "training_state/training_step.json",
    "training_state/rng_state.safetensors",
]


@pytest.mark.parametrize("with_manifest", [True, False], ids=["manifest", "no-manifest"])
@pytest.mark.parametrize("how", ["truncated", "missing"])
def test_every_file_of_a_checkpoint_is_checked(two_checkpoints, tmp_path, how, with_manifest):
    """Each file `--resume=true` reads, cut short or deleted, makes the checkpoint incomplete, named; a
    checkpoint written before manifests existed is checked by reading its files."""
    from lerobot_histcql.training.checkpoints import MANIFEST_FILE, checkpoint_problem

    for name in BROKEN_FILES:
        checkpoint = tmp_path / name.replace("/", "_")
        shutil.copytree(two_checkpoints / "checkpoints" / "000010", checkpoint)
        if not with_manifest:
            (checkpoint / MANIFEST_FILE).unlink()
        assert checkpoint_problem(checkpoint) is None
        path = checkpoint / name
        _truncate(path) if how == "truncated" else path.unlink()
        problem = checkpoint_problem(checkpoint)
        assert problem is not None and str(path) in problem, (name, problem)


_main = run_main


def test_resume_of_a_truncated_last_continues_from_the_newest_complete_checkpoint(
    two_checkpoints, tmp_path, monkeypatch, capfd
):
    out = _copy(two_checkpoints, tmp_path)
    model = out / "checkpoints" / "000010" / "pretrained_model" / "model.safetensors"
    _truncate(model, 100)
    assert _main(_resume_args(out, "--steps=15"), monkeypatch) == 0
    stderr = capfd.readouterr().err
    assert "Traceback" not in stderr
    [warning] = [line for line in stderr.splitlines() if "cannot resume from" in line]
    assert str(model) in warning and "100 bytes" in warning
    assert f"{out / 'checkpoints' / '000005'} (step 5)" in warning
    last = out / "checkpoints" / "last"
    assert os.readlink(last) == "000015" and _step(last) == 15
    assert "steps 5->15" in stderr  # from step 5, not from 0 and not from the broken 10


def test_resume_without_a_complete_checkpoint_is_refused_in_one_line(
    two_checkpoints, tmp_path, monkeypatch, capfd
):
    out = _copy(two_checkpoints, tmp_path)
    (out / "checkpoints" / "000010" / "training_state" / "optimizer_state.safetensors").unlink()
    _truncate(out / "checkpoints" / "000005" / "pretrained_model" / "train_config.json")
    with pytest.raises(SystemExit) as exit_:
        from lerobot_histcql.training.fast_train import main

        monkeypatch.setattr(sys, "argv", _resume_args(out, "--steps=15"))
        main()
    message = str(exit_.value.code)
    assert "Traceback" not in capfd.readouterr().err
    assert "\n" not in message
    assert message.startswith("lerobot-histcql-train: error: cannot resume from ")
    assert "optimizer_state.safetensors is missing" in message
    assert "no other checkpoint of the run" in message
    assert _step(out / "checkpoints" / "000010") == 10  # nothing was overwritten
    assert not (out / "checkpoints" / "000015").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (
            ["--policy.type=cql_ext", "--policy.sequence_length=0"],
            "--policy.sequence_length must be >= 1, got 0",
        ),
        (
            ["--policy.type=bc_rnn", "--policy.sequence_length=0"],
            "--policy.sequence_length must be >= 1, got 0",
        ),
        (
            ["--policy.type=bc_rnn", "--policy.sequence_length=10"],
            "windows of 10 frames, longer than every episode",
        ),
        (
            ["--policy.type=cql_rnn", "--policy.sequence_length=9"],
            "windows of 10 frames, longer than every episode",
        ),
        (["--policy.type=cql", "--policy.actor_lr=-0.001"], "--policy.actor_lr must be a learning rate >= 0"),
        (["--policy.type=cql", "--policy.critic_lr=-1"], "--policy.critic_lr must be a learning rate >= 0"),
        (["--policy.type=bc", "--policy.lr=-1e-4"], "--policy.lr must be a learning rate >= 0"),
        (
            ["--policy.type=cql", "--policy.target_tau=0"],
            "--policy.target_tau must be a rate in (0, 1], got 0",
        ),
        (["--policy.type=cql", "--policy.target_tau=1.5"], "--policy.target_tau must be a rate in (0, 1]"),
        (["--policy.type=bc", "--dataset.episodes=[]"], "--dataset.episodes is an empty list"),
    ],
)
def test_config_values_out_of_range_are_refused_in_one_line_before_any_work(
    dataset, tmp_path, monkeypatch, capfd, flags, message
):
    out = tmp_path / "run"
    args = [str(BIN / "lerobot-histcql-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={dataset}",
            f"--output_dir={out}", "--policy.device=cpu", "--steps=5", *flags]  # fmt: skip
    assert _main(args, monkeypatch) != 0
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert len([line for line in err.splitlines() if message in line]) >= 1, err[-2000:]
    assert not (out / "checkpoints").exists() and not (out / "metrics.jsonl").exists()


def test_a_batch_larger_than_the_training_split_is_named_in_one_line(tmp_path, monkeypatch, capfd):
    """Batches are sampled with replacement, so it trains; the line says what it means. (The held-out
    last episode makes the whole dataset larger than the batch: only the training split is smaller.)"""
    from histcql_helpers import make_synthetic_dataset

    root = tmp_path / "dataset"
    make_synthetic_dataset(root, lengths=(9, 6, 7, 100), repo_id=REPO)
    out = tmp_path / "run"
    args = _train_args(root, out, "--steps=1", "--batch_size=100", "--dataset.eval_split=0.25")
    args.remove("--batch_size=8")
    assert _main(args, monkeypatch) == 0
    assert "--batch_size=100 is larger than the 22 training frames" in capfd.readouterr().err


@pytest.mark.parametrize(
    ("batch_size", "message"),
    [
        (23, "--batch_size=23 is larger than the whole dataset (22 frames): pass --batch_size=22 or less"),
        (0, "--batch_size must be >= 1, got 0"),
    ],
)
def test_a_batch_larger_than_the_whole_dataset_is_refused_in_one_line_before_any_work(
    dataset, tmp_path, monkeypatch, capfd, batch_size, message
):
    out = tmp_path / "run"
    args = _train_args(dataset, out, "--steps=1", f"--batch_size={batch_size}")
    args.remove("--batch_size=8")
    assert _main(args, monkeypatch) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert f"lerobot-histcql-train: error: {message}" in err.splitlines()
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.parametrize(
    ("key", "value"),
    [("observation.state", float("nan")), ("action", float("inf")), ("next.reward", float("nan"))],
)
def test_non_finite_data_is_refused_before_the_first_update(tmp_path, monkeypatch, capfd, key, value):
    from histcql_helpers import make_synthetic_dataset

    root = tmp_path / "dataset"
    make_synthetic_dataset(root, repo_id=REPO, corrupt={(1, 3): {key: value}})
    out = tmp_path / "run"
    args = _train_args(root, out, "--steps=5", "--policy.type=cql", "--policy.actor_layer_dims=[16]",
                       "--policy.critic_layer_dims=[16]")  # fmt: skip
    args.remove("--policy.type=bc")
    assert _main(args, monkeypatch) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err
    [line] = [x for x in err.splitlines() if "not finite" in x]
    assert line.startswith(f"lerobot-histcql-train: error: the dataset's '{key}' is not finite")
    assert "in episode 1, frame 3:" in line
    assert line.endswith(
        "non-finite frames are in episodes [1]: --drop_non_finite=true (lerobot-histcql-train) leaves out "
        "the windows over those frames, --dataset.episodes can leave out those episodes"
    )
    assert not (out / "metrics.jsonl").exists() and not (out / "checkpoints").exists()


# Episodes 0-2 train, 3 is held out (`--dataset.eval_split=0.25`): a bad frame in the middle of one, at
# the start of another (its padding reads it) and in the held-out one.
CORRUPT = {(1, 3): {"observation.state": float("nan")}, (2, 0): {"action": float("inf")},
           (3, 5): {"next.reward": float("nan")}}  # fmt: skip
LENGTHS = (9, 6, 7, 8)


@pytest.fixture(scope="module")
def corrupt_dataset(tmp_path_factory) -> Path:
    from histcql_helpers import make_synthetic_dataset

    root = tmp_path_factory.mktemp("corrupt") / "dataset"
    make_synthetic_dataset(root, lengths=LENGTHS, repo_id=REPO, corrupt=CORRUPT)
    return root


def _record_batches(monkeypatch) -> list[dict]:
    """Every batch the trainer reads from its in-memory windows (training, validation, diagnostics)."""
    from lerobot_histcql.data.in_memory import InMemoryWindowDataset

    read, batches = InMemoryWindowDataset.__getitem__, []

    def recording(self, indices):
        batches.append(read(self, indices))
        return batches[-1]

    monkeypatch.setattr(InMemoryWindowDataset, "__getitem__", recording)
    return batches


def test_drop_non_finite_trains_without_any_window_over_those_frames(
    corrupt_dataset, tmp_path, monkeypatch, capfd
):
    """`--drop_non_finite=true` on a LeRobot-written dataset with NaN / inf in three episodes: it trains and
    validates, no batch holds a non-finite value or a window (s' and padding included) over a bad frame,
    one line per split says what was left out, the saved statistics are finite, and `train_config.json`
    stays `lerobot-train`'s."""
    import torch
    from lerobot.configs.train import TrainPipelineConfig
    from safetensors.torch import load_file

    batches = _record_batches(monkeypatch)
    out = tmp_path / "run"
    args = _train_args(corrupt_dataset, out, "--drop_non_finite=true", "--policy.type=cql_ext",
                       "--policy.sequence_length=2", "--policy.critic_layer_dims=[16]", "--steps=20",
                       "--log_freq=10", "--dataset.eval_split=0.25", "--eval_steps=10", "--batch_size=16")  # fmt: skip
    args.remove("--policy.type=bc")
    assert _main(args, monkeypatch) == 0
    err = capfd.readouterr().err
    dropped = [
        line[line.index("--drop_non_finite:") :] for line in err.splitlines() if "--drop_non_finite:" in line
    ]
    assert dropped == [
        "--drop_non_finite: train episodes: 2 non-finite frames left out, and the 5 of 22 windows that read "
        "them; episodes 1 (frames [3]), 2 (frames [0])",
        "--drop_non_finite: held-out episodes: 1 non-finite frames left out, and the 3 of 8 windows that "
        "read them; episodes 3 (frames [5])",
    ]
    bad = set(CORRUPT)
    read_rows = set()
    for batch in batches:
        for key, value in batch.items():
            assert value.dtype == torch.bool or torch.isfinite(value.float()).all(), key
        for episode, frame in zip(
            batch["episode_index"].tolist(), batch["frame_index"].tolist(), strict=True
        ):
            last = LENGTHS[episode] - 1
            reads = {
                (episode, min(max(frame + d, 0), last)) for d in (-1, 0, 1)
            }  # s = (t-1, t), s' = (t, t+1)
            assert not reads & bad, (episode, frame)
            read_rows.add((episode, frame))
    assert {e for e, _ in read_rows} == {0, 1, 2, 3}  # training and validation both read
    summary = json.loads((out / "summary.json").read_text())
    assert np.isfinite(summary["final"]["train/loss"]) and np.isfinite(summary["final"]["val/loss"])
    pretrained = out / "checkpoints" / "last" / "pretrained_model"
    for stats in pretrained.glob("*processor*.safetensors"):
        assert all(torch.isfinite(v).all() for v in load_file(stats).values()), stats
    assert "drop_non_finite" not in json.loads((pretrained / "train_config.json").read_text())
    assert TrainPipelineConfig.from_pretrained(pretrained).steps == 20


def test_episodes_without_the_non_finite_frames_train_without_the_flag(
    corrupt_dataset, tmp_path, monkeypatch
):
    """`--dataset.episodes` without the bad episodes trains on them (LeRobot's statistics, NaN for those
    features, are computed again over the loaded frames)."""
    out = tmp_path / "run"
    args = _train_args(corrupt_dataset, out, "--dataset.episodes=[0]", "--steps=3", "--log_freq=3")
    assert _main(args, monkeypatch) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert np.isfinite(summary["final"]["train/loss"])


def _under_size_limit(limit: int):
    """A child's setup: writes past `limit` bytes fail with EFBIG (SIGXFSZ ignored), as on a full disk."""
    import resource

    def setup() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return setup


def test_a_full_disk_while_saving_a_checkpoint_leaves_the_previous_one_and_no_staging(
    two_checkpoints, tmp_path
):
    """A resumed run whose next checkpoint does not fit (a file-size limit: EFBIG): one line, exit 1,
    `last` still names the previous checkpoint, byte for byte, and no staging folder is left."""
    out = _copy(two_checkpoints, tmp_path)
    previous = out / "checkpoints" / "000010"
    files = {p: p.read_bytes() for p in previous.rglob("*") if p.is_file()}
    limit = max(len(b) for b in files.values()) - 1  # the largest file of a checkpoint does not fit
    proc = subprocess.run(_resume_args(out, "--steps=15", "--save_freq=5"), cwd=tmp_path, env=cli_env(),
                          capture_output=True, text=True, timeout=300, preexec_fn=_under_size_limit(limit))  # fmt: skip
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    [line] = [x for x in proc.stderr.splitlines() if x.startswith("lerobot-histcql-train: error:")]
    assert "cannot write checkpoint 000015" in line and "File too large" in line
    assert os.readlink(out / "checkpoints" / "last") == "000010"
    assert {p: p.read_bytes() for p in previous.rglob("*") if p.is_file()} == files
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["000005", "000010", "last"]


def test_lerobot_eval_of_a_checkpoint_the_env_does_not_fit_is_one_line(two_checkpoints, tmp_path):
    """The real `lerobot-eval`: a checkpoint trained on other features than the env's (the synthetic
    data's 4 action dimensions against OpenDrawer's 11) ends in one line naming the feature, expected
    against found, and no traceback (it was a state-dict size mismatch deep in one)."""
    checkpoint = two_checkpoints / "checkpoints" / "last" / "pretrained_model"
    proc = subprocess.run(
        [str(BIN / "lerobot-eval"), f"--policy.path={checkpoint}", "--policy.device=cpu",
         f"--output_dir={tmp_path / 'eval'}", "--env.type=grasp", "--env.task=OpenDrawer-v0",
         "--eval.n_episodes=1", "--eval.batch_size=1", "--eval.use_async_envs=false"],
        cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    [line] = [x for x in proc.stderr.splitlines() if "error:" in x]
    assert line == (
        "lerobot-eval: error: FeatureMismatchError: 'action' is offered with shape (11,) (under lerobot-eval: "
        "the env's) but the checkpoint was trained on shape (4,)"
    ), line
    assert not (tmp_path / "eval" / "eval_info.json").exists()


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--policy.actor_layer_dims=[32]"],
         "with another network: --policy.actor_layer_dims is [32] but the checkpoint was trained with [16] "
         "('head.out.weight' would be (4, 32) against (4, 16) in the checkpoint)"),
        (["--policy.type=cql"],
         "as another policy: --policy.type is 'cql' but the checkpoint was trained as 'bc'"),
    ],
)  # fmt: skip
def test_a_resume_with_another_policy_type_or_network_size_is_refused_in_one_line(
    two_checkpoints, tmp_path, monkeypatch, capfd, flags, message
):
    """Not a state-dict traceback, not a half-loaded network: one line naming the field, expected against
    found, exit 1, and the run's files untouched."""
    out = _copy(two_checkpoints, tmp_path)
    files = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert _main(_resume_args(out, "--steps=15", *flags), monkeypatch) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err
    [line] = [x for x in err.splitlines() if x.startswith("lerobot-histcql-train: error:")]
    assert line.startswith(f"lerobot-histcql-train: error: cannot resume {out / 'checkpoints' / 'last'} ")
    assert message in line, line
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == files


def test_lerobot_train_refuses_non_finite_data_before_the_first_update(tmp_path, monkeypatch):
    """The real `lerobot-train` with one of this package's policy types: the policy, built with the
    dataset's metadata, reads its numeric files first; one line names feature, episode and frame."""
    from histcql_helpers import make_synthetic_dataset

    root = tmp_path / "dataset"
    make_synthetic_dataset(root, repo_id=REPO, corrupt={(2, 4): {"next.reward": float("inf")}})
    out = tmp_path / "run"
    proc = subprocess.run(
        [str(BIN / "lerobot-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={root}", f"--output_dir={out}",
         "--policy.type=cql", "--policy.actor_layer_dims=[16]", "--policy.critic_layer_dims=[16]",
         "--policy.device=cpu", "--policy.push_to_hub=false", "--batch_size=4", "--steps=2", "--num_workers=0"],
        cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 1, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    [line] = [x for x in proc.stderr.splitlines() if "error:" in x]
    assert line.startswith(
        "lerobot-train: error: NonFiniteDataError: the dataset's 'next.reward' is not finite"
    )
    assert "in episode 2, frame 4:" in line
    assert "train with lerobot-histcql-train and --drop_non_finite=true" in line
    assert not (out / "checkpoints").exists()
    # The other way out it names, LeRobot's own `lerobot-edit-dataset` as written (in this process): a
    # copy without the episode, which the check passes and whose statistics are finite.
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
    from lerobot.scripts.lerobot_edit_dataset import edit_dataset

    from lerobot_histcql.data.in_memory import raise_if_dataset_non_finite

    command = line[line.index("lerobot-edit-dataset ") :].split()
    assert command[-1] == "--operation.episode_indices=[2]"
    monkeypatch.setattr(sys, "argv", command)
    edit_dataset()
    meta = LeRobotDatasetMetadata(f"{REPO}_finite", root=f"{root}_finite")
    assert meta.total_episodes == 2
    raise_if_dataset_non_finite(meta)
    assert all(np.isfinite(v).all() for stats in meta.stats.values() for v in stats.values())
