"""Every kind of bad input: one clear line naming file, demo and key, exit status 2, nothing written."""

import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from hdf5_fixtures import write_robomimic_hdf5, write_teleop_hdf5
from helpers import cli_env, console_script
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot_histcql.converters.cli import main


def convert(capsys, *args: str) -> tuple[int, str]:
    code = main(list(args))
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(errors) <= 1, errors
    return code, errors[0] if errors else ""


def assert_refused(capsys, out: Path, *args: str, expect: list[str]) -> str:
    """Run the converter into `out`; it must fail with one line containing every `expect` text."""
    siblings_before = set(out.parent.iterdir())
    code, error = convert(capsys, *args, "--repo-id", "t/bad", "--root", str(out))
    assert code == 2
    for text in expect:
        assert text in error, (text, error)
    assert not out.exists()
    assert set(out.parent.iterdir()) == siblings_before  # no temporary folder left behind
    return error


def edit(path: Path, change) -> Path:
    with h5py.File(path, "a") as f:
        change(f)
    return path


def test_missing_file(tmp_path, capsys):
    missing = tmp_path / "nope.hdf5"
    assert_refused(capsys, tmp_path / "out", "robomimic", str(missing), expect=[str(missing), "no such file"])


def test_not_an_hdf5_file(tmp_path, capsys):
    text = tmp_path / "notes.hdf5"
    text.write_text("not hdf5")
    assert_refused(capsys, tmp_path / "out", "teleop", str(text), expect=[str(text), "not an HDF5 file"])


def test_no_data_group(tmp_path, capsys):
    path = tmp_path / "empty.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("other")
    assert_refused(
        capsys, tmp_path / "out", "robomimic", str(path), expect=[str(path), "no 'data' group", "other"]
    )


def test_no_demos(tmp_path, capsys):
    path = tmp_path / "nodemos.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("data")
    assert_refused(capsys, tmp_path / "out", "teleop", str(path), "--obs-types", "handPose",
                   expect=[str(path), "holds no demos"])  # fmt: skip


def test_demo_missing_actions_lists_existing_keys(robomimic_file, tmp_path, capsys):
    edit(robomimic_file, lambda f: f["data/demo_2"].pop("actions"))
    error = assert_refused(
        capsys, tmp_path / "out", "robomimic", str(robomimic_file),
        expect=[str(robomimic_file), "demo 'demo_2'", "key 'actions'", "missing", "dones, next_obs, obs, rewards"],
    )  # fmt: skip
    assert "actions," not in error


def test_missing_requested_key_lists_existing_keys(robomimic_file, tmp_path, capsys):
    assert_refused(
        capsys, tmp_path / "out", "robomimic", str(robomimic_file), "--state-keys", "robot0_eef_pos,robot0_eef_pose",
        expect=["demo 'demo_0'", "key 'obs/robot0_eef_pose'", "missing", "robot0_eef_pos, robot0_eef_quat"],
    )  # fmt: skip


def test_teleop_missing_obs_type(teleop_file, tmp_path, capsys):
    assert_refused(capsys, tmp_path / "out", "teleop", str(teleop_file), "--obs-types", "handPose,objectPos",
                   expect=["demo 'demo_0'", "key 'obs/objectPos'", "drawerOpening, fingertipContactForces"])  # fmt: skip


def test_teleop_without_default_obs_types_needs_obs_types(tmp_path, capsys):
    path = write_teleop_hdf5(tmp_path / "old.hdf5", default_obs_types=None)
    assert_refused(capsys, tmp_path / "out", "teleop", str(path),
                   expect=[str(path), "key 'data/env_args'", "--obs-types"])  # fmt: skip


@pytest.mark.parametrize("key", ["rewards", "dones", "obs/object"])
def test_length_mismatch(robomimic_file, tmp_path, capsys, key):
    def shorten(f):
        values = f[f"data/demo_1/{key}"][()]
        del f[f"data/demo_1/{key}"]
        f[f"data/demo_1/{key}"] = values[:-2]

    edit(robomimic_file, shorten)
    assert_refused(capsys, tmp_path / "out", "robomimic", str(robomimic_file),
                   expect=["demo 'demo_1'", f"key '{key}'", "does not match 'actions' length 9"])  # fmt: skip


def test_teleop_length_mismatch(teleop_file, tmp_path, capsys):
    def lengthen(f):
        values = f["data/demo_0/obs/handDofPos"][()]
        del f["data/demo_0/obs/handDofPos"]
        f["data/demo_0/obs/handDofPos"] = np.concatenate([values, values[:1]])

    edit(teleop_file, lengthen)
    assert_refused(capsys, tmp_path / "out", "teleop", str(teleop_file),
                   expect=["demo 'demo_0'", "key 'obs/handDofPos'", "length 11 does not match"])  # fmt: skip


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_nan_or_inf(teleop_file, tmp_path, capsys, bad):
    def poison(f):
        f["data/demo_1/obs/handPose"][3, 2] = bad

    edit(teleop_file, poison)
    assert_refused(capsys, tmp_path / "out", "teleop", str(teleop_file),
                   expect=["demo 'demo_1'", "key 'obs/handPose'", "NaN or Inf at index (3, 2)"])  # fmt: skip


