"""Checkpoints in `lerobot-train`'s layout, published atomically, and the choice of the `best` one.

LeRobot's `save_checkpoint` writes each checkpoint into a hidden staging folder beside its final
place; a complete folder is then renamed into place, and the `last` and `best` symlinks are switched
with one `os.replace`. Killing the trainer at any moment therefore leaves `last` pointing at a complete
checkpoint that `lerobot-eval` loads and `--resume=true` continues; the next start removes the stale
staging folders.

Each checkpoint ends with `manifest.json`, written last: every file's size and SHA-256. A checkpoint
whose files do not match it (a disk that filled up, a file cut short or deleted by hand) is not
complete; `--resume=true` then names the file and what is wrong, and continues from the newest
complete checkpoint of the run or refuses (`resume_checkpoint`).
"""

from __future__ import annotations

import copy
import hashlib
import json
import logging
import math
import os
import re
import shutil
from collections.abc import Callable
from pathlib import Path

from lerobot.common.train_utils import get_step_checkpoint_dir, get_step_identifier, save_checkpoint
from lerobot.utils.constants import CHECKPOINTS_DIR, LAST_CHECKPOINT_LINK
from safetensors import SafetensorError

STAGING_PREFIX = ".staging-"


class CheckpointWriteError(RuntimeError):
    """A checkpoint could not be written (a full disk); its staging folder is removed."""


BEST_LINK = "best"
BEST_INFO_FILE = "best.json"
MANIFEST_FILE = "manifest.json"
# What `--resume=true` and `lerobot-eval` read; checked by parsing them where there is no manifest
# (a checkpoint written before manifests were).
REQUIRED_FILES = (
    "pretrained_model/config.json",
    "pretrained_model/train_config.json",
    "pretrained_model/model.safetensors",
    "training_state/training_step.json",
    "training_state/optimizer_param_groups.json",
    "training_state/optimizer_state.safetensors",
    "training_state/rng_state.safetensors",
)


class BrokenCheckpointError(ValueError):
    """`--resume=true` found no complete checkpoint to continue from."""


def _sha256(path: Path) -> str:
    with path.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_manifest(checkpoint: Path, step: int) -> None:
    """`manifest.json`: the size and SHA-256 of every file of `checkpoint`, written after all of them."""
    files = sorted(p for p in checkpoint.rglob("*") if p.is_file() and p.name != MANIFEST_FILE)
    manifest = {
        "step": step,
        "files": {
            str(p.relative_to(checkpoint)): {"bytes": p.stat().st_size, "sha256": _sha256(p)} for p in files
        },
    }
    (checkpoint / MANIFEST_FILE).write_text(json.dumps(manifest, indent=1))


def _parse_problem(path: Path) -> str | None:
    """What is wrong with a JSON or safetensors file, by reading it; None when it reads."""
    try:
        if path.suffix == ".json":
            json.loads(path.read_text())
        else:
            from safetensors import safe_open

            with safe_open(str(path), "pt"):
                pass
    except Exception as e:  # noqa: BLE001  (any reader error means the same: the file is broken)
        return f"cannot be read ({str(e).splitlines()[0] if str(e) else type(e).__name__})"
    return None


def checkpoint_problem(checkpoint: Path) -> str | None:
    """The first thing that makes `checkpoint` incomplete, naming the file; None when it is complete."""
    if not checkpoint.is_dir():
        return f"{checkpoint} does not exist"
    manifest_file = checkpoint / MANIFEST_FILE
    if manifest_file.is_file():
        try:
            files = json.loads(manifest_file.read_text())["files"]
        except (ValueError, KeyError):
            return f"{manifest_file} cannot be read"
        for name, want in files.items():
            path = checkpoint / name
            if not path.is_file():
                return f"{path} is missing"
            if path.stat().st_size != want["bytes"]:
                return f"{path} has {path.stat().st_size} bytes, the manifest says {want['bytes']}"
            if _sha256(path) != want["sha256"]:
                return f"{path} does not match its SHA-256 in the manifest"
        return None
    for name in REQUIRED_FILES:
        path = checkpoint / name
        if not path.is_file():
            return f"{path} is missing"
        problem = _parse_problem(path)
        if problem:
            return f"{path} {problem}"
    return None


def checkpoint_step(checkpoint: Path) -> int | None:
    state = checkpoint / "training_state" / "training_step.json"
    try:
        return json.loads(state.read_text())["step"]
    except (OSError, ValueError, KeyError):
        return None


