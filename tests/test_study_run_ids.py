"""Run identity is frozen: every committed store keeps being reused run for run.

A run's folder name is `<demos_id>__<policy>__seed<N>-<hash of its identity>`. These golden tests pin
that function to the ids already committed in `benchmarks/results/*/`: each spec record
(`studies/<name>.json`) must resolve to the run ids it recorded, and every stored run's `run.json`
must map back to its own folder name. A change to the spec parser, the presets or the identity that
moved any id would make the store useless for `run --reuse`; these tests fail first.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import yaml

from lerobot_histcql.study.cli import packaged_specs
from lerobot_histcql.study.spec import load_study

RESULTS = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
RECORDS = sorted(RESULTS.glob("*/studies/*.json"))
STORED_RUNS = sorted(RESULTS.glob("*/runs/*/run.json"))

# The CQL family's flags of `lerobot_histcql/presets/cql_cpu.yaml`, as the study expands them.
CQL_CPU_FLAGS = {
    "policy.actor_layer_dims": [1024, 1024],
    "policy.critic_layer_dims": [128, 128],
    "policy.actor_lr": 1.0e-4,
    "policy.critic_lr": 3.0e-4,
    "policy.cql_weight_lr": 3.0e-5,
    "policy.target_tau": 5.0e-3,
    "policy.num_action_samples": 1,
    "policy.target_q_gap": 5.0,
    "policy.normalization_std_eps": 1.0e-3,
    "policy.action_bounds": [-1.0, 1.0],
    "batch_size": 128,
}
# Records made before the study's `cpu` preset gained its 2,000-update BC warm start: their spec
# resolves to their ids with the `cpu` preset of that time, given in the spec itself.
CPU_BEFORE_WARM_START = {
    "cpu": {
        "cql": CQL_CPU_FLAGS,
        "cql_ext": CQL_CPU_FLAGS,
        "cql_rnn": CQL_CPU_FLAGS,
        "bc": {"batch_size": 256},
        "bc_rnn": {"batch_size": 64},
    }
}
MADE_BEFORE_WARM_START = {"table_6_5_10k", "robomimic_lift_scripted"}


def _record_id(path: Path) -> str:
    return f"{path.parents[1].name}/{path.stem}"


def _ids(study) -> list[str]:
    return [r.id for r in study.runs()] if study.trains else []


def test_the_stores_are_found():
    assert len(RECORDS) >= 16 and len(STORED_RUNS) >= 200
    assert {p.parents[1].name for p in RECORDS} >= {
        "study",
        "table_6_5_cql_recording",
        "figure_6_2b_seq2_recording",
    }


@pytest.mark.parametrize("record_path", RECORDS, ids=_record_id)
def test_each_record_resolves_to_its_run_ids(record_path, tmp_path):
    """The record's own spec (as read, after `--set`) gives exactly the ids it recorded, in order."""
    record = json.loads(record_path.read_text())
    recorded = [r["id"] for r in record["runs"]]
    spec = dict(record["spec"])
    if record_path.stem in MADE_BEFORE_WARM_START:
        assert "presets" not in spec
        spec["presets"] = CPU_BEFORE_WARM_START
    # named as the record's file: a spec without `name` takes the file's stem
    path = tmp_path / f"{record_path.stem}.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    assert _ids(load_study(path)) == recorded


@pytest.mark.parametrize("record_path", [p for p in RECORDS if p.stem in packaged_specs()], ids=_record_id)
def test_each_packaged_spec_resolves_to_the_recorded_run_ids(record_path):
    """The packaged spec of a record gives the recorded ids (a spec edited since, e.g. to pin a preset
    it ran with, must still name the same runs)."""
    recorded = [r["id"] for r in json.loads(record_path.read_text())["runs"]]
    assert _ids(load_study(packaged_specs()[record_path.stem])) == recorded


def test_every_packaged_spec_with_runs_has_a_record_or_is_not_run_yet():
    """The packaged specs without any record: listed, so a newly recorded one is not missed above."""
    recorded = {p.stem for p in RECORDS}
    assert set(packaged_specs()) - recorded == {
        "appendix_a_2_cql_ext",
        "appendix_a_3_cql_rnn",
        "table_6_8",
        "table_6_8_generated",
    }


def _run_spec_from_record(data: dict):
    """A RunSpec rebuilt from a stored run's `run.json` (or a record's run entry)."""
    from lerobot_histcql.study import spec

    ds = dict(data["dataset"])
    ds.pop("demos_id"), ds.pop("dataset_id")
    demo_args = tuple(sorted(ds.pop("demo_args").items()))
    if ds.pop("source", "grasp") == "robomimic":
        keys = {k: None if (v := ds.pop(k)) is None else tuple(v) for k in ("state_keys", "env_state_keys")}
        dataset = spec.RobomimicDatasetSpec(**ds, **keys, demo_args=demo_args)
    else:
        dataset = spec.GraspDatasetSpec(**(ds | {"obs_types": tuple(ds["obs_types"])}), demo_args=demo_args)
    m = data["method"]
    method = spec.MethodSpec(m["name"], m["policy"], m["preset"], tuple(m["overrides"].items()), m["goal"])
    ev = dict(data["evaluation"])
    evaluation = spec.EvalSpec(
        **ev | {"checkpoints": tuple(ev["checkpoints"]), "env_overrides": tuple(ev["env_overrides"].items())}
    )
    return spec.RunSpec(
        dataset=dataset,
        method=method,
        scan_point=tuple(data["scan_point"].items()),
        seed=data["seed"],
        steps=data["steps"],
        save_every=data["save_every"],
        log_every=data["log_every"],
        device=data["device"],
        evaluation=evaluation,
        train_flags=tuple(data["train_flags"]),
    )


@pytest.mark.parametrize("store", sorted({p.parents[2] for p in STORED_RUNS}), ids=lambda p: p.name)
def test_every_stored_run_maps_back_to_its_folder(store):
    """The identity of each stored run, rebuilt from what its run.json says, is its folder name."""
    for path in sorted(store.glob("runs/*/run.json")):
        data = json.loads(path.read_text())
        assert data["id"] == path.parent.name
        assert _run_spec_from_record(data).id == data["id"], path


def test_informational_fields_change_no_run_id(monkeypatch):
    """A field added to what the records show (`to_dict`) is not part of any run's identity."""
    from lerobot_histcql.study import model, sources

    spec = packaged_specs()["table_6_6"]
    before = _ids(load_study(spec))
    for cls in (sources.GraspDatasetSpec, sources.RobomimicDatasetSpec, model.EvalSpec, model.MethodSpec):
        to_dict = cls.to_dict
        monkeypatch.setattr(cls, "to_dict", lambda self, f=to_dict: f(self) | {"note": "informational"})
    after = load_study(spec)
    assert after.runs()[0].to_dict()["dataset"]["note"] == "informational"
    assert _ids(after) == before
    # a label names a table cell, not a result
    run = after.runs()[0]
    relabelled = dataclasses.replace(run, dataset=dataclasses.replace(run.dataset, label="another"))
    assert relabelled.id == run.id
    assert dataclasses.replace(run, seed=run.seed + 1).id != run.id  # while a setting does change it
