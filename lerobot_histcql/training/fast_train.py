"""`lerobot-histcql-train`: `lerobot-train`'s arguments and checkpoints, without its data bottleneck.

`lerobot-train` builds every window through `LeRobotDataset.__getitem__` (a few hundred windows/s on
two cores). Here the whole low-dimensional dataset sits on the training device as tensors
(`InMemoryWindowDataset`) and a batch of windows is one gather. The loop keeps every number on the
device (no `.item()` per step) and reads metrics back only when it logs.

Same flags (`FastTrainConfig`, whose batch size defaults to 256), same checkpoint layout
(`lerobot-eval --policy.path=<out>/checkpoints/last/pretrained_model` loads it, `--resume=true`
continues it), plus:
- with `--env.*`, an env evaluation every `--env_eval_freq` steps and at the end, each on its own
  seeds with one rollout video, tracking the maximum success rate over training (how the thesis
  reports it);
- with `--dataset.eval_split>0 --eval_steps=N`, a validation loss on the held-out episodes;
- `checkpoints/best`: lowest validation loss when there is a validation split (the thesis' choice for
  BC), otherwise highest env success rate;
- checkpoints published atomically, and a clear stop when a loss term or a parameter turns non-finite;
- `--drop_non_finite=true`: a dataset with NaN or infinities trains without the windows over them
  (refused in one line otherwise, as by `lerobot-train`);
- with `--policy.freeze_vision_encoder=true`, every camera frame encoded once by the frozen encoder
  when the data is loaded, the batches carrying those features instead of frames (`_cache_camera_features`);
- `--seeds=[0,1,2]`: the configuration trained for each seed in one process, one batched update for all
  of them per step, seed S into `<output_dir>/seed<S>/` as a separate `--seed=S` run writes it
  (`seeds_train`);
- `metrics.jsonl`, `summary.json` and `learning_curve.png` in the output folder, wandb when
  `--wandb.enable=true`, a progress bar, and `--policy.push_to_hub=true` as in `lerobot-train`.
"""

import json
import logging
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import torch
from lerobot.common.train_utils import load_training_state
from lerobot.configs import NormalizationMode, parser
from lerobot.datasets.factory import make_train_eval_datasets, resolve_delta_timestamps
from lerobot.optim.factory import make_optimizer_and_scheduler
from lerobot.policies.factory import make_policy
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK
from lerobot.utils.import_utils import register_third_party_plugins
from lerobot.utils.random_utils import set_seed
from lerobot.utils.utils import init_logging
from tqdm import tqdm

from lerobot_histcql.atomic import atomic_write_json
from lerobot_histcql.data.in_memory import (
    FRAMES_CHECKED,
    InMemoryWindowDataset,
    NonFiniteDataError,
    finite_frame_stats,
)
from lerobot_histcql.diagnostics import CriticDiagnostics
from lerobot_histcql.envs.base import NamedStateEnvConfig
from lerobot_histcql.model_card import SUMMARY_FILE
from lerobot_histcql.networks import encoded_camera_key
from lerobot_histcql.policies import POLICY_TYPES
from lerobot_histcql.policies.base import HistcqlPolicy
from lerobot_histcql.policies.config import (
    ConfigValueError,
    DatasetFeatureError,
    HistcqlConfig,
    VisualFeatureError,
)
from lerobot_histcql.training.checkpoints import (
    BestTracker,
    BrokenCheckpointError,
    CheckpointWriteError,
    CheckpointWriter,
    ResumeMismatchError,
    check_resumed_network,
    check_resumed_type,
    checkpoint_step,
    remove_unpublished_checkpoints,
    resume_checkpoint,
)
from lerobot_histcql.training.config import FastTrainConfig
from lerobot_histcql.training.curves import MetricsLog, plot_learning_curve
from lerobot_histcql.training.evaluation import EnvEvaluator, validation_loss
from lerobot_histcql.training.interrupts import StopOnSignal, TrainingInterrupted
from lerobot_histcql.training.metrics import (
    NonFiniteTrainingError,
    WindowMetrics,
    raise_if_parameters_non_finite,
)
from lerobot_histcql.training.processors import make_training_processors
from lerobot_histcql.warm_start import WARM_START_KEY, is_warm_start, method_max_success


