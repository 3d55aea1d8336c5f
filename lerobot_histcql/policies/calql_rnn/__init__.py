"""The `calql_rnn` policy type: Cal-QL with `cql_rnn`'s history (see `calql`)."""

from lerobot_histcql.policies.calql_rnn.configuration_calql_rnn import CalQLRNNConfig

__all__ = ["CalQLRNNConfig"]
