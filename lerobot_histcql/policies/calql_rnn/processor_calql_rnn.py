"""Pre/post-processors of the `calql_rnn` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.calql_rnn.configuration_calql_rnn import CalQLRNNConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_calql_rnn_pre_post_processors(config: CalQLRNNConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) for the tanh actor and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