class UnsupportedPolicyError(ValueError):
    """The policy type is not one of this package's (the trainer relies on `HistcqlPolicy`)."""


def is_due(step: int, freq: int, last_step: int) -> bool:
    """The trainer's schedule: every `freq` steps (none with freq 0) and at the last step."""
    return (freq > 0 and step % freq == 0) or step == last_step


def check_histcql_policy(cfg: FastTrainConfig) -> None:
    """The trainer relies on `HistcqlPolicy`: a policy of another package is for `lerobot-train`."""
    if cfg.policy is None:
        raise ValueError("lerobot-histcql-train trains policies: pass --policy.type=... or --policy.path=...")
    if not isinstance(cfg.policy, HistcqlConfig):
        raise UnsupportedPolicyError(
            f"policy type '{cfg.policy.type}' is not one of this package's ({', '.join(POLICY_TYPES)}): "
            "train it with lerobot-train"
        )


class UpdateTimer:
    """Seconds of a log window spent in updates: its wall time less that of the bookkeeping in it."""

    def __init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        self.start, self.other_s = time.perf_counter(), 0.0

    def updates_s(self) -> float:
        return time.perf_counter() - self.start - self.other_s

    @contextmanager
    def not_training(self) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.other_s += time.perf_counter() - start


def run_trainers(
    trainers: Sequence["FastTrainer"],
    update: Callable[[], None],
    stop: StopOnSignal,
    desc: str,
    on_stop: Callable[[TrainingInterrupted], TrainingInterrupted],
) -> list[dict]:
    """Train `trainers` (see `train_loop`) with one progress bar, then finish each; their summaries.

    A signal raises `on_stop(interrupted)`, which saves what the stop keeps and gives the line to show.
    """
    first = trainers[0]
    progress = tqdm(total=first.cfg.steps, initial=first.step, desc=desc, unit="step", dynamic_ncols=True)
    for trainer in trainers:
        trainer.policy.train()
        trainer.saved_step = trainer.step if trainer.cfg.resume else None
    try:
        with stop.deferred():
            train_loop(trainers, update, stop, progress)
    except TrainingInterrupted as e:
        progress.close()
        raise on_stop(e) from None
    progress.close()
    with stop.deferred():  # a signal now changes nothing: the training is complete
        return [trainer._finish() for trainer in trainers]


def train_loop(
    trainers: Sequence["FastTrainer"], update: Callable[[], None], stop: StopOnSignal, progress: tqdm
) -> None:
    """Train `trainers` (one run, or the seeds of a batched run, all at one step) to their last step;
    `update()` advances every one of them by one step.

    Every trainer's evaluations of a step come before any of its checkpoints, so a stop inside an
    evaluation leaves all of them at the same last checkpoint.
    """
    first = trainers[0]
    timer = UpdateTimer()
    for trainer in trainers:
        trainer.step_complete = True
    while first.step < first.cfg.steps:
        stop.raise_if_requested()  # the safe point: everything belongs to the trainers' step
        for trainer in trainers:
            trainer.step_complete = False
        update()
        progress.update(1)
        updates_s = timer.updates_s()
        with timer.not_training():  # evaluations, checkpoints and plots are not training time
            records = [trainer.evaluate_step(stop, updates_s) for trainer in trainers]
            for trainer, record in zip(trainers, records, strict=True):
                trainer.save_step(record)
        if logged := [r for r in records if "train/loss" in r]:
            loss = sum(r["train/loss"] for r in logged) / len(logged)
            progress.set_postfix(loss=f"{loss:.3g}", ups=f"{logged[0]['train/updates_per_s']:.1f}")
            timer.restart()
    stop.raise_if_requested()


