"""The PourCup and LiftObject scripted experts: the phase rules that keep them from letting go,
checked on edited states; the machine demonstrator's success rate on a few episodes; and the
per-task demonstrator settings that calibrate demo lengths toward thesis Table 6.4."""

from __future__ import annotations

import gym_grasp
import numpy as np
import pytest
from gym_grasp import experts
from gym_grasp.demonstrators import make_demonstrator
from gym_grasp.demos import demo_episode_seed, record_demos, rollout
from gym_grasp.experts import expert_action, task_state


def _pour_state(cup_up_z: float, in_cup: float, mouth_offset: np.ndarray) -> dict:
    """A PourCup state with the hand hooked on the bar, the cup tipped so its axis has z `cup_up_z`
    (leaning toward -x, the bowl), and its mouth `mouth_offset` from the bowl's centre."""
    env = gym_grasp.make_raw("PourCup-v0")
    env.reset(seed=0)
    s = task_state(env)
    env.close()
    bar, bowl = s["bar_pos"], s["bowl_pos"]
    s["palm_pos"] = bar + np.array([-experts.BAR_IN_HAND[2], 0.0, experts.BAR_IN_HAND[0]])
    s["palm_quat"] = experts.PALM_DOWN.copy()
    s["fingers"] = np.array([0.0, 0.0, 1.6, 1.6, 1.6])  # closed round the bar
    up = np.array([-np.sqrt(1.0 - cup_up_z**2), 0.0, cup_up_z])
    side = np.array([0.0, 1.0, 0.0])
    s["cup_mat"] = np.column_stack([np.cross(side, up), side, up])
    s["in_cup"] = in_cup
    s["mouth_pos"] = bowl + np.array([*mouth_offset, 0.05])
    return s


def test_pour_cup_draws_the_mouth_over_the_bowl_centre() -> None:
    # pouring (mouth down, half out), mouth 4 cm beyond the bowl's centre: the hand draws it back
    a = expert_action("PourCup-v0", _pour_state(-0.2, 0.5, np.array([0.04, 0.01])))
    assert a[0] < -0.05 and a[1] < 0.0 and a[2] == 0.0
    assert np.max(np.abs(a[:3])) <= experts.POUR_CENTRE_SPEED
    assert np.all(a[8:] == 1.0)  # the fingers stay closed on the bar
    # mouth over the centre: the hand holds still
    a = expert_action("PourCup-v0", _pour_state(-0.2, 0.5, np.array([0.005, 0.0])))
    assert np.all(a[:6] == 0.0)
    # the hand no longer at the bar (the cup has fallen): it does not chase the mouth
    s = _pour_state(-0.2, 0.5, np.array([0.04, 0.01]))
    s["palm_pos"] = s["palm_pos"] + np.array([0.0, 0.0, 0.1])
    assert np.all(expert_action("PourCup-v0", s)[:3] == 0.0)


def test_pour_cup_keeps_tipping_a_full_cup_held_level() -> None:
    # the cup lies level on the bowl's rim, still full: nothing would run out, so keep tipping
    a = expert_action("PourCup-v0", _pour_state(0.05, 1.0, np.array([0.04, 0.0])))
    assert a[0] < -0.1 and a[2] < 0.0  # pulling back and down, as while tipping
    # the same pose with its mouth pointing down: hold (it pours)
    a = expert_action("PourCup-v0", _pour_state(-0.1, 1.0, np.array([0.005, 0.0])))
    assert np.all(a[:6] == 0.0)


def _lift_state(height_gain: float, lemon_yaw: float, curl: float) -> dict:
    """LiftObject state with the lemon under the palm at its grasp offset for yaw 0, but lying at
    `lemon_yaw` (so the yaw-dependent grasp pose is elsewhere), `height_gain` above its rest."""
    env = gym_grasp.make_raw("LiftObject-v0")
    env.reset(seed=0)
    s = task_state(env)
    env.close()
    c, n = np.cos(lemon_yaw), np.sin(lemon_yaw)
    s["object_mat"] = np.array([[c, -n, 0.0], [n, c, 0.0], [0.0, 0.0, 1.0]])
    s["object_pos"] = np.array([0.5, 0.0, s["rest_height"] + height_gain])
    s["palm_pos"] = s["object_pos"] - experts.LIFT_OFFSET + np.array([0.0, 0.0, experts.LIFT_PALM_ABOVE])
    s["palm_quat"] = s["default_quat"].copy()
    s["fingers"] = np.array([1.57, 0.3, curl, curl, curl])
    s["height_gain"] = height_gain
    return s


def test_lift_object_keeps_lifting_a_lemon_that_turned_in_the_hand() -> None:
    # 5 cm up, fingers closed, but the lemon has turned 60 degrees in the hand: keep rising and
    # closing (the yaw-dependent in-hand test alone would let go)
    a = expert_action("LiftObject-v0", _lift_state(0.05, np.pi / 2 + np.pi / 3, 1.2))
    assert a[2] > 0.5 and np.all(a[8:] == 1.0)
    # the same hand pose with the lemon back on the table: no lifting
    a = expert_action("LiftObject-v0", _lift_state(0.0, np.pi / 2 + np.pi / 3, 1.2))
    assert a[2] <= 0.0 or not np.all(a[8:] == 1.0)


def test_lift_object_approach_comes_down_at_a_capped_speed() -> None:
    s = _lift_state(0.0, np.pi / 2, 0.0)
    s["palm_pos"] = s["palm_pos"] + np.array([0.05, 0.0, 0.2])  # far above and off to the side
    a = expert_action("LiftObject-v0", s)
    assert a[2] == pytest.approx(-experts.LIFT_APPROACH_DOWN)


@pytest.mark.parametrize("task", ["PourCup-v0", "LiftObject-v0"])
def test_machine_demonstrator_success_rate(tmp_path, task: str) -> None:
    # 20 episodes; over 50-200 the measured rate is >= 94% on every seed tried
    stats = record_demos(
        task, "machine", 20, seed=0, out=tmp_path / "d.hdf5", max_attempts=20, progress=False
    )
    assert stats["success_rate"] >= 0.9


def _successful_lengths(task: str, kind: str, episodes: int) -> list[int]:
    env = gym_grasp.make_raw(task)
    demonstrator = make_demonstrator(kind, task)
    runs = [rollout(env, demonstrator, demo_episode_seed(0, i)) for i in range(episodes)]
    return [len(ep) for ep in runs if ep.success]


def test_task_settings_give_thesis_like_demo_lengths() -> None:
    # thesis Table 6.4: OpenDoor machine 73 steps (our capped machine: 67-84 measured), PourCup
    # human 102 vs machine 35 (ours: 66-183 vs 32-40)
    door = _successful_lengths("OpenDoor-v0", "machine", 4)
    assert len(door) == 4 and all(55 <= n <= 92 for n in door)
    human, machine = (
        _successful_lengths("PourCup-v0", "human", 3),
        _successful_lengths("PourCup-v0", "machine", 3),
    )
    assert human and machine and np.mean(human) > 1.5 * np.mean(machine)
