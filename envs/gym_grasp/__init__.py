"""MuJoCo re-creations of the gym-grasp arm-and-hand tasks, registered as `gym_grasp/<Task>-v0`.

Importing this package is cheap: it registers string entry points and imports neither MuJoCo
nor the env modules (the teleop converter imports `gym_grasp.obs_spec` on machines without GL).
"""

from __future__ import annotations

import os
from typing import NamedTuple

import gymnasium as gym

# Offscreen rendering needs a headless GL. Mesa's EGL works without a display, so default to it
# (before anything imports MuJoCo, which reads MUJOCO_GL once); a user's choice always wins, and
# with a display (the teleop viewer) MuJoCo's own default (GLFW) stays.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from gym_grasp.obs_spec import ROBOT_OBS_TYPES

# Shared by every task; objectPos/Rot/LinVel/AngVel describe the task's main moving body.
GENERIC_OBJECT_TYPES = ("objectPos", "objectRot", "objectLinVel", "objectAngVel")


class TaskSpec(NamedTuple):
    entry_point: str
    horizon: int  # control steps at 30 Hz; picked from thesis Table 6.4 (see README)
    task_obs_types: tuple[str, ...]  # the task's own object-part types
    default_obs_types: tuple[str, ...]  # what the env and the teleop converter select by default

    @property
    def available_obs_types(self) -> tuple[str, ...]:
        return ROBOT_OBS_TYPES + GENERIC_OBJECT_TYPES + self.task_obs_types


_HAND = ("handPose", "handDofPos")
# Horizons from thesis Table 6.4 (mean +- std demo length, machine / human): OpenDrawer 11 / 47+-17,
# OpenDoor 73+-62 / 73+-15, PourCup 35+-50 / 102+-22, LiftObject 19 / 91+-32. Each horizon leaves
# room for the slowest human demos (at least mean + 3 std) and for this project's human proxy, whose
# successful demos reach about 90 (drawer), 250 (door; 200 cut off one in ten), 180 (lemon) and 130
# (pouring) steps. CuedDrawer is a diagnostic: 5 cue steps plus about 20 to open a drawer.
TASKS: dict[str, TaskSpec] = {
    "OpenDrawer-v0": TaskSpec(
        "gym_grasp.tasks.open_drawer:OpenDrawerEnv",
        100,
        ("handlePos", "drawerOpening"),
        _HAND + ("drawerOpening",),
    ),
    "OpenDoor-v0": TaskSpec(
        "gym_grasp.tasks.open_door:OpenDoorEnv", 250, ("handlePos", "handlePose"), _HAND + ("handlePose",)
    ),
    "LiftObject-v0": TaskSpec(
        "gym_grasp.tasks.lift_object:LiftObjectEnv", 200, (), _HAND + ("objectPos", "objectRot")
    ),
    "PourCup-v0": TaskSpec(
        "gym_grasp.tasks.pour_cup:PourCupEnv",
        250,
        ("fullCupPose", "emptyCupPose"),
        _HAND + ("fullCupPose", "emptyCupPose"),
    ),
    "CuedDrawer-v0": TaskSpec(
        "gym_grasp.tasks.cued_drawer:CuedDrawerEnv",
        40,
        ("drawerOpenings", "cue"),
        _HAND + ("drawerOpenings", "cue"),
    ),
}

for _task, _spec in TASKS.items():
    _id = f"gym_grasp/{_task}"
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_spec.entry_point, max_episode_steps=_spec.horizon)


def make_raw(task: str, **kwargs):  # noqa: ANN201 - returns a GraspEnv, imported lazily
    """The task's env class instantiated directly (no gymnasium wrappers)."""
    import importlib

    if task not in TASKS:
        raise ValueError(f"unknown gym-grasp task {task!r}; known: {sorted(TASKS)}")
    module, cls = TASKS[task].entry_point.split(":")
    return getattr(importlib.import_module(module), cls)(**kwargs)
