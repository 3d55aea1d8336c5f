"""MuJoCo re-creations of the gym-grasp arm-and-hand tasks, Gymnasium ids `gym_grasp/<Task>-v0`.

The package's top level is the task table: one `TaskSpec` per task (name, env class, horizon,
instruction, observation types), read by the env classes, by LeRobot's `grasp` env config and by
the demo tools. Importing it loads neither MuJoCo nor the env modules, so those readers work on
machines without GL. As in Gymnasium-Robotics, `register_envs()` registers every id with string
entry points when the package is imported: LeRobot's `make_env` imports `gym_grasp` to find
`gym_grasp/<task>`. Each task's behaviour lives in its own file under `gym_grasp.tasks`, the shared
arm, hand and control law in `gym_grasp.base`.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from gym_grasp.obs_spec import ACTION_DIM, GENERIC_OBJECT_TYPES, ROBOT_OBS_TYPES

if TYPE_CHECKING:
    from gym_grasp.base import GraspEnv

__all__ = ["ACTION_DIM", "TASKS", "TaskSpec", "make_raw", "register_envs"]


@dataclass(frozen=True)
class TaskSpec:
    """Everything about a task that holds without simulating it."""

    name: str  # e.g. "OpenDrawer-v0"; the Gymnasium id is `gym_grasp/<name>`
    entry_point: str  # "module:EnvClass"
    horizon: int  # control steps at 30 Hz before truncation
    description: str  # the instruction LeRobot hands to language-conditioned policies
    task_obs_types: tuple[str, ...]  # the task's own object-part observation types
    default_obs_types: tuple[str, ...]  # what the env and the teleop converter select by default

    @property
    def gym_id(self) -> str:
        return f"gym_grasp/{self.name}"

    @property
    def available_obs_types(self) -> tuple[str, ...]:
        return ROBOT_OBS_TYPES + GENERIC_OBJECT_TYPES + self.task_obs_types

    def check_obs_types(self, obs_types: list[str] | tuple[str, ...] | None) -> tuple[str, ...]:
        """`obs_types` (the task's defaults for None) checked against the task: the one place that
        says which selections the env, LeRobot's env config and the study accept."""
        chosen = tuple(self.default_obs_types if obs_types is None else obs_types)
        if not chosen:
            raise ValueError(f"{self.name}: obs_types must name at least one observation type")
        unknown = [t for t in chosen if t not in self.available_obs_types]
        if unknown:
            raise ValueError(
                f"{self.name} has no observation type(s) {unknown}; available: {list(self.available_obs_types)}"
            )
        if len(set(chosen)) != len(chosen):
            raise ValueError(f"{self.name}: obs_types has duplicates: {list(chosen)}")
        return chosen


_HAND = ("handPose", "handDofPos")
# Horizons leave room for the slowest demos of thesis Table 6.4 (mean + 3 std of the human
# demos: OpenDrawer 47 +- 17, OpenDoor 73 +- 15, LiftObject 91 +- 32, PourCup 102 +- 22 steps)
# and of this project's demonstrators. CuedDrawer is a diagnostic: 5 cue steps plus about 20 to
# open a drawer.
_SPECS = (
    TaskSpec(
        name="OpenDrawer-v0",
        entry_point="gym_grasp.tasks.open_drawer:OpenDrawerEnv",
        horizon=100,
        description="Open the drawer by 20 cm.",
        task_obs_types=("handlePos", "drawerOpening"),
        default_obs_types=_HAND + ("drawerOpening",),
    ),
    TaskSpec(
        name="OpenDoor-v0",
        entry_point="gym_grasp.tasks.open_door:OpenDoorEnv",
        horizon=250,
        description="Turn the door handle, then pull the door open by 45 degrees.",
        task_obs_types=("handlePos", "handlePose"),
        default_obs_types=_HAND + ("handlePose",),
    ),
    TaskSpec(
        name="LiftObject-v0",
        entry_point="gym_grasp.tasks.lift_object:LiftObjectEnv",
        horizon=200,
        description="Lift the lemon 10 cm above the table.",
        task_obs_types=(),
        default_obs_types=_HAND + ("objectPos", "objectRot"),
    ),
    TaskSpec(
        name="PourCup-v0",
        entry_point="gym_grasp.tasks.pour_cup:PourCupEnv",
        horizon=250,
        description="Pour the particles from the cup into the bowl.",
        task_obs_types=("fullCupPose", "emptyCupPose"),
        default_obs_types=_HAND + ("fullCupPose", "emptyCupPose"),
    ),
    TaskSpec(
        name="CuedDrawer-v0",
        entry_point="gym_grasp.tasks.cued_drawer:CuedDrawerEnv",
        horizon=40,
        description="Open the drawer that was cued at the start.",
        task_obs_types=("drawerOpenings", "cue"),
        default_obs_types=_HAND + ("drawerOpenings", "cue"),
    ),
)
TASKS: dict[str, TaskSpec] = {spec.name: spec for spec in _SPECS}


def register_envs() -> None:
    """Register `gym_grasp/<task>` for every task (idempotent; imports no env module)."""
    for spec in TASKS.values():
        if spec.gym_id not in gym.registry:
            gym.register(id=spec.gym_id, entry_point=spec.entry_point, max_episode_steps=spec.horizon)


def make_raw(task: str, **kwargs: Any) -> GraspEnv:
    """The task's env class instantiated directly (no Gymnasium wrappers)."""
    if task not in TASKS:
        raise ValueError(f"unknown gym-grasp task {task!r}; known: {sorted(TASKS)}")
    module, cls = TASKS[task].entry_point.split(":")
    return getattr(importlib.import_module(module), cls)(**kwargs)


register_envs()
