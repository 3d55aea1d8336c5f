"""`lerobot-histcql-train`: `lerobot-train`'s arguments and checkpoints, without its data bottleneck.

`lerobot-train` builds every window through `LeRobotDataset.__getitem__` (a few hundred windows/s on
two cores). Here the whole low-dimensional dataset sits on the training device as tensors
(`InMemoryWindowDataset`) and a batch of windows is one gather. The loop keeps every number on the
device (no `.item()` per step) and reads metrics back only when it logs.

Same `TrainPipelineConfig` (so the same flags), same checkpoint layout (`lerobot-eval
--policy.path=<out>/checkpoints/<step>/pretrained_model` loads it, `--resume=true` continues it), plus:
- the batch size defaults to 256 when `--batch_size` is not given (LeRobot's default is 8);
- with `--env.*`, an env evaluation every `--env_eval_freq` steps and at the end, tracking the maximum
  success rate over training (how the thesis reports it);
- with `--dataset.eval_split>0 --eval_steps=N`, a validation loss on the held-out episodes;
- a `checkpoints/best` checkpoint: lowest validation loss when there is a validation split (the
  thesis' choice for BC), otherwise highest env success rate;
- `metrics.jsonl` and `learning_curve.png` in the output folder, wandb when `--wandb.enable=true`,
  and a progress bar.
"""

import json
import logging
import math
import sys
import time
from collections import defaultdict
from pathlib import Path

import torch
from lerobot.common.train_utils import (
    get_step_checkpoint_dir,
    load_training_state,
    save_checkpoint,
    update_last_checkpoint,
)
from lerobot.configs import parser
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.factory import make_train_eval_datasets, resolve_delta_timestamps
from lerobot.optim.factory import make_optimizer_and_scheduler
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.import_utils import register_third_party_plugins
from lerobot.utils.random_utils import set_seed
from lerobot.utils.utils import init_logging
from tqdm import tqdm

from lerobot_histcql.data.in_memory import InMemoryWindowDataset
from lerobot_histcql.training.curves import MetricsLog, plot_learning_curve

DEFAULT_BATCH_SIZE = 256
BEST_DIR = "best"


def _flag_given(name: str, argv: list[str]) -> bool:
    return any(a == f"--{name}" or a.startswith(f"--{name}=") for a in argv)


def _processor_kwargs(cfg: TrainPipelineConfig, policy, dataset, device: torch.device) -> dict:
    """The same processor set-up as `lerobot-train` (fresh stats, or the checkpoint's on resume)."""
    kwargs: dict = {}
    pretrained = cfg.policy.pretrained_path
    if not pretrained or not cfg.resume:
        kwargs["dataset_stats"] = dataset.meta.stats
    if pretrained is not None:
        pre = {
            "device_processor": {"device": device.type},
            "normalizer_processor": {
                "features": {**policy.config.input_features, **policy.config.output_features},
                "norm_map": policy.config.normalization_mapping,
            },
            "rename_observations_processor": {"rename_map": cfg.rename_map},
        }
        post = {
            "unnormalizer_processor": {
                "features": policy.config.output_features,
                "norm_map": policy.config.normalization_mapping,
            }
        }
        if not cfg.resume:
            pre["normalizer_processor"]["stats"] = dataset.meta.stats
            post["unnormalizer_processor"]["stats"] = dataset.meta.stats
        kwargs["preprocessor_overrides"] = pre
        kwargs["postprocessor_overrides"] = post
    return kwargs


@torch.no_grad()
def validation_loss(
    policy, preprocessor, data: InMemoryWindowDataset, batch_size: int, seed: int = 0
) -> float:
    """Mean of the policy's training loss over every window of the held-out episodes.

    Sampling inside the loss (CQL's action samples) uses a fixed seed, so the figure is comparable
    between evaluations, and the training RNG stream is left untouched.
    """
    device = data.device
    devices = [device] if device.type == "cuda" else []
    was_training = policy.training
    policy.eval()
    total = torch.zeros((), device=device)
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        for start in range(0, len(data), batch_size):
            rows = torch.arange(start, min(start + batch_size, len(data)), device=device)
            loss, _ = policy.forward(preprocessor(data[rows]))
            total += loss.detach() * len(rows)
    policy.train(was_training)
    return float(total / max(len(data), 1))


