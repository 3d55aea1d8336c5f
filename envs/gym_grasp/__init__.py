"""MuJoCo re-creations of the gym-grasp arm-and-hand tasks, registered as `gym_grasp/<Task>-v0`.

Importing this package is cheap: it registers string entry points and imports neither MuJoCo
nor the env modules (the teleop converter imports `gym_grasp.obs_spec` on machines without GL).
"""

from __future__ import annotations

import gymnasium as gym

# task name -> (entry point, horizon in control steps)
TASKS: dict[str, tuple[str, int]] = {
    "OpenDrawer-v0": ("gym_grasp.tasks.open_drawer:OpenDrawerEnv", 100),
    "CuedDrawer-v0": ("gym_grasp.tasks.cued_drawer:CuedDrawerEnv", 40),
}

for _task, (_entry, _horizon) in TASKS.items():
    _id = f"gym_grasp/{_task}"
    if _id not in gym.registry:
        gym.register(id=_id, entry_point=_entry, max_episode_steps=_horizon)


def make_raw(task: str, **kwargs):  # noqa: ANN201 - returns a GraspEnv, imported lazily
    """The task's env class instantiated directly (no gymnasium wrappers)."""
    import importlib

    if task not in TASKS:
        raise ValueError(f"unknown gym-grasp task {task!r}; known: {sorted(TASKS)}")
    module, cls = TASKS[task][0].split(":")
    return getattr(importlib.import_module(module), cls)(**kwargs)
