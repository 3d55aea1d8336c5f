"""The fast trainer `lerobot-histcql-train` (LeRobot's `TrainPipelineConfig`, in-memory windows)."""
