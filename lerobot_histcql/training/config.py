"""`FastTrainConfig`: `lerobot-train`'s `TrainPipelineConfig` with the fast trainer's batch-size default."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.train import TrainPipelineConfig

DEFAULT_BATCH_SIZE = 256


@dataclass
class FastTrainConfig(TrainPipelineConfig):
    """The fields, flags and `train_config.json` of `lerobot-train`; only the batch size's default differs.

    A batch of in-memory windows is one gather, so the offline-RL batch of CORL's and d3rlpy's CQL (256)
    costs little more than LeRobot's default of 8 and gives the critics a useful estimate per update.
    Being a field default, it applies the same way from the command line, from a YAML/JSON
    `--config_path` and from Python; an explicit value (a flag, a resumed run's `train_config.json`)
    always wins. The checkpoint's `train_config.json` keeps the plain `TrainPipelineConfig` schema, so
    `lerobot-train --config_path=...` reads it too.
    """

    batch_size: int = DEFAULT_BATCH_SIZE
