"""The `calql_ext` policy: `cql_ext` with the Cal-QL floor (each frame's Monte-Carlo return)."""

from lerobot_histcql.policies.calql.modeling_calql import CalQLPolicy
from lerobot_histcql.policies.calql_ext.configuration_calql_ext import CalQLExtConfig
from lerobot_histcql.policies.cql_ext.modeling_cql_ext import CQLExtPolicy


class CalQLExtPolicy(CalQLPolicy, CQLExtPolicy):
    """`CalQLPolicy`'s returns on top of `CQLExtPolicy`'s windows, encoders and rollout history."""

    config_class = CalQLExtConfig
    name = "calql_ext"
