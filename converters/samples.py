"""A small robomimic-format low-dim HDF5 file of synthetic data, for `examples/demo.py`.

The same writer as `tests/hdf5_fixtures.py`'s, kept importable from the package until the demo
imports it from there; robomimic's layout key for key (float64 observations, sparse 0/1 rewards
r(s'), done mode 2), so the robomimic converter is tried without robosuite.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np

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