def _env_eval(cfg, policy, preprocessor, postprocessor) -> dict:
    from lerobot.envs import close_envs, make_env, make_env_pre_post_processors
    from lerobot.scripts.lerobot_eval import eval_policy_all

    env_pre, env_post = make_env_pre_post_processors(env_cfg=cfg.env, policy_cfg=cfg.policy)
    envs = make_env(cfg.env, n_envs=cfg.eval.batch_size, use_async_envs=cfg.eval.use_async_envs)
    try:
        policy.eval()
        with torch.no_grad():
            info = eval_policy_all(
                envs=envs,
                policy=policy,
                env_preprocessor=env_pre,
                env_postprocessor=env_post,
                preprocessor=preprocessor,
                postprocessor=postprocessor,
                n_episodes=cfg.eval.n_episodes,
                videos_dir=None,
                max_episodes_rendered=0,
                start_seed=cfg.seed,
                max_parallel_tasks=cfg.env.max_parallel_tasks,
            )
    finally:
        close_envs(envs)
        policy.train()
    overall = info["overall"]
    return {"success_rate": overall["pc_success"] / 100.0, "avg_sum_reward": overall["avg_sum_reward"]}


def _check_env_composition(cfg: TrainPipelineConfig, policy) -> None:
    names = getattr(cfg.env, "feature_names", None)
    check = getattr(policy.config, "check_environment", None)
    if names and callable(check):
        check(names)


def _save(cfg, checkpoint_dir: Path, step: int, policy, optimizer, scheduler, pre, post) -> None:
    save_checkpoint(
        checkpoint_dir=checkpoint_dir,
        step=step,
        cfg=cfg,
        policy=policy,
        optimizer=optimizer,
        scheduler=scheduler,
        preprocessor=pre,
        postprocessor=post,
        num_processes=1,
        batch_size=cfg.batch_size,
    )


