"""The `bc` policy type: behaviour cloning with an MLP and a deterministic, Gaussian or GMM head."""

from lerobot_histcql.policies.bc.configuration_bc import BCConfig

__all__ = ["BCConfig"]
