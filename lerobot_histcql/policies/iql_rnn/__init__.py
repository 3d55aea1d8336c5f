"""The `iql_rnn` policy type: IQL with `cql_rnn`'s history (see `iql`)."""

from lerobot_histcql.policies.iql_rnn.configuration_iql_rnn import IQLRNNConfig

__all__ = ["IQLRNNConfig"]
