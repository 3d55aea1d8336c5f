"""Reading demonstration HDF5 files into validated, in-memory episodes.

Both source formats share the robomimic skeleton (`data/demo_N/...`); what differs is which keys
make up the state vectors and how reward and done are spelled. This module holds the shared,
format-agnostic parts: opening files, ordering demos, and checking arrays before anything is written.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from lerobot_histcql.converters.errors import ConversionError


@dataclass
class Episode:
    """One demo as the LeRobot frames it becomes: row t is (s_t, a_t, r_t+1, done_t+1, ...)."""

    name: str
    state: np.ndarray  # (T, D_state) float32
    environment_state: np.ndarray  # (T, D_env) float32
    action: np.ndarray  # (T, A) float32
    reward: np.ndarray  # (T,) float32, the source's own meaning
    done: np.ndarray  # (T,) bool
    success: np.ndarray  # (T,) bool, the next state is a success
    truncated: np.ndarray  # (T,) bool, last frame of an episode that ended without done

    def __len__(self) -> int:
        return len(self.action)


@dataclass
class SourceData:
    """Everything a converter read from one file, ready to be written as a LeRobotDataset."""

    source_format: str
    file: Path
    env_args: dict[str, Any]
    state_keys: list[str]
    env_state_keys: list[str]
    key_sizes: dict[str, int]  # dimensions of each state key
    state_names: list[str]
    env_state_names: list[str]
    action_names: list[str]
    episodes: list[Episode]
    reward_key: str  # the source dataset `next.reward` comes from
    masks: dict[str, list[int]] = field(default_factory=dict)

    @property
    def num_frames(self) -> int:
        return sum(len(e) for e in self.episodes)


def _demo_sort_key(name: str) -> tuple[int, str]:
    # demo_10 after demo_9: robomimic names demos by index, not zero-padded.
    match = re.fullmatch(r"demo_(\d+)", name)
    return (int(match.group(1)) if match else 1 << 62, name)


def open_demo_file(path: Path) -> h5py.File:
    """Open `path` for reading, turning a missing or non-HDF5 file into a ConversionError."""
    if not path.exists():
        raise ConversionError("no such file", file=path)
    if not path.is_file():
        raise ConversionError("not a regular file", file=path)
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise ConversionError(f"not an HDF5 file ({exc.__class__.__name__})", file=path) from exc


def demo_names(f: h5py.File, path: Path) -> list[str]:
    """The demos under `data`, in index order; a file without any is an error."""
    if "data" not in f or not isinstance(f["data"], h5py.Group):
        raise ConversionError(f"no 'data' group (top-level keys: {sorted(f.keys())})", file=path)
    names = sorted((k for k in f["data"] if isinstance(f["data"][k], h5py.Group)), key=_demo_sort_key)
    if not names:
        raise ConversionError("the 'data' group holds no demos", file=path, key="data")
    return names


def read_array(group: h5py.Group, key: str, path: Path, demo: str, ndim: int | None = None) -> np.ndarray:
    """Read `group[key]` as a finite numeric array, with errors that name file, demo and key."""
    if key not in group or not isinstance(group[key], h5py.Dataset):
        parent, _, leaf = key.rpartition("/")
        siblings = group[parent] if parent and parent in group else group
        existing = sorted(siblings.keys()) if isinstance(siblings, h5py.Group) else []
        raise ConversionError(
            f"missing (keys here: {', '.join(existing) or 'none'})", file=path, demo=demo, key=key
        )
    dataset = group[key]
    if not (np.issubdtype(dataset.dtype, np.number) or np.issubdtype(dataset.dtype, np.bool_)):
        raise ConversionError(f"non-numeric dtype {dataset.dtype}", file=path, demo=demo, key=key)
    values = dataset[()]
    if ndim is not None:
        if ndim == 2 and values.ndim == 1:
            values = values[:, None]
        if values.ndim != ndim:
            raise ConversionError(
                f"expected {ndim} dimensions, got shape {values.shape}", file=path, demo=demo, key=key
            )
    if np.issubdtype(values.dtype, np.floating) and not np.isfinite(values).all():
        bad = np.argwhere(~np.isfinite(values))[0]
        raise ConversionError(
            f"NaN or Inf at index {tuple(int(i) for i in bad)}", file=path, demo=demo, key=key
        )
    return values


def check_lengths(arrays: dict[str, np.ndarray], path: Path, demo: str) -> int:
    """All arrays of a demo must have one row per step; name the first that does not."""
    reference_key = "actions" if "actions" in arrays else next(iter(arrays))
    length = len(arrays[reference_key])
    if length == 0:
        raise ConversionError("empty demo (0 steps)", file=path, demo=demo, key=reference_key)
    for key, values in arrays.items():
        if len(values) != length:
            raise ConversionError(
                f"length {len(values)} does not match {reference_key!r} length {length}",
                file=path,
                demo=demo,
                key=key,
            )
    return length


def truncated_flags(done: np.ndarray) -> np.ndarray:
    """Mark the last frame when the episode ended without done: there is no next state to bootstrap from."""
    truncated = np.zeros_like(done, dtype=bool)
    truncated[-1] = not bool(done[-1])
    return truncated


def as_float32(values: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.float32)
