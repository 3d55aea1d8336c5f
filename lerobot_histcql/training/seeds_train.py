"""`lerobot-histcql-train --seeds=[0,1,2]`: one configuration trained for several seeds in one process.

Each seed is a `FastTrainer` of its own, built from a copy of the config with `seed=S` and
`output_dir=<output_dir>/seed<S>` (or the seed's folder of `--seed_output_dirs`): it starts from the weights, the minibatch generator and the env
evaluation seeds of a separate `--seed=S` run, and writes that run's folder (checkpoints, metrics,
summary, curve), so `lerobot-eval`, `--resume=true` of one seed folder as a separate run and anything
reading a run folder read it unchanged. What the seeds share is the update: one `SeedBatch` step for all
of them per training step (`batched_seeds`), each on its own minibatch. Before each checkpoint the seed's
slice of the batched optimizer's state is copied into its trainer's optimizer, which the checkpoint saves;
a resume stacks those states back. The random draws inside the losses come from one batched stream
(`vmap(randomness="different")`), so they are not a separate run's: a seed's run is a run of its config,
not the bit-identical twin of a separate one.

The bookkeeping stays per seed and sequential (validation, env evaluations, checkpoints). A signal stops
every seed at the same safe point, each with its checkpoint.
"""

from __future__ import annotations

import copy
import shlex
from collections.abc import Sequence
from pathlib import Path

from lerobot.configs import parser
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK
from torch import Tensor

from lerobot_histcql.policies.config import ConfigValueError
from lerobot_histcql.training.batched_seeds import SeedBatch, stack_batches
from lerobot_histcql.training.checkpoints import checkpoint_step
from lerobot_histcql.training.config import FastTrainConfig
from lerobot_histcql.training.fast_train import FastTrainer, check_histcql_policy, run_trainers
from lerobot_histcql.training.interrupts import StopOnSignal, TrainingInterrupted
from lerobot_histcql.training.seed_flags import seed_output_dirs_flag, seeds_flag


def seed_dir(output_dir: Path, seed: int) -> Path:
    """Where seed `seed` of a batched run in `output_dir` writes its run folder."""
    return Path(output_dir) / f"seed{seed}"


def refuse_seed_with_seeds(argv: Sequence[str]) -> None:
    """`--seed` names one run's seed and `--seeds` several: given both, which one is meant is unclear.
    Likewise `--output_dir` and `--seed_output_dirs`: the seed folders are the whole output."""
    given = lambda name: parser.parse_arg(name, list(argv)) is not None  # noqa: E731
    if given("seeds") and given("seed"):
        raise ConfigValueError("--seed and --seeds are given together: pass the seeds only, --seeds=[0,1,2]")
    if given("seed_output_dirs") and given("output_dir"):
        raise ConfigValueError(
            "--output_dir and --seed_output_dirs are given together: the seed folders are the output, "
            "pass --seed_output_dirs only"
        )


def _check_seeds(cfg: FastTrainConfig) -> list[int]:
    """The seed list itself, refused before any work when it is empty or repeats a seed."""
    seeds = list(cfg.seeds or [])
    if not seeds:
        raise ConfigValueError("--seeds is an empty list: name at least one seed, e.g. --seeds=[0,1,2]")
    if repeated := sorted({s for s in seeds if seeds.count(s) > 1}):
        raise ConfigValueError(f"--seeds names seed {repeated[0]} more than once: each seed trains one run")
    dirs = cfg.seed_output_dirs
    if dirs is not None:
        if len(dirs) != len(seeds):
            raise ConfigValueError(
                f"--seed_output_dirs names {len(dirs)} folders for {len(seeds)} seeds: one folder per seed"
            )
        if len({Path(d).resolve() for d in dirs}) != len(dirs):
            raise ConfigValueError("--seed_output_dirs names a folder more than once: each seed has its own")
    return seeds


def _check_supported(cfg: FastTrainConfig) -> None:
    """What a batched run does not do (yet), refused on the validated config (the policy of a
    `--policy.path` and the optimizer preset are known only then), before any work."""
    check_histcql_policy(cfg)
    if cfg.scheduler is not None:
        raise ConfigValueError(
            f"--seeds with a learning-rate scheduler ({cfg.scheduler.type}) is not supported: the "
            "batched update steps one optimizer for all seeds and no scheduler"
        )
    if cfg.wandb.enable:
        raise ConfigValueError("--seeds with --wandb.enable=true is not supported: one wandb run per process")
    if cfg.policy.push_to_hub:
        raise ConfigValueError(
            "--seeds with --policy.push_to_hub=true is not supported: the seeds would push to one repo"
        )


def _seed_config(cfg: FastTrainConfig, seed: int, output_dir: Path) -> FastTrainConfig:
    """Seed `seed`'s config: a separate run's (`seed=S`, its own folder, no `seeds`); when `cfg.resume`,
    resumed from the checkpoint of that folder named as `--config_path`'s (`last`, or a step)."""
    seed_cfg = copy.deepcopy(cfg)
    seed_cfg.seed, seed_cfg.seeds, seed_cfg.output_dir = seed, None, output_dir
    seed_cfg.seed_output_dirs = None
    if cfg.resume:
        seed_cfg.checkpoint_path = output_dir / CHECKPOINTS_DIR / Path(cfg.checkpoint_path).name
        seed_cfg.policy.pretrained_path = seed_cfg.checkpoint_path / "pretrained_model"
    return seed_cfg


