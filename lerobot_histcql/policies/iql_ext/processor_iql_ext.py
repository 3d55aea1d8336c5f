"""Pre/post-processors of the `iql_ext` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.iql_ext.configuration_iql_ext import IQLExtConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_iql_ext_pre_post_processors(config: IQLExtConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) for the tanh actor and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
