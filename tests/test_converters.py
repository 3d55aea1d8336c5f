"""Both converters against their HDF5 sources: values, metadata, stats and LeRobot's own writer."""

import json
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
from hdf5_fixtures import TELEOP_DEFAULT_OBS_TYPES
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot_histcql.converters import read_robomimic, read_teleop, write_dataset
from lerobot_histcql.converters.cli import main
from lerobot_histcql.converters.writer import write_frame_by_frame


def _frames(ds: LeRobotDataset, key: str) -> np.ndarray:
    return np.asarray(ds.hf_dataset.with_format("numpy")[key])


def _demo_order(path: Path) -> list[str]:
    with h5py.File(path) as f:
        return sorted(f["data"], key=lambda n: int(n.split("_")[1]))


def test_robomimic_round_trip(robomimic_file, tmp_path):
    root = tmp_path / "lift"
    assert main(["robomimic", str(robomimic_file), "--repo-id", "test/lift", "--root", str(root)]) == 0
    ds = LeRobotDataset("test/lift", root=root)
    state_keys = ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos"]
    demos = _demo_order(robomimic_file)
    assert ds.meta.total_episodes == len(demos) and ds.fps == 20
    names = ds.meta.features["observation.state"]["names"]
    assert names[:7] == [f"robot0_eef_pos.{c}" for c in "xyz"] + [f"robot0_eef_quat.q{c}" for c in "xyzw"]
    assert names[7:] == ["robot0_gripper_qpos.0", "robot0_gripper_qpos.1"]
    assert ds.meta.features["observation.environment_state"]["names"] == [f"object.{i}" for i in range(10)]
    with h5py.File(robomimic_file) as f:
        episode_index = _frames(ds, "episode_index")
        for i, demo in enumerate(demos):
            g = f["data"][demo]
            rows = episode_index == i
            state = np.concatenate([g[f"obs/{k}"][()] for k in state_keys], axis=1)
            np.testing.assert_array_equal(_frames(ds, "observation.state")[rows], state.astype(np.float32))
            np.testing.assert_array_equal(
                _frames(ds, "observation.environment_state")[rows], g["obs/object"][()].astype(np.float32)
            )
            np.testing.assert_array_equal(_frames(ds, "action")[rows], g["actions"][()].astype(np.float32))
            np.testing.assert_array_equal(
                _frames(ds, "next.reward")[rows], g["rewards"][()].astype(np.float32)
            )
            np.testing.assert_array_equal(_frames(ds, "next.done")[rows], g["dones"][()].astype(bool))
            np.testing.assert_array_equal(_frames(ds, "next.success")[rows], g["rewards"][()] == 1)
            # done mode 2 ends every demo with done: nothing is truncated
            assert not _frames(ds, "next.truncated")[rows].any()
    source = json.loads((root / "meta/source.json").read_text())
    assert source["source_format"] == "robomimic" and source["source_file"] == robomimic_file.name
    assert source["env_args"]["env_name"] == "Lift" and ds.meta.tasks.index[0] == "Lift"
    assert source["demos"] == demos
    assert source["masks"] == {"train": [0, 1, 2], "valid": [3]}
    assert [p["key"] for p in source["composition"]["observation.state"]] == state_keys
    assert [p["size"] for p in source["composition"]["observation.state"]] == [3, 4, 2]


def test_robomimic_masks_select_episodes(robomimic_file, tmp_path):
    root = tmp_path / "lift"
    main(["robomimic", str(robomimic_file), "--repo-id", "test/lift", "--root", str(root)])
    valid = json.loads((root / "meta/source.json").read_text())["masks"]["valid"]
    ds = LeRobotDataset("test/lift", root=root, episodes=valid)
    demo = _demo_order(robomimic_file)[valid[0]]
    with h5py.File(robomimic_file) as f:
        np.testing.assert_array_equal(
            _frames(ds, "action"), f["data"][demo]["actions"][()].astype(np.float32)
        )


