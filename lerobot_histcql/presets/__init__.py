"""Named training settings as files for `--config_path` (partial TrainPipelineConfig YAML).

    lerobot-histcql-train --config_path=$(python -m lerobot_histcql.presets cql_cpu) \
        --policy.type=cql_ext --dataset.repo_id=... --dataset.root=...

Flags given on the command line override a preset's values. `lerobot-train` reads them the same way.
"""

from __future__ import annotations

from pathlib import Path

PRESET_DIR = Path(__file__).parent


def available_presets() -> list[str]:
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def preset_path(name: str) -> Path:
    """The file of preset `name` (e.g. `cql_thesis_human`)."""
    path = PRESET_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"unknown preset {name!r}; available: {', '.join(available_presets())}")
    return path