def train(cfg: TrainPipelineConfig, argv: list[str] | None = None) -> dict:
    """Run a training job; returns a summary (final metrics, best checkpoint, max success rate)."""
    argv = sys.argv[1:] if argv is None else argv
    if not _flag_given("batch_size", argv) and not cfg.resume:
        cfg.batch_size = DEFAULT_BATCH_SIZE
    cfg.validate()
    init_logging()
    if cfg.policy is None:
        raise ValueError("lerobot-histcql-train trains policies: pass --policy.type=... or --policy.path=...")
    if cfg.seed is not None:
        set_seed(cfg.seed)
    device = torch.device(cfg.policy.device)
    output_dir = Path(cfg.output_dir)

    # Data: LeRobot's own train / held-out split, then moved onto the device as tensors.
    dataset, eval_dataset = make_train_eval_datasets(cfg)
    delta = resolve_delta_timestamps(cfg.policy, dataset.meta)
    train_data = InMemoryWindowDataset(dataset, delta, device=device)
    val_data = InMemoryWindowDataset(eval_dataset, delta, device=device) if eval_dataset is not None else None

    policy = make_policy(cfg=cfg.policy, ds_meta=dataset.meta, rename_map=cfg.rename_map)
    if hasattr(policy, "metrics_as_floats"):
        policy.metrics_as_floats = False  # keep metrics on the device; read them back when logging
    if cfg.env is not None:
        _check_env_composition(cfg, policy)
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=cfg.policy,
        pretrained_path=cfg.policy.pretrained_path,
        **_processor_kwargs(cfg, policy, dataset, device),
    )
    optimizer, scheduler = make_optimizer_and_scheduler(cfg, policy)
    step = 0
    if cfg.resume:
        step, optimizer, scheduler = load_training_state(cfg.checkpoint_path, optimizer, scheduler)

    ckpt_root = output_dir / "checkpoints"
    log = MetricsLog(output_dir / "metrics.jsonl")
    best_file = ckpt_root / BEST_DIR / "best.json"
    best = json.loads(best_file.read_text()) if best_file.is_file() else {}
    best_by = "val/loss" if val_data is not None and cfg.eval_steps > 0 else "eval/success_rate"
    max_success = max((r["eval/success_rate"] for r in log.records if "eval/success_rate" in r), default=None)

    wandb_logger = None
    if cfg.wandb.enable and cfg.wandb.project:
        from lerobot.common.wandb_utils import WandBLogger

        wandb_logger = WandBLogger(cfg)

    generator = torch.Generator(device=device)
    generator.manual_seed((cfg.seed or 0) + step)
    grad_clip = float(getattr(cfg.optimizer, "grad_clip_norm", 0.0) or 0.0)
    has_update = callable(getattr(policy, "update", None))
    logging.info(
        f"lerobot-histcql-train: {cfg.policy.type}, {train_data.num_frames} train frames"
        f"{f', {val_data.num_frames} held-out' if val_data else ''}, batch {cfg.batch_size}, "
        f"steps {step}->{cfg.steps}, device {device}"
    )

    def maybe_update_best(metric: str, value: float, at_step: int) -> None:
        nonlocal best
        if metric != best_by or value is None or math.isnan(value):
            return
        better = (
            value < best.get("value", math.inf) if metric == "val/loss" else value > best.get("value", -1.0)
        )
        if better:
            best = {"metric": metric, "value": value, "step": at_step}
            _save(
                cfg, ckpt_root / BEST_DIR, at_step, policy, optimizer, scheduler, preprocessor, postprocessor
            )
            best_file.write_text(json.dumps(best))

    sums: dict[str, torch.Tensor] = defaultdict(lambda: torch.zeros((), device=device))
    n_acc = 0
    t_window, other_s = time.perf_counter(), 0.0
    policy.train()
    progress = tqdm(
        total=cfg.steps, initial=step, desc=f"train {cfg.policy.type}", unit="step", dynamic_ncols=True
    )
    while step < cfg.steps:
        batch = preprocessor(train_data.sample(cfg.batch_size, generator=generator))
        loss, info = policy.forward(batch)
        loss.backward()
        if grad_clip > 0:
            torch.nn.utils.clip_grad_norm_(policy.parameters(), grad_clip)
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        if scheduler is not None:
            scheduler.step()
        if has_update:
            policy.update()
        step += 1
        progress.update(1)

        # Accumulate on the device: no host round-trip until the next log line.
        sums["loss"] += loss.detach()
        for k, v in (info or {}).items():
            if isinstance(v, torch.Tensor):
                sums[k] += v.detach().float()
        n_acc += 1

        record: dict = {}
        if (cfg.log_freq > 0 and step % cfg.log_freq == 0) or step == cfg.steps:
            values = torch.stack(list(sums.values())).div(n_acc).tolist()  # the one sync of this window
            elapsed = time.perf_counter() - t_window - other_s  # training time only
            record |= {f"train/{k}": v for k, v in zip(sums.keys(), values, strict=True)}
            record["train/updates_per_s"] = n_acc / max(elapsed, 1e-9)
            progress.set_postfix(
                loss=f"{record['train/loss']:.3g}", ups=f"{record['train/updates_per_s']:.1f}"
            )
            sums.clear()
            n_acc = 0
            t_window, other_s = time.perf_counter(), 0.0
        t_other = time.perf_counter()
        if val_data is not None and cfg.eval_steps > 0 and (step % cfg.eval_steps == 0 or step == cfg.steps):
            record["val/loss"] = validation_loss(policy, preprocessor, val_data, cfg.batch_size)
            maybe_update_best("val/loss", record["val/loss"], step)
        if (
            cfg.env is not None
            and cfg.env_eval_freq > 0
            and (step % cfg.env_eval_freq == 0 or step == cfg.steps)
        ):
            ev = _env_eval(cfg, policy, preprocessor, postprocessor)
            max_success = ev["success_rate"] if max_success is None else max(max_success, ev["success_rate"])
            record |= {f"eval/{k}": v for k, v in ev.items()} | {"eval/max_success_rate": max_success}
            maybe_update_best("eval/success_rate", ev["success_rate"], step)
            logging.info(f"step {step}: success {ev['success_rate']:.2f} (max {max_success:.2f})")
        if cfg.save_checkpoint and ((cfg.save_freq > 0 and step % cfg.save_freq == 0) or step == cfg.steps):
            checkpoint_dir = get_step_checkpoint_dir(output_dir, cfg.steps, step)
            _save(cfg, checkpoint_dir, step, policy, optimizer, scheduler, preprocessor, postprocessor)
            update_last_checkpoint(checkpoint_dir)
        if record:
            record["step"] = step
            log.add(record)
            if wandb_logger is not None:
                wandb_logger.log_dict({k: v for k, v in record.items() if k != "step"}, step)
            if any(k.startswith(("val/", "eval/")) for k in record):
                plot_learning_curve(
                    log, output_dir / "learning_curve.png", f"{cfg.policy.type} on {cfg.dataset.repo_id}"
                )
        other_s += time.perf_counter() - t_other  # evaluation, checkpoints and plots are not training time
    progress.close()
    curve = plot_learning_curve(
        log, output_dir / "learning_curve.png", f"{cfg.policy.type} on {cfg.dataset.repo_id}"
    )
    summary = {
        "final": log.records[-1] if log.records else {},
        "best": best,
        "max_success_rate": max_success,
        "learning_curve": str(curve),
    }
    (output_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    logging.info(f"done: {json.dumps(summary)}")
    return summary


@parser.wrap()
def _cli(cfg: TrainPipelineConfig) -> dict:
    return train(cfg)


def main() -> None:
    register_third_party_plugins()
    _cli()


if __name__ == "__main__":
    main()
