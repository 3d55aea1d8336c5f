"""Scripted, state-feedback experts: the Markovian core of both demonstrators.

`task_state(env)` reads what an expert may know (poses, finger positions, task variables; on
CuedDrawer the cued drawer); `expert_action(task, state)` maps it to a clean 11-D action. The
demonstrators in `demonstrators.py` add noise (machine) or human-like traits (human proxy).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gym_grasp.base import FINGER_STEP, POS_STEP, ROT_STEP, GraspEnv, quat_conj, quat_mul, quat_to_rotvec

State = dict[str, Any]


def task_state(env: GraspEnv) -> State:
    pos, quat = env.palm_pose()
    s: State = {
        "palm_pos": pos,
        "palm_quat": quat,
        "fingers": env.data.qpos[env._act_qadr].copy(),
        "default_quat": env._default_quat.copy(),
    }
    s.update(env.expert_state())
    return s


# Proportional gains (fraction of the error removed per control step) for position, rotation and
# fingers. A delayed actor (the human proxy) must use lower gains or its loop oscillates.
DEFAULT_GAINS = (0.8, 1.0, 1.0)


def _gains(s: State) -> tuple[float, float, float]:
    return s.get("gains", DEFAULT_GAINS)


def _move(a: np.ndarray, s: State, target: np.ndarray) -> None:
    """Position part of a: proportional step toward target, saturating at unit action."""
    a[:3] = np.clip(_gains(s)[0] * (target - s["palm_pos"]) / POS_STEP, -1.0, 1.0)


def _orient(a: np.ndarray, s: State, target_quat: np.ndarray) -> None:
    err = quat_to_rotvec(quat_mul(target_quat, quat_conj(s["palm_quat"])))
    a[3:6] = np.clip(_gains(s)[1] * err / ROT_STEP, -1.0, 1.0)


def _fingers_to(a: np.ndarray, s: State, goal: np.ndarray) -> None:
    a[6:] = np.clip(_gains(s)[2] * (goal - s["fingers"]) / FINGER_STEP, -1.0, 1.0)


HOOK_CURL = 1.2  # rad: fingers bent enough to pass between bar and drawer front from above
APPROACH_HEIGHT = 0.09  # m above the grasp pose, clear of the bar with curled fingers


def _drawer_hook(s: State, handle: np.ndarray, opening: float, goal_opening: float) -> np.ndarray:
    """Curl the fingers, lower them behind a bar handle from above, close them and pull back.

    Markovian, with hysteresis taken from the state itself: once the hand is below the approach
    height it keeps descending under looser tolerances, so noise does not bounce it up and down.
    """
    a = np.zeros(11)
    pos, fingers = s["palm_pos"], s["fingers"]
    # palm over the bar so that the finger roots sit between the bar and the drawer front
    grasp = handle + np.array([0.006, 0.0, 0.032])
    dx, dy, dz = np.abs(pos - grasp)
    curl = float(np.min(fingers[2:]))
    hook = np.array([0.0, 0.0, HOOK_CURL, HOOK_CURL, HOOK_CURL])
    at_grasp = dx < 0.015 and dy < 0.03 and dz < 0.015
    lowered = pos[2] < grasp[2] + APPROACH_HEIGHT - 0.02
    holding = dx < 0.04 and dy < 0.05 and dz < 0.03 and curl > 1.3
    if (opening > 0.02 and holding) or (at_grasp and curl > 1.4):
        # pull straight back at the bar's height, fingers kept closed
        _move(a, s, np.array([pos[0] - 0.1, grasp[1], grasp[2]]))
        a[6:] = [0.0, 0.0, 1.0, 1.0, 1.0]
    elif at_grasp:
        _move(a, s, grasp)
        a[6:] = [0.0, 0.0, 1.0, 1.0, 1.0]
    elif (dx < 0.012 and dy < 0.02 and curl > HOOK_CURL - 0.15) or (lowered and dx < 0.015 and dy < 0.04):
        _move(a, s, grasp)
        _fingers_to(a, s, hook)
    elif lowered and dx < 0.04:
        # slipped off while low: back up before moving sideways, so the fingers clear the bar
        _move(a, s, np.array([pos[0], pos[1], grasp[2] + APPROACH_HEIGHT]))
        _fingers_to(a, s, hook - np.array([0.0, 0.0, 0.4, 0.4, 0.4]))  # open a little to let go
    else:
        _move(a, s, grasp + np.array([0.0, 0.0, APPROACH_HEIGHT]))
        _fingers_to(a, s, hook)
    _orient(a, s, s["default_quat"])
    return a


def _open_drawer(s: State) -> np.ndarray:
    return _drawer_hook(s, s["handle_pos"], s["opening"], s["goal_opening"])


def _cued_drawer(s: State) -> np.ndarray:
    i = s["target_drawer"]
    return _drawer_hook(s, s["handle_pos"][i], s["opening"][i], s["goal_opening"])


EXPERTS: dict[str, Callable[[State], np.ndarray]] = {
    "OpenDrawer-v0": _open_drawer,
    "CuedDrawer-v0": _cued_drawer,
}


def expert_action(task: str, state: State) -> np.ndarray:
    try:
        expert = EXPERTS[task]
    except KeyError:
        raise ValueError(f"no scripted expert for task {task!r}; have {sorted(EXPERTS)}") from None
    return expert(state)
