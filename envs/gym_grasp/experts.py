"""Scripted, state-feedback experts: the Markovian core of both demonstrators.

`task_state(env)` reads what an expert may know (poses, finger positions, task variables; on
CuedDrawer the cued drawer); `expert_action(task, state)` maps it to a clean 11-D action. The
demonstrators in `demonstrators.py` add noise (machine) or human-like traits (human proxy).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from gym_grasp.base import (
    FINGER_STEP,
    POS_STEP,
    ROT_STEP,
    GraspEnv,
    quat_conj,
    quat_mul,
    quat_to_rotvec,
    rotvec_to_quat,
)

State = dict[str, Any]


def task_state(env: GraspEnv) -> State:
    pos, quat = env.palm_pose()
    s: State = {
        "palm_pos": pos,
        "palm_quat": quat,
        "fingers": env.hand_dof_pos(),
        "default_quat": env.default_palm_quat(),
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


def _rot_z(v: np.ndarray, angle: float) -> np.ndarray:
    c, s_ = np.cos(angle), np.sin(angle)
    return np.array([c * v[0] - s_ * v[1], s_ * v[0] + c * v[1], v[2]])


def _open_door(s: State) -> np.ndarray:
    """Hook the lever like a drawer bar, press it down to unlatch, pull the door along its arc."""
    a = np.zeros(11)
    pos, fingers = s["palm_pos"], s["fingers"]
    door, lever = s["door_angle"], s["lever_angle"]
    yaw = -door  # the door turns about -z; the hand turns with it to stay hooked
    grasp = s["handle_pos"] + _rot_z(np.array([0.006, 0.0, 0.032]), yaw)
    rel = _rot_z(pos - grasp, -yaw)  # in the door's frame
    dx, dy, dz = np.abs(rel)
    curl = float(np.min(fingers[2:]))
    hook = np.array([0.0, 0.0, HOOK_CURL, HOOK_CURL, HOOK_CURL])
    close = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    at_grasp = dx < 0.015 and dy < 0.03 and dz < 0.015
    # the lever blocks the fingers from closing fully: hooked already at a smaller curl
    holding = dx < 0.04 and dy < 0.05 and dz < 0.035 and curl > 1.1
    lowered = rel[2] < APPROACH_HEIGHT - 0.02
    # turn with the door (yaw) and roll with the lever so the fingers stay along it
    roll = quat_mul(rotvec_to_quat(np.array([-min(lever, 0.6), 0.0, 0.0])), s["default_quat"])
    target_quat = quat_mul(rotvec_to_quat(np.array([0.0, 0.0, yaw])), roll)
    if holding and (lever > 0.55 or door > 0.08):
        # pull along the arc: tangent of the handle's circle about the hinge, pressing down a little
        radial = s["handle_pos"] - s["hinge_pos"]
        tangent = np.array([radial[1], -radial[0], 0.0])
        tangent /= np.linalg.norm(tangent)
        target = grasp + 0.1 * tangent
        target[2] = grasp[2] - (0.02 if door < 0.15 else 0.0)
        _move(a, s, target)
        a[6:] = close
    elif holding or (at_grasp and curl > 1.4):
        # press the lever down: the palm sits on it, the fingers keep it hooked
        _move(a, s, grasp - np.array([0.0, 0.0, 0.03]))
        a[6:] = close
    elif at_grasp:
        _move(a, s, grasp)
        a[6:] = close
    elif (dx < 0.012 and dy < 0.02 and curl > HOOK_CURL - 0.15) or (lowered and dx < 0.015 and dy < 0.04):
        _move(a, s, grasp)
        _fingers_to(a, s, hook)
    elif lowered and dx < 0.04:
        _move(a, s, np.array([pos[0], pos[1], grasp[2] + APPROACH_HEIGHT]))
        _fingers_to(a, s, hook - np.array([0.0, 0.0, 0.4, 0.4, 0.4]))
    else:
        _move(a, s, grasp + np.array([0.0, 0.0, APPROACH_HEIGHT]))
        _fingers_to(a, s, hook)
    _orient(a, s, target_quat)
    return a


# Grasp pose, found by a grid search over palm offsets and thumb pre-shapes in this simulator:
# palm centre 5.3 cm above the lemon centre, lemon 1.5 cm ahead of the palm centre and 2.5 cm to
# the thumb side; the opposed thumb stays put and the fingers curl the lemon against it.
LIFT_PALM_ABOVE = 0.053
LIFT_OFFSET = np.array([0.015, 0.025, 0.0])  # lemon centre - palm centre, in the yawed default frame
LIFT_PRESHAPE = np.array([1.57, 0.0, 0.0, 0.0, 0.0])  # thumb opposed and straight, fingers open
LIFT_HOVER = 0.06  # m above the grasp pose where the hand aligns before coming down
LIFT_APPROACH_DOWN = 0.6  # cap on the downward action while approaching the hover pose
LIFT_TOL = (0.01, 0.15)  # xy (m) and yaw (rad) alignment over the lemon before coming down
# action cap while coming down. Coming down nudges the lemon (about 3 cm, tilting it in about
# half the episodes) before the fingers close; measured first grasps that lift: 37/60 at a cap of
# 0.4 (the slow nudge carries it out of the grasp tolerances before the palm gets there), 46/60
# at 0.6, about the same up to 0.8, while faster still knocks it
LIFT_DESCENT = 0.6
LIFT_CLOSE = np.array([0.0, 0.0, 1.0, 1.0, 1.0])  # fingers curl the lemon against the thumb
LIFT_HELD_CURL = 0.8  # mean finger bend above which a lifted lemon near the palm counts as held
LIFT_HELD_DIST = 0.1  # m palm-to-lemon distance within which a lifted lemon counts as held


def _lift_object(s: State) -> np.ndarray:
    """Align the finger spread with the lemon's long axis, come down over it, curl the fingers
    to pinch it against the opposed thumb, lift."""
    a = np.zeros(11)
    pos, fingers = s["palm_pos"], s["fingers"]
    obj = s["object_pos"]
    long_axis = s["object_mat"][:, 0]
    # the finger-spread axis (world y at the default pose) goes along the lemon: yaw modulo pi
    yaw = float(np.arctan2(long_axis[1], long_axis[0]) - np.pi / 2)
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    target_quat = quat_mul(rotvec_to_quat(np.array([0.0, 0.0, yaw])), s["default_quat"])
    yaw_err = np.linalg.norm(quat_to_rotvec(quat_mul(target_quat, quat_conj(s["palm_quat"]))))
    grasp = obj - _rot_z(LIFT_OFFSET, yaw) + np.array([0.0, 0.0, LIFT_PALM_ABOVE])
    rel = pos - grasp
    curl = float(np.mean(fingers[2:]))
    in_hand = np.linalg.norm(rel[:2]) < 0.02 and abs(rel[2]) < 0.02
    xy = float(np.linalg.norm(rel[:2]))
    # once low over the lemon, looser tolerances: touching it moves it a little, and backing off
    # to re-align would only push it further
    low = rel[2] < 0.03
    # Once off the table the lemon counts as held while it stays near the palm. The in-hand test
    # measures against a grasp pose that depends on the lemon's yaw, which swings (even by the
    # modulo-pi wrap, moving the pose by 5 cm) as the lemon tilts in the closing hand; failing
    # it mid-lift would send the expert to its pre-shape, which opens the fingers and drops the
    # lemon. Once lifting, a finger bend of LIFT_HELD_CURL is enough: a single pre-shape step
    # opens the fingers just below the 1.0 that starts the lift, and the lift would not resume.
    lifting = s["height_gain"] > 0.005 and float(np.linalg.norm(pos - obj)) < LIFT_HELD_DIST
    if (in_hand and curl > 1.0) or (lifting and curl > LIFT_HELD_CURL):
        _move(a, s, np.array([pos[0], pos[1], pos[2] + 0.1]))
        a[6:] = LIFT_CLOSE
    elif (
        (np.linalg.norm(rel) < 0.006 and yaw_err < 0.15)
        or (low and abs(rel[2]) < 0.008 and xy < 0.015)
        or (in_hand and curl > 0.3)
    ):
        _move(a, s, grasp)
        a[6:] = LIFT_CLOSE
    elif (xy < LIFT_TOL[0] and yaw_err < LIFT_TOL[1] and rel[2] < LIFT_HOVER + 0.01) or (
        low and xy < 0.025 and yaw_err < 0.5
    ):
        _move(a, s, grasp)
        a[:3] = np.clip(a[:3], -LIFT_DESCENT, LIFT_DESCENT)  # gently: a knock sends the lemon rolling
        _fingers_to(a, s, LIFT_PRESHAPE)
        if low:
            a[6:8] = 0.0  # let the thumb give way where it touches the lemon
    else:
        _move(a, s, grasp + np.array([0.0, 0.0, LIFT_HOVER]))
        # the wrist target runs ahead of the lagging arm: a fast way down overshoots the hover
        # height by 2-3 cm, and the opposed thumb hits the lemon and tips it over
        a[2] = max(a[2], -LIFT_APPROACH_DOWN)
        _fingers_to(a, s, LIFT_PRESHAPE)
    _orient(a, s, target_quat)
    return a


PALM_DOWN = np.array([0.7071067811865476, 0.0, 0.7071067811865476, 0.0])  # fingers +x, palm -z
# the hooked bar in the palm frame (x out of the palm, z along the fingers): under the palm, inside
# the curled fingers
BAR_IN_HAND = np.array([0.028, 0.0, 0.028])
CUP_PRECURL = 0.8  # rad: the fingers come down in front of the bar, then sweep under it
POUR_PULL = 0.1  # m the target leads the hand while tipping the cup over toward the bowl
POUR_SPEED = 0.3  # action cap while tipping: a slow pour keeps the particles together
POUR_TIP = 0.15  # the cup's axis z component below which it has tipped over: let it pour
POUR_MOUTH_DOWN = 0.0  # ... and below which its mouth points down, so a full cup pours
POUR_MOUTH_TOL = 0.015  # m: horizontal distance of the mouth from the bowl's centre left alone
POUR_CENTRE_SPEED = 0.15  # action cap while drawing the mouth over the bowl's centre


def _pour_cup(s: State) -> np.ndarray:
    """Hook the cup's bar handle from above, then pull it back over the bowl: the cup tips over
    its back edge and the particles pour out of its mouth into the bowl, its base stays outside."""
    a = np.zeros(11)
    pos, fingers = s["palm_pos"], s["fingers"]
    bar, bowl, cup_up = s["bar_pos"], s["bowl_pos"], s["cup_mat"][:, 2]
    grasp = bar + np.array([-BAR_IN_HAND[2], 0.0, BAR_IN_HAND[0]])
    curl = float(np.min(fingers[2:]))
    hook = np.array([0.0, 0.0, CUP_PRECURL, CUP_PRECURL, CUP_PRECURL])
    close = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    rel = pos - grasp
    dxy = float(np.linalg.norm(rel[:2]))
    tilted = cup_up[2] < 0.95
    dist = float(np.linalg.norm(rel))
    hooked = curl > 1.4 and dist < 0.03
    # Closing the fingers round the bar pulls the cup toward the palm, so the bar (and the grasp
    # pose) moves, and the load bends the fingers open a little. The phases below are therefore
    # kept by loose conditions once the fingers have begun to close near the bar (or the cup
    # leans): tight ones would flip the expert back into its approach branches, which open the
    # fingers or yank the leaning cup upward, and the cup falls on its side outside the bowl.
    closing = curl > CUP_PRECURL + 0.2 and dist < 0.04
    # a cup held level on the bowl's rim (axis just above horizontal) keeps its particles: only
    # once its mouth points down, or it has emptied, does the hand hold still
    poured = (cup_up[2] < POUR_TIP and (cup_up[2] < POUR_MOUTH_DOWN or s["in_cup"] < 0.9)) or s[
        "in_cup"
    ] < 0.5
    if poured:
        # tipped over the bowl's rim: let the particles run out, the mouth kept over the bowl's
        # centre. Tipping alone leaves the mouth 3-6 cm beyond it, at the bowl's far edge, where
        # a tenth or more of the particles miss; so the hand, holding its height, draws the
        # hanging cup slowly until the mouth is over the centre
        err = s["mouth_pos"][:2] - bowl[:2]
        if np.linalg.norm(err) > POUR_MOUTH_TOL and dist < 0.05:  # only while it holds the cup
            _move(a, s, np.array([pos[0] - err[0], pos[1] - err[1], pos[2]]))
            a[:3] = np.clip(a[:3], -POUR_CENTRE_SPEED, POUR_CENTRE_SPEED)
        a[6:] = close
        return a
    if hooked or (tilted and (curl > 1.3 or dist < 0.05)):
        # tip it over toward the bowl: pull back, and down once it leans, following its arc
        target = pos + np.array([-POUR_PULL, 0.0, -POUR_PULL * max(0.0, 1.0 - cup_up[2]) * 2.0])
        target[2] = max(target[2], bowl[2] + 0.06)
        _move(a, s, target)
        a[:3] = np.clip(a[:3], -POUR_SPEED, POUR_SPEED)
        a[6:] = close
    elif (dxy < 0.012 and abs(rel[2]) < 0.012) or closing:
        _move(a, s, grasp)
        a[6:] = close
    elif (dxy < 0.01 and abs(curl - CUP_PRECURL) < 0.15) or (rel[2] < APPROACH_HEIGHT - 0.02 and dxy < 0.015):
        _move(a, s, grasp)
        a[:3] = np.clip(a[:3], -0.6, 0.6)
        _fingers_to(a, s, hook)
    else:
        _move(a, s, grasp + np.array([0.0, 0.0, APPROACH_HEIGHT]))
        _fingers_to(a, s, hook)
    _orient(a, s, PALM_DOWN)
    return a


EXPERTS: dict[str, Callable[[State], np.ndarray]] = {
    "PourCup-v0": _pour_cup,
    "LiftObject-v0": _lift_object,
    "OpenDoor-v0": _open_door,
    "OpenDrawer-v0": _open_drawer,
    "CuedDrawer-v0": _cued_drawer,
}


def expert_action(task: str, state: State) -> np.ndarray:
    try:
        expert = EXPERTS[task]
    except KeyError:
        raise ValueError(f"no scripted expert for task {task!r}; have {sorted(EXPERTS)}") from None
    return expert(state)
