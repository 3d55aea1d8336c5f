"""Configuration of the `calql_ext` policy type: Cal-QL with `cql_ext`'s history."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_histcql.policies.calql.configuration_calql import CALQL_DOC
from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig


@PreTrainedConfig.register_subclass("calql_ext")
@dataclass
class CalQLExtConfig(CQLExtConfig):
    __doc__ = (
        "Cal-QL with `cql_ext`'s history: `CQLExtConfig`'s data windows, encoders and arguments.\n"
        + CALQL_DOC
    )
