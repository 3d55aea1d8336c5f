"""Configuration of the `cql_rnn` policy type: CQL with recurrent critics (thesis 5.3)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig


@PreTrainedConfig.register_subclass("cql_rnn")
@dataclass
class CQLRNNConfig(CQLExtConfig):
    """CQL-RNN: the critics read the last T steps through an LSTM or GRU (Ni, Eysenbach, Salakhutdinov).

    Per step k the critic RNN reads x_k = (o_k, a_{k-1}, r_{k-1}), with zeros for the action and reward
    before the episode start; Q(s_t, a_t) = head(RNN(x_{t-T+1..t}), a_t), and Q(s_{t+1}, .) uses the
    window shifted by one. The optional recurrent actor reads (o_k, a_{k-1}) only: `lerobot-eval` hands
    a policy observations, not rewards, and the actor's own previous action is known at rollout.

    Data windows: `observation_delta_indices = [-(T-1), ..., 1]`, `action_delta_indices = [-T, ..., 0]`
    and `reward_delta_indices = [-T, ..., 0]` (T + 1 frames each): position j of the window holds o at
    offset j-(T-1) together with the action and reward of the step before it; the last action is a_t
    (scored by the Q head) and the last reward r_t (the TD reward).

    Args:
        sequence_length: T (Table A.3: 2 on gym-grasp; 4 on robomimic); its check and the observation
            window are `CQLExtConfig`'s.
        critic_rnn_type: "lstm" or "gru".
        critic_rnn_hidden_dim / critic_rnn_num_layers: Table A.3 "Critic RNN Dimensions (256, 256)".
        shared_critic_rnn: one RNN for all critics (Table A.3 choice) or one per critic.
        recurrent_actor: give the actor its own RNN (Table A.3 choice: off).
        actor_rnn_type / actor_rnn_hidden_dim / actor_rnn_num_layers: the actor's RNN when recurrent.
        critic_layer_dims / actor_layer_dims: the MLPs on top of the RNN output / of the actor input.
        All other arguments: see `CQLExtConfig` and `CQLConfig`.
    """

    critic_rnn_type: str = "lstm"
    critic_rnn_hidden_dim: int = 256
    critic_rnn_num_layers: int = 2
    shared_critic_rnn: bool = True
    recurrent_actor: bool = False
    actor_rnn_type: str = "lstm"
    actor_rnn_hidden_dim: int = 256
    actor_rnn_num_layers: int = 2

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(-self.sequence_length, 1))

    @property
    def reward_delta_indices(self) -> list[int]:
        return list(range(-self.sequence_length, 1))
