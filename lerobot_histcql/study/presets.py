"""Named sets of training flags ("presets") that a study's methods refer to.

A preset maps a policy type to the `lerobot-histcql-train` flags it sets, with `common` applied to
every type first:

    cpu:
      doc: what the preset is for
      common: {batch_size: 128}
      cql: {policy.actor_lr: 3e-4}

Two kinds of preset, one name each:

- a *training preset* is a `--config_path` file of `lerobot_histcql.presets` (`cql_cpu`,
  `cql_cpu_warm_start`, `cql_thesis_human`, ...): settings of the CQL family and its batch size;
  each is also a study preset of that name, for the CQL family;
- a *study preset* (`presets.yaml` next to this module: `cpu`) picks a training preset for the CQL
  family (`cql_family:`) and sets the other types' flags. `cpu`'s CQL family is
  `cql_cpu_warm_start`, so `--config_path=cql_cpu_warm_start` alone trains what the README reports
  as the `cpu` preset.

A spec's own `presets:` mapping and a file passed as `--preset FILE.yaml` (one preset, named by the
file's stem) add to or replace them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

PRESETS_FILE = Path(__file__).with_name("presets.yaml")


def _check(name: str, preset: Any, source: Path | str) -> dict:
    special = ("doc", "cql_family")
    if not isinstance(preset, dict) or not all(
        isinstance(v, dict) for k, v in preset.items() if k not in special
    ):
        raise ValueError(f"{source}: preset {name!r} must map policy types (or 'common') to flag mappings")
    return preset


def _cql_family() -> tuple[str, ...]:
    from lerobot_histcql.policies import CQL_FAMILY

    return CQL_FAMILY


def _expand_cql_family(name: str, preset: dict, source: Path | str, training: dict[str, dict]) -> dict:
    """`cql_family: <training preset>`: the CQL family's flags from that `lerobot_histcql.presets` file,
    followed by those the preset gives a CQL-family type itself."""
    family = preset.get("cql_family")
    if family is None:
        return preset
    if family not in training:
        raise ValueError(f"{source}: preset {name!r}: cql_family {family!r} is not one of {sorted(training)}")
    rest = {k: v for k, v in preset.items() if k != "cql_family"}
    return rest | {t: training[family][t] | rest.get(t, {}) for t in _cql_family()}


# The warm start is a stage of training, not a setting of the networks: its flag follows the others.
# (The `cpu` preset's runs were named with it last, when the study added it to cql_cpu's flags.)
WARM_START_FLAG = "policy.bc_start_steps"


def training_preset_flags(data: dict) -> dict:
    """A `--config_path` file's policy settings and batch size as study flags, the warm start last;
    steps and the evaluation protocol stay the spec's."""
    flags = {f"policy.{k}": v for k, v in (data.get("policy") or {}).items()}
    warm_start = {WARM_START_FLAG: flags.pop(WARM_START_FLAG)} if WARM_START_FLAG in flags else {}
    if "batch_size" in data:
        flags["batch_size"] = data["batch_size"]
    return flags | warm_start


def training_presets() -> dict[str, dict]:
    """`lerobot_histcql.presets`' files as study presets of the CQL family, by their names."""
    from lerobot_histcql.presets import available_presets, preset_path

    out = {}
    for name in available_presets():
        flags = training_preset_flags(yaml.safe_load(preset_path(name).read_text()) or {})
        out[name] = {"doc": f"lerobot_histcql/presets/{name}.yaml"} | dict.fromkeys(_cql_family(), flags)
    return out


def packaged_presets() -> dict[str, dict]:
    data = yaml.safe_load(PRESETS_FILE.read_text()) or {}
    training = training_presets()
    return training | {
        name: _expand_cql_family(name, _check(name, p, PRESETS_FILE), PRESETS_FILE, training)
        for name, p in data.items()
    }


def load_preset_file(path: Path) -> dict[str, dict]:
    """One preset from its own YAML file, named by the file's stem."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ValueError(f"{path}: cannot read the preset file: {e}") from e
    return {path.stem: _expand_cql_family(path.stem, _check(path.stem, data, path), path, training_presets())}


def preset_overrides(name: str | None, policy_type: str, presets: dict[str, dict]) -> dict[str, Any]:
    """The flags preset `name` sets for `policy_type` (`common` first, then the type's own)."""
    if name is None:
        return {}
    preset = presets[name]
    return dict(preset.get("common", {})) | dict(preset.get(policy_type, {}))
