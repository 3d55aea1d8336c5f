"""Pre/post-processors of the `bc_rnn` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.bc_rnn.configuration_bc_rnn import BCRNNConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_bc_rnn_pre_post_processors(config: BCRNNConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
