"""The scripts in examples/ run as a researcher would run them (real subprocesses), at tiny settings."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import av
import h5py
import pytest
from helpers import console_script, run_cli

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def example(name: str, *args: str | Path, cwd: Path, env: dict[str, str] | None = None) -> str:
    proc = run_cli([sys.executable, str(EXAMPLES / name), *map(str, args)], cwd=cwd, env=env)
    return proc.stdout


@pytest.fixture
def drawer_dataset(tmp_path: Path) -> Path:
    """Two scripted OpenDrawer demos converted to a LeRobotDataset (repo id `examples/drawer`)."""
    demos, root = tmp_path / "drawer.hdf5", tmp_path / "drawer"
    run_cli(
        [console_script("lerobot-histcql-demos"), "--task", "OpenDrawer-v0", "--demonstrator", "machine",
         "--num-demos", "2", "--seed", "0", "--out", str(demos), "--no-progress"],
        cwd=tmp_path,
    )  # fmt: skip
    run_cli(
        [console_script("lerobot-histcql-convert"), "teleop", str(demos), "--repo-id", "examples/drawer",
         "--root", str(root)],
        cwd=tmp_path,
    )  # fmt: skip
    return root


def test_convert_and_share_offline_says_so_and_loads_by_root(robomimic_file: Path, tmp_path: Path):
    with h5py.File(robomimic_file, "r") as f:
        demos = len(f["data"])
        frames = sum(int(f["data"][k].attrs["num_samples"]) for k in f["data"])
    root = tmp_path / "lift"
    out = example(
        "convert_and_share.py", robomimic_file, "--repo-id", "examples/lift", "--root", root, "--push",
        cwd=tmp_path, env={"HF_HUB_OFFLINE": "1"},
    )  # fmt: skip
    assert f"HF_HUB_OFFLINE=1: not pushing examples/lift; loading it from {root}" in out
    assert f"examples/lift: {demos} episodes, {frames} frames at 20 fps" in out
    assert "observation.state" in out and "robot0_eef_pos.x" in out
    assert (root / "meta" / "info.json").is_file()


def test_train_from_python_then_evaluate_with_a_video(drawer_dataset: Path, tmp_path: Path):
    checkpoint = tmp_path / "checkpoint"
    out = example(
        "train_policy.py", "--repo-id", "examples/drawer", "--root", drawer_dataset, "--policy-type", "cql_ext",
        "--steps", "3", "--batch-size", "16", "--log-every", "1", "--set", "actor_layer_dims=[32]",
        "--set", "critic_layer_dims=[32]", "--set", "sequence_length=3", "--out", checkpoint,
        cwd=tmp_path,
    )  # fmt: skip
    assert "step 3: loss" in out
    # history window of 3 observations plus s': delta timestamps -2/30 .. +1/30 s on every observation key
    assert (
        "'observation.state': [-0.06666666666666667, -0.03333333333333333, 0.0, 0.03333333333333333]" in out
    )
    config = json.loads((checkpoint / "config.json").read_text())
    assert (
        config["type"] == "cql_ext" and config["actor_layer_dims"] == [32] and config["sequence_length"] == 3
    )
    for name in ("model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"):
        assert (checkpoint / name).is_file(), name

    eval_dir = tmp_path / "eval"
    out = example(
        "evaluate_checkpoint.py", "--policy-path", checkpoint, "--task", "OpenDrawer-v0", "--episodes", "2",
        "--videos", "1", "--batch-size", "2", "--out", eval_dir,
        cwd=tmp_path,
    )  # fmt: skip
    assert "cql_ext on OpenDrawer-v0: success" in out
    info = json.loads((eval_dir / "eval_info.json").read_text())
    assert [e["seed"] for e in info["per_episode"]] == [1000, 1001]
    (video,) = info["video_paths"]
    assert Path(video).is_relative_to(eval_dir / "videos") and Path(video).suffix == ".mp4"
    with av.open(video) as container:
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)]
    assert len(frames) > 1 and frames[0].shape == (256, 256, 3)  # the grasp env's default render size
    assert frames[0].std() > 10  # a rendered scene, not a blank frame


@pytest.mark.slow
def test_cued_drawer_memory_runs_all_three_policy_types(tmp_path: Path):
    out_dir = tmp_path / "memory"
    out = example(
        "cued_drawer_memory.py", "--out", out_dir, "--num-demos", "2", "--steps", "2", "--eval-episodes", "1",
        "--sequence-length", "8", "--batch-size", "16",  # two demos: 40 frames of 20-frame episodes
        cwd=tmp_path,
    )  # fmt: skip
    results = json.loads((out_dir / "results.json").read_text())
    assert list(results) == ["bc", "bc_rnn", "cql_rnn"]
    assert all(value in (0.0, 1.0) for value in results.values())  # one episode each
    assert "CuedDrawer-v0, 2 machine demos, success over 1 new episodes:" in out
    for policy in results:
        assert (out_dir / policy / "metrics.jsonl").is_file()


def test_cued_drawer_memory_rejects_an_unknown_policy_type(tmp_path: Path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "cued_drawer_memory.py"), "--out", str(tmp_path), "--policies", "bc,act"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "unknown policy type(s) ['act']" in proc.stderr
    assert not any(tmp_path.iterdir())  # rejected before recording anything
