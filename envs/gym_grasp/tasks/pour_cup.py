"""PourCup-v0: pour the particles from the full cup into the bowl (the "empty cup").

The cup (with a bar handle across its top, which this hand hooks like the drawer's bar) stands
behind the bowl as seen from the robot. The scripted expert pours by tipping the cup over its back
edge toward the bowl, so that the particles run out of its mouth into the bowl while its base
stays outside (carried through the air and turned, the full cup slips off this hand's hook).
Success: >= 90% of the particles within 5 cm (xy) and 2 cm (z) of the bowl's floor,
never while the cup's base sits inside the bowl.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv

SUCCESS_FRACTION = 0.9  # of the particles in the bowl, thesis 2.1.1
BOWL_XY = 0.05  # m: a particle is in the bowl within this horizontal distance of its centre
BOWL_Z = 0.02  # m: ... and this height above or below its floor (gym-grasp's success test)
CUP_IN_BOWL_XY = 0.052  # m: the cup sits in the bowl when its base centre is inside the bowl...
CUP_IN_BOWL_Z = 0.05  # m: ... with its base this low
SETTLE_TIME = 0.3  # s the particles get to settle in the cup at reset


class PourCupEnv(GraspEnv):
    """Pour the particles from the cup into the bowl.

    ## Description
    See the module docstring: the hand hooks the cup's bar handle and tips the cup over its back
    edge so that the particles run into the bowl.

    ## Action Space
    `Box(-1, 1, (11,))`: the relative wrist and finger control of `gym_grasp.base`.

    ## Observation Space
    `Dict(agent_pos, environment_state)` from the selected `obs_types`; by default `handPose`,
    `handDofPos`, `fullCupPose` and `emptyCupPose` (the cup and the bowl). Task types:
    `fullCupPose`, `emptyCupPose`.

    ## Rewards
    Sparse: 0 on success, -1 otherwise. `info["dense_reward"]`: minus the palm-to-handle
    distance, plus 2 x the fraction in the bowl, minus the fraction spilled elsewhere.

    ## Starting State
    The particles settle in the upright cup for `SETTLE_TIME`; the palm at the default pose plus
    up to 2 cm per axis.

    ## Episode End
    Terminates on success (see the module docstring); truncates at the task's horizon.
    """

    task_spec = TASKS["PourCup-v0"]
    xml_file = "pour_cup.xml"
    object_body = "cup"
    default_hand_pos = (0.52, 0.0, 0.25)  # palm down, fingers toward the cup
    default_fingers = (0.0, 0.0, 0.6, 0.6, 0.6)

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        m = self.model
        self._particles = np.array([m.body(f"p{i}").id for i in range(self.n_particles)])
        self._bowl = m.body("bowl").id
        self._bowl_site = m.site("bowl").id
        self._bar = m.site("cup_bar").id
        self._mouth = m.site("cup_mouth").id
        self._init_qpos = self.data.qpos.copy()

    @property
    def n_particles(self) -> int:
        return sum(1 for i in range(self.model.nbody) if self.model.body(i).name.startswith("p"))

    def _task_reset(self) -> None:
        d = self.data
        free = slice(len(self._init_qpos) - 7 * (self.n_particles + 1), None)
        d.qpos[free] = self._init_qpos[free]
        d.qvel[len(d.qvel) - 6 * (self.n_particles + 1) :] = 0.0
        self.settle(SETTLE_TIME)

    def particles_in_bowl(self) -> float:
        rel = self.data.xpos[self._particles] - self.data.site_xpos[self._bowl_site]
        inside = (np.linalg.norm(rel[:, :2], axis=1) < BOWL_XY) & (np.abs(rel[:, 2]) < BOWL_Z)
        return float(inside.mean())

    def particles_in_cup(self) -> float:
        """Fraction still inside the cup (in the cup's frame: within its radius and height)."""
        d = self.data
        rel = (d.xpos[self._particles] - d.xpos[self._obj]) @ d.xmat[self._obj].reshape(3, 3)
        inside = (np.linalg.norm(rel[:, :2], axis=1) < 0.035) & (rel[:, 2] > -0.005) & (rel[:, 2] < 0.075)
        return float(inside.mean())

    def cup_in_bowl(self) -> bool:
        rel = self.data.xpos[self._obj] - self.data.xpos[self._bowl]
        return bool(np.linalg.norm(rel[:2]) < CUP_IN_BOWL_XY and rel[2] < CUP_IN_BOWL_Z)

    def _task_obs(self, obs_type: str) -> np.ndarray:
        d = self.data
        if obs_type == "fullCupPose":
            q = d.xquat[self._obj]
            return np.concatenate([d.xpos[self._obj], q if q[0] >= 0 else -q])
        if obs_type == "emptyCupPose":
            return np.concatenate([d.xpos[self._bowl], d.xquat[self._bowl]])
        raise KeyError(obs_type)

    def _success(self) -> bool:
        return self.particles_in_bowl() >= SUCCESS_FRACTION and not self.cup_in_bowl()

    def _dense_reward(self) -> float:
        reach = np.linalg.norm(self.palm_pose()[0] - self.data.site_xpos[self._bar])
        return float(
            -reach
            + 2.0 * self.particles_in_bowl()
            - (1.0 - self.particles_in_cup() - self.particles_in_bowl())
        )

    def _task_info(self) -> dict[str, Any]:
        return {
            "particles_in_bowl": self.particles_in_bowl(),
            "particles_in_cup": self.particles_in_cup(),
            "cup_in_bowl": self.cup_in_bowl(),
        }

    def expert_state(self) -> dict[str, Any]:
        d = self.data
        return {
            "bar_pos": d.site_xpos[self._bar].copy(),
            "cup_pos": d.xpos[self._obj].copy(),
            "cup_mat": d.xmat[self._obj].reshape(3, 3).copy(),
            "mouth_pos": d.site_xpos[self._mouth].copy(),
            "bowl_pos": d.site_xpos[self._bowl_site].copy(),
            "in_cup": self.particles_in_cup(),
            "in_bowl": self.particles_in_bowl(),
        }