class FastTrainer:
    """One training run: `__init__` sets it up (or resumes it), `run` trains, evaluates and saves.

    `before_publish(staging, step)` runs inside every checkpoint save, once the checkpoint is complete
    in its staging folder and before it is renamed into place (see `CheckpointWriter`); `before_save(step)`
    runs before each save once the policy is checked finite (a batched run copies the seed's optimizer
    state in). `validate=False` takes `cfg` as already validated (`cfg.validate()` reads the command line
    again, which would point every seed of a batched run at the first seed's checkpoint).
    """

    def __init__(
        self,
        cfg: FastTrainConfig,
        before_publish: Callable[[Path, int], None] = lambda staging, step: None,
        before_save: Callable[[int], None] = lambda step: None,
        validate: bool = True,
    ) -> None:
        if cfg.seeds is not None:
            raise ConfigValueError(
                "FastTrainer trains one seed: --seeds runs go through train() (SeedsTrainer)"
            )
        if cfg.seed_output_dirs is not None:
            raise ConfigValueError("--seed_output_dirs names the folders of --seeds' seeds: pass --seeds too")
        if validate:
            cfg.validate()
        check_histcql_policy(cfg)
        lr = getattr(cfg.optimizer, "lr", None)
        if lr is not None and not lr >= 0:
            raise ConfigValueError(f"--optimizer.lr must be a learning rate >= 0, got {lr}")
        if cfg.seed is not None:
            set_seed(cfg.seed)
        self.cfg = cfg
        self.device = torch.device(cfg.policy.device)
        self.output_dir = Path(cfg.output_dir)
        remove_unpublished_checkpoints(self.output_dir / CHECKPOINTS_DIR)
        if cfg.resume:
            self._use_complete_checkpoint()
        self._load_data()
        self._build_policy()
        self._cache_camera_features()
        self._start_or_resume()
        self._open_outputs(before_publish, before_save)
        logging.info(
            f"lerobot-histcql-train: {cfg.policy.type}, {self.train_data.num_frames} train frames"
            f"{f', {self.val_data.num_frames} held-out' if self.val_data else ''}, batch {cfg.batch_size}, "
            f"steps {self.step}->{cfg.steps}, device {self.device}"
        )

    def _use_complete_checkpoint(self) -> None:
        """Resume from `cfg.checkpoint_path` if it is complete, else from the newest complete one."""
        checkpoint = resume_checkpoint(Path(self.cfg.checkpoint_path))
        if checkpoint != Path(self.cfg.checkpoint_path):
            self.cfg.checkpoint_path = checkpoint
            self.cfg.policy.pretrained_path = checkpoint / "pretrained_model"
        check_resumed_network(self.cfg.policy, checkpoint)

    def _load_data(self) -> None:
        """LeRobot's own train / held-out split, moved onto the device as tensors."""
        if self.cfg.dataset.episodes is not None and len(self.cfg.dataset.episodes) == 0:
            raise ConfigValueError("--dataset.episodes is an empty list: name at least one episode")
        dataset, eval_dataset = make_train_eval_datasets(self.cfg)
        self.dataset_meta = dataset.meta
        _check_windows_fit(self.cfg.policy, dataset)
        _check_batch_fits(self.cfg.batch_size, dataset, eval_dataset)
        delta = resolve_delta_timestamps(self.cfg.policy, dataset.meta)
        drop = self.cfg.drop_non_finite
        self.train_data = InMemoryWindowDataset(dataset, delta, device=self.device, drop_non_finite=drop)
        if self.cfg.batch_size > self.train_data.num_frames:  # sampling is with replacement: allowed
            logging.warning(
                f"--batch_size={self.cfg.batch_size} is larger than the {self.train_data.num_frames} "
                "training frames: each batch repeats frames"
            )
        self.val_data = None
        if eval_dataset is not None:
            self.val_data = InMemoryWindowDataset(
                eval_dataset, delta, device=self.device, drop_non_finite=drop
            )
        held = [(n, d) for n, d in (("train", self.train_data), ("held-out", self.val_data)) if d is not None]
        for split, data in held:
            if dropped := data.describe_dropped():
                logging.warning(f"--drop_non_finite: {split} episodes: {dropped}")
        # LeRobot's statistics cover every frame: NaN for a feature with a NaN frame, dropped or not loaded
        # (`--dataset.episodes`); for those features, the statistics of the frames trained on.
        if self.dataset_meta.stats is not None:
            self.dataset_meta.stats = finite_frame_stats(self.dataset_meta.stats, [d for _, d in held])
        setattr(self.dataset_meta, FRAMES_CHECKED, True)  # the frames trained on were checked above

    def _build_policy(self) -> None:
        """Policy, processors, optimizer and scheduler, as `lerobot-train` makes them."""
        cfg = self.cfg
        # A `HistcqlPolicy` (the config was checked): the trainer uses only what that base documents.
        self.policy: HistcqlPolicy = make_policy(
            cfg=cfg.policy, ds_meta=self.dataset_meta, rename_map=cfg.rename_map
        )
        self.policy.metrics_as_floats = False  # keep metrics on the device; read them back when logging
        if isinstance(cfg.env, NamedStateEnvConfig) and cfg.env.feature_names:
            self.policy.check_environment(
                cfg.env.feature_names
            )  # fail before training, not at the first rollout
        self.preprocessor, self.postprocessor = make_training_processors(
            cfg, self.policy, self.dataset_meta, self.device
        )
        self.optimizer, self.scheduler = make_optimizer_and_scheduler(cfg, self.policy)
        self.diagnostics = CriticDiagnostics.for_policy(self.policy, self.train_data)
        self.grad_clip = float(getattr(cfg.optimizer, "grad_clip_norm", 0.0) or 0.0)

    def _cache_camera_features(self) -> None:
        """With a frozen camera encoder, each frame of each camera of both splits encoded once, here, and
        the uint8 frames dropped: the training batches carry those features instead (`InMemoryWindowDataset.
        cache_camera_features`), so an update costs about what a low-dimensional one does. Rollouts still
        encode the env's frames, one encoder pass per step.

        The frames are encoded as the dataset gives them, before the pre-processor: right only when the
        pre-processor leaves them as they are (`VISUAL: IDENTITY`, the default); any other mapping is
        refused here, not applied (`lerobot-train` runs the frozen encoder on each normalised batch)."""
        encoder = self.policy.frozen_cameras
        if encoder is None:
            return
        policy_cfg = self.cfg.policy
        mode = NormalizationMode(policy_cfg.normalization_mapping.get("VISUAL", NormalizationMode.IDENTITY))
        if mode is not NormalizationMode.IDENTITY:
            raise ConfigValueError(
                f"{policy_cfg.type}: --policy.freeze_vision_encoder=true: lerobot-histcql-train encodes each "
                "frame once, as the dataset holds it, which needs the frames fed as they are (VISUAL: "
                f"IDENTITY in --policy.normalization_mapping, the default), found VISUAL: {mode.value}; "
                "lerobot-train runs the frozen encoder on each normalised batch instead"
            )
        start = time.perf_counter()
        for data in (d for d in (self.train_data, self.val_data) if d is not None):
            names = {cam: self.cfg.rename_map.get(cam, cam) for cam in data.frames}  # dataset -> policy key
            names = {cam: name for cam, name in names.items() if name in encoder.keys}
            held = sum(f.numel() * f.element_size() for f in data.frames.values())

            def encode(frames: dict[str, torch.Tensor], names=names) -> dict[str, torch.Tensor]:
                out = encoder.camera_features({names[cam]: f for cam, f in frames.items()})
                return {cam: out[names[cam]] for cam in frames}

            data.cache_camera_features(encode, {cam: encoded_camera_key(n) for cam, n in names.items()})
            kept = sum(f.numel() * f.element_size() for f in data.camera_features.values())
            logging.info(
                f"frozen camera encoder: {data.num_frames} frames x {len(names)} cameras encoded once "
                f"({time.perf_counter() - start:.1f} s so far); {held / 2**20:.0f} MiB of uint8 frames "
                f"replaced by {kept / 2**20:.1f} MiB of features"
            )

    def _start_or_resume(self) -> None:
        """Step 0, or the checkpoint's step, optimizer, scheduler and RNG states with `--resume=true`."""
        self.step = 0
        if self.cfg.resume:
            self.step, self.optimizer, self.scheduler = load_training_state(
                self.cfg.checkpoint_path, self.optimizer, self.scheduler
            )
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed((self.cfg.seed or 0) + self.step)

    def _open_outputs(
        self, before_publish: Callable[[Path, int], None], before_save: Callable[[int], None]
    ) -> None:
        """Metrics log, checkpoint writer, best-checkpoint record, env evaluator and wandb."""
        cfg = self.cfg
        self.log = MetricsLog(self.output_dir / "metrics.jsonl")
        # Records after the resumed checkpoint belong to the abandoned continuation: not this run's.
        self.evaluations = [
            self._evaluation_entry(r["step"], {k.removeprefix("eval/"): v for k, v in r.items()})
            for r in self.log.records
            if "eval/success_rate" in r and r["step"] <= self.step
        ]
        self.metrics = WindowMetrics(self.device)
        self.writer = CheckpointWriter(
            cfg,
            self.policy,
            self.optimizer,
            self.scheduler,
            self.preprocessor,
            self.postprocessor,
            before_save=lambda step: (self._raise_if_diverged(step), before_save(step)),
            before_publish=before_publish,
        )
        self.best = BestTracker(
            self.output_dir / CHECKPOINTS_DIR, self.val_data is not None and cfg.eval_steps > 0
        )
        self.env_evaluator = EnvEvaluator(cfg, done=len(self.evaluations)) if cfg.env is not None else None
        self.wandb_logger = None
        if cfg.wandb.enable and cfg.wandb.project:
            from lerobot.common.wandb_utils import WandBLogger

            self.wandb_logger = WandBLogger(cfg)

    # ---- the loop ------------------------------------------------------------------------------------

    def run(self, stop: StopOnSignal | None = None) -> dict:
        """Train to `cfg.steps`; returns the summary also written to `summary.json`.

        With `stop` (installed signal handlers), SIGINT/SIGTERM end the loop between two steps with a
        checkpoint of the current step, or during an env evaluation without one (that evaluation is
        then done again on resume), raising `TrainingInterrupted` with the message to show.
        """
        stop = stop or StopOnSignal()  # not entered: no handlers, never interrupts
        [summary] = run_trainers(
            [self], self.update_policy, stop, f"train {self.cfg.policy.type}", self._stop_on
        )
        return summary

    def evaluate_step(self, stop: StopOnSignal, updates_s: float) -> dict:
        """The bookkeeping of `self.step` that reads the policy: the log window, the validation loss and
        the env evaluation (rollouts are interruptible: they change no training state), and the best
        checkpoint they may make. Returns the record so far."""
        cfg = self.cfg
        record: dict = {}
        if is_due(self.step, cfg.log_freq, cfg.steps):
            record |= self._read_window(updates_s=updates_s)
        if self.val_data is not None and cfg.eval_steps > 0 and is_due(self.step, cfg.eval_steps, cfg.steps):
            record |= self._validate()
        if (
            self.env_evaluator is not None
            and cfg.env_eval_freq > 0
            and is_due(self.step, cfg.env_eval_freq, cfg.steps)
        ):
            with stop.immediate():  # rollouts change no training state: stop within seconds
                record |= self._evaluate_in_env()
        return record

    def save_step(self, record: dict) -> None:
        """The rest of `self.step`'s bookkeeping: its checkpoint when due and its record; then the step is
        complete (a stop saves it)."""
        cfg = self.cfg
        if cfg.save_checkpoint and is_due(self.step, cfg.save_freq, cfg.steps):
            self.writer.save_step(self.step)
            self.saved_step = self.step
        if record:
            self._write_record(record)
        self.step_complete = True

    def save_on_stop(self) -> None:
        """On a stop, save the current step if it is complete and not saved yet."""
        if self.step_complete and self.cfg.save_checkpoint and self.saved_step != self.step and self.step > 0:
            self.writer.save_step(self.step)
            self.saved_step = self.step

    def stopped_where(self, interrupted: TrainingInterrupted) -> str:
        if not self.step_complete:
            return f"{interrupted.signal_name} in the env evaluation of step {self.step}"
        return f"{interrupted.signal_name} at step {self.step}"

    def _stop_on(self, interrupted: TrainingInterrupted) -> TrainingInterrupted:
        """Save the current step if it is complete and not saved yet; the one line to show."""
        self.save_on_stop()
        last = self.output_dir / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
        if last.is_dir():
            saved = f"checkpoint {last.resolve()} (step {checkpoint_step(last)})"
            how = f"continue with {self.resume_flags()}"
        else:
            saved, how = "no checkpoint was written", "start it again"
        return TrainingInterrupted(
            interrupted.signum, f"interrupted by {self.stopped_where(interrupted)}: {saved}; {how}"
        )

    def resume_flags(self) -> str:
        """The flags that continue this run from its last checkpoint."""
        last = self.output_dir / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
        return f"--config_path={last / 'pretrained_model' / 'train_config.json'} --resume=true" + (
            " --drop_non_finite=true" if self.cfg.drop_non_finite else ""
        )

    def update_policy(self) -> None:
        """One gradient step on a batch sampled from the in-memory windows (as `lerobot-train`'s)."""
        batch = self.preprocessor(self.train_data.sample(self.cfg.batch_size, generator=self.generator))
        loss, info = self.policy.forward(batch)
        loss.backward()
        if self.grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.grad_clip)
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        if self.scheduler is not None:
            self.scheduler.step()
        self.policy.update()
        self.step += 1
        self.metrics.add(self.step, loss, info)  # stays on the device

    def _raise_if_diverged(self, step: int) -> None:
        last = self.output_dir / CHECKPOINTS_DIR / LAST_CHECKPOINT_LINK
        hint = (
            f"the last good checkpoint is {last} (step {checkpoint_step(last)})"
            if last.exists()
            else "no checkpoint was written"
        )
        self.metrics.raise_if_non_finite(hint)
        raise_if_parameters_non_finite(self.policy, step, hint)

    def _read_window(self, updates_s: float) -> dict:
        count = self.metrics.count
        self._raise_if_diverged(self.step)
        record = {f"train/{k}": v for k, v in self.metrics.read().items()}
        record["train/updates_per_s"] = count / max(updates_s, 1e-9)
        if self.diagnostics is not None:
            record |= self.diagnostics(self.policy, self.preprocessor)
        return record

    def _validate(self) -> dict:
        loss = validation_loss(self.policy, self.preprocessor, self.val_data, self.cfg.batch_size)
        self._offer_best("val/loss", loss)
        return {"val/loss": loss}

    def _evaluate_in_env(self) -> dict:
        ev = self.env_evaluator(self.policy, self.preprocessor, self.postprocessor, self.step)
        entry = self._evaluation_entry(self.step, ev)
        warm_start = entry.get(WARM_START_KEY, False)
        self.evaluations.append(entry)
        max_success = method_max_success(self.evaluations)
        logging.info(
            f"step {self.step}: success {ev['success_rate']:.2f} over {ev['n_episodes']} episodes from seed "
            f"{ev['start_seed']}" + (" (BC warm start)" if warm_start else f" (max {max_success:.2f})")
        )
        if not warm_start:
            self._offer_best("eval/success_rate", ev["success_rate"])
        if self.wandb_logger is not None and ev["video"]:
            self.wandb_logger.log_video(str(self.output_dir / ev["video"]), self.step, mode="eval")
        record = {f"eval/{k}": v for k, v in ev.items()}
        return record if max_success is None else record | {"eval/max_success_rate": max_success}

    def _evaluation_entry(self, step: int, ev: dict) -> dict:
        """One evaluation as the summary lists it, from a fresh one or from a logged record on resume;
        marked when it falls in the BC warm start (`lerobot_histcql.warm_start`)."""
        entry = {
            "step": step,
            **{k: ev.get(k) for k in ("success_rate", "n_episodes", "start_seed", "video")},
        }
        if is_warm_start(step, self.policy.warm_start_steps):
            entry[WARM_START_KEY] = True
        return entry

    def _offer_best(self, metric: str, value: float) -> None:
        if self.best.improves(metric, value):
            self.writer.save_best(self.step, self.best.record(metric, value, self.step))

    def _write_record(self, record: dict) -> None:
        record["step"] = self.step
        self.log.add(record)
        if self.wandb_logger is not None:
            self._log_to_wandb(record)
        if any(k.startswith(("val/", "eval/")) for k in record):
            self._plot()

    def _log_to_wandb(self, record: dict) -> None:
        """Under wandb's `train/` and `eval/` sections, the validation loss as `eval/eval_loss` as
        `lerobot-train` logs it; the video path is left out (the video itself is logged as media)."""
        train = {k.removeprefix("train/"): v for k, v in record.items() if k.startswith("train/")}
        evaluation = {
            k.removeprefix("eval/"): v
            for k, v in record.items()
            if k.startswith("eval/") and k != "eval/video"
        }
        if "val/loss" in record:
            evaluation["eval_loss"] = record["val/loss"]
        if train:
            self.wandb_logger.log_dict(train, self.step, mode="train")
        if evaluation:
            self.wandb_logger.log_dict(evaluation, self.step, mode="eval")

    def _plot(self) -> Path:
        title = f"{self.cfg.policy.type} on {self.cfg.dataset.repo_id}"
        return plot_learning_curve(self.log, self.output_dir / "learning_curve.png", title)

    # ---- the end -------------------------------------------------------------------------------------

    def _finish(self) -> dict:
        summary = {
            "final": self.log.records[-1] if self.log.records else {},
            "best": self.best.info,
            "max_success_rate": method_max_success(self.evaluations),
            "evaluations": self.evaluations,
            "learning_curve": str(self._plot()),
        }
        atomic_write_json(self.output_dir / SUMMARY_FILE, summary)
        logging.info(f"done: {json.dumps({k: v for k, v in summary.items() if k != 'evaluations'})}")
        if self.cfg.policy.push_to_hub:
            self._push_to_hub()
        return summary

    def _push_to_hub(self) -> None:
        """As `lerobot-train`: weights, config and model card (which reads `summary.json`), processors."""
        self.policy.push_model_to_hub(self.cfg, dataset_meta=self.dataset_meta)
        self.preprocessor.push_to_hub(self.cfg.policy.repo_id)
        self.postprocessor.push_to_hub(self.cfg.policy.repo_id)


