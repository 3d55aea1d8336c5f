"""robomimic low-dim HDF5 -> LeRobotDataset (REFERENCE.md section 2).

Rewards stay r(s') in {0, 1} and dones keep robomimic's done mode 2; `next.success` is a reward
of 1. Quaternion components are named in the file's own order: robosuite writes (x, y, z, w).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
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

DEFAULT_STATE_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos")
DEFAULT_ENV_STATE_KEYS = ("object",)
DEFAULT_FPS = 20  # robosuite's control rate


def component_names(key: str, size: int) -> list[str]:
    """`robot0_eef_pos.x`, `robot0_eef_quat.qx`, ...; `<key>.<i>` where robomimic gives no component names."""
    if key.endswith("_pos") and "joint" not in key and "qpos" not in key and size == 3:
        components = ["x", "y", "z"]
    elif key.endswith("_quat") and size == 4:
        components = ["qx", "qy", "qz", "qw"]
    elif (key.endswith("_vel_lin") or key.endswith("_vel_ang")) and size == 3:
        components = ["x", "y", "z"]
    else:
        components = [str(i) for i in range(size)]
    return [f"{key}.{c}" for c in components]


def default_state_keys(f_keys: list[str]) -> list[str]:
    """robot0_* defaults, plus the robot1_* twins when the file has them (Transport)."""
    keys = list(DEFAULT_STATE_KEYS)
    if any(k.startswith("robot1_") for k in f_keys):
        keys += [k.replace("robot0_", "robot1_") for k in DEFAULT_STATE_KEYS]
    return keys


def read_robomimic(
    path: Path | str,
    state_keys: list[str] | None = None,
    env_state_keys: list[str] | None = None,
) -> SourceData:
    path = Path(path)
    with open_demo_file(path) as f:
        names = demo_names(f, path)
        data = f["data"]
        if state_keys is None:
            first_obs = data[names[0]].get("obs")
            state_keys = default_state_keys(list(first_obs.keys()) if first_obs is not None else [])
        env_state_keys = list(DEFAULT_ENV_STATE_KEYS) if env_state_keys is None else env_state_keys
        try:
            env_args = json.loads(data.attrs.get("env_args", "{}"))
        except json.JSONDecodeError as exc:
            raise ConversionError(
                f"env_args is not valid JSON ({exc.msg})", file=path, key="data/env_args"
            ) from exc

        sizes: dict[str, int] = {}
        episodes = []
        for name in tqdm(names, desc=f"read {path.name}", unit="demo", leave=False):
            demo = data[name]
            arrays = {
                "actions": read_array(demo, "actions", path, name, ndim=2),
                "rewards": read_array(demo, "rewards", path, name, ndim=1),
                "dones": read_array(demo, "dones", path, name, ndim=1),
            }
            for key in [*state_keys, *env_state_keys]:
                arrays[f"obs/{key}"] = read_array(demo, f"obs/{key}", path, name, ndim=2)
            check_lengths(arrays, path, name)
            for key, values in arrays.items():
                if key in ("rewards", "dones"):
                    continue
                expected = sizes.setdefault(key, values.shape[1])
                if values.shape[1] != expected:
                    raise ConversionError(
                        f"has {values.shape[1]} dimensions, earlier demos have {expected}",
                        file=path,
                        demo=name,
                        key=key,
                    )

            def part(
                keys: list[str], arrays: dict = arrays, length: int = len(arrays["actions"])
            ) -> np.ndarray:
                if not keys:
                    return np.zeros((length, 0), dtype=np.float32)
                return as_float32(np.concatenate([arrays[f"obs/{k}"] for k in keys], axis=1))

            done = arrays["dones"].astype(bool)
            episodes.append(
                Episode(
                    name=name,
                    state=part(state_keys),
                    environment_state=part(env_state_keys),
                    action=as_float32(arrays["actions"]),
                    reward=as_float32(arrays["rewards"]),
                    done=done,
                    success=arrays["rewards"] > 0,
                    truncated=truncated_flags(done),
                )
            )
        masks = _read_masks(f, names, path)

    def names_for(keys: list[str]) -> list[str]:
        return [n for k in keys for n in component_names(k, sizes[f"obs/{k}"])]

    return SourceData(
        source_format="robomimic",
        file=path,
        env_args=env_args,
        reward_key="rewards",
        state_keys=list(state_keys),
        env_state_keys=list(env_state_keys),
        key_sizes={k: sizes[f"obs/{k}"] for k in [*state_keys, *env_state_keys]},
        state_names=names_for(state_keys),
        env_state_names=names_for(env_state_keys),
        action_names=[f"action.{i}" for i in range(sizes["actions"])],
        episodes=episodes,
        masks=masks,
    )


def _read_masks(f, names: list[str], path: Path) -> dict[str, list[int]]:
    """robomimic filter keys (`mask/train`, ...) as lists of episode indices in our episode order."""
    if "mask" not in f:
        return {}
    position = {name: i for i, name in enumerate(names)}
    masks = {}
    for key in f["mask"]:
        demos = [n.decode() if isinstance(n, bytes) else str(n) for n in f["mask"][key][()]]
        unknown = [n for n in demos if n not in position]
        if unknown:
            raise ConversionError(f"names unknown demos {unknown[:5]}", file=path, key=f"mask/{key}")
        masks[key] = sorted(position[n] for n in demos)
    return masks
