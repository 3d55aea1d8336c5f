"""The `iql_rnn` policy: IQL with `cql_rnn`'s windows, encoders and rollout history."""

from lerobot_histcql.policies.cql_rnn.modeling_cql_rnn import CQLRNNPolicy
from lerobot_histcql.policies.iql.modeling_iql import IQLPolicy
from lerobot_histcql.policies.iql_rnn.configuration_iql_rnn import IQLRNNConfig


class IQLRNNPolicy(IQLPolicy, CQLRNNPolicy):
    """`IQLPolicy`'s learner on top of `CQLRNNPolicy`'s windows, encoders and rollout history."""

    config_class = IQLRNNConfig
    name = "iql_rnn"
