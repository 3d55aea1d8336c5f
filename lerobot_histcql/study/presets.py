"""Named sets of training flags ("presets") that a study's methods refer to.

A preset maps a policy type to the `lerobot-histcql-train` flags it sets, with `common` applied to
every type first:

    cpu:
      doc: what the preset is for
      common: {batch_size: 128}
      cql: {policy.actor_lr: 3e-4}

`presets.yaml` next to this module holds the study's own; the training presets of
`lerobot_histcql.presets` (files for `--config_path`, e.g. `cql_thesis_human`) are available by
name too, for the CQL family. A spec's own `presets:` mapping and a file passed as
`--preset FILE.yaml` (one preset, named by the file's stem) add to or replace them.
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


def _expand_cql_family(name: str, preset: dict, source: Path | str, training: dict[str, dict]) -> dict:
    """`cql_family: <training preset>`: the CQL family's flags from that `lerobot_histcql.presets` file,
    followed by those the preset gives a CQL-family type itself."""
    family = preset.get("cql_family")
    if family is None:
        return preset
    if family not in training:
        raise ValueError(f"{source}: preset {name!r}: cql_family {family!r} is not one of {sorted(training)}")
    rest = {k: v for k, v in preset.items() if k != "cql_family"}
    return rest | {t: training[family][t] | rest.get(t, {}) for t in CQL_FAMILY}


CQL_FAMILY = ("cql", "cql_ext", "cql_rnn")


def training_presets() -> dict[str, dict]:
    """`lerobot_histcql.presets`' files as study presets of the CQL family: their policy settings and
    batch size; steps and the evaluation protocol stay the spec's."""
    from lerobot_histcql.presets import available_presets, preset_path

    out = {}
    for name in available_presets():
        data = yaml.safe_load(preset_path(name).read_text()) or {}
        flags = {f"policy.{k}": v for k, v in (data.get("policy") or {}).items()}
        if "batch_size" in data:
            flags["batch_size"] = data["batch_size"]
        out[name] = {"doc": f"lerobot_histcql/presets/{name}.yaml"} | dict.fromkeys(CQL_FAMILY, flags)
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
