"""Writing converted episodes as a LeRobotDataset v3, in bulk.

LeRobot's own writer (`add_frame` + `save_episode`) builds a `datasets.Dataset`, rewrites
`info.json` and re-aggregates `stats.json` once per episode, which caps it at a few hundred
frames/s here. We write the same files once: the frame table straight from numpy through pyarrow,
the episode table in one go, and `stats.json` from per-episode statistics computed as LeRobot's
`compute_episode_stats` does (`stats.py`) and LeRobot's own `aggregate_stats`, so the numbers are
the ones LeRobot itself would have written. Everything is built in a temporary folder next to
the destination and moved into place only when complete.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from lerobot.datasets.compute_stats import aggregate_stats
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.feature_utils import get_hf_features_from_features
from lerobot.datasets.io_utils import write_info, write_stats, write_tasks
from lerobot.datasets.utils import DEFAULT_EPISODES_PATH, update_chunk_file_indices
from lerobot.utils.constants import HF_LEROBOT_HOME
from lerobot_histcql.converters.errors import ConversionError
from lerobot_histcql.converters.source import SourceData
from lerobot_histcql.converters.stats import episodes_stats
from tqdm import tqdm

SOURCE_INFO_PATH = "meta/source.json"
_EPISODE_COLUMNS = {
    "observation.state": "state",
    "observation.environment_state": "environment_state",
    "action": "action",
    "next.reward": "reward",
    "next.done": "done",
    "next.success": "success",
    "next.truncated": "truncated",
}


def dataset_features(source: SourceData) -> dict[str, dict]:
    """LeRobot feature spec of a converted dataset; an empty object part is left out."""
    vector = lambda names: {"dtype": "float32", "shape": (len(names),), "names": list(names)}  # noqa: E731
    scalar = lambda dtype: {"dtype": dtype, "shape": (1,), "names": None}  # noqa: E731
    features = {"observation.state": vector(source.state_names)}
    if source.env_state_names:
        features["observation.environment_state"] = vector(source.env_state_names)
    features["action"] = vector(source.action_names)
    features["next.reward"] = scalar("float32")
    features["next.done"] = scalar("bool")
    features["next.success"] = scalar("bool")
    features["next.truncated"] = scalar("bool")
    return features


def _frame_columns(source: SourceData, features: dict, fps: int) -> dict[str, np.ndarray]:
    """Every frame column, episodes back to back, in the dtypes LeRobot's `save_episode` computes stats on."""
    lengths = [len(e) for e in source.episodes]
    columns = {
        key: np.concatenate([getattr(e, attr) for e in source.episodes])
        for key, attr in _EPISODE_COLUMNS.items()
        if key in features
    }
    frame_index = np.concatenate([np.arange(n, dtype=np.int64) for n in lengths])
    columns["timestamp"] = frame_index / fps  # float64 as in add_frame; stored as float32
    columns["frame_index"] = frame_index
    columns["episode_index"] = np.repeat(np.arange(len(lengths), dtype=np.int64), lengths)
    columns["index"] = np.arange(sum(lengths), dtype=np.int64)
    columns["task_index"] = np.zeros(sum(lengths), dtype=np.int64)
    return columns


def _arrow_column(values: np.ndarray, feature: dict) -> pa.Array:
    dtype = np.dtype(feature["dtype"])
    if tuple(feature["shape"]) == (1,):
        return pa.array(np.ascontiguousarray(values.reshape(-1), dtype=dtype))
    flat = pa.array(np.ascontiguousarray(values, dtype=dtype).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, feature["shape"][0])


def _frame_bytes(features: dict) -> int:
    return sum(int(np.prod(ft["shape"])) * np.dtype(ft["dtype"]).itemsize for ft in features.values())


def _plan_files(lengths: list[int], bytes_per_frame: int, max_file_mb: float) -> list[list[int]]:
    """Group consecutive episodes into data files that stay under LeRobot's file size limit."""
    groups: list[list[int]] = [[]]
    size = 0.0
    for index, length in enumerate(lengths):
        episode_mb = length * bytes_per_frame / 1e6
        if groups[-1] and size + episode_mb >= max_file_mb:
            groups.append([])
            size = 0.0
        groups[-1].append(index)
        size += episode_mb
    return groups


