"""lerobot-histcql: history-aware offline RL for LeRobot."""

__version__ = "0.1.0"
