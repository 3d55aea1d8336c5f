"""LeRobot policy types of this package: bc, bc_rnn, cql, cql_ext, cql_rnn.

Importing this package registers every config with `PreTrainedConfig.register_subclass`; LeRobot's
factory then finds `<X>Policy` in the sibling `modeling_<type>` module and
`make_<type>_pre_post_processors` in `processor_<type>` by its naming convention.
"""

# Registers the processor steps, so saved pipelines load without a policy type's processor module.
import lerobot_histcql.policies.processors  # noqa: F401
from lerobot_histcql.policies.bc.configuration_bc import BCConfig
from lerobot_histcql.policies.bc_rnn.configuration_bc_rnn import BCRNNConfig
from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig
from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig

__all__ = ["BCConfig", "BCRNNConfig", "CQLConfig", "CQLExtConfig", "CQLRNNConfig"]
