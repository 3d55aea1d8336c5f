"""Presets are partial TrainPipelineConfig files: each parses for every CQL type and sets its values."""
# No `from __future__ import annotations`: `parser.wrap` reads the real type of its argument.

import subprocess
import sys

import pytest
import yaml
from helpers import parse_train_config

import lerobot_histcql.policies  # noqa: F401
from lerobot_histcql.presets import available_presets, preset_path


def test_thesis_and_cpu_presets_are_shipped():
    assert {"cql_thesis_human", "cql_thesis_machine", "cql_cpu"} <= set(available_presets())
    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        preset_path("nope")


@pytest.mark.parametrize("name", ["cql_thesis_human", "cql_thesis_machine", "cql_cpu"])
@pytest.mark.parametrize("policy_type", ["cql", "cql_ext", "cql_rnn"])
def test_preset_values_reach_the_config(name, policy_type):
    path = preset_path(name)
    values = yaml.safe_load(path.read_text())
    cfg = parse_train_config(
        [f"--config_path={path}", f"--policy.type={policy_type}", "--dataset.repo_id=a/b"]
    )
    assert cfg.policy.type == policy_type
    for key, want in values["policy"].items():
        got = getattr(cfg.policy, key)
        assert (list(got) if isinstance(got, tuple) else got) == want, key
    assert (cfg.batch_size, cfg.steps, cfg.env_eval_freq) == (
        values["batch_size"],
        values["steps"],
        values["env_eval_freq"],
    )
    # The command line overrides a preset's value.
    cfg = parse_train_config(
        [f"--config_path={path}", "--policy.type=cql", "--dataset.repo_id=a/b", "--batch_size=7"]
    )
    assert cfg.batch_size == 7


def test_thesis_presets_differ_only_in_the_actor():
    human, machine = (
        yaml.safe_load(preset_path(n).read_text()) for n in ("cql_thesis_human", "cql_thesis_machine")
    )
    assert human["policy"].pop("actor_layer_dims") == [256, 512, 256]
    assert machine["policy"].pop("actor_layer_dims") == [256, 256]
    assert human == machine


def test_module_prints_a_preset_path():
    out = subprocess.run(
        [sys.executable, "-m", "lerobot_histcql.presets", "cql_cpu"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == str(preset_path("cql_cpu"))