def test_teleop_round_trip_and_truncation(teleop_file, tmp_path):
    root = tmp_path / "drawer"
    assert main(["teleop", str(teleop_file), "--repo-id", "test/drawer", "--root", str(root)]) == 0
    ds = LeRobotDataset("test/drawer", root=root)
    assert ds.fps == 30 and ds.meta.tasks.index[0] == "OpenDrawer-v0"
    features = ds.meta.features
    assert features["observation.state"]["names"][:7] == [
        "handPose.x", "handPose.y", "handPose.z", "handPose.qw", "handPose.qx", "handPose.qy", "handPose.qz"
    ]  # fmt: skip
    assert features["observation.state"]["shape"] == (12,)
    assert features["observation.environment_state"]["names"] == ["drawerOpening.0"]
    assert features["action"]["names"][:3] == ["action.x", "action.y", "action.z"]
    with h5py.File(teleop_file) as f:
        demos = _demo_order(teleop_file)
        episode_index = _frames(ds, "episode_index")
        for i, demo in enumerate(demos):
            g = f["data"][demo]
            rows = episode_index == i
            state = np.concatenate([g["obs/handPose"][()], g["obs/handDofPos"][()]], axis=1)
            np.testing.assert_array_equal(_frames(ds, "observation.state")[rows], state)
            # LeRobot stores shape-(1,) features as scalars
            np.testing.assert_array_equal(
                _frames(ds, "observation.environment_state")[rows], g["obs/drawerOpening"][()].reshape(-1)
            )
            np.testing.assert_array_equal(_frames(ds, "next.reward")[rows], g["sparse_rewards"][()])
            np.testing.assert_array_equal(_frames(ds, "next.done")[rows], g["dones"][()])
            np.testing.assert_array_equal(_frames(ds, "next.success")[rows], g["sparse_rewards"][()] == 0)
            truncated = _frames(ds, "next.truncated")[rows]
            # The fixture's last demo ends without done: only its last frame is truncated.
            assert truncated[:-1].sum() == 0 and truncated[-1] == (i == len(demos) - 1)
    source = json.loads((root / "meta/source.json").read_text())
    assert source["env_args"]["default_obs_types"] == TELEOP_DEFAULT_OBS_TYPES
    assert source["reward_key"] == "sparse_rewards"


