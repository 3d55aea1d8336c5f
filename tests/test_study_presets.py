"""One name per preset: the study's `cpu` trains the CQL family with the `cql_cpu_warm_start` file."""
# No `from __future__ import annotations`: `parser.wrap` reads the real type of its argument.

import pytest
import yaml
from helpers import parse_train_config

import lerobot_histcql.policies  # noqa: F401
from lerobot_histcql.policies import CQL_FAMILY
from lerobot_histcql.presets import preset_path
from lerobot_histcql.study.flags import as_flags
from lerobot_histcql.study.presets import packaged_presets, preset_overrides


def test_the_warm_start_preset_is_cql_cpu_with_a_warm_start():
    cpu, warm = (yaml.safe_load(preset_path(n).read_text()) for n in ("cql_cpu", "cql_cpu_warm_start"))
    assert warm["policy"].pop("bc_start_steps") == 2000
    assert "bc_start_steps" not in cpu["policy"]  # d3rlpy's peer row runs cql_cpu as it is
    assert warm == cpu


@pytest.mark.parametrize("policy_type", CQL_FAMILY)
def test_the_cpu_study_preset_is_the_training_preset(policy_type):
    """The flags the study's `cpu` gives the CQL family set what `--config_path` alone sets."""
    path = preset_path("cql_cpu_warm_start")
    flags = as_flags(preset_overrides("cpu", policy_type, packaged_presets()))
    base = [f"--policy.type={policy_type}", "--dataset.repo_id=a/b"]
    from_file, from_flags = (
        parse_train_config([f"--config_path={path}", *base]),
        parse_train_config(base + flags),
    )
    assert from_file.policy.bc_start_steps == 2000
    assert from_flags.policy == from_file.policy and from_flags.batch_size == from_file.batch_size == 128
    # the warm start follows the other flags, as the `cpu` runs in the committed store were named
    assert flags[-2:] == ["--batch_size=128", "--policy.bc_start_steps=2000"]


def test_the_cpu_preset_names_its_training_preset():
    assert packaged_presets()["cpu"]["cql"] == packaged_presets()["cql_cpu_warm_start"]["cql"]
    assert preset_overrides("cpu", "bc", packaged_presets()) == {"batch_size": 256}
    assert preset_overrides("cpu", "bc_rnn", packaged_presets()) == {"batch_size": 64}
