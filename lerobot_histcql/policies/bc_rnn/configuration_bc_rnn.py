"""Configuration of the `bc_rnn` policy type: robomimic's BC-RNN."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.config import HistcqlConfig


@PreTrainedConfig.register_subclass("bc_rnn")
@dataclass
class BCRNNConfig(HistcqlConfig):
    """BC-RNN: an LSTM over the observation sequence, a GMM head on every step's output.

    Data window: `observation_delta_indices = action_delta_indices = [0, ..., T-1]`: T consecutive
    (o, a) pairs from frame t on, the RNN starting from a zero state at frame t, a loss on every step.
    Steps past the episode end (LeRobot pads them with the last frame) are left out of the loss.
    At rollout the hidden state is carried from step to step and reset every `rnn_horizon` steps
    (robomimic: every 10), so the first T rollout steps of an episode see exactly the training window
    that starts at the episode's first frame.

    Args:
        rnn_type: "lstm" (robomimic) or "gru".
        rnn_hidden_dim / rnn_num_layers: robomimic BC-RNN: 2 layers of 400.
        sequence_length: T, the training window (robomimic: 10).
        rnn_horizon: reset the hidden state every this many rollout steps; 0 keeps it for the whole
            episode (what a task with an early cue needs).
        actor_layer_dims: an optional MLP between the RNN output and the head (robomimic: none).
        head / gmm_num_modes / gmm_min_std: the output head (robomimic BC-RNN: GMM with 5 modes).
        lr / weight_decay: Adam settings (robomimic: 1e-4, 0).
    """

    rnn_type: str = "lstm"
    rnn_hidden_dim: int = 400
    rnn_num_layers: int = 2
    sequence_length: int = 10
    rnn_horizon: int = 10
    actor_layer_dims: tuple[int, ...] = ()
    head: str = "gmm"
    gmm_num_modes: int = 5
    gmm_min_std: float = 1e-4
    lr: float = 1e-4
    weight_decay: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.sequence_length < 1 or self.rnn_horizon < 0:
            raise ValueError("sequence_length must be >= 1 and rnn_horizon >= 0")

    @property
    def preset_lr(self) -> float:
        return self.lr

    @property
    def observation_delta_indices(self) -> list[int]:
        return list(range(self.sequence_length))

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.sequence_length))

    @property
    def reward_delta_indices(self) -> None:
        return None
