"""LiftObject-v0: lift a lemon, dropped at a random position, 10 cm above its resting height."""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv, euler_to_quat

SUCCESS_HEIGHT = 0.10  # m above the resting height, thesis 2.1.1
DROP_REGION = ((0.5, 0.6), (-0.08, 0.08))  # x, y ranges (m) of the drop point
DROP_HEIGHT = 0.06  # m, lemon centre above the table when released
SETTLE_TIME = 1.0  # s of simulated time the lemon gets to come to rest during reset


class LiftObjectEnv(GraspEnv):
    """Lift a lemon, dropped at a random position, 10 cm above its resting height.

    ## Description
    The hand comes down over the lemon with the thumb opposed, curls the fingers round it against
    the thumb and lifts. This cage grasp holds only while the fingers keep closing and the hand
    keeps rising (held still, the lemon slips out within about a second); success comes during
    the lift.

    ## Action Space
    `Box(-1, 1, (11,))`: the relative wrist and finger control of `gym_grasp.base`.

    ## Observation Space
    `Dict(agent_pos, environment_state)` from the selected `obs_types`; by default `handPose`,
    `handDofPos`, `objectPos` and `objectRot` (the lemon). No task-specific types.

    ## Rewards
    Sparse: 0 on success, -1 otherwise. `info["dense_reward"]`: minus the palm-to-lemon distance
    plus 3 x the height gain (up to success).

    ## Starting State
    The lemon falls from `DROP_HEIGHT` at a uniform point of `DROP_REGION` with a random yaw and a
    small tilt and settles for `SETTLE_TIME`; the palm at the default pose plus up to 2 cm per axis.

    ## Episode End
    Terminates when the lemon is `SUCCESS_HEIGHT` above its resting height; truncates at the
    task's horizon.
    """

    task_spec = TASKS["LiftObject-v0"]
    xml_file = "lift_object.xml"
    object_body = "lemon"
    default_hand_pos = (0.45, 0.0, 0.2)
    default_fingers = (1.57, 0.0, 0.0, 0.0, 0.0)  # thumb opposed, fingers open

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        joint = self.model.joint("lemon_free")
        self._qadr, self._dadr = joint.qposadr[0], joint.dofadr[0]
        self.rest_height = 0.0

    def _task_reset(self) -> None:
        (x0, x1), (y0, y1) = DROP_REGION
        x, y = self.np_random.uniform(x0, x1), self.np_random.uniform(y0, y1)
        yaw = self.np_random.uniform(-np.pi, np.pi)
        tilt = self.np_random.uniform(-0.2, 0.2, size=2)  # it lands a little askew and rolls
        quat = euler_to_quat(np.array([tilt[0], tilt[1], yaw]), "xyz")
        d = self.data
        d.qpos[self._qadr : self._qadr + 7] = [x, y, DROP_HEIGHT, *quat]
        d.qvel[self._dadr : self._dadr + 6] = 0.0
        self.settle(SETTLE_TIME)  # it falls and comes to rest while the arm holds its pose
        d.qvel[self._dadr : self._dadr + 6] = 0.0
        self.rest_height = float(d.qpos[self._qadr + 2])

    def height_gain(self) -> float:
        return float(self.data.qpos[self._qadr + 2] - self.rest_height)

    def _success(self) -> bool:
        return self.height_gain() >= SUCCESS_HEIGHT

    def _dense_reward(self) -> float:
        reach = np.linalg.norm(self.palm_pose()[0] - self.data.xpos[self._obj])
        return float(-reach + 3.0 * np.clip(self.height_gain(), 0.0, SUCCESS_HEIGHT))

    def _task_info(self) -> dict[str, Any]:
        return {"height_gain": self.height_gain(), "rest_height": self.rest_height}

    def expert_state(self) -> dict[str, Any]:
        d = self.data
        return {
            "object_pos": d.xpos[self._obj].copy(),
            "object_mat": d.xmat[self._obj].reshape(3, 3).copy(),
            "rest_height": self.rest_height,
            "height_gain": self.height_gain(),
        }
