"""The `cql_rnn` policy type: CQL with recurrent critics (LSTM / GRU) and an optional recurrent actor."""

from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig

__all__ = ["CQLRNNConfig"]
