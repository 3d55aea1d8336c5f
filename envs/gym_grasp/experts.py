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


def _move(a: np.ndarray, pos: np.ndarray, target: np.ndarray, gain: float = 0.8) -> None:
    """Position part of a: proportional step toward target, saturating at unit action."""
    a[:3] = np.clip(gain * (target - pos) / POS_STEP, -1.0, 1.0)


def _orient(a: np.ndarray, quat: np.ndarray, target_quat: np.ndarray, gain: float = 1.0) -> None:
    err = quat_to_rotvec(quat_mul(target_quat, quat_conj(quat)))
    a[3:6] = np.clip(gain * err / ROT_STEP, -1.0, 1.0)


def _fingers_to(a: np.ndarray, fingers: np.ndarray, goal: np.ndarray) -> None:
    a[6:] = np.clip((goal - fingers) / FINGER_STEP, -1.0, 1.0)


HOOK_CURL = 1.2  # rad: fingers bent enough to pass between bar and drawer front from above
APPROACH_HEIGHT = 0.09  # m above the grasp pose, clear of the bar with curled fingers


def _drawer_hook(s: State, handle: np.ndarray, opening: float, goal_opening: float) -> np.ndarray:
    """Curl the fingers, lower them behind a bar handle from above, close them and pull back."""
    a = np.zeros(11)
    pos, fingers = s["palm_pos"], s["fingers"]
    # palm over the bar so that the finger roots sit between the bar and the drawer front
    grasp = handle + np.array([-0.004, 0.0, 0.032])
    curl = float(np.min(fingers[2:]))
    at_grasp = np.linalg.norm(pos - grasp) < 0.015
    if opening > 0.02 or (at_grasp and curl > 1.4):
        # pull straight back at the bar's height, fingers kept closed
        _move(a, pos, np.array([pos[0] - 0.1, grasp[1], grasp[2]]))
        a[6:] = [0.0, 0.0, 1.0, 1.0, 1.0]
    elif at_grasp:
        _move(a, pos, grasp)
        a[6:] = [0.0, 0.0, 1.0, 1.0, 1.0]
    elif np.linalg.norm((pos - grasp)[:2]) < 0.012 and curl > HOOK_CURL - 0.1:
        _move(a, pos, grasp)
        _fingers_to(a, fingers, np.array([0.0, 0.0, HOOK_CURL, HOOK_CURL, HOOK_CURL]))
    else:
        _move(a, pos, grasp + np.array([0.0, 0.0, APPROACH_HEIGHT]))
        _fingers_to(a, fingers, np.array([0.0, 0.0, HOOK_CURL, HOOK_CURL, HOOK_CURL]))
    _orient(a, s["palm_quat"], s["default_quat"])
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
