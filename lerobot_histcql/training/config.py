"""`FastTrainConfig`: `lerobot-train`'s `TrainPipelineConfig` with the fast trainer's batch-size default
and its fields more, `--drop_non_finite`, `--seeds` and `--seed_output_dirs`."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import draccus
from lerobot.configs.train import TRAIN_CONFIG_NAME, TrainPipelineConfig

DEFAULT_BATCH_SIZE = 256


@dataclass
class FastTrainConfig(TrainPipelineConfig):
    """The fields, flags and `train_config.json` of `lerobot-train`; the batch size's default differs.

    A batch of in-memory windows is one gather, so the offline-RL batch of CORL's and d3rlpy's CQL (256)
    costs little more than LeRobot's default of 8 and gives the critics a useful estimate per update.
    Being a field default, it applies the same way from the command line, from a YAML/JSON
    `--config_path` and from Python; an explicit value (a flag, a resumed run's `train_config.json`)
    always wins. The checkpoint's `train_config.json` keeps the plain `TrainPipelineConfig` schema, so
    `lerobot-train --config_path=...` reads it too: `drop_non_finite` is left out of it, and a resumed
    run is given it again (the interrupted trainer's line says so).

    `drop_non_finite`: a dataset whose `observation.*`, `action` or `next.reward` hold NaN or an
    infinity is refused (false, the default); true trains without those frames: no window that reads
    one (s' included) is ever sampled, in training or validation, the statistics of the features they
    spoil are computed again over the other frames, and a log line says what was left out.

    `seeds`: train this configuration for each of these seeds in one process, one batched update for
    all of them (`lerobot_histcql.training.seeds_train`), seed S into `<output_dir>/seed<S>/` as a
    separate `--seed=S` run writes it. Also left out of `train_config.json`: each seed's is a plain
    single-seed config.

    `seed_output_dirs`: with `seeds`, each seed's run folder in place of `<output_dir>/seed<S>/` (one
    folder per seed, in the order of `seeds`; the study harness trains its runs' seeds into their own
    run folders). Left out of `train_config.json` too.
    """

    batch_size: int = DEFAULT_BATCH_SIZE
    drop_non_finite: bool = False
    seeds: list[int] | None = None
    seed_output_dirs: list[Path] | None = None

    def _save_pretrained(self, save_directory: Path) -> None:
        config = draccus.encode(self)
        del config["drop_non_finite"], config["seeds"], config["seed_output_dirs"]
        (Path(save_directory) / TRAIN_CONFIG_NAME).write_text(json.dumps(config, indent=4))