def _seed_dirs(cfg: FastTrainConfig, seeds: list[int]) -> list[Path]:
    """Each seed's run folder: `--seed_output_dirs`, else `<output_dir>/seed<S>` (`_batched_output_dir`).

    The explicit folders are checked as `--output_dir` is for one run: new ones for a new run (a
    separate run refuses an existing folder too), and on `--resume=true` the checkpoint `--config_path`
    names belongs to one of them."""
    if cfg.seed_output_dirs is None:
        output_dir = _batched_output_dir(cfg)
        return [seed_dir(output_dir, seed) for seed in seeds]
    dirs = [Path(d) for d in cfg.seed_output_dirs]
    if not cfg.resume:
        if existing := [d for d in dirs if d.is_dir()]:
            raise ConfigValueError(
                f"--seed_output_dirs: {existing[0]} already exists and --resume is false; name new folders"
            )
        return dirs
    run = Path(cfg.checkpoint_path).parent.parent  # <run>/checkpoints/<step> -> <run>
    if run.resolve() not in {d.resolve() for d in dirs}:
        raise ConfigValueError(
            f"--resume=true --seed_output_dirs: --config_path must name a checkpoint of one of the seed "
            f"folders ({', '.join(map(str, dirs))}), got one of {run}"
        )
    return dirs


def _batched_output_dir(cfg: FastTrainConfig) -> Path:
    """The folder holding the seed folders: `--output_dir`, or on `--resume=true` the folder around the
    seed folder whose checkpoint `--config_path` names (that config's `output_dir` is the seed's)."""
    if not cfg.resume:
        return Path(cfg.output_dir)
    run = Path(cfg.checkpoint_path).parent.parent  # <dir>/seed<S>/checkpoints/<step> -> <dir>/seed<S>
    if run.name != seed_dir(run.parent, cfg.seed).name:
        raise ConfigValueError(
            f"--resume=true --seeds continues a batched run: --config_path must name a checkpoint of one "
            f"of its seed folders (<output_dir>/seed<S>/checkpoints/...), got one of {run}"
        )
    return run.parent


class SeedsTrainer:
    """The seeds of one configuration: a `FastTrainer` each, one `SeedBatch` update for all per step."""

    def __init__(self, cfg: FastTrainConfig) -> None:
        self.seeds = _check_seeds(cfg)
        cfg.validate()  # once: resolves --policy.path, --config_path and the optimizer preset
        _check_supported(cfg)
        self.cfg = cfg
        self.seed_dirs = _seed_dirs(cfg, self.seeds)
        self.trainers = [
            FastTrainer(
                _seed_config(cfg, seed, folder),
                before_save=lambda step, s=s: self._copy_optimizer_state(s),
                validate=False,
            )
            for s, (seed, folder) in enumerate(zip(self.seeds, self.seed_dirs, strict=True))
        ]
        steps = {t.step for t in self.trainers}
        if len(steps) > 1:
            at = ", ".join(
                f"seed {seed} at step {t.step}" for seed, t in zip(self.seeds, self.trainers, strict=True)
            )
            raise ConfigValueError(
                f"--resume=true --seeds: the seeds' checkpoints are at different steps ({at}): resume them "
                f"from a step all of them saved, step {min(steps)} or earlier (--config_path="
                f"{self.seed_dirs[0]}/checkpoints/<step>/pretrained_model/"
                "train_config.json), or each seed folder as a separate run"
            )
        first = self.trainers[0]
        self.batch = SeedBatch([t.policy for t in self.trainers], optimizer_config=first.cfg.optimizer)
        if cfg.resume:
            self.batch.load_optimizer_states([t.optimizer for t in self.trainers])

    def _copy_optimizer_state(self, s: int) -> None:
        self.batch.copy_optimizer_state_to(s, self.trainers[s].optimizer)

    def update(self) -> None:
        """One step of every seed: each on a batch from its own generator and pre-processor, one update."""
        batches = [
            t.preprocessor(t.train_data.sample(t.cfg.batch_size, generator=t.generator))
            for t in self.trainers
        ]
        losses, info = self.batch.update(stack_batches(batches))
        for s, trainer in enumerate(self.trainers):
            trainer.step += 1
            trainer.metrics.add(
                trainer.step, losses[s], {k: v[s] for k, v in info.items() if isinstance(v, Tensor)}
            )

    def run(self, stop: StopOnSignal | None = None) -> dict[int, dict]:
        """Train every seed to `cfg.steps`; each seed's summary (also in its folder's `summary.json`)."""
        stop = stop or StopOnSignal()
        desc = f"train {self.cfg.policy.type} x{len(self.seeds)} seeds"
        summaries = run_trainers(self.trainers, self.update, stop, desc, self._stop_on)
        return dict(zip(self.seeds, summaries, strict=True))

    def _stop_on(self, interrupted: TrainingInterrupted) -> TrainingInterrupted:
        """Every seed saves its current step (they are at the same one); the one line to show."""
        for trainer in self.trainers:
            trainer.save_on_stop()
        first = self.trainers[0]
        last = first.output_dir / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
        if self.cfg.seed_output_dirs is None:
            where, dirs_flag = f"{self.seed_dirs[0].parent}/seed<S>/checkpoints/last", ""
        else:  # the resume needs the folders again: they are not in train_config.json
            where = "each seed folder's checkpoints/last"
            dirs_flag = " " + shlex.quote(seed_output_dirs_flag(self.seed_dirs))
        if last.is_dir():
            saved = f"checkpoints of step {checkpoint_step(last)} in {where}"
            how = f"continue with {first.resume_flags()} {seeds_flag(self.seeds)}{dirs_flag}"
        else:
            saved, how = "no checkpoint was written", "start it again"
        return TrainingInterrupted(
            interrupted.signum, f"interrupted by {first.stopped_where(interrupted)}: {saved}; {how}"
        )
