"""`lerobot-histcql-train --seeds=[...]`: the seeds of one configuration in one process, one batched update
per step, each seed's folder as a separate `--seed=S` run writes it (`lerobot_histcql.training.seeds_train`).

What a batched seed shares with a separate run of its seed, and is checked equal here: the folder's files
and `train_config.json`, the initial weights, the minibatch stream, the env evaluation seeds, and (for a
policy whose loss draws nothing at random, bc_rnn) the weights and optimizer state of every checkpoint
up to float rounding. The random draws of CQL's losses come from one batched stream and differ.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
from helpers import CONVERTED_TELEOP_REPO as REPO
from helpers import run_cli, run_main
from safetensors.torch import load_file

BIN = Path(sys.executable).parent
TINY_CQL = ["--policy.type=cql", "--policy.actor_layer_dims=[16]", "--policy.critic_layer_dims=[16]",
            "--policy.num_random_actions=3"]  # fmt: skip
TINY_BC_RNN = ["--policy.type=bc_rnn", "--policy.rnn_hidden_dim=8", "--policy.sequence_length=4"]
ENV = ["--env.type=grasp", "--env.task=OpenDrawer-v0", "--env.episode_length=10", "--eval.n_episodes=1",
       "--eval.batch_size=1", "--eval.use_async_envs=false"]  # fmt: skip
TOLERANCE = 1e-5


def _args(dataset: Path, out: Path, *extra: str) -> list[str]:
    return [str(BIN / "lerobot-histcql-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={dataset}",
            "--policy.device=cpu", "--batch_size=8", f"--output_dir={out}", *extra]  # fmt: skip


def _files(run: Path) -> list[str]:
    return sorted(str(p.relative_to(run)) for p in run.rglob("*") if p.is_file())


def _train_config(run: Path) -> dict:
    return json.loads((run / "checkpoints" / "last" / "pretrained_model" / "train_config.json").read_text())


def _step(run: Path) -> int:
    return json.loads((run / "checkpoints" / "last" / "training_state" / "training_step.json").read_text())[
        "step"
    ]


def _assert_close(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if a[k].dtype.is_floating_point:
            scale = b[k].abs().max().clamp_min(1e-30)
            assert ((a[k] - b[k]).abs().max() / scale).item() <= TOLERANCE, k
        else:
            assert torch.equal(a[k], b[k]), k


def _checkpoint(run: Path, step: int) -> tuple[dict, dict]:
    """A checkpoint's weights and optimizer state."""
    checkpoint = run / "checkpoints" / f"{step:06d}"
    return (
        load_file(checkpoint / "pretrained_model" / "model.safetensors"),
        load_file(checkpoint / "training_state" / "optimizer_state.safetensors"),
    )


@pytest.fixture(scope="module")
def batched_cql(converted, tmp_path_factory) -> tuple[Path, Path]:
    """A real `lerobot-histcql-train --seeds=[0,1]` process (cql, an env evaluation at the end), and a
    separate `--seed=1` run of the same flags; the batched run's folder and the separate seed folder."""
    work = tmp_path_factory.mktemp("seeds_cql")
    flags = [*TINY_CQL, *ENV, "--steps=4", "--save_freq=2", "--log_freq=2", "--env_eval_freq=4"]
    run_cli([*_args(converted, work / "batched", *flags), "--seeds=[0,1]"], work)
    with pytest.MonkeyPatch.context() as monkeypatch:
        assert (
            run_main([*_args(converted, work / "separate" / "seed1", *flags), "--seed=1"], monkeypatch) == 0
        )
    return work / "batched", work / "separate" / "seed1"


