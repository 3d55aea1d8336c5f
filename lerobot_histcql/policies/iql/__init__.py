"""The `iql` policy type: Implicit Q-Learning (expectile V, TD on V, advantage-weighted actor)."""

from lerobot_histcql.policies.iql.configuration_iql import IQLConfig

__all__ = ["IQLConfig"]
