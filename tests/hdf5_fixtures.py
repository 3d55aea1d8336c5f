"""Small robomimic-format and gym-grasp-format HDF5 files of synthetic data, for tests and benchmarks.

The robomimic writer follows robomimic's low-dim layout key for key (float64 observations, sparse
0/1 rewards r(s'), done mode 2), so the robomimic converter is tried without robosuite; the
gym-grasp writer goes through `teleop_layout.write_demo_file`, the recorders' own writer.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
from gym_grasp.obs_spec import ACTION_DIM, OBS_SIZES, ROBOT_OBS_TYPES
from lerobot_histcql.converters import teleop_layout

ROBOMIMIC_LOW_DIM = {
    "robot0_eef_pos": 3,
    "robot0_eef_quat": 4,
    "robot0_gripper_qpos": 2,
    "robot0_eef_vel_lin": 3,
    "robot0_eef_vel_ang": 3,
    "robot0_gripper_qvel": 2,
    "robot0_joint_pos": 7,
    "robot0_joint_pos_cos": 7,
    "robot0_joint_pos_sin": 7,
    "robot0_joint_vel": 7,
    "object": 10,
}

# Every type a gym-grasp OpenDrawer demo records: all robot types and the drawer's.
TELEOP_OBS_TYPES = (*ROBOT_OBS_TYPES, "handlePos", "drawerOpening")
TELEOP_DEFAULT_OBS_TYPES = ["handPose", "handDofPos", "drawerOpening"]


def _obs_and_next(rng: np.random.Generator, length: int, size: int, dtype) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random trajectory of length + 1 states, split into obs (s_t) and next_obs (s_t+1)."""
    states = np.cumsum(rng.normal(scale=0.1, size=(length + 1, size)), axis=0).astype(dtype)
    return states[:-1], states[1:]


def write_robomimic_hdf5(
    path: Path,
    lengths: tuple[int, ...] = (12, 9, 15, 7),
    seed: int = 0,
    masks: dict[str, list[str]] | None = None,
    successful_ends: bool = True,
) -> Path:
    """A robomimic Lift-like low-dim file; demo i succeeds at its last 3 steps when `successful_ends`.

    Demos are named demo_0 ... demo_{n-1} but stored in a shuffled order, as real files are sorted
    by name only by convention.
    """
    rng = np.random.default_rng(seed)
    if masks is None:
        names = [f"demo_{i}" for i in range(len(lengths))]
        masks = {"train": names[:-1], "valid": names[-1:]}
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = int(sum(lengths))
        data.attrs["env_args"] = json.dumps(
            {"env_name": "Lift", "env_type": 1, "env_kwargs": {"control_freq": 20, "robots": ["Panda"]}}
        )
        for i in rng.permutation(len(lengths)):
            length = lengths[i]
            demo = data.create_group(f"demo_{i}")
            demo.attrs["num_samples"] = length
            demo.attrs["model_file"] = "<mujoco model='lift'/>"
            demo.create_dataset("actions", data=rng.uniform(-1, 1, size=(length, 7)))
            rewards = np.zeros(length)
            dones = np.zeros(length, dtype=np.int64)
            if successful_ends:
                rewards[-3:] = 1.0
                dones[-3:] = 1
            dones[-1] = 1 if successful_ends else 0
            demo.create_dataset("rewards", data=rewards)
            demo.create_dataset("dones", data=dones)
            demo.create_dataset("states", data=rng.normal(size=(length, 32)))
            for key, size in ROBOMIMIC_LOW_DIM.items():
                obs, next_obs = _obs_and_next(rng, length, size, np.float64)
                demo.create_dataset(f"obs/{key}", data=obs)
                demo.create_dataset(f"next_obs/{key}", data=next_obs)
        for key, names in masks.items():
            f.create_dataset(f"mask/{key}", data=np.array([n.encode() for n in names], dtype="S"))
    return path


def write_teleop_hdf5(
    path: Path,
    lengths: tuple[int, ...] = (10, 14, 8),
    seed: int = 0,
    default_obs_types: list[str] | None = TELEOP_DEFAULT_OBS_TYPES,
    truncated_last: bool = True,
) -> Path:
    """A gym-grasp OpenDrawer demo file; every demo but (optionally) the last ends in success and done."""
    rng = np.random.default_rng(seed)
    env_args = {teleop_layout.TASK_ARG: "OpenDrawer-v0", "seed": seed, "demonstrator": {"kind": "human"}}
    if default_obs_types is not None:
        env_args[teleop_layout.DEFAULT_OBS_TYPES_ARG] = default_obs_types
    demos = []
    for i, length in enumerate(lengths):
        actions = rng.uniform(-1, 1, size=(length, ACTION_DIM))
        succeeds = not (truncated_last and i == len(lengths) - 1)
        sparse = np.full(length, teleop_layout.FAILURE_REWARD)
        dones = np.zeros(length, dtype=bool)
        if succeeds:
            sparse[-1] = teleop_layout.SUCCESS_REWARD
            dones[-1] = True
        dense = rng.normal(size=length)
        obs, next_obs = {}, {}
        for obs_type in TELEOP_OBS_TYPES:
            obs[obs_type], next_obs[obs_type] = _obs_and_next(rng, length, OBS_SIZES[obs_type], np.float64)
        demos.append(teleop_layout.Demo(actions, sparse, dense, dones, obs, next_obs, seed=i))
    return teleop_layout.write_demo_file(path, demos, env_args)
