"""LeRobot plugin entry point.

LeRobot's `register_third_party_plugins()` imports every installed distribution whose name starts
with `lerobot_policy_`, using that name as the module. Importing this module registers everything
lerobot-histcql adds: its policy types and the `grasp` env config.
"""

import lerobot_histcql  # noqa: F401