def test_each_seed_folder_is_what_a_separate_run_writes(batched_cql):
    batched, separate = batched_cql
    assert sorted(p.name for p in batched.iterdir()) == ["seed0", "seed1"]
    assert _files(batched / "seed1") == _files(separate)
    assert "checkpoints/000002/training_state/optimizer_state.safetensors" in _files(separate)
    # The seed's train_config.json is a plain single-seed one: that seed, its folder, no `seeds`.
    mine, theirs = _train_config(batched / "seed1"), _train_config(separate)
    assert mine["seed"] == 1 and "seeds" not in mine and mine["output_dir"] == str(batched / "seed1")
    assert {k: v for k, v in mine.items() if k != "output_dir"} == {
        k: v for k, v in theirs.items() if k != "output_dir"
    }
    assert _train_config(batched / "seed0")["seed"] == 0
    # Each seed evaluates on its own seeds: those of a separate run of it (seed * 10_000 onwards).
    for seed, run in ((0, batched / "seed0"), (1, batched / "seed1"), (1, separate)):
        summary = json.loads((run / "summary.json").read_text())
        assert [(e["step"], e["start_seed"]) for e in summary["evaluations"]] == [(4, seed * 10_000)]
        records = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        assert [r["step"] for r in records] == [2, 4] and "train/td_loss" in records[0]
    # Different seeds, different weights.
    w0, _ = _checkpoint(batched / "seed0", 4)
    w1, _ = _checkpoint(batched / "seed1", 4)
    assert any(not torch.equal(w0[k], w1[k]) for k in w0)


