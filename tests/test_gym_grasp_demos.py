"""Demonstrators and the `lerobot-histcql-demos` writer: layout, content, success, traits."""

from __future__ import annotations

import json
import os
import subprocess

import gym_grasp
import h5py
import numpy as np
import pytest
from gym_grasp.demonstrators import HumanDemonstrator, make_demonstrator
from gym_grasp.demos import OutputPathError, main, record_demos
from gym_grasp.obs_spec import OBS_SIZES
from helpers import cli_env, console_script
from lerobot_histcql.converters import teleop_layout
from lerobot_histcql.converters.teleop import read_teleop


@pytest.fixture(scope="module")
def drawer_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("demos")
    stats = {}
    for kind in ("machine", "human"):
        out = root / f"{kind}.hdf5"
        stats[kind] = record_demos("OpenDrawer-v0", kind, 6, seed=1, out=out, progress=False)
    return root, stats


def test_layout_and_content(drawer_files) -> None:
    root, stats = drawer_files
    spec = gym_grasp.TASKS["OpenDrawer-v0"]
    with h5py.File(root / "machine.hdf5") as f:
        data = f["data"]
        args = json.loads(data.attrs["env_args"])
        assert args["task"] == "OpenDrawer-v0" and args["seed"] == 1
        assert args["default_obs_types"] == list(spec.default_obs_types)
        assert args["demonstrator"]["kind"] == "machine" and "noise_std" in args["demonstrator"]
        demos = sorted(data.keys(), key=lambda n: int(n.split("_")[1]))
        assert len(demos) == 6
        assert data.attrs["total"] == sum(data[d].attrs["num_samples"] for d in demos)
        for name in demos:
            g = data[name]
            n = g.attrs["num_samples"]
            assert g["actions"].shape == (n, 11) and np.all(np.abs(g["actions"][()]) <= 1.0)
            assert set(g["obs"].keys()) == set(spec.available_obs_types) == set(g["next_obs"].keys())
            for t in spec.available_obs_types:
                assert g["obs"][t].shape == (n, OBS_SIZES[t])
                # next_obs of step i is obs of step i + 1
                assert np.array_equal(g["next_obs"][t][:-1], g["obs"][t][1:])
            sparse = g["sparse_rewards"][()]
            assert sparse[-1] == 0.0 and np.all(sparse[:-1] == -1.0)  # only the last step succeeds
            assert g["dones"][-1] == 1 and not g["dones"][:-1].any()
            assert g["next_obs"]["drawerOpening"][-1, 0] >= 0.20
            assert g["dense_rewards"].shape == (n,)
            # the dtypes the layout module states, for every array the recorder wrote
            for key in ("actions", "sparse_rewards", "dense_rewards", "dones"):
                assert g[key].dtype == teleop_layout.DTYPES[key], key
            assert {g[f"{part}/{t}"].dtype for part in ("obs", "next_obs") for t in g["obs"]} == {
                np.dtype("float64")
            }


def test_success_and_lengths(drawer_files) -> None:
    _, stats = drawer_files
    assert stats["machine"]["success_rate"] >= 0.95
    assert stats["human"]["written"] == 6 and stats["human"]["success_rate"] >= 0.5
    # the human proxy is slower (thesis Table 6.4: 47 vs 11 steps on OpenDrawer)
    assert stats["human"]["mean_length"] > stats["machine"]["mean_length"] + 10


def test_converter_reads_demo_file(drawer_files) -> None:
    root, _ = drawer_files
    src = read_teleop(root / "human.hdf5")
    assert src.state_keys == ["handPose", "handDofPos"] and src.env_state_keys == ["drawerOpening"]
    assert src.episodes[0].state.shape[1] == 12 and src.episodes[0].success[-1]
    picked = read_teleop(root / "human.hdf5", obs_types=["jointPos", "fingertipContactForces", "handlePos"])
    assert picked.episodes[0].state.shape[1] == 32


def test_same_seed_same_file(tmp_path) -> None:
    a = record_demos("CuedDrawer-v0", "human", 2, seed=5, out=tmp_path / "a.hdf5", progress=False)
    b = record_demos("CuedDrawer-v0", "human", 2, seed=5, out=tmp_path / "b.hdf5", progress=False)
    assert a["mean_length"] == b["mean_length"]
    with h5py.File(tmp_path / "a.hdf5") as fa, h5py.File(tmp_path / "b.hdf5") as fb:
        assert np.array_equal(fa["data/demo_1/actions"][()], fb["data/demo_1/actions"][()])


