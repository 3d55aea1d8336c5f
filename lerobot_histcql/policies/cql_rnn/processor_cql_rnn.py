"""Pre/post-processors of the `cql_rnn` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_cql_rnn_pre_post_processors(config: CQLRNNConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) for the tanh actor and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
