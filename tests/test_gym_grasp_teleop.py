"""The keyboard teleop recorder, driven headless by scripted key sequences."""

from __future__ import annotations

import subprocess

import h5py
import numpy as np
import pytest
from gym_grasp.base import POS_STEP
from gym_grasp.experts import expert_action, task_state
from gym_grasp.teleop import (
    KEY_BACKSPACE,
    KEY_ENTER,
    KEY_ESCAPE,
    KEY_SPACE,
    MOTION_KEYS,
    KeyHandler,
    TeleopSession,
)
from helpers import cli_env, console_script
from lerobot_histcql.converters.teleop import read_teleop

# action component and sign -> key
KEY_FOR = {v: k for k, v in MOTION_KEYS.items()}


def test_key_handler_mapping_pulses_and_clutch() -> None:
    h = KeyHandler(pulse_steps=2)
    h.handle_key(ord("W"))
    h.handle_key(ord("0"))  # open ring+little
    h.handle_key(ord("Z"))  # unknown: ignored
    assert np.array_equal(h.action(), np.r_[1.0, np.zeros(9), -1.0])
    assert np.array_equal(h.action(), np.r_[1.0, np.zeros(9), -1.0])
    assert not h.action().any()  # the pulse lasted 2 steps
    h.handle_key(KEY_SPACE)  # clutch released: motion keys do nothing
    h.handle_key(ord("E"))
    assert not h.clutch and not h.action().any()
    h.handle_key(KEY_SPACE)
    h.handle_key(ord("E"))
    assert h.action()[2] == 1.0
    for key in (KEY_ENTER, KEY_BACKSPACE, KEY_ESCAPE):
        h.handle_key(key)
    assert h.commands == ["end", "discard", "quit"]
    with pytest.raises(ValueError):
        KeyHandler(pulse_steps=0)


def keys_from_expert(session: TeleopSession, deadband: float = 0.3) -> list[int]:
    """What a scripted operator presses: the sign of each large expert action component."""
    a = expert_action(session.task, task_state(session.env))
    return [KEY_FOR[(i, float(np.sign(a[i])))] for i in range(11) if abs(a[i]) > deadband]


def test_scripted_keys_open_the_drawer_and_the_file_converts(tmp_path) -> None:
    s = TeleopSession("OpenDrawer-v0", seed=0, pulse_steps=1)
    start = s.env.palm_pose()[0]
    s.step([ord("W")])
    assert np.isclose(s.env._target_pos[0] - start[0], POS_STEP)  # one press, one unit step
    # a discarded episode is not written
    s.step([KEY_BACKSPACE])
    assert s.discarded == 1 and len(s.episode) == 0
    # the scripted operator opens the drawer: the episode succeeds and is kept automatically
    for _ in range(s.env.horizon):
        s.step(keys_from_expert(s))
        if s.kept:
            break
    assert len(s.kept) == 1 and s.kept[0].success
    # an episode ended early with Enter but without success is not kept
    s.step([ord("W")] * 3)
    s.step([KEY_ENTER])
    assert len(s.kept) == 1 and s.failed == 1
    s.step([KEY_ESCAPE])
    assert s.done
    out = tmp_path / "teleop.hdf5"
    assert s.write(out) == 1
    with h5py.File(out) as f:
        assert f["data"].attrs["total"] == f["data/demo_0"].attrs["num_samples"]
        assert f["data/demo_0/sparse_rewards"][-1] == 0.0
    src = read_teleop(out)
    assert src.episodes[0].success[-1] and src.episodes[0].state.shape[1] == 12


def test_nothing_kept_is_an_error(tmp_path) -> None:
    s = TeleopSession("CuedDrawer-v0", seed=0)
    s.step([KEY_ESCAPE])
    with pytest.raises(RuntimeError, match="nothing written"):
        s.write(tmp_path / "none.hdf5")
    assert not (tmp_path / "none.hdf5").exists()


def test_cli_refuses_unwritable_out_before_the_session(tmp_path) -> None:
    """No viewer, no env: an output path that cannot be written is refused first, in one line."""
    out = tmp_path / "missing" / "teleop.hdf5"
    result = subprocess.run(
        [console_script("lerobot-histcql-teleop"), "--task", "OpenDrawer-v0", "--out", str(out)],
        capture_output=True, text=True, timeout=120, env=cli_env(),
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(out) in lines[0] and "does not exist" in lines[0], lines
    assert list(tmp_path.iterdir()) == []