def _check_batch_fits(batch_size: int, dataset, eval_dataset) -> None:
    """A batch larger than every frame the run reads (both splits) is a mistake, not a sampling choice.

    A batch larger than the training split alone is allowed: sampling is with replacement.
    """
    if batch_size < 1:
        raise ConfigValueError(f"--batch_size must be >= 1, got {batch_size}")
    total = dataset.num_frames + (eval_dataset.num_frames if eval_dataset is not None else 0)
    if batch_size > total:
        raise ConfigValueError(
            f"--batch_size={batch_size} is larger than the whole dataset ({total} frames"
            f"{', held-out episodes included' if eval_dataset is not None else ''}): "
            f"pass --batch_size={total} or less"
        )


def _check_windows_fit(policy: HistcqlConfig, dataset) -> None:
    """A history window longer than every episode would be all padding: refuse it before any update."""
    offsets = [d for d in (policy.observation_delta_indices or [0]) if d is not None]
    span = max(offsets) - min(offsets) + 1
    episodes = dataset.meta.episodes
    selected = set(dataset.episodes) if dataset.episodes is not None else None
    lengths = [
        int(to) - int(start)
        for e, start, to in zip(
            episodes["episode_index"],
            episodes["dataset_from_index"],
            episodes["dataset_to_index"],
            strict=True,
        )
        if selected is None or int(e) in selected
    ]
    if lengths and span > max(lengths):
        raise ConfigValueError(
            f"{policy.type}: --policy.sequence_length={getattr(policy, 'sequence_length', '?')} reads windows "
            f"of {span} frames, longer than every episode of the dataset (the longest has {max(lengths)})"
        )


