"""Configuration of the `iql_rnn` policy type: IQL with recurrent critics and value function (as `cql_rnn`)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig
from lerobot_histcql.policies.iql_ext.configuration_iql_ext import IQLExtConfig


@PreTrainedConfig.register_subclass("iql_rnn")
@dataclass
class IQLRNNConfig(IQLExtConfig):
    """IQL whose critics read the last T steps x_k = (o_k, a_{k-1}, r_{k-1}) through an LSTM or GRU, and
    whose value function reads them through its own RNN of the same shape (`cql_rnn`'s windows; see
    `CQLRNNConfig` for their layout). The optional recurrent actor reads (o_k, a_{k-1}).

    Args:
        sequence_length: T; its check and the observation window are `IQLExtConfig`'s.
        critic_rnn_type / critic_rnn_hidden_dim / critic_rnn_num_layers: the critics' (and V's) RNN.
        shared_critic_rnn: one RNN for all critics; must stay true (V copies that one RNN; `cql_rnn`'s
            one-RNN-per-critic option has no single encoder to copy).
        recurrent_actor / actor_rnn_type / actor_rnn_hidden_dim / actor_rnn_num_layers: as `cql_rnn`.
        All other arguments: see `IQLConfig`.
    """

    critic_rnn_type: str = "lstm"
    critic_rnn_hidden_dim: int = 256
    critic_rnn_num_layers: int = 2
    shared_critic_rnn: bool = True
    recurrent_actor: bool = False
    actor_rnn_type: str = "lstm"
    actor_rnn_hidden_dim: int = 256
    actor_rnn_num_layers: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.shared_critic_rnn:
            raise ValueError(
                "iql_rnn needs shared_critic_rnn=true: the value function copies the one critic RNN"
            )

    action_delta_indices = CQLRNNConfig.action_delta_indices
    reward_delta_indices = CQLRNNConfig.reward_delta_indices
