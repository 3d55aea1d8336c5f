"""Converters from demonstration HDF5 files (robomimic, gym-grasp teleop) to LeRobotDataset v3."""

from lerobot_histcql.converters.errors import ConversionError
from lerobot_histcql.converters.robomimic import read_robomimic
from lerobot_histcql.converters.teleop import read_teleop
from lerobot_histcql.converters.writer import write_dataset

__all__ = ["ConversionError", "read_robomimic", "read_teleop", "write_dataset"]
