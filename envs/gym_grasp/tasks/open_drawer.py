"""OpenDrawer-v0: pull the cabinet's drawer open by 20 cm."""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv

SUCCESS_OPENING = 0.20  # m, thesis 2.1.1


class OpenDrawerEnv(GraspEnv):
    xml_file = "open_drawer.xml"
    # thesis Table 6.4: human demos 47 +- 17 steps, machine 11 +- 1; 100 leaves room for slow humans
    task = "OpenDrawer-v0"
    task_description = "Open the drawer by 20 cm."
    horizon = TASKS["OpenDrawer-v0"].horizon
    task_obs_types = TASKS["OpenDrawer-v0"].task_obs_types
    default_obs_types = TASKS["OpenDrawer-v0"].default_obs_types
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
