"""Pre/post-processors of the `cql_ext` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_cql_ext_pre_post_processors(config: CQLExtConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) for the tanh actor and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
