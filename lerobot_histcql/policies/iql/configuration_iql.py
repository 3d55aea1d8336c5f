"""Configuration of the `iql` policy type: IQL (Kostrikov et al. 2021, see `lerobot_histcql.iql_objective`).

Defaults are the paper's for locomotion, which CORL (`algorithms/offline/iql.py`) and d3rlpy
(`algos/qlearning/iql.py`) both ship: expectile 0.7, temperature (beta) 3.0, advantage weights clipped
at 100, gamma 0.99, target rate 5e-3, learning rates 3e-4, two critics, (256, 256) networks. The paper's
AntMaze setting is expectile 0.9 with temperature 10.0 (CORL's Adroit configs: 0.8 and 3.0 with actor
dropout). Not carried over: CORL's cosine decay of the actor's learning rate (LeRobot's one scheduler
would decay every group) and its reward rescaling (the rewards here are the tasks' own).

History variants are types of their own (`iql_ext`, `iql_rnn`), as `cql_ext` and `cql_rnn` are, rather
than a `history: none|stack|recurrent` field: each config then holds only the fields its model uses (no
RNN sizes on a memoryless policy), checkpoints and study specs name the model by its type, and each
variant reuses its CQL twin's data windows, encoders and rollout history (`modeling_iql`).
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.config import HistcqlConfig
from lerobot_histcql.policies.cql.configuration_cql import REWARD_SOURCES, CQLConfig


@PreTrainedConfig.register_subclass("iql")
@dataclass
class IQLConfig(HistcqlConfig):
    """IQL on the current observation.

    Data window: `cql`'s, `observation_delta_indices = [0, 1]` (s and s'), one action and one reward per
    sample; the last frame of an episode bootstraps nothing after `next.done` and has no TD target after
    `next.truncated`.

    Args:
        actor_layer_dims / critic_layer_dims / value_layer_dims: hidden sizes of pi, each Q_i and V.
        critic_ensemble_n: number of critics; V's target and the advantage take their minimum (2).
        actor_lr / critic_lr / value_lr: Adam learning rates of the three parameter groups.
        discount: gamma.
        target_tau: soft-update rate of the target critics (the paper's and CORL's 5e-3).
        expectile: tau of eq. (5), in (0, 1): 0.5 regresses V on the mean of Q, towards 1 on its maximum
            over the data's actions.
        temperature: beta of eq. (7): 0 is behaviour cloning, larger follows the advantage more.
        max_weight: the clip of exp(beta * A) (the paper's 100).
        bc_start_steps: optimizer steps with AWR weight 1 (plain behaviour cloning), the CQL types' BC
            warm start; 0 (IQL needs none).
        actor_init_std / actor_init_last_fc_weight / actor_std_limits / actor_mean_limits: the tanh
            Gaussian actor shared with CQL (see `CQLConfig`).
        reward_source / retain_cpu_memory / flush_denormal: as in `CQLConfig`.
    """

    actor_layer_dims: tuple[int, ...] = (256, 256)
    critic_layer_dims: tuple[int, ...] = (256, 256)
    value_layer_dims: tuple[int, ...] = (256, 256)
    critic_ensemble_n: int = 2
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    value_lr: float = 3e-4
    discount: float = 0.99
    target_tau: float = 5e-3
    expectile: float = 0.7
    temperature: float = 3.0
    max_weight: float = 100.0
    bc_start_steps: int = 0
    actor_init_std: float = 0.3
    actor_init_last_fc_weight: float | None = 1e-3
    actor_std_limits: tuple[float, float] = (0.007, 7.5)
    actor_mean_limits: tuple[float, float] = (-9.0, 9.0)
    reward_source: str = "dataset"
    retain_cpu_memory: bool = True
    flush_denormal: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 < self.expectile < 1.0:
            raise ValueError(f"expectile must be in (0, 1), got {self.expectile}")
        if self.temperature < 0 or self.max_weight <= 0:
            raise ValueError(
                f"temperature must be >= 0 and max_weight > 0, got {self.temperature} and {self.max_weight}"
            )
        if self.critic_ensemble_n < 1:
            raise ValueError("critic_ensemble_n must be >= 1")
        if self.reward_source not in REWARD_SOURCES:
            raise ValueError(f"reward_source must be one of {REWARD_SOURCES}, got {self.reward_source!r}")

    # The same reward sources and data window as CQL (the functions themselves, not copies).
    required_dataset_features = CQLConfig.required_dataset_features
    observation_delta_indices = CQLConfig.observation_delta_indices

    @property
    def preset_lr(self) -> float:
        return self.actor_lr
