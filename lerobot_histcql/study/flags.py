"""How spec values become `lerobot-histcql-train` flags, and the short hashes that name runs."""

from __future__ import annotations

import hashlib
import json
from typing import Any

# Flags the harness sets itself from the spec's own fields; an override of one would desynchronize
# the run's folder, its evaluation seeds or its data from what the spec says.
RESERVED_FLAGS = frozenset(
    {"steps", "seed", "output_dir", "resume", "config_path", "dataset.repo_id", "dataset.root", "policy.type"}
    | {"policy.device", "env.type", "env.task", "env.obs_types", "env_eval_freq", "eval.n_episodes"}
    | {"dataset.eval_split", "eval_steps", "env.dataset_root", "env.dataset_file"}
    | {"seeds", "seed_output_dirs"}  # a seed group's (`batch_seeds`)
)


def short_hash(value: Any) -> str:
    """Eight hex digits of the SHA-256 of `value` as sorted JSON: the part of a folder name that
    changes with any setting."""
    return hashlib.sha256(json.dumps(value, sort_keys=True, default=str).encode()).hexdigest()[:8]


def flag_value(value: Any) -> str:
    """A spec value as LeRobot's command line parser (draccus) reads it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, list | tuple):
        return "[" + ",".join(flag_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return json.dumps(value, separators=(",", ":"))
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str) and any(c in value.lower() for c in ".e"):
        # YAML reads 3e-4 as a string and 3.0e-4 as a float: one spelling, so equal settings are one run.
        try:
            return repr(float(value))
        except ValueError:
            pass
    return str(value)


def as_flags(overrides: dict[str, Any]) -> list[str]:
    return [f"--{key}={flag_value(value)}" for key, value in overrides.items()]


def scan_label(point: dict[str, Any]) -> str:
    """A scan point's name in tables and figures: `name=value, ...`, or `preset` for no change."""
    return ", ".join(f"{k}={flag_value(v)}" for k, v in point.items()) or "preset"
