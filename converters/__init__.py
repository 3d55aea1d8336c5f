"""Converters from demonstration HDF5 files (robomimic, gym-grasp teleop) to LeRobotDataset v3.

The names below are imported on first use: a robomimic conversion never loads the gym-grasp
vocabulary, and `lerobot-histcql-convert --help` loads neither LeRobot nor torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ConversionError": "errors",
    "read_robomimic": "robomimic",
    "read_teleop": "teleop",
    "write_dataset": "writer",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
