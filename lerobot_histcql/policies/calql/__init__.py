"""The `calql` policy type: Cal-QL, CQL(H) whose penalty on policy actions stops at the data's return."""

from lerobot_histcql.policies.calql.configuration_calql import CalQLConfig

__all__ = ["CalQLConfig"]
