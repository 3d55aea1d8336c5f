"""Pre/post-processors of the `bc` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.bc.configuration_bc import BCConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_bc_pre_post_processors(config: BCConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
