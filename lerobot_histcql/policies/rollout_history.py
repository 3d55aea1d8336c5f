"""The observation history a history-aware policy keeps during rollouts."""

from __future__ import annotations

import torch
from torch import Tensor


class HistoryBuffer:
    """The last `length` per-step inputs of each env in a batch, for rollouts.

    At an episode start the window is filled with the first input, which is exactly what LeRobot's
    dataset does with the out-of-episode frames of a training window (clamped to the first frame).
    """

    def __init__(self, length: int) -> None:
        self.length = length
        self.window: Tensor | None = None

    def reset(self) -> None:
        self.window = None

    def push(self, x: Tensor) -> Tensor:
        """Append x [B, D]; return the window [B, length, D], oldest first."""
        if self.window is None or self.window.shape[0] != x.shape[0]:
            self.window = x.unsqueeze(1).expand(-1, self.length, -1).clone()
        else:
            self.window = torch.cat([self.window[:, 1:], x.unsqueeze(1)], dim=1)
        return self.window
