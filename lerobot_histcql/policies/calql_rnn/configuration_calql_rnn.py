"""Configuration of the `calql_rnn` policy type: Cal-QL with `cql_rnn`'s history."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.calql.configuration_calql import CALQL_DOC
from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig


@PreTrainedConfig.register_subclass("calql_rnn")
@dataclass
class CalQLRNNConfig(CQLRNNConfig):
    __doc__ = (
        "Cal-QL with `cql_rnn`'s history: `CQLRNNConfig`'s data windows, encoders and arguments.\n"
        + CALQL_DOC
    )
