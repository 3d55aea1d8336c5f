"""The command lines of a run: convert, train (or resume) and re-evaluate, built from its spec."""

from __future__ import annotations

import sys
from pathlib import Path

from lerobot_histcql.study.flags import flag_value
from lerobot_histcql.study.model import RunSpec
from lerobot_histcql.study.sources import DataSource
from lerobot_histcql.training.seed_flags import seed_output_dirs_flag, seeds_flag

BIN = Path(sys.executable).parent


def convert_command(ds: DataSource, demos: Path, out: Path) -> list[str]:
    fmt, flags = ds.convert_args()
    return [
        str(BIN / "lerobot-histcql-convert"),
        *(fmt, str(demos), "--repo-id", f"study/{ds.dataset_id}", "--root", str(out)),
        *flags,
    ]


def env_flags(run: RunSpec, dataset: Path, episodes: int) -> list[str]:
    """The env of `run`'s data and the evaluation's episodes, batch and the spec's env overrides."""
    ev = run.evaluation
    batch_size = run.dataset.eval_batch or min(ev.batch_size, episodes)
    return [
        *run.dataset.env_flags(dataset),
        f"--eval.n_episodes={episodes}",
        f"--eval.batch_size={batch_size}",
        "--eval.use_async_envs=false",
        *(f"--{k}={flag_value(v)}" for k, v in ev.env_overrides),
    ]


def train_command(run: RunSpec, dataset: Path, out: Path) -> list[str]:
    ev = run.evaluation
    args = [
        str(BIN / "lerobot-histcql-train"),
        f"--dataset.repo_id=study/{run.dataset.dataset_id}",
        f"--dataset.root={dataset}",
        f"--policy.type={run.method.policy}",
        f"--policy.device={run.device}",
        *run.train_flags,
        f"--steps={run.steps}",
        f"--seed={run.seed}",
        f"--save_freq={run.save_every}",
        f"--log_freq={run.log_every}",
        f"--env_eval_freq={ev.every}",
        *env_flags(run, dataset, ev.episodes),
        f"--output_dir={out}",
    ]
    if ev.validation_split:
        args += [f"--dataset.eval_split={ev.validation_split}", f"--eval_steps={ev.validation_every}"]
    return args


def resume_command(run: RunSpec, config: Path, dataset: Path, out: Path) -> list[str]:
    """Training continued from the checkpoint whose `train_config.json` is `config`."""
    return [
        str(BIN / "lerobot-histcql-train"),
        f"--config_path={config}",
        "--resume=true",
        f"--output_dir={out}",  # the study folder may have moved since the checkpoint
        f"--dataset.root={dataset}",
        *run.dataset.resume_flags(dataset),
    ]


def _as_seed_group(args: list[str], runs: list[RunSpec], outs: list[Path]) -> list[str]:
    """A run's command made its seed group's: every run's seed and training folder, in `runs`' order."""
    own = ("--seed=", "--output_dir=")
    return [a for a in args if not a.startswith(own)] + [seeds_flag([r.seed for r in runs]),
                                                          seed_output_dirs_flag(outs)]  # fmt: skip


def group_train_command(runs: list[RunSpec], dataset: Path, outs: list[Path]) -> list[str]:
    """The runs of a seed group (`seed_groups`) trained in one `--seeds` process, run i into `outs[i]`."""
    return _as_seed_group(train_command(runs[0], dataset, outs[0]), runs, outs)


def group_resume_command(runs: list[RunSpec], config: Path, dataset: Path, outs: list[Path]) -> list[str]:
    """A seed group continued from its runs' checkpoints of one step; `config` is the first run's."""
    return _as_seed_group(resume_command(runs[0], config, dataset, outs[0]), runs, outs)


def eval_command(run: RunSpec, checkpoint: Path, out: Path, dataset: Path) -> list[str]:
    ev = run.evaluation
    return [
        str(BIN / "lerobot-eval"),
        f"--policy.path={checkpoint}",
        f"--policy.device={run.device}",
        *env_flags(run, dataset, ev.final_episodes),
        f"--seed={ev.final_seed(run.seed)}",
        f"--output_dir={out}",
    ]
