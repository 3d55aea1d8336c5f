"""Cal-QL's floor: the discounted Monte-Carlo return of every frame of a dataset, computed once.

G_t = sum_k gamma^k r_{t+k} to the end of t's episode (`lerobot_histcql.diagnostics.discounted_returns`,
the return the critic diagnostics compare Q(data) with). An episode that ends without `next.done`
(truncated) is summed to its last frame, as CORL's `get_return_to_go` and d3rlpy's `rewards_to_go` do.
The table is indexed by LeRobot's absolute frame `index`, which every training batch carries, so a batch's
floor is one gather on the device (`lookup`), the same under `lerobot-train` and `lerobot-histcql-train`.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
import torch
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.utils.constants import REWARD
from torch import Tensor

from lerobot_histcql.diagnostics import discounted_returns

INDEX_KEY = "index"


class MissingReturnsError(ValueError):
    """A Cal-QL batch whose frames cannot be looked up in the returns table."""


def episode_ends(meta: LeRobotDatasetMetadata) -> np.ndarray:
    """[total_frames] bool, by absolute frame index: whether the frame is its episode's last."""
    ends = np.zeros(meta.total_frames, dtype=bool)
    ends[np.asarray(meta.episodes["dataset_to_index"], dtype=np.int64) - 1] = True
    return ends


def dataset_rewards(meta: LeRobotDatasetMetadata) -> np.ndarray:
    """[total_frames] float64 `next.reward` by absolute frame index, read from the dataset's parquet files."""
    if REWARD not in meta.features:
        raise MissingReturnsError(f"the dataset at {meta.root} has no '{REWARD}' to compute returns from")
    paths = sorted((meta.root / "data").glob("*/*.parquet"))
    tables = [pq.read_table(path, columns=[INDEX_KEY, REWARD]) for path in paths]
    index = np.concatenate([t[INDEX_KEY].to_numpy() for t in tables]).astype(np.int64)
    reward = np.concatenate([_flat(t[REWARD]) for t in tables])
    rewards = np.full(meta.total_frames, np.nan)
    rewards[index] = reward
    if np.isnan(rewards).any():
        raise MissingReturnsError(f"the parquet files under {meta.root / 'data'} miss some frames' rewards")
    return rewards


def _flat(column: pa.ChunkedArray) -> np.ndarray:
    """A scalar column as float64, whether stored as numbers or as one-element lists (shape (1,))."""
    if pa.types.is_list(column.type) or pa.types.is_fixed_size_list(column.type):
        column = pc.list_flatten(column)
    return column.to_numpy().astype(np.float64)


def returns_to_go(meta: LeRobotDatasetMetadata, discount: float, reward_source: str) -> Tensor:
    """[total_frames] float32 Monte-Carlo returns, with the rewards the policy learns from: the dataset's
    (`reward_source="dataset"`), or -1 per step and 0 on an episode's last frame (`"episode_end"`)."""
    ends = episode_ends(meta)
    rewards = ends.astype(np.float64) - 1.0 if reward_source == "episode_end" else dataset_rewards(meta)
    return torch.from_numpy(discounted_returns(rewards, ends, discount)).float()


def lookup(table: Tensor, batch: dict[str, Tensor]) -> Tensor:
    """The floor of each frame of a training batch: table[batch['index']] ([B])."""
    index = batch.get(INDEX_KEY)
    if not isinstance(index, Tensor):
        raise MissingReturnsError(
            f"a Cal-QL training batch needs each frame's '{INDEX_KEY}' (LeRobot's absolute frame index) to "
            f"look up its Monte-Carlo return; this batch has only {sorted(batch)}"
        )
    return table[index.reshape(-1).to(device=table.device, dtype=torch.long)]
