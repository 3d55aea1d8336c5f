"""The `iql_ext` policy type: IQL with `cql_ext`'s history (see `iql`)."""

from lerobot_histcql.policies.iql_ext.configuration_iql_ext import IQLExtConfig

__all__ = ["IQLExtConfig"]