def test_lerobot_eval_loads_a_seeds_checkpoint(batched_cql, tmp_path):
    batched, _ = batched_cql
    out = tmp_path / "eval"
    run_cli([str(BIN / "lerobot-eval"), f"--policy.path={batched / 'seed1/checkpoints/last/pretrained_model'}",
             "--policy.device=cpu", *ENV, f"--output_dir={out}"], tmp_path)  # fmt: skip
    overall = json.loads((out / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1 and 0.0 <= overall["pc_success"] <= 100.0


def test_a_seed_starts_from_a_separate_runs_weights_and_draws_its_minibatches(
    converted, tmp_path, monkeypatch
):
    """In one process: seed s's initial parameters and buffers are those of a separate `--seed=s` trainer,
    bit for bit, and after two batched steps its minibatch generator is where the separate run's is."""
    import draccus

    import lerobot_policy_histcql  # noqa: F401  (registers the policy types, as LeRobot's plugin loader does)
    from lerobot_histcql.training.config import FastTrainConfig
    from lerobot_histcql.training.fast_train import FastTrainer
    from lerobot_histcql.training.seeds_train import SeedsTrainer

    def parse(out: Path, *extra: str):
        argv = _args(converted, out, *TINY_CQL, "--steps=2", "--save_freq=2", *extra)
        monkeypatch.setattr(sys, "argv", argv)  # `validate()` reads the command line again
        return draccus.parse(FastTrainConfig, args=argv[1:])

    batched = SeedsTrainer(parse(tmp_path / "batched", "--seeds=[0,1]"))
    initial = [{k: v.clone() for k, v in t.policy.state_dict().items()} for t in batched.trainers]
    batched.run()
    for seed, start in zip((0, 1), initial, strict=True):
        separate = FastTrainer(parse(tmp_path / f"separate{seed}", f"--seed={seed}"))
        theirs = separate.policy.state_dict()
        assert start.keys() == theirs.keys()
        assert all(torch.equal(start[k], theirs[k]) for k in start)
        separate.run()
        assert torch.equal(batched.trainers[seed].generator.get_state(), separate.generator.get_state())
    assert not all(torch.equal(initial[0][k], initial[1][k]) for k in initial[0])


def test_without_random_draws_each_seed_trains_as_a_separate_run_and_resumes_as_one(
    converted, tmp_path, monkeypatch, capfd
):
    """bc_rnn's loss draws nothing at random: a batched seed's checkpoints (weights and optimizer state)
    equal a separate run's up to float rounding. Its folder resumed as a separate run continues as the
    separate run's folder resumed from the same step does. A batched resume needs all seeds at one step."""
    flags = [*TINY_BC_RNN, "--steps=4", "--save_freq=2", "--log_freq=2"]
    assert run_main([*_args(converted, tmp_path / "batched", *flags), "--seeds=[0,1]"], monkeypatch) == 0
    separate = tmp_path / "separate" / "seed1"
    assert run_main([*_args(converted, separate, *flags), "--seed=1"], monkeypatch) == 0
    mine = tmp_path / "batched" / "seed1"
    for step in (2, 4):
        for a, b in zip(_checkpoint(mine, step), _checkpoint(separate, step), strict=True):
            _assert_close(a, b)
    # A batched resume needs every seed at one step: seed 1's step 4 broken, `last` resumes seed 0 at 4
    # and seed 1 at 2, refused; the step both saved, named by --config_path, resumes both.
    copy = tmp_path / "copy"
    shutil.copytree(tmp_path / "batched", copy, symlinks=True)
    (copy / "seed1" / "checkpoints" / "000004" / "pretrained_model" / "model.safetensors").write_bytes(b"")
    resume = [str(BIN / "lerobot-histcql-train"), "--resume=true", "--seeds=[0,1]", "--steps=6"]
    checkpoints = copy / "seed0" / "checkpoints"
    assert run_main([*resume, f"--config_path={checkpoints / 'last' / 'pretrained_model'}"], monkeypatch) == 1
    assert "different steps (seed 0 at step 4, seed 1 at step 2)" in capfd.readouterr().err
    assert (
        run_main([*resume, f"--config_path={checkpoints / '000002' / 'pretrained_model'}"], monkeypatch) == 0
    )
    assert _step(copy / "seed0") == _step(copy / "seed1") == 6

    for run in (mine, separate):
        config = run / "checkpoints" / "000002" / "pretrained_model" / "train_config.json"
        argv = [str(BIN / "lerobot-histcql-train"), f"--config_path={config}", "--resume=true", "--steps=6"]
        assert run_main(argv, monkeypatch) == 0
        assert _step(run) == 6
    # The same continuation as the batched resume of both seeds (its optimizer states stacked back).
    for resumed in (mine, copy / "seed1"):
        for a, b in zip(_checkpoint(resumed, 6), _checkpoint(separate, 6), strict=True):
            _assert_close(a, b)


def test_seed_output_dirs_put_each_seed_where_it_is_named_and_resume_there(converted, tmp_path, monkeypatch):
    """`--seed_output_dirs=["a","b"]`: seed 0 writes folder a and seed 1 folder b, each a plain
    single-seed run folder (the list is left out of train_config.json); the resume names them again
    (as JSON: a resume reads its flags as JSON)."""
    from lerobot_histcql.training.seed_flags import seed_output_dirs_flag

    a, b = tmp_path / "runs" / "a" / "train", tmp_path / "runs" / "b" / "train"
    base = [str(BIN / "lerobot-histcql-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={converted}",
            "--policy.device=cpu", "--batch_size=8", *TINY_BC_RNN, "--steps=2", "--save_freq=2",
            "--log_freq=2", "--seeds=[0,1]"]  # fmt: skip
    assert run_main([*base, seed_output_dirs_flag([a, b])], monkeypatch) == 0
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["a", "b"]
    assert _files(a) == _files(b) and "checkpoints/000002/pretrained_model/model.safetensors" in _files(a)
    for seed, run in ((0, a), (1, b)):
        config = _train_config(run)
        assert (config["seed"], config["output_dir"]) == (seed, str(run))
        assert "seeds" not in config and "seed_output_dirs" not in config
    config = b / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    resume = [str(BIN / "lerobot-histcql-train"), f"--config_path={config}", "--resume=true", "--seeds=[0,1]",
              seed_output_dirs_flag([a, b]), "--steps=4"]  # fmt: skip
    assert run_main(resume, monkeypatch) == 0
    assert _step(a) == _step(b) == 4 and _train_config(a)["seed"] == 0


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--seeds=[0,1]", "--seed_output_dirs=[{a}]"], "--seed_output_dirs names 1 folders for 2 seeds: one folder per seed"),
        (["--seeds=[0,1]", "--seed_output_dirs=[{a},{a}]"], "--seed_output_dirs names a folder more than once"),
        (["--seeds=[0,1]", "--seed_output_dirs=[{a},{b}]", "--output_dir={a}"],
         "--output_dir and --seed_output_dirs are given together"),
        (["--seed_output_dirs=[{a}]", "--output_dir={b}"], "--output_dir and --seed_output_dirs are given together"),
        (["--seed_output_dirs=[{a}]"], "--seed_output_dirs names the folders of --seeds' seeds: pass --seeds too"),
        (["--seeds=[0,1]", "--seed_output_dirs=[{a},{existing}]"], "--seed_output_dirs: {existing} already exists"),
    ],
)  # fmt: skip
def test_seed_output_dirs_refusals(converted, tmp_path, monkeypatch, capfd, flags, message):
    names = {"a": tmp_path / "a", "b": tmp_path / "b", "existing": tmp_path / "existing"}
    names["existing"].mkdir()
    argv = [str(BIN / "lerobot-histcql-train"), f"--dataset.repo_id={REPO}", f"--dataset.root={converted}",
            "--policy.device=cpu", *TINY_CQL, "--steps=2", *(f.format(**names) for f in flags)]  # fmt: skip
    assert run_main(argv, monkeypatch) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith(f"lerobot-histcql-train: error: {message.format(**names)}")
    assert not names["a"].exists() and not names["b"].exists()


def _signal_after_a_log(metrics: Path, signum: int, after_step: int) -> threading.Thread:
    """A thread sending `signum` to this process once `metrics` logs a step past `after_step`."""

    def send() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            lines = metrics.read_text().splitlines() if metrics.is_file() else []
            if lines and json.loads(lines[-1])["step"] > after_step:
                break
            time.sleep(0.05)
        os.kill(os.getpid(), signum)

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    return thread


def test_a_signal_stops_every_seed_with_a_checkpoint_and_the_line_resumes_them_all(
    converted, tmp_path, monkeypatch, capfd
):
    out = tmp_path / "batched"
    argv = [*_args(converted, out, *TINY_CQL, "--steps=1000000", "--save_freq=1000000", "--log_freq=2"),
            "--seeds=[0,1]"]  # fmt: skip
    thread = _signal_after_a_log(out / "seed1" / "metrics.jsonl", signal.SIGTERM, 0)
    assert run_main(argv, monkeypatch) == 143
    thread.join()
    [line] = [x for x in capfd.readouterr().err.splitlines() if "interrupted" in x]
    stopped = _step(out / "seed0")
    assert stopped > 0 and _step(out / "seed1") == stopped  # both saved at the same step, on the signal
    assert line.startswith(
        f"lerobot-histcql-train: interrupted by SIGTERM at step {stopped}: checkpoints of "
    )
    config = out / "seed0" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    assert line.endswith(f"continue with --config_path={config} --resume=true --seeds=[0,1]")

    resume = re.search(r"continue with (.*)$", line).group(1).split()
    assert run_main([str(BIN / "lerobot-histcql-train"), *resume, f"--steps={stopped + 2}"], monkeypatch) == 0
    for seed in (0, 1):
        run = out / f"seed{seed}"
        assert _step(run) == stopped + 2
        assert _train_config(run)["seed"] == seed
        steps = [json.loads(line)["step"] for line in (run / "metrics.jsonl").read_text().splitlines()]
        assert steps[-1] == stopped + 2 and sorted(steps) == steps

    # One seed's folder also resumes on its own, as a separate run.
    shutil.rmtree(out / "seed0")
    config = out / "seed1" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    argv = [
        str(BIN / "lerobot-histcql-train"),
        f"--config_path={config}",
        "--resume=true",
        f"--steps={stopped + 3}",
    ]
    assert run_main(argv, monkeypatch) == 0
    assert _step(out / "seed1") == stopped + 3


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--seeds=[]"], "--seeds is an empty list: name at least one seed, e.g. --seeds=[0,1,2]"),
        (["--seeds=[0,1,0]"], "--seeds names seed 0 more than once: each seed trains one run"),
        (["--seeds=[0,1]", "--seed=3"], "--seed and --seeds are given together: pass the seeds only, --seeds=[0,1,2]"),
        (
            ["--seeds=[0,1]", "--use_policy_training_preset=false", "--optimizer.type=adam",
             "--scheduler.type=diffuser", "--scheduler.num_warmup_steps=1"],
            "--seeds with a learning-rate scheduler (diffuser) is not supported: the batched update steps one "
            "optimizer for all seeds and no scheduler",
        ),
        (
            ["--seeds=[0,1]", "--policy.type=act", "--policy.push_to_hub=false"],
            "policy type 'act' is not one of this package's",
        ),
    ],
)  # fmt: skip
def test_what_a_batched_run_does_not_support_is_refused_in_one_line(
    converted, tmp_path, monkeypatch, capfd, flags, message
):
    out = tmp_path / "run"
    policy = [] if "--policy.type=act" in flags else TINY_CQL
    assert run_main([*_args(converted, out, *policy, "--steps=2"), *flags], monkeypatch) == 1
    err = capfd.readouterr().err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith(f"lerobot-histcql-train: error: {message}"), err[-2000:]
    assert not out.exists()
