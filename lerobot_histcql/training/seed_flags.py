"""The flags of a batched `--seeds` run that the study harness writes too, without importing the trainer."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path


def seeds_flag(seeds: Sequence[int]) -> str:
    return f"--seeds=[{','.join(map(str, seeds))}]"


def seed_output_dirs_flag(dirs: Sequence[Path]) -> str:
    """`--seed_output_dirs=[...]` as JSON: a resume reads its flags as JSON (the config it continues is a
    `train_config.json`), where an unquoted path is no value."""
    return f"--seed_output_dirs={json.dumps([str(d) for d in dirs])}"
