"""History windows: which frames around t a policy sees, as LeRobot `delta_timestamps`.

A history-aware learner needs, per sample, the last `t` observations s_{t-h+1..t} plus the next
observation s_{t+1} for the TD target, and for recurrent critics the actions and rewards that led
to each observation. Policies declare these windows as LeRobot's `observation_delta_indices`,
`action_delta_indices` and `reward_delta_indices`; `history_delta_timestamps` turns them into the
`delta_timestamps` both `lerobot-train` and our in-memory loader use, so the two see the same windows.
"""

from __future__ import annotations

from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.factory import resolve_delta_timestamps


def history_indices(history: int, include_next: bool = True) -> list[int]:
    """Frame offsets of an observation history of length `history` ending at 0, plus +1 for s'.

    `history_indices(2)` is `[-1, 0, 1]`: the stacked state (s_{t-1}, s_t) and, shifted by one,
    the next stacked state (s_t, s_{t+1}).
    """
    if history < 1:
        raise ValueError(f"history length must be >= 1, got {history}")
    return list(range(1 - history, 2 if include_next else 1))


def history_delta_timestamps(
    policy_config, dataset_meta: LeRobotDatasetMetadata
) -> dict[str, list[float]] | None:
    """`delta_timestamps` for `dataset_meta` from a policy config's delta-index properties.

    The observation window applies to every `observation.*` feature, the action window to
    `action` and the reward window to `next.reward`, exactly as `lerobot-train` resolves them.
    """
    return resolve_delta_timestamps(policy_config, dataset_meta)
