"""Configuration of the `bc` policy type: behaviour cloning with an MLP (robomimic's BC)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.config import HistcqlConfig


@PreTrainedConfig.register_subclass("bc")
@dataclass
class BCConfig(HistcqlConfig):
    """BC: a = head(MLP(o_t)). No history: one observation and one action per sample.

    Args:
        actor_layer_dims: MLP hidden sizes (robomimic BC: (1024, 1024)).
        head: "deterministic" (L2 loss, robomimic's default), "gaussian" or "gmm" (negative log-likelihood).
        gmm_num_modes: mixture components of the GMM head.
        gmm_min_std: lower bound added to the Gaussian scales.
        lr: Adam learning rate (robomimic BC: 1e-4).
        weight_decay: Adam L2 regularisation (robomimic: 0).
    """

    actor_layer_dims: tuple[int, ...] = (1024, 1024)
    head: str = "deterministic"
    gmm_num_modes: int = 5
    gmm_min_std: float = 1e-4
    lr: float = 1e-4
    weight_decay: float = 0.0

    @property
    def preset_lr(self) -> float:
        return self.lr
