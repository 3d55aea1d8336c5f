"""Pre/post-processors of the `iql_rnn` policy type (the package's shared normalisation pipelines)."""

from lerobot_histcql.policies.iql_rnn.configuration_iql_rnn import IQLRNNConfig
from lerobot_histcql.policies.processors import make_histcql_pre_post_processors


def make_iql_rnn_pre_post_processors(config: IQLRNNConfig, dataset_stats=None):
    """Observations by mean/std, actions to [-1, 1] (MIN_MAX) for the tanh actor and back."""
    return make_histcql_pre_post_processors(config, dataset_stats)
