"""The `iql_ext` policy: IQL with `cql_ext`'s windows, encoders and rollout history."""

from lerobot_histcql.policies.cql_ext.modeling_cql_ext import CQLExtPolicy
from lerobot_histcql.policies.iql.modeling_iql import IQLPolicy
from lerobot_histcql.policies.iql_ext.configuration_iql_ext import IQLExtConfig


class IQLExtPolicy(IQLPolicy, CQLExtPolicy):
    """`IQLPolicy`'s learner on top of `CQLExtPolicy`'s windows, encoders and rollout history."""

    config_class = IQLExtConfig
    name = "iql_ext"