def _write_bulk(
    source: SourceData, repo_id: str, root: Path, fps: int, task: str, robot_type: str | None
) -> None:
    features = dataset_features(source)
    meta = LeRobotDatasetMetadata.create(
        repo_id, fps, features, robot_type=robot_type, root=root, use_videos=False
    )
    features = meta.features  # now with LeRobot's index columns
    hf_features = get_hf_features_from_features(features)
    schema = hf_features.arrow_schema
    write_tasks(pd.DataFrame({"task_index": [0]}, index=pd.Index([task], name="task")), root)

    lengths = [len(e) for e in source.episodes]
    starts = np.concatenate([[0], np.cumsum(lengths)]).astype(int)
    columns = _frame_columns(source, features, fps)
    stats_per_episode = episodes_stats(columns, lengths)
    episode_rows: list[dict[str, Any]] = []
    chunk_index, file_index = 0, 0
    file_groups = _plan_files(lengths, _frame_bytes(features), meta.data_files_size_in_mb)
    for group_number, group in enumerate(
        tqdm(file_groups, desc="write data files", unit="file", leave=False)
    ):
        if group_number > 0:
            chunk_index, file_index = update_chunk_file_indices(chunk_index, file_index, meta.chunks_size)
        for i in group:
            episode_rows.append(
                {
                    "episode_index": i,
                    "tasks": [task],
                    "length": lengths[i],
                    "data/chunk_index": chunk_index,
                    "data/file_index": file_index,
                    "dataset_from_index": int(starts[i]),
                    "dataset_to_index": int(starts[i + 1]),
                    **{
                        f"stats/{key}/{name}": value.tolist()
                        for key, feature_stats in stats_per_episode[i].items()
                        for name, value in feature_stats.items()
                    },
                    "meta/episodes/chunk_index": 0,
                    "meta/episodes/file_index": 0,
                }
            )
        rows = slice(starts[group[0]], starts[group[-1] + 1])
        arrays = [_arrow_column(columns[name][rows], features[name]) for name in schema.names]
        path = root / meta.data_path.format(chunk_index=chunk_index, file_index=file_index)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path, compression="snappy")

    episodes_path = root / DEFAULT_EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_path.parent.mkdir(parents=True, exist_ok=True)
    episodes_table = pa.Table.from_pylist(episode_rows)
    pq.write_table(episodes_table, episodes_path, compression="snappy")

    meta.info.total_episodes = len(lengths)
    meta.info.total_frames = int(starts[-1])
    meta.info.total_tasks = 1
    meta.info.splits = {"train": f"0:{len(lengths)}"}
    write_info(meta.info, root)
    write_stats(aggregate_stats(stats_per_episode), root)


def write_frame_by_frame(source: SourceData, repo_id: str, root: Path, fps: int, task: str) -> None:
    """The same dataset through LeRobot's public writer (`add_frame` + `save_episode`).

    The baseline our bulk writer is measured and checked against; it writes into `root` directly.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = dataset_features(source)
    dataset = LeRobotDataset.create(repo_id, fps=fps, features=features, root=root, use_videos=False)
    for episode in tqdm(source.episodes, desc="write episodes (LeRobot add_frame)", unit="ep", leave=False):
        columns = {key: getattr(episode, attr) for key, attr in _EPISODE_COLUMNS.items() if key in features}
        for t in range(len(episode)):
            dataset.add_frame(
                {key: np.atleast_1d(values[t]) for key, values in columns.items()} | {"task": task}
            )
        dataset.save_episode()
    dataset.finalize()


def source_info(source: SourceData) -> dict[str, Any]:
    """What `meta/source.json` records: where the data came from and how each vector is composed."""

    def composition(keys: list[str]) -> list[dict[str, Any]]:
        parts, start = [], 0
        for key in keys:
            parts.append({"key": key, "start": start, "size": source.key_sizes[key]})
            start += source.key_sizes[key]
        return parts

    return {
        "source_format": source.source_format,
        "source_file": source.file.name,
        "env_args": source.env_args,
        "reward_key": source.reward_key,
        "composition": {
            "observation.state": composition(source.state_keys),
            "observation.environment_state": composition(source.env_state_keys),
        },
        "demos": [e.name for e in source.episodes],
        "masks": source.masks,
    }


def resolve_root(repo_id: str, root: Path | str | None) -> Path:
    return Path(root) if root is not None else HF_LEROBOT_HOME / repo_id


def write_dataset(
    source: SourceData,
    repo_id: str,
    root: Path | str | None = None,
    fps: int = 30,
    task: str = "",
    overwrite: bool = False,
    robot_type: str | None = None,
) -> Path:
    """Write `source` as a LeRobotDataset at `root` (default: LeRobot's cache for `repo_id`).

    The dataset is built in a temporary sibling folder and renamed into place, so a failure
    leaves no partial output; an existing dataset is replaced only with `overwrite`.
    """
    final_root = resolve_root(repo_id, root)
    if final_root.exists() and not overwrite:
        raise ConversionError(
            "output folder already exists (pass --overwrite to replace it)", file=final_root
        )
    try:
        final_root.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{final_root.name}.tmp-", dir=final_root.parent))
    except OSError as exc:
        raise ConversionError(
            f"cannot create the output folder ({exc.strerror or exc})", file=final_root
        ) from exc
    try:
        built = staging / "dataset"
        _write_bulk(source, repo_id, built, fps, task or "", robot_type)
        (built / SOURCE_INFO_PATH).write_text(json.dumps(source_info(source), indent=2))
        if final_root.exists():
            old = staging / "replaced"
            os.replace(final_root, old)
        os.replace(built, final_root)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return final_root
