"""The `calql_ext` policy type: Cal-QL with `cql_ext`'s history (see `calql`)."""

from lerobot_histcql.policies.calql_ext.configuration_calql_ext import CalQLExtConfig

__all__ = ["CalQLExtConfig"]
