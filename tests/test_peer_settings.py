"""The d3rlpy peer's settings (`benchmarks/peer_d3rlpy.py`): what it maps from a study method, and what it
refuses. d3rlpy itself lives in a separate venv; these parts of the script need only this package."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "peer_d3rlpy.py"


@pytest.fixture(scope="module")
def peer():
    spec = importlib.util.spec_from_file_location("peer_d3rlpy", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    path = list(sys.path)  # the script puts the repository's folders first (for the bench venv)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]
    sys.path[:] = path


def test_iql_method_maps_its_overrides_over_the_iql_defaults(peer):
    algo, ours, steps, _ = peer.method_settings("iql_calql_human", "IQL")
    assert (algo, steps) == ("iql", 20000)
    assert ours["actor_layer_dims"] == [1024, 1024] and ours["value_layer_dims"] == [128, 128]
    assert (ours["actor_lr"], ours["critic_lr"], ours["value_lr"], ours["batch_size"]) == (
        1e-4,
        3e-4,
        3e-4,
        128,
    )
    assert (ours["expectile"], ours["temperature"], ours["max_weight"]) == (0.7, 3.0, 100.0)  # IQL's defaults
    peer.check_mappable(ours, algo, "IQL")


def test_calql_method_is_cql_cpu(peer):
    """The spec's Cal-QL repeats cql_cpu's settings, so its peer trains d3rlpy's CalQL on exactly what the
    CQL peer row trains d3rlpy's CQL on."""
    algo, ours, _, _ = peer.method_settings("iql_calql_human", "Cal-QL")
    preset = peer.preset_settings("cql_cpu", peer.read_preset("cql_cpu"))
    assert algo == "calql"
    assert {k: ours[k] for k in peer.CQL_KEYS} == {k: preset[k] for k in peer.CQL_KEYS}


@pytest.mark.parametrize(
    "method, expected",
    [
        ("IQL + BC start", "d3rlpy's IQL has no equivalent of bc_start_steps=2000"),
        ("Cal-QL + BC start", "d3rlpy's CalQL has no equivalent of bc_start_steps=2000"),
    ],
)
def test_unmappable_settings_are_refused(peer, capsys, method, expected):
    algo, ours, _, _ = peer.method_settings("iql_calql_human", method)
    with pytest.raises(SystemExit) as e:
        peer.check_mappable(ours, algo, method)
    assert e.value.code == 2 and expected in capsys.readouterr().err


@pytest.mark.parametrize(
    "method, expected",
    [
        ("CQL-EXT", "policy 'cql_ext'; d3rlpy has only ['calql', 'cql', 'iql']"),
        ("IQL-RNN", "no method 'IQL-RNN'"),
    ],
)
def test_methods_without_a_peer_are_refused(peer, capsys, method, expected):
    with pytest.raises(SystemExit) as e:
        peer.method_settings("iql_calql_human", method)
    assert e.value.code == 2 and expected in capsys.readouterr().err
