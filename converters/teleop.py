"""gym-grasp teleoperation demo HDF5 -> LeRobotDataset (REFERENCE.md section 3).

The robot part (`observation.state`) is the selected robot observation types, the object part
(`observation.environment_state`) every other selected type, each in the order selected.
Rewards keep gym-grasp's meaning: sparse 0 on success and -1 otherwise (or the dense shaped
reward with `reward="dense"`); `next.success` always comes from the sparse reward.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from gym_grasp.obs_spec import OBS_SIZES, dimension_names, split_robot_object
from lerobot_histcql.converters.errors import ConversionError
from lerobot_histcql.converters.source import (
    Episode,
    SourceData,
    as_float32,
    check_lengths,
    demo_names,
    open_demo_file,
    read_array,
    truncated_flags,
)
from tqdm import tqdm

DEFAULT_FPS = 30  # gym-grasp's control rate
ACTION_NAMES = [f"action.{n.split('.', 1)[1]}" for n in dimension_names("previousAction")]
REWARD_KEYS = {"sparse": "sparse_rewards", "dense": "dense_rewards"}


def read_teleop(path: Path | str, obs_types: list[str] | None = None, reward: str = "sparse") -> SourceData:
    path = Path(path)
    if reward not in REWARD_KEYS:
        raise ConversionError(f"reward must be one of {sorted(REWARD_KEYS)}, got {reward!r}", file=path)
    with open_demo_file(path) as f:
        names = demo_names(f, path)
        data = f["data"]
        try:
            env_args = json.loads(data.attrs.get("env_args", "{}"))
        except json.JSONDecodeError as exc:
            raise ConversionError(
                f"env_args is not valid JSON ({exc.msg})", file=path, key="data/env_args"
            ) from exc
        if obs_types is None:
            obs_types = env_args.get("default_obs_types")
            if not obs_types:
                raise ConversionError(
                    "env_args has no default_obs_types: choose observation types with --obs-types",
                    file=path,
                    key="data/env_args",
                )
        robot_types, object_types = split_robot_object(obs_types)
        if not robot_types:
            raise ConversionError(f"no robot observation type among {list(obs_types)}", file=path)

        sizes: dict[str, int] = {}
        episodes = []
        for name in tqdm(names, desc=f"read {path.name}", unit="demo", leave=False):
            demo = data[name]
            arrays = {
                "actions": read_array(demo, "actions", path, name, ndim=2),
                "sparse_rewards": read_array(demo, "sparse_rewards", path, name, ndim=1),
                "dones": read_array(demo, "dones", path, name, ndim=1),
            }
            if reward == "dense":
                arrays["dense_rewards"] = read_array(demo, "dense_rewards", path, name, ndim=1)
            for obs_type in obs_types:
                values = read_array(demo, f"obs/{obs_type}", path, name, ndim=2)
                known = OBS_SIZES.get(obs_type)
                if known is not None and values.shape[1] != known:
                    raise ConversionError(
                        f"gym-grasp type {obs_type} has {known} dimensions, the file has {values.shape[1]}",
                        file=path,
                        demo=name,
                        key=f"obs/{obs_type}",
                    )
                arrays[f"obs/{obs_type}"] = values
            check_lengths(arrays, path, name)
            for key, values in arrays.items():
                if values.ndim == 2:
                    expected = sizes.setdefault(key, values.shape[1])
                    if values.shape[1] != expected:
                        raise ConversionError(
                            f"has {values.shape[1]} dimensions, earlier demos have {expected}",
                            file=path,
                            demo=name,
                            key=key,
                        )
            if sizes["actions"] != len(ACTION_NAMES):
                raise ConversionError(
                    f"gym-grasp actions are {len(ACTION_NAMES)}-D, the file has {sizes['actions']}",
                    file=path,
                    demo=name,
                    key="actions",
                )

            def part(
                types: list[str], arrays: dict = arrays, length: int = len(arrays["actions"])
            ) -> np.ndarray:
                if not types:
                    return np.zeros((length, 0), dtype=np.float32)
                return as_float32(np.concatenate([arrays[f"obs/{t}"] for t in types], axis=1))

            done = arrays["dones"].astype(bool)
            episodes.append(
                Episode(
                    name=name,
                    state=part(robot_types),
                    environment_state=part(object_types),
                    action=as_float32(arrays["actions"]),
                    reward=as_float32(arrays[REWARD_KEYS[reward]]),
                    done=done,
                    success=arrays["sparse_rewards"] == 0,
                    truncated=truncated_flags(done),
                )
            )

    def names_for(types: list[str]) -> list[str]:
        return [n for t in types for n in dimension_names(t, sizes[f"obs/{t}"])]

    return SourceData(
        source_format="teleop",
        file=path,
        env_args=env_args,
        reward_key=REWARD_KEYS[reward],
        state_keys=robot_types,
        env_state_keys=object_types,
        key_sizes={k: sizes[f"obs/{k}"] for k in obs_types},
        state_names=names_for(robot_types),
        env_state_names=names_for(object_types),
        action_names=ACTION_NAMES,
        episodes=episodes,
    )
