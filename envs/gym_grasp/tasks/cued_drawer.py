"""CuedDrawer-v0: a memory diagnostic. Open the drawer that was cued at the start.

The cue (one-hot, left/right) is observable only during the first `CUE_STEPS` control steps,
while the hand is held still (actions are ignored and `previousAction` reads zeros), so neither
the hand pose nor the previous action can carry it. After that the two cases look identical, so
a memoryless policy succeeds at most half the time. The cued drawer is drawn from its own
generator, `default_rng([CUE_STREAM, seed])`, not from `np_random` (which places the hand): it is
independent of the whole initial state by construction, and nothing that shapes the initial state
depends on how many numbers the cue draw consumes. Physics and every observation except `cue` are
the same for both cues at every step for the same seed and actions (only the lamp colours, i.e.
rendered frames during the cue phase, differ). Opening the wrong drawer by `WRONG_OPENING`
ends the episode as a failure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gym_grasp import TASKS
from gym_grasp.base import GraspEnv

CUE_STEPS = 5
SUCCESS_OPENING = 0.10  # m: shorter than OpenDrawer's 20 cm so that an episode fits in 40 steps
WRONG_OPENING = 0.05  # m
CUE_STREAM = 0xC0E  # tags the cue's generator seed, so its stream differs from np_random's


class CuedDrawerEnv(GraspEnv):
    """Open the drawer (left or right) that a lamp cued during the first `CUE_STEPS` steps.

    ## Description
    See the module docstring: the cue is visible only while the hand is held still, so a policy
    needs memory to beat chance.

    ## Action Space
    `Box(-1, 1, (11,))`: the relative wrist and finger control of `gym_grasp.base`; ignored (the
    hand held still) during the cue phase.

    ## Observation Space
    `Dict(agent_pos, environment_state)` from the selected `obs_types`; by default `handPose`,
    `handDofPos`, `drawerOpenings` (left, right) and `cue` (one-hot, zeros after the cue phase).

    ## Rewards
    Sparse: 0 on success, -1 otherwise. `info["dense_reward"]`: minus the palm-to-cued-handle
    distance, plus 10 x the cued drawer's opening, minus 10 x the other's.

    ## Starting State
    Both drawers closed, the cued one drawn from its own generator; the palm at the default pose
    plus up to 2 cm per axis.

    ## Episode End
    Terminates when the cued drawer is open by `SUCCESS_OPENING` (success) or the other one by
    `WRONG_OPENING` (failure); truncates at the task's horizon.
    """

    task_spec = TASKS["CuedDrawer-v0"]
    xml_file = "cued_drawer.xml"
    object_body = "drawer_left"
    default_hand_pos = (0.56, 0.0, 0.27)  # close to both handles: an episode fits in 40 steps
    default_fingers = (0.0, 0.0, 1.2, 1.2, 1.2)  # already bent to hook a handle
    hold_steps = CUE_STEPS

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        m = self.model
        self._slides = [m.joint(f"drawer_{s}_slide").qposadr[0] for s in ("left", "right")]
        self._handles = [m.site(f"drawer_{s}_handle").id for s in ("left", "right")]
        self._lamps = [m.geom(f"cue_{s}").id for s in ("left", "right")]
        self.target = 0
        self._cue_rng: np.random.Generator | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):  # type: ignore[override]
        if seed is not None:
            self._cue_rng = np.random.default_rng([CUE_STREAM, int(seed)])
        elif self._cue_rng is None:
            self._cue_rng = np.random.default_rng()  # unseeded env: fresh entropy, like np_random
        return super().reset(seed=seed, options=options)

    def _task_reset(self) -> None:
        # an independent stream: the cue is independent of the hand offset drawn from np_random
        assert self._cue_rng is not None
        self.target = int(self._cue_rng.integers(2))
        self._update_lamps()

    def _update_lamps(self) -> None:
        cue = self.cue()
        for i, geom in enumerate(self._lamps):
            self.model.geom_rgba[geom] = (0.1, 0.9, 0.2, 1) if cue[i] else (0.2, 0.2, 0.2, 1)

    def cue(self) -> np.ndarray:
        c = np.zeros(2)
        if self._steps < CUE_STEPS:
            c[self.target] = 1.0
        return c

    def openings(self) -> np.ndarray:
        return self.data.qpos[self._slides].copy()

    def _task_obs(self, obs_type: str) -> np.ndarray:
        if obs_type == "drawerOpenings":
            return self.openings()
        if obs_type == "cue":
            return self.cue()
        raise KeyError(obs_type)

    def step(self, action: np.ndarray):  # type: ignore[override]
        out = super().step(action)
        self._update_lamps()
        return out

    def _success(self) -> bool:
        return bool(self.openings()[self.target] >= SUCCESS_OPENING)

    def _failure(self) -> bool:
        return bool(self.openings()[1 - self.target] >= WRONG_OPENING)

    def _dense_reward(self) -> float:
        handle = self.data.site_xpos[self._handles[self.target]]
        reach = np.linalg.norm(self.palm_pose()[0] - handle)
        o = self.openings()
        return float(-reach + 10.0 * min(o[self.target], SUCCESS_OPENING) - 10.0 * o[1 - self.target])

    def _task_info(self) -> dict[str, Any]:
        return {"target_drawer": self.target, "wrong_drawer_opened": self._failure()}

    def expert_state(self) -> dict[str, Any]:
        return {
            "handle_pos": [self.data.site_xpos[h].copy() for h in self._handles],
            "opening": self.openings(),
            "goal_opening": SUCCESS_OPENING,
            "target_drawer": self.target,
        }
