"""The `calql_rnn` policy: `cql_rnn` with the Cal-QL floor (each frame's Monte-Carlo return)."""

from lerobot_histcql.policies.calql.modeling_calql import CalQLPolicy
from lerobot_histcql.policies.calql_rnn.configuration_calql_rnn import CalQLRNNConfig
from lerobot_histcql.policies.cql_rnn.modeling_cql_rnn import CQLRNNPolicy


class CalQLRNNPolicy(CalQLPolicy, CQLRNNPolicy):
    """`CalQLPolicy`'s returns on top of `CQLRNNPolicy`'s windows, encoders and rollout history."""

    config_class = CalQLRNNConfig
    name = "calql_rnn"
