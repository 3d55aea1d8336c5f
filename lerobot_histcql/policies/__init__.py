"""LeRobot policy types of this package: bc, bc_rnn, cql, cql_ext, cql_rnn, calql, calql_ext, calql_rnn,
iql, iql_ext, iql_rnn.

Importing this package registers every config with `PreTrainedConfig.register_subclass`; LeRobot's
factory then finds `<X>Policy` in the sibling `modeling_<type>` module and
`make_<type>_pre_post_processors` in `processor_<type>` by its naming convention.
"""

# Registers the processor steps, so saved pipelines load without a policy type's processor module.
import lerobot_histcql.policies.processors  # noqa: F401
from lerobot_histcql.policies.bc.configuration_bc import BCConfig
from lerobot_histcql.policies.bc_rnn.configuration_bc_rnn import BCRNNConfig
from lerobot_histcql.policies.calql.configuration_calql import CalQLConfig
from lerobot_histcql.policies.calql_ext.configuration_calql_ext import CalQLExtConfig
from lerobot_histcql.policies.calql_rnn.configuration_calql_rnn import CalQLRNNConfig
from lerobot_histcql.policies.config import HistcqlConfig
from lerobot_histcql.policies.cql.configuration_cql import CQLConfig
from lerobot_histcql.policies.cql_ext.configuration_cql_ext import CQLExtConfig
from lerobot_histcql.policies.cql_rnn.configuration_cql_rnn import CQLRNNConfig
from lerobot_histcql.policies.iql.configuration_iql import IQLConfig
from lerobot_histcql.policies.iql_ext.configuration_iql_ext import IQLExtConfig
from lerobot_histcql.policies.iql_rnn.configuration_iql_rnn import IQLRNNConfig


def _registered_types(family: type[HistcqlConfig]) -> tuple[str, ...]:
    """The registered names of every policy type of this package whose config is a `family`."""
    return tuple(
        name
        for name, config in HistcqlConfig.get_known_choices().items()
        if isinstance(config, type) and issubclass(config, family)
    )


# Every policy type this package registers, those trained by the CQL objective (cql* and, with its floor,
# calql*) and those trained by the IQL objective; read from the registry so a new type joins the lists by
# registering its config.
POLICY_TYPES = _registered_types(HistcqlConfig)
CQL_FAMILY = _registered_types(CQLConfig)
IQL_FAMILY = _registered_types(IQLConfig)

__all__ = [
    "BCConfig",
    "BCRNNConfig",
    "CQLConfig",
    "CQLExtConfig",
    "CQLRNNConfig",
    "CQL_FAMILY",
    "CalQLConfig",
    "CalQLExtConfig",
    "CalQLRNNConfig",
    "IQLConfig",
    "IQLExtConfig",
    "IQLRNNConfig",
    "IQL_FAMILY",
    "POLICY_TYPES",
]
