"""OpenDrawer-v0: pull the cabinet's drawer open by 20 cm."""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv

SUCCESS_OPENING = 0.20  # m, thesis 2.1.1


class OpenDrawerEnv(GraspEnv):
    """Pull the cabinet's drawer open by 20 cm.

    ## Description
    A drawer with a bar handle stands in front of the arm; the hand hooks the bar with its curled
    fingers and pulls straight back.

    ## Action Space
    `Box(-1, 1, (11,))`: the relative wrist and finger control of `gym_grasp.base`.

    ## Observation Space
    `Dict(agent_pos, environment_state)` from the selected `obs_types`; by default `handPose`,
    `handDofPos` and `drawerOpening` (m). Task types: `handlePos`, `drawerOpening`.

    ## Rewards
    Sparse: 0 on success, -1 otherwise. `info["dense_reward"]`: minus the palm-to-handle
    distance plus 5 x the opening (capped at the success distance).

    ## Starting State
    Drawer closed; the palm at the default pose plus a uniform offset of up to 2 cm per axis.

    ## Episode End
    Terminates when the opening reaches `SUCCESS_OPENING`; truncates at the task's horizon.
    """

    task_spec = TASKS["OpenDrawer-v0"]
    xml_file = "open_drawer.xml"
    object_body = "drawer"
    default_hand_pos = (0.52, 0.0, 0.25)
    default_fingers = (0.0, 0.0, 0.6, 0.6, 0.6)  # relaxed, half-curled fingers

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._slide = self.model.joint("drawer_slide").qposadr[0]
        self._handle = self.model.site("handle").id

    def opening(self) -> float:
        return float(self.data.qpos[self._slide])

    def handle_pos(self) -> np.ndarray:
        return self.data.site_xpos[self._handle].copy()

    def _task_obs(self, obs_type: str) -> np.ndarray:
        if obs_type == "handlePos":
            return self.handle_pos()
        if obs_type == "drawerOpening":
            return np.array([self.opening()])
        raise KeyError(obs_type)

    def _success(self) -> bool:
        return self.opening() >= SUCCESS_OPENING

    def _dense_reward(self) -> float:
        # approach the handle, then reward the opening (up to the success distance)
        reach = np.linalg.norm(self.palm_pose()[0] - self.handle_pos())
        return float(-reach + 5.0 * min(self.opening(), SUCCESS_OPENING))

    def _task_info(self) -> dict[str, Any]:
        return {"drawer_opening": self.opening()}

    def expert_state(self) -> dict[str, Any]:
        return {"handle_pos": self.handle_pos(), "opening": self.opening(), "goal_opening": SUCCESS_OPENING}
