"""LeRobot plugin entry point.

LeRobot's `register_third_party_plugins()` imports every installed distribution whose name starts
with `lerobot_policy_`, using that name as the module. Importing this module registers everything
lerobot-histcql adds: the policy types bc, bc_rnn, cql, cql_ext, cql_rnn, calql, calql_ext,
calql_rnn, iql, iql_ext and iql_rnn, and the env configs `grasp` and `robomimic` (`--env.type=...`).
It also makes a checkpoint that does not fit its env end `lerobot-eval` with one line, not a traceback.
"""

import lerobot_histcql.envs.grasp  # noqa: F401
import lerobot_histcql.envs.robomimic  # noqa: F401  (imports robosuite only when an env is built)
import lerobot_histcql.policies  # noqa: F401
from lerobot_histcql.feature_names import report_feature_mismatches_in_one_line

report_feature_mismatches_in_one_line()