def test_teleop_ablation_types_and_dense_reward(teleop_file, tmp_path):
    root = tmp_path / "drawer"
    types = "handPose,jointVel,fingertipContactForces,previousAction,handlePos,drawerOpening"
    args = ["teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(root), "--obs-types", types]
    assert main([*args, "--reward", "dense"]) == 0
    ds = LeRobotDataset("t/d", root=root)
    names = ds.meta.features["observation.state"]["names"]
    assert len(names) == 7 + 17 + 15 + 11
    assert "fingertipContactForces.little.z" in names and "jointVel.16" in names
    assert ds.meta.features["observation.environment_state"]["names"] == [
        "handlePos.x", "handlePos.y", "handlePos.z", "drawerOpening.0"
    ]  # fmt: skip
    with h5py.File(teleop_file) as f:
        np.testing.assert_array_equal(
            _frames(ds, "next.reward")[: len(f["data/demo_0/actions"])], f["data/demo_0/dense_rewards"][()]
        )
        np.testing.assert_array_equal(
            _frames(ds, "next.success")[: len(f["data/demo_0/actions"])],
            f["data/demo_0/sparse_rewards"][()] == 0,
        )


@pytest.mark.parametrize("kind", ["robomimic", "teleop"])
def test_bulk_writer_matches_lerobot_writer(kind, robomimic_file, teleop_file, tmp_path):
    """Same frames, episode table and stats.json as LeRobot's add_frame + save_episode."""
    source = read_robomimic(robomimic_file) if kind == "robomimic" else read_teleop(teleop_file)
    ours = write_dataset(source, "t/ours", tmp_path / "ours", fps=20, task="task")
    theirs = tmp_path / "theirs"
    write_frame_by_frame(source, "t/theirs", theirs, fps=20, task="task")

    ours_info = json.loads((ours / "meta/info.json").read_text())
    theirs_info = json.loads((theirs / "meta/info.json").read_text())
    assert ours_info == theirs_info

    ours_stats = json.loads((ours / "meta/stats.json").read_text())
    theirs_stats = json.loads((theirs / "meta/stats.json").read_text())
    assert ours_stats.keys() == theirs_stats.keys()
    for key in theirs_stats:
        assert ours_stats[key].keys() == theirs_stats[key].keys(), key
        for stat in theirs_stats[key]:
            np.testing.assert_allclose(ours_stats[key][stat], theirs_stats[key][stat], rtol=1e-6, atol=1e-9)

    data = "data/chunk-000/file-000.parquet"
    assert pq.read_table(ours / data).equals(pq.read_table(theirs / data))
    episodes = "meta/episodes/chunk-000/file-000.parquet"
    assert pq.read_table(ours / episodes).to_pylist() == pq.read_table(theirs / episodes).to_pylist()
    assert pq.read_table(ours / "meta/tasks.parquet").equals(pq.read_table(theirs / "meta/tasks.parquet"))


def test_large_datasets_split_into_files(teleop_file, tmp_path, monkeypatch):
    """Over LeRobot's file-size limit, episodes spread over several data files and still load."""
    from lerobot_histcql.converters import writer

    monkeypatch.setattr(writer, "_frame_bytes", lambda features: 40_000)  # ~0.5 MB per demo
    source = read_teleop(teleop_file)
    root = write_dataset(source, "t/split", tmp_path / "split", fps=30, task="task")
    files = sorted((root / "data").rglob("*.parquet"))
    assert len(files) == 1  # 100 MB limit is far away

    monkeypatch.setattr(writer, "_frame_bytes", lambda features: 5_000_000)  # every demo over the limit
    root = write_dataset(source, "t/split", tmp_path / "split", fps=30, task="task", overwrite=True)
    assert len(sorted((root / "data").rglob("*.parquet"))) == len(source.episodes)
    ds = LeRobotDataset("t/split", root=root)
    np.testing.assert_array_equal(_frames(ds, "action"), np.concatenate([e.action for e in source.episodes]))
    assert ds[len(ds) - 1]["episode_index"].item() == len(source.episodes) - 1


def test_overwrite_replaces_existing_dataset(teleop_file, robomimic_file, tmp_path):
    root = tmp_path / "ds"
    assert main(["teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(root)]) == 0
    assert (
        main(["robomimic", str(robomimic_file), "--repo-id", "t/d", "--root", str(root), "--overwrite"]) == 0
    )
    assert json.loads((root / "meta/source.json").read_text())["source_format"] == "robomimic"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["ds", teleop_file.name, robomimic_file.name])


def test_push_to_hub_offline_fails_clearly_and_keeps_local_dataset(teleop_file, tmp_path, capsys):
    root = tmp_path / "ds"
    code = main(["teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(root), "--push-to-hub"])
    assert code == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(errors) == 1 and "push of t/d failed" in errors[0] and str(root) in errors[0]
    assert LeRobotDataset("t/d", root=root).meta.total_episodes == 3  # loads back offline by repo_id + root


def test_robomimic_two_robot_files_default_to_both_robots(robomimic_file, tmp_path):
    """Transport-style files (robot0_* and robot1_*) get both robots' default state keys."""
    with h5py.File(robomimic_file, "a") as f:
        for demo in f["data"].values():
            for group in ("obs", "next_obs"):
                for key in ("eef_pos", "eef_quat", "gripper_qpos"):
                    demo[f"{group}/robot1_{key}"] = demo[f"{group}/robot0_{key}"][()] + 1.0
    source = read_robomimic(robomimic_file)
    assert source.state_keys == [
        "robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos",
        "robot1_eef_pos", "robot1_eef_quat", "robot1_gripper_qpos",
    ]  # fmt: skip
    assert source.state_names[9:12] == ["robot1_eef_pos.x", "robot1_eef_pos.y", "robot1_eef_pos.z"]
    with h5py.File(robomimic_file) as f:
        demo = f["data/demo_0/obs"]
        robot1 = np.concatenate(
            [demo[f"robot1_{k}"][()] for k in ("eef_pos", "eef_quat", "gripper_qpos")], axis=1
        )
    np.testing.assert_array_equal(source.episodes[0].state[:, 9:], robot1.astype(np.float32))