def train(cfg: FastTrainConfig) -> dict:
    """Run a training job; returns a summary (final metrics, evaluations, best checkpoint, max success).

    SIGINT / SIGTERM stop it cleanly (`lerobot_histcql.training.interrupts`): `TrainingInterrupted`.
    With `cfg.seeds`, every seed's run in one process (`seeds_train`); a dict of their summaries by seed.
    """
    init_logging()
    with StopOnSignal() as stop:
        if cfg.seeds is not None:
            from lerobot_histcql.training.seeds_train import SeedsTrainer  # it builds on this module

            return SeedsTrainer(cfg).run(stop)
        return FastTrainer(cfg).run(stop)


@parser.wrap()
def _cli(cfg: FastTrainConfig) -> dict:
    return train(cfg)


def _resume_from_a_complete_checkpoint(argv: list[str]) -> list[str]:
    """`argv` with `--config_path` moved to the newest complete checkpoint when `--resume=true` names an
    incomplete one: the config parser reads its `train_config.json` before the trainer could check it."""
    config_path = parser.parse_arg("config_path", argv)
    if str(parser.parse_arg("resume", argv)).lower() not in ("true", "1", "yes") or not config_path:
        return argv
    path = Path(config_path)
    checkpoint = path.parent.parent if path.name == "train_config.json" else path.parent
    chosen = resume_checkpoint(checkpoint)
    check_resumed_type(parser.parse_arg("policy.type", argv), chosen)  # before the parser meets it
    if chosen == checkpoint:
        return argv
    new_path = f"--config_path={chosen / 'pretrained_model' / 'train_config.json'}"
    return [new_path if a.startswith("--config_path") else a for a in argv if a != config_path]


def main() -> None:
    init_logging()
    register_third_party_plugins()
    try:
        from lerobot_histcql.training.seeds_train import refuse_seed_with_seeds

        refuse_seed_with_seeds(sys.argv[1:])
        sys.argv[1:] = _resume_from_a_complete_checkpoint(sys.argv[1:])
        _cli()
    except TrainingInterrupted as e:
        print(f"lerobot-histcql-train: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    except VisualFeatureError as e:  # an input error: exit 2
        print(f"lerobot-histcql-train: error: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    except (
        NonFiniteTrainingError,
        DatasetFeatureError,
        UnsupportedPolicyError,
        BrokenCheckpointError,
        CheckpointWriteError,
        ConfigValueError,
        NonFiniteDataError,
        ResumeMismatchError,
    ) as e:
        sys.exit(f"lerobot-histcql-train: error: {e}")


if __name__ == "__main__":
    main()
