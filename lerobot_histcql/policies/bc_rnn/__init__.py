"""The `bc_rnn` policy type: robomimic's BC-RNN."""

from lerobot_histcql.policies.bc_rnn.configuration_bc_rnn import BCRNNConfig

__all__ = ["BCRNNConfig"]
