"""The `cql_ext` policy type: CQL on a stacked window of the last T observations."""

from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig

__all__ = ["CQLExtConfig"]
