"""The robomimic tasks in robosuite as gymnasium envs, registered as `gym_robomimic/<Task>`.

Tasks: Lift, Can, Square, Transport, ToolHang (robosuite's Lift, PickPlaceCan, NutAssemblySquare,
TwoArmTransport, ToolHang). Importing this package is cheap and does not import robosuite, which is
an optional extra: the env classes import it when an env is built, and `require_robosuite()` turns a
missing install into an error that names the extra.
"""

from __future__ import annotations

from types import ModuleType
from typing import NamedTuple

import gymnasium as gym

EXTRA_HINT = 'pip install "lerobot_policy_histcql[robomimic]"'
CONTROL_FPS = 20  # robomimic's robosuite control_freq


class TaskSpec(NamedTuple):
    env_name: str  # robosuite's environment name, as in a robomimic file's env_args
    horizon: int  # robomimic's rollout horizon for the task's PH data (see below)
    robots: tuple[str, ...]
    object_dim: int  # size of robomimic's `object` observation (robosuite's `object-state`)
    env_configuration: str | None = None  # two-arm layout


# Horizons: robomimic `robomimic/__init__.py` `register_all_links()` registers the PH datasets with
# rollout horizons 400 (lift, can, square) and 700 (transport, tool_hang); robomimic's paper configs
# (`scripts/generate_paper_configs.py`, `modify_config_for_dataset`) set `experiment.rollout.horizon`
# from that registry.
TASKS: dict[str, TaskSpec] = {
    "Lift": TaskSpec("Lift", 400, ("Panda",), 10),
    "Can": TaskSpec("PickPlaceCan", 400, ("Panda",), 14),
    "Square": TaskSpec("NutAssemblySquare", 400, ("Panda",), 14),
    "Transport": TaskSpec("TwoArmTransport", 700, ("Panda", "Panda"), 41, "opposed"),
    "ToolHang": TaskSpec("ToolHang", 700, ("Panda",), 44),
}
TASK_BY_ENV_NAME = {spec.env_name: task for task, spec in TASKS.items()}

# Sizes of the per-robot low-dim keys robosuite 1.5 observes for a Panda (prefix `robot<i>_`).
ROBOT_KEY_SIZES = {
    "eef_pos": 3,
    "eef_quat": 4,
    "eef_quat_site": 4,
    "gripper_qpos": 2,
    "gripper_qvel": 2,
    "joint_pos": 7,
    "joint_pos_cos": 7,
    "joint_pos_sin": 7,
    "joint_vel": 7,
}


def low_dim_key_sizes(task: str) -> dict[str, int]:
    """robomimic's low-dim observation keys of `task` and their sizes, known without building the env."""
    spec = TASKS[task]
    sizes = {
        f"robot{i}_{key}": size for i in range(len(spec.robots)) for key, size in ROBOT_KEY_SIZES.items()
    }
    sizes["object"] = spec.object_dim
    return sizes


def require_robosuite() -> ModuleType:
    """Import robosuite, or fail with the install command of the extra that provides it.

    Headless machines get MuJoCo's EGL backend first (robosuite imports MuJoCo, which reads
    `MUJOCO_GL` once), so that offscreen `rgb_array` rendering works without a display.
    """
    from gym_grasp.headless_gl import choose_gl_backend

    choose_gl_backend()
    try:
        import robosuite
    except ImportError as exc:
        raise ModuleNotFoundError(
            f"the robomimic env needs robosuite, which could not be imported ({exc}); "
            f"install the extra: {EXTRA_HINT}"
        ) from exc
    return robosuite


for _task, _spec in TASKS.items():
    _id = f"gym_robomimic/{_task}"
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="gym_robomimic.env:RobomimicEnv",
            max_episode_steps=_spec.horizon,
            kwargs={"task": _task},
        )
