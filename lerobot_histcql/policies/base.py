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

Cameras are plumbed here once for every type: `observations(batch)` reads a batch into the policy's input
(the low-dimensional features concatenated, with the camera frames beside them as a `CameraObservation`),
`camera_encoder()` builds a vision encoder from the config, and `with_cameras` puts encoders in front of
an actor's and a critic's history encoders. With `freeze_vision_encoder` the one frozen encoder is
`frozen_cameras`, and a batch may carry its features of every frame instead of the frames (the fast
trainer's cache, under `encoded_camera_key(camera)`), which `observations` then passes on.
"""

import json
import logging
from contextvars import ContextVar
from pathlib import Path
from typing import Any

from huggingface_hub.constants import CONFIG_NAME
from lerobot.configs.policies import PreTrainedConfig
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn

from lerobot_histcql.data.in_memory import raise_if_dataset_non_finite
from lerobot_histcql.feature_names import check_checkpoint_shapes
from lerobot_histcql.model_card import HistcqlModelCardMixin
from lerobot_histcql.networks import (
    CameraEncoder,
    CameraFrames,
    CameraHistoryEncoder,
    CameraObservation,
    PretrainedTrunkError,
    VisualCore,
    encoded_camera_key,
)
from lerobot_histcql.policies.batch import concat_observations
from lerobot_histcql.policies.config import HistcqlConfig, VisualFeatureError, refused
from lerobot_histcql.policies.vision_encoder import load_actor_camera_encoder

# Set while `from_pretrained` builds a policy whose weights its checkpoint then gives: its camera encoder
# is not read from `vision_encoder_path` (a folder the machine running lerobot-eval may not have).
_FROM_CHECKPOINT: ContextVar[bool] = ContextVar("histcql_from_checkpoint", default=False)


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
            for key, feature in (trained.get("input_features") or {}).items():
                offered = (config.input_features or {}).get(key)
                is_camera = feature.get("type") == "VISUAL" and offered is not None
                if is_camera and list(offered.shape) != list(feature["shape"]):
                    raise VisualFeatureError(
                        f"'{key}' is offered as [{', '.join(map(str, offered.shape))}] frames (under "
                        "lerobot-eval: the env's camera) but the checkpoint was trained on "
                        f"[{', '.join(map(str, feature['shape']))}]"
                    )
            check_checkpoint_shapes(
                {k: f["shape"] for part in ("input_features", "output_features")
                 for k, f in (trained.get(part) or {}).items()},
                {k: list(f.shape) for k, f in {**config.input_features, **config.output_features}.items()},
            )  # fmt: skip
        token = _FROM_CHECKPOINT.set(True)
        try:
            return super().from_pretrained(pretrained_name_or_path, config=config, **kwargs)
        finally:
            _FROM_CHECKPOINT.reset(token)

    def _save_pretrained(self, save_directory: Path, state_dict: dict[str, Tensor] | None = None) -> None:
        """LeRobot's, except that tensors which are views into a larger storage (one seed's row of a
        `SeedBatch`'s stacked parameters) are written from copies: safetensors refuses to save part of a
        storage. Tensors that are shared (the same object under two names) stay shared."""
        if state_dict is None:
            own = self.state_dict()
            if any(_is_partial_view(t) for t in own.values()):
                copies: dict[int, Tensor] = {}
                state_dict = {
                    k: copies.setdefault(id(t), t.clone()) if _is_partial_view(t) else t
                    for k, t in own.items()
                }
        super()._save_pretrained(save_directory, state_dict)

    # ---- inputs, cameras included ------------------------------------------------------------------------

    def observations(
        self, batch: dict[str, Tensor], window: int | None = None, training: bool = True
    ) -> Tensor | CameraObservation:
        """The policy's input in a (pre-processed) batch: its low-dimensional features concatenated,
        [B, D] or a window [B, window, D]; with cameras, a `CameraObservation` of those vectors and the
        frames beside them (their shapes checked against the config), encoded later by each encoder once.
        A batch holding the frozen encoder's features of its frames (`encoded_camera_key(camera)` for every
        camera, the fast trainer's cache) gives them instead of frames; only a frozen policy reads them.

        `window`: the frames of a training window (the config's observation window), None for one frame;
        `training`: whether `batch` is a training batch or a rollout's observation (for the error line).
        """
        vectors = concat_observations(batch, self.config.observation_keys)
        if not self.config.camera_keys:
            return vectors
        where = "in a training batch" if training else "at rollout"
        positions = None if window is None else range(window)
        cached = [encoded_camera_key(k) for k in self.config.camera_keys]
        if any(key in batch for key in cached):
            if self.frozen_cameras is None:
                raise VisualFeatureError(
                    f"'{cached[0]}' {where}: cached camera features are for a policy with a frozen camera "
                    "encoder (--policy.freeze_vision_encoder=true); this one trains its encoder on frames"
                )
            self.config.check_camera_features(batch, window, where)
            features = {k: batch[c] for k, c in zip(self.config.camera_keys, cached, strict=True)}
            return CameraObservation(vectors, CameraFrames({}, features=features), positions)
        self.config.check_camera_frames(batch, window, where)
        frames = CameraFrames({k: batch[k] for k in self.config.camera_keys})
        return CameraObservation(vectors, frames, positions)

    def camera_encoder(self) -> CameraEncoder | None:
        """A fresh vision encoder for the config's cameras (None without any): one `VisualCore` for all;
        initialised from `vision_encoder_path` (unless a checkpoint is being loaded, which holds them) and
        frozen with `freeze_vision_encoder`."""
        cfg = self.config
        if not cfg.camera_keys:
            return None
        channels = {shape[0] for shape in cfg.camera_shapes.values()}
        if len(channels) != 1:
            raise VisualFeatureError(f"the cameras must share their channel count, found {cfg.camera_shapes}")
        try:
            core = VisualCore(
                channels.pop(),
                cfg.vision_trunk,
                cfg.vision_keypoints,
                cfg.vision_feature_dim,
                cfg.vision_crop_fraction,
                cfg.vision_pretrained_trunk,
            )
        except PretrainedTrunkError as e:
            raise refused(f"{cfg.type}: --policy.vision_pretrained_trunk: {e}") from None
        encoder = CameraEncoder(cfg.camera_shapes, core)
        if cfg.vision_encoder_path and not _FROM_CHECKPOINT.get():
            prefix = load_actor_camera_encoder(encoder, cfg.vision_encoder_path, cfg)
            logging.info(f"{cfg.type}: camera encoder '{prefix}' of {cfg.vision_encoder_path}")
        return encoder.freeze() if cfg.freeze_vision_encoder else encoder

    @property
    def frozen_cameras(self) -> CameraEncoder | None:
        """The frozen camera encoder (`freeze_vision_encoder`), the only one the policy has; None if it has
        none or trains its encoders."""
        cameras = getattr(self, "cameras", None)
        return cameras if isinstance(cameras, CameraEncoder) and cameras.frozen else None

    def with_cameras(self, actor: nn.Module, critic: nn.Module) -> tuple[nn.Module, nn.Module]:
        """The actor's and the critic's history encoders, each behind a vision encoder if the config has
        cameras: their own (robomimic) or, with `shared_vision_encoder`, the critic's, borrowed by the
        actor. With `freeze_vision_encoder`, one frozen encoder, the policy's `cameras`, borrowed by both
        (and by the copies made of the critic's, its targets). Without cameras they are returned as they
        are."""
        critic_cameras = self.camera_encoder()
        if critic_cameras is None:
            return actor, critic
        if critic_cameras.frozen:
            self.cameras = critic_cameras
            return (
                CameraHistoryEncoder(critic_cameras, actor, borrowed=True),
                CameraHistoryEncoder(critic_cameras, critic, borrowed=True),
            )
        shared = self.config.shared_vision_encoder
        actor_cameras = critic_cameras if shared else self.camera_encoder()
        return (
            CameraHistoryEncoder(actor_cameras, actor, borrowed=shared),
            CameraHistoryEncoder(critic_cameras, critic),
        )

    def update(self) -> None:
        """After each optimizer step; nothing to do unless the policy keeps target networks."""

    @property
    def warm_start_steps(self) -> int:
        """Updates at the start of training during which the actor is trained by behaviour cloning."""
        return 0

    def check_environment(self, feature_names: dict[str, list[str]]) -> None:
        """Raise `FeatureMismatchError` if the env's per-dimension observation names differ from the data's."""
        self.config.check_environment(feature_names)


def _is_partial_view(tensor: Tensor) -> bool:
    """Whether `tensor` covers only part of its storage (e.g. one row of a stacked tensor)."""
    return tensor.untyped_storage().nbytes() != tensor.numel() * tensor.element_size()
