"""`HistcqlPolicy`: the base of this package's policies, and all a trainer may use of them.

LeRobot's `PreTrainedPolicy` contract (`forward`, `select_action`, `reset`, `get_optim_params`,
`save_pretrained` / `from_pretrained`) is what `lerobot-train` and `lerobot-eval` call. The fast
trainer (`lerobot-histcql-train`) uses four things more, and only these:

- `metrics_as_floats`: `forward` returns its metrics as Python floats (True, the default: what
  `lerobot-train` logs) or as tensors on the device (False: the fast trainer reads them back only
  when it logs, so an update needs no host sync).
- `update()`: called after every optimizer step, as `lerobot-train` calls it; the CQL types
  soft-update their target critics there, the BC types do nothing.
- `warm_start_steps`: the first updates, during which the actor is trained by behaviour cloning
  (the CQL types' `bc_start_steps`; 0 for the others). Evaluations up to that step measure BC, not
  the method (`lerobot_histcql.warm_start`).
- `check_environment(feature_names)`: refuse an env whose observation dimensions (by name) differ
  from those of the training data, before any rollout.

Its critic diagnostics (`lerobot_histcql.diagnostics`) read the CQL types' `q_values(batch)` too.
"""

import json
from pathlib import Path
from typing import Any

from huggingface_hub.constants import CONFIG_NAME
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.policies.pretrained import PreTrainedPolicy

from lerobot_histcql.data.in_memory import raise_if_dataset_non_finite
from lerobot_histcql.feature_names import check_checkpoint_shapes
from lerobot_histcql.model_card import HistcqlModelCardMixin
from lerobot_histcql.policies.config import HistcqlConfig


class HistcqlPolicy(HistcqlModelCardMixin, PreTrainedPolicy):
    """Base of `BCPolicy`, `BCRNNPolicy` and `CQLPolicy` (and through it `cql_ext`, `cql_rnn`)."""

    # LeRobot requires both on every subclass; this base is not a policy type of its own.
    config_class = HistcqlConfig
    name = "histcql"

    def __init__(self, config: HistcqlConfig, dataset_meta: Any = None) -> None:
        super().__init__(config)
        config.validate_features()
        if isinstance(dataset_meta, LeRobotDatasetMetadata):  # built for training (lerobot-train, ours)
            raise_if_dataset_non_finite(dataset_meta)
        self.metrics_as_floats = True

    @classmethod
    def from_pretrained(
        cls, pretrained_name_or_path: str | Path, *, config: PreTrainedConfig | None = None, **kwargs: Any
    ):
        """LeRobot's loader, after checking that `config`'s features have the checkpoint's shapes.

        `lerobot-eval` sets the action feature from the env: another env's action size is named here,
        expected against found, instead of failing as a state-dict size mismatch.
        """
        saved = Path(pretrained_name_or_path) / CONFIG_NAME
        if config is not None and saved.is_file():
            trained = json.loads(saved.read_text())
            check_checkpoint_shapes(
                {k: f["shape"] for part in ("input_features", "output_features")
                 for k, f in (trained.get(part) or {}).items()},
                {k: list(f.shape) for k, f in {**config.input_features, **config.output_features}.items()},
            )  # fmt: skip
        return super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)

    def update(self) -> None:
        """After each optimizer step; nothing to do unless the policy keeps target networks."""

    @property
    def warm_start_steps(self) -> int:
        """Updates at the start of training during which the actor is trained by behaviour cloning."""
        return 0

    def check_environment(self, feature_names: dict[str, list[str]]) -> None:
        """Raise `FeatureMismatchError` if the env's per-dimension observation names differ from the data's."""
        self.config.check_environment(feature_names)