def resume_checkpoint(checkpoint: Path) -> Path:
    """`checkpoint` when it is complete; otherwise the newest complete step checkpoint beside it (with a
    warning naming what is wrong, and `last` pointed at it); `BrokenCheckpointError` when there is none."""
    broken = checkpoint.resolve()  # `last` is a link: name the files where they are
    problem = checkpoint_problem(broken)
    if problem is None:
        return checkpoint
    root = checkpoint.parent
    numbered = [p for p in root.iterdir() if re.fullmatch(r"\d+", p.name)] if root.is_dir() else []
    steps = sorted((p for p in numbered if p.resolve() != broken), key=lambda p: int(p.name), reverse=True)
    for candidate in steps:
        if checkpoint_problem(candidate) is None:
            logging.warning(
                f"cannot resume from {checkpoint}: {problem}; resuming from the newest complete checkpoint, "
                f"{candidate} (step {checkpoint_step(candidate)})"
            )
            point_link(root / LAST_CHECKPOINT_LINK, candidate.name)
            return candidate
    raise BrokenCheckpointError(
        f"cannot resume from {checkpoint}: {problem}; no other checkpoint of the run in {root} is complete "
        "(start a new run without --resume=true)"
    )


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
        staging = final.with_name(f"{STAGING_PREFIX}{final.name}-{os.getpid()}")
        if staging.exists():
            shutil.rmtree(staging)
        try:
            self._write_staging(staging, step, extra)
        except (OSError, SafetensorError) as e:  # a full disk: the staging goes, `last` stays
            shutil.rmtree(staging, ignore_errors=True)
            raise CheckpointWriteError(
                f"cannot write checkpoint {final.name} ({e}); the checkpoints already published are untouched"
            ) from e
        except BaseException:  # a signal's second stop
            shutil.rmtree(staging, ignore_errors=True)
            raise
        publish_folder(staging, final)

    def _write_staging(self, staging: Path, step: int, extra: dict[str, dict] | None) -> None:
        policy, optimizer, scheduler, preprocessor, postprocessor = self._parts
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
        write_manifest(staging, step)
        self._before_publish(staging, step)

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


class ResumeMismatchError(ValueError):
    """`--resume=true` with a policy that is not the checkpoint's (another type or other network shapes)."""


def _saved_policy_config(checkpoint: Path) -> dict:
    return json.loads((checkpoint / "pretrained_model" / "config.json").read_text())


def check_resumed_type(policy_type: str | None, checkpoint: Path) -> None:
    """A `--policy.type` given with `--resume=true` must be the checkpoint's own."""
    trained = _saved_policy_config(checkpoint).get("type")
    if policy_type is not None and policy_type != trained:
        raise ResumeMismatchError(
            f"cannot resume {checkpoint} as another policy: --policy.type is '{policy_type}' but the checkpoint "
            f"was trained as '{trained}' (leave --policy.type out, or start a new run in another --output_dir)"
        )


def check_resumed_network(policy_cfg, checkpoint: Path) -> None:
    """Refuse a resume whose `--policy.*` values build other network shapes than the checkpoint's weights,
    naming the fields that differ, expected against found.

    LeRobot loads the weights non-strictly: a changed head would start half from scratch, a changed size
    fails as a state-dict size mismatch. A fresh policy of the new config is compared, by parameter name and
    shape, with the weights file's header (no weights are read).
    """
    import draccus
    from lerobot.policies.factory import get_policy_class
    from safetensors import safe_open

    config = copy.deepcopy(policy_cfg)
    config.pretrained_path = None
    fresh = {k: tuple(v.shape) for k, v in get_policy_class(config.type)(config).state_dict().items()}
    with safe_open(checkpoint / "pretrained_model" / "model.safetensors", "pt") as weights:
        saved = {k: tuple(weights.get_slice(k).get_shape()) for k in weights.keys()}  # noqa: SIM118
    # Keys only in `fresh` may be shared tensors the writer stored once; keys only in `saved` may not.
    differs = [k for k in saved if fresh.get(k) != saved[k]]
    if not differs:
        return
    trained = _saved_policy_config(checkpoint)
    now = draccus.encode(policy_cfg)
    fields = [
        k for k in trained if k in now and k not in ("pretrained_path", "device") and now[k] != trained[k]
    ]
    changed = "; ".join(
        f"--policy.{k} is {json.dumps(now[k])} but the checkpoint was trained with {json.dumps(trained[k])}"
        for k in fields
    )
    first = differs[0]
    raise ResumeMismatchError(
        f"cannot resume {checkpoint} with another network: "
        f"{changed or 'the policy builds other parameters'} ('{first}' would be "
        f"{fresh.get(first, 'absent')} against {saved[first]} in the checkpoint)"
    )
