"""OpenDoor-v0: turn the lever handle down, then pull the door open by 45 degrees."""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv

SUCCESS_ANGLE = np.pi / 4  # rad, thesis 2.1.1
LATCH_RELEASE = 0.5  # rad of lever turn that frees the door
RELATCH_ANGLE = 0.03  # rad: a door closed this far with the lever up is caught again


class OpenDoorEnv(GraspEnv):
    """Turn the lever handle down, then pull the door open by 45 degrees.

    ## Description
    The door is latched until the lever has turned by `LATCH_RELEASE`; closed again with the
    lever up, it is caught again. The hand hooks the lever, presses it down and pulls the door
    along its arc.

    ## Action Space
    `Box(-1, 1, (11,))`: the relative wrist and finger control of `gym_grasp.base`.

    ## Observation Space
    `Dict(agent_pos, environment_state)` from the selected `obs_types`; by default `handPose`,
    `handDofPos` and `handlePose` (the lever's grip point and orientation). Task types:
    `handlePos`, `handlePose`.

    ## Rewards
    Sparse: 0 on success, -1 otherwise. `info["dense_reward"]`: minus the palm-to-grip distance,
    plus the lever turn (up to the release angle), plus 2 x the door angle (up to success).

    ## Starting State
    Door closed and latched; the palm at the default pose plus up to 2 cm per axis.

    ## Episode End
    Terminates when the door angle reaches `SUCCESS_ANGLE`; truncates at the task's horizon.
    """

    task_spec = TASKS["OpenDoor-v0"]
    xml_file = "open_door.xml"
    object_body = "door"
    default_hand_pos = (0.52, -0.08, 0.35)
    default_fingers = (0.0, 0.0, 0.6, 0.6, 0.6)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        m = self.model
        self._hinge = m.joint("door_hinge").qposadr[0]
        self._lever = m.joint("lever_hinge").qposadr[0]
        self._grip = m.site("lever_grip").id
        self._lever_body = m.body("lever").id
        self._latch = m.equality("latch").id
        self._hinge_pos = m.body("door").pos.copy()
        self.handle_turned = False

    def _task_reset(self) -> None:
        self.data.eq_active[self._latch] = 1
        self.model.eq_data[self._latch, 0] = 0.0
        self.handle_turned = False

    def door_angle(self) -> float:
        return float(self.data.qpos[self._hinge])

    def lever_angle(self) -> float:
        return float(self.data.qpos[self._lever])

    def _before_physics(self) -> None:
        latched = bool(self.data.eq_active[self._latch])
        if self.lever_angle() >= LATCH_RELEASE:
            self.handle_turned = True
            if latched:
                self.data.eq_active[self._latch] = 0
        elif not latched and self.door_angle() < RELATCH_ANGLE:
            self.model.eq_data[self._latch, 0] = self.door_angle()  # catch it where it is
            self.data.eq_active[self._latch] = 1

    def _task_obs(self, obs_type: str) -> np.ndarray:
        if obs_type == "handlePos":
            return self.data.site_xpos[self._grip].copy()
        if obs_type == "handlePose":
            q = self.data.xquat[self._lever_body].copy()
            return np.concatenate([self.data.site_xpos[self._grip], q if q[0] >= 0 else -q])
        raise KeyError(obs_type)

    def _success(self) -> bool:
        return self.door_angle() >= SUCCESS_ANGLE

    def _dense_reward(self) -> float:
        reach = np.linalg.norm(self.palm_pose()[0] - self.data.site_xpos[self._grip])
        turn = min(self.lever_angle(), LATCH_RELEASE)
        return float(-reach + turn + 2.0 * min(self.door_angle(), SUCCESS_ANGLE))

    def _task_info(self) -> dict[str, Any]:
        return {
            "door_angle": self.door_angle(),
            "lever_angle": self.lever_angle(),
            "latched": bool(self.data.eq_active[self._latch]),
        }

    def expert_state(self) -> dict[str, Any]:
        return {
            "handle_pos": self.data.site_xpos[self._grip].copy(),
            "door_angle": self.door_angle(),
            "lever_angle": self.lever_angle(),
            "hinge_pos": self._hinge_pos.copy(),
        }