def test_non_numeric_dtype(robomimic_file, tmp_path, capsys):
    def stringify(f):
        del f["data/demo_0/rewards"]
        f["data/demo_0/rewards"] = np.array([b"x"] * 12)

    edit(robomimic_file, stringify)
    assert_refused(capsys, tmp_path / "out", "robomimic", str(robomimic_file),
                   expect=["demo 'demo_0'", "key 'rewards'", "non-numeric dtype"])  # fmt: skip


def test_mask_naming_unknown_demo(tmp_path, capsys):
    path = write_robomimic_hdf5(tmp_path / "lift.hdf5", masks={"train": ["demo_0", "demo_9"]})
    assert_refused(capsys, tmp_path / "out", "robomimic", str(path),
                   expect=[str(path), "key 'mask/train'", "unknown demos ['demo_9']"])  # fmt: skip


def test_existing_output_refused_without_overwrite(teleop_file, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    code, error = convert(capsys, "teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(out))
    assert code == 2 and str(out) in error and "--overwrite" in error
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_unwritable_root(teleop_file, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = blocker / "dataset"
    code, error = convert(capsys, "teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(out))
    assert code == 2 and str(out) in error and "cannot create the output folder" in error
    assert blocker.read_text() == ""


def test_console_script_exit_status(tmp_path):
    """The installed `lerobot-histcql-convert` prints one error line and exits 2."""
    result = subprocess.run(
        [console_script("lerobot-histcql-convert"), "robomimic", str(tmp_path / "missing.hdf5"), "--repo-id", "t/x",
         "--root", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        f"lerobot-histcql-convert: error: {tmp_path / 'missing.hdf5'}: no such file"
    )
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("fps", ["0", "-5"])
def test_fps_must_be_positive(teleop_file, tmp_path, capsys, fps):
    assert_refused(capsys, tmp_path / "out", "teleop", str(teleop_file), "--fps", fps,
                   expect=["fps must be a positive number", f"got {fps}"])  # fmt: skip


def test_console_script_fps_zero_is_one_line(teleop_file, tmp_path):
    result = subprocess.run(
        [console_script("lerobot-histcql-convert"), "teleop", str(teleop_file), "--repo-id", "t/x", "--fps", "0",
         "--root", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=120, env=cli_env(),
    )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "lerobot-histcql-convert: error: fps must be a positive number of frames per second, got 0"
    ]
    assert not (tmp_path / "out").exists()


# A real conversion that stops once its dataset is complete in the staging folder, so the test can
# kill it there (the rename into place is all that is left).
STALLING_CONVERSION = """
import sys, time
from lerobot_histcql.converters import cli, writer

build = writer._write_bulk

def build_then_stall(*args):
    build(*args)
    print("staged", flush=True)
    time.sleep(600)

writer._write_bulk = build_then_stall
sys.exit(cli.main(sys.argv[1:]))
"""


def test_staging_of_a_killed_conversion_is_removed_by_the_next(teleop_file, tmp_path):
    root = tmp_path / "ds"
    args = ["teleop", str(teleop_file), "--repo-id", "t/d", "--root", str(root)]

    def staging_folders() -> set[Path]:
        return {p for p in tmp_path.iterdir() if p.name.startswith(".ds.tmp-")}

    def start_stalled() -> subprocess.Popen:
        proc = subprocess.Popen(
            [sys.executable, "-c", STALLING_CONVERSION, *args],
            stdout=subprocess.PIPE,
            text=True,
            env=cli_env(),
        )
        assert proc.stdout.readline().strip() == "staged"
        return proc

    killed = start_stalled()
    killed.send_signal(signal.SIGKILL)
    assert killed.wait(timeout=60) == -signal.SIGKILL
    stale = staging_folders()
    assert len(stale) == 1 and (next(iter(stale)) / "dataset/meta/info.json").exists() and not root.exists()

    running = start_stalled()  # a conversion still at work keeps its staging folder
    try:
        live = staging_folders() - stale
        assert len(live) == 1
        assert main(args) == 0
        assert staging_folders() == live
        assert LeRobotDataset("t/d", root=root).meta.total_episodes == 3
    finally:
        running.kill()
        running.wait(timeout=60)
    assert main([*args, "--overwrite"]) == 0
    assert staging_folders() == set()
