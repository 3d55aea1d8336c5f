"""The `cql` policy type: CQL(H) on the current observation."""

from lerobot_histcql.policies.cql.configuration_cql import CQLConfig

__all__ = ["CQLConfig"]