def test_cli(tmp_path, capsys) -> None:
    out = tmp_path / "cued.hdf5"
    rc = main(
        [
            "--task",
            "CuedDrawer-v0",
            "--demonstrator",
            "machine",
            "--num-demos",
            "3",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert rc == 0 and out.exists()
    text = capsys.readouterr().out
    assert "success rate" in text and "attempts" in text
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left behind
    # Hopeless by construction, on any simulator: without noise and with the arm actions capped at 0
    # the wrist target never moves, so the drawer cannot travel the 0.20 m that success needs.
    bad = tmp_path / "bad.hdf5"
    rc = main(
        [
            "--task",
            "OpenDrawer-v0",
            "--demonstrator",
            "machine",
            "--num-demos",
            "2",
            "--out",
            str(bad),
            "--max-attempts",
            "2",
            "--noise-std",
            "0",
            "--max-arm-action",
            "0",
            "--no-progress",
        ]
    )
    assert rc == 1 and not bad.exists() and "no successful episode" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--task", "Nope-v0", "--demonstrator", "machine", "--out", str(bad)])


def test_human_traits() -> None:
    env = gym_grasp.make_raw("OpenDrawer-v0")
    human = HumanDemonstrator("OpenDrawer-v0", latency_steps=3, pause_prob=0.0, noise_std=0.0)
    env.reset(seed=0)
    human.reset(np.random.default_rng(0))
    positions = []
    for _ in range(6):
        positions.append(env.palm_pose()[0])
        env.step(human.act(env))
    # it acts on what it saw latency_steps ago
    assert np.allclose(human._history[0]["palm_pos"], positions[-4])
    # per-demo speed profiles differ between demos
    speeds = set()
    for seed in range(4):
        human.reset(np.random.default_rng(seed))
        speeds.add(round(human._speed, 6))
    assert len(speeds) == 4
    assert make_demonstrator("human", "CuedDrawer-v0").latency_steps == 1  # task default
    assert make_demonstrator("human", "CuedDrawer-v0", latency_steps=4).latency_steps == 4
    with pytest.raises(ValueError, match="latency_steps"):
        HumanDemonstrator("OpenDrawer-v0", latency_steps=-1)
    with pytest.raises(ValueError, match="demonstrator must be"):
        make_demonstrator("robot", "OpenDrawer-v0")


@pytest.mark.parametrize("task", ["OpenDoor-v0", "LiftObject-v0", "CuedDrawer-v0", "PourCup-v0"])
@pytest.mark.parametrize("kind", ["machine", "human"])
def test_other_tasks_record_and_convert(tmp_path, task: str, kind: str) -> None:
    out = tmp_path / f"{task}-{kind}.hdf5"
    stats = record_demos(task, kind, 2, seed=3, out=out, progress=False)
    assert stats["written"] == 2
    src = read_teleop(out)
    spec = gym_grasp.TASKS[task]
    robot = [t for t in spec.default_obs_types if t in ("handPose", "handDofPos")]
    assert src.state_keys == robot and all(ep.success[-1] for ep in src.episodes)


def _unwritable_cases(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    read_only = tmp_path / "read_only"
    read_only.mkdir()
    read_only.chmod(0o555)
    return {
        "missing folder": (tmp_path / "missing" / "demos.hdf5", "does not exist"),
        "file as folder": (blocker / "demos.hdf5", "is a file, not a folder"),
        "folder as file": (tmp_path, "it is a folder"),
        "read-only folder": (read_only / "demos.hdf5", "Permission denied"),
    }


@pytest.mark.parametrize("case", ["missing folder", "file as folder", "folder as file", "read-only folder"])
def test_cli_refuses_unwritable_out_before_recording(tmp_path, case: str) -> None:
    out, reason = _unwritable_cases(tmp_path)[case]
    if case == "read-only folder" and os.access(out.parent, os.W_OK):
        pytest.skip("this user writes into read-only folders (root)")
    # 100,000 demos would take hours: only a check before recording ends within the timeout
    result = subprocess.run(
        [console_script("lerobot-histcql-demos"), "--task", "OpenDrawer-v0", "--demonstrator", "machine",
         "--num-demos", "100000", "--out", str(out), "--no-progress"],
        capture_output=True, text=True, timeout=120, env=cli_env(),
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and reason in lines[0], lines
    with pytest.raises(OutputPathError, match=reason):
        record_demos("OpenDrawer-v0", "machine", 100000, seed=0, out=out, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "read_only"]  # no probe left behind


@pytest.mark.parametrize(
    ("args", "reason"),
    [(["--demonstrator", "human", "--max-arm-action", "0"], "machine demonstrator only"),
     (["--demonstrator", "machine", "--max-arm-action", "1.5"], "must be in [0, 1]")],
)  # fmt: skip
def test_max_arm_action_is_checked(tmp_path, capsys, args, reason) -> None:
    out = tmp_path / "demos.hdf5"
    assert main(["--task", "OpenDrawer-v0", *args, "--out", str(out), "--no-progress"]) == 2
    assert reason in capsys.readouterr().err and not out.exists()
