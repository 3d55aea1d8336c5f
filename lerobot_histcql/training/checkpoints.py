"""Checkpoints in `lerobot-train`'s layout, published atomically, and the choice of the `best` one.

LeRobot's `save_checkpoint` writes each checkpoint into a hidden staging folder beside its final
place; a complete folder is then renamed into place, and the `last` and `best` symlinks are switched
with one `os.replace`. Killing the trainer at any moment therefore leaves `last` pointing at a complete
checkpoint that `lerobot-eval` loads and `--resume=true` continues; the next start removes the stale
staging folders.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from lerobot.common.train_utils import get_step_checkpoint_dir, get_step_identifier, save_checkpoint
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK

STAGING_PREFIX = ".staging-"
BEST_LINK = "best"
BEST_INFO_FILE = "best.json"


def remove_unpublished_checkpoints(checkpoints_dir: Path) -> list[Path]:
    """Delete the staging folders and links a killed run left behind; returns what was removed."""
    stale = sorted(checkpoints_dir.glob(f"{STAGING_PREFIX}*")) if checkpoints_dir.is_dir() else []
    for path in stale:
        if path.is_symlink() or path.is_file():
            path.unlink()
        else:
            shutil.rmtree(path)
    if stale:
        logging.info(f"removed {len(stale)} unfinished checkpoint folder(s) of an interrupted run")
    return stale


def point_link(link: Path, target_name: str) -> None:
    """Make `link` a relative symlink to the sibling `target_name`, atomically (one rename)."""
    tmp = link.with_name(f"{STAGING_PREFIX}link-{link.name}-{os.getpid()}")
    tmp.unlink(missing_ok=True)
    tmp.symlink_to(target_name)
    if link.is_dir() and not link.is_symlink():  # a plain folder cannot be replaced by a rename
        shutil.rmtree(link)
    os.replace(tmp, link)


def publish_folder(staging: Path, final: Path) -> None:
    """Rename the complete `staging` folder to `final`, replacing an older folder of that name."""
    if not final.exists():
        os.rename(staging, final)
        return
    old = final.with_name(f"{STAGING_PREFIX}old-{final.name}-{os.getpid()}")
    os.rename(final, old)
    os.rename(staging, final)
    shutil.rmtree(old)


class CheckpointWriter:
    """Saves the run's policy, processors and training state; `save_step` moves `last`, `save_best` `best`.

    `before_save(step)` runs first and may raise: a checkpoint of a diverged policy is never written.
    `before_publish(staging, step)` runs once the checkpoint is complete in its staging folder, just
    before it is renamed into place (the tests kill the trainer there).
    """

    def __init__(
        self,
        cfg,
        policy,
        optimizer,
        scheduler,
        preprocessor,
        postprocessor,
        before_save: Callable[[int], None] = lambda step: None,
        before_publish: Callable[[Path, int], None] = lambda staging, step: None,
    ) -> None:
        self.cfg = cfg
        self.output_dir = Path(cfg.output_dir)
        self.root = self.output_dir / CHECKPOINTS_DIR
        self._parts = (policy, optimizer, scheduler, preprocessor, postprocessor)
        self._before_save = before_save
        self._before_publish = before_publish

    def _write(self, final: Path, step: int, extra: dict[str, dict] | None = None) -> None:
        self._before_save(step)
        policy, optimizer, scheduler, preprocessor, postprocessor = self._parts
        staging = final.with_name(f"{STAGING_PREFIX}{final.name}-{os.getpid()}")
        if staging.exists():
            shutil.rmtree(staging)
        save_checkpoint(
            checkpoint_dir=staging,
            step=step,
            cfg=self.cfg,
            policy=policy,
            optimizer=optimizer,
            scheduler=scheduler,
            preprocessor=preprocessor,
            postprocessor=postprocessor,
            num_processes=1,
            batch_size=self.cfg.batch_size,
        )
        for name, content in (extra or {}).items():
            (staging / name).write_text(json.dumps(content))
        self._before_publish(staging, step)
        publish_folder(staging, final)

    def save_step(self, step: int) -> Path:
        """`checkpoints/<step>`, then `checkpoints/last` -> it."""
        final = get_step_checkpoint_dir(self.output_dir, self.cfg.steps, step)
        self._write(final, step)
        point_link(self.root / LAST_CHECKPOINT_LINK, final.name)
        return final

    def save_best(self, step: int, info: dict) -> Path:
        """`checkpoints/best_<step>` with `best.json`, then `checkpoints/best` -> it; the older one goes."""
        link = self.root / BEST_LINK
        previous = os.readlink(link) if link.is_symlink() else None
        final = self.root / f"{BEST_LINK}_{get_step_identifier(step, self.cfg.steps)}"
        self._write(final, step, extra={BEST_INFO_FILE: info})
        point_link(link, final.name)
        if previous and previous != final.name and (self.root / previous).is_dir():
            shutil.rmtree(self.root / previous)
        return final


class BestTracker:
    """Which evaluation makes `best`: the lowest validation loss when there is a held-out split (the
    thesis' choice for BC), otherwise the highest env success rate. Resumed runs continue its record."""

    def __init__(self, checkpoints_dir: Path, by_validation_loss: bool) -> None:
        self.metric = "val/loss" if by_validation_loss else "eval/success_rate"
        info_file = checkpoints_dir / BEST_LINK / BEST_INFO_FILE
        self.info: dict = json.loads(info_file.read_text()) if info_file.is_file() else {}

    def improves(self, metric: str, value: float | None) -> bool:
        if metric != self.metric or value is None or math.isnan(value):
            return False
        if metric == "val/loss":
            return value < self.info.get("value", math.inf)
        return value > self.info.get("value", -1.0)

    def record(self, metric: str, value: float, step: int) -> dict:
        self.info = {"metric": metric, "value": value, "step": step}
        return self.info
