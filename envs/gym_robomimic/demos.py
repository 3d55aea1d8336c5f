"""`lerobot-histcql-robomimic-demos`: scripted robosuite demos written in robomimic's own HDF5 layout.

The robomimic PH files are human demos; this generator stands in for them where they cannot be
downloaded (tests, the closed loop robomimic HDF5 -> converter -> training -> `lerobot-eval`). A
scripted expert per task drives the `RobomimicEnv`: Lift (reach, grasp, lift), Can (reach, grasp,
carry to the target bin over the walls, release, retreat) and Square (grasp the nut's handle, turn it
square to the peg, align over the peg, lower, release). Two demonstrators: `machine`, the expert with
i.i.d. Gaussian noise on its position commands (Markovian), and `human`, the expert seen through a
teleoperating person's traits (`HumanProxy`: latency, drift and tremor, pauses, per-demo speed,
overshoot and correction; non-Markovian), calibrated to robomimic's PH demo lengths
(`HUMAN_DEFAULTS`). Transport and ToolHang have no scripted expert: they come from PH files only.

Each successful episode is written the way robomimic's dataset tools write one: `states` (flattened
MuJoCo state before each action), `actions`, sparse `rewards` r(s') in {0, 1}, `dones` in done mode 2
(1 at success states and at the last step), low-dim `obs/<key>` recomputed from each state (as
robomimic's `dataset_states_to_obs.py` does) and `next_obs/<key>`; demo attrs `num_samples` and
`model_file` (the scene MJCF), `data` attrs `env_args` (JSON) and `total`, and `mask/train` /
`mask/valid` filter keys (a 90/10 split as robomimic's `split_train_val.py` makes, with at least one
validation demo). Each episode starts from robomimic's `reset_to(model_file, states[0])`, so a replay
of the recorded actions from the recorded initial state reproduces it: `--replay FILE` does that for
every demo of a file (robomimic's `playback_dataset.py --use-actions`), and a file it cannot replay
(another task's, an env robosuite does not know, a `states[0]` the scene rejects) is one error line
naming the file, the demo(s) and the key, exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from gym_grasp.demonstrators import check_human_proxy_settings, next_overshoot_bias
from tqdm import tqdm

from lerobot_histcql.atomic import atomic_path

PROG = "lerobot-histcql-robomimic-demos"
VALID_FRACTION = 0.1  # robomimic's split_train_val.py default


POS_SCALE = 0.05  # OSC_POSE output_max: one unit of position action moves the goal 5 cm
ROT_SCALE = 0.5  # and one unit of rotation action turns it 0.5 rad

State = dict[str, Any]


def _toward(target: np.ndarray, current: np.ndarray, gain: float = 1.0) -> np.ndarray:
    """OSC_POSE position command toward `target`."""
    return np.clip(gain * (target - current) / POS_SCALE, -1.0, 1.0)


def _fingers_down(yaw: float) -> np.ndarray:
    """The gripper pointing down with its fingers closing along the world direction at `yaw`."""
    across = np.array([np.cos(yaw), np.sin(yaw), 0.0])  # a Panda's fingers close along its eef x axis
    down = np.array([0.0, 0.0, -1.0])
    return np.column_stack([across, np.cross(down, across), down])


def _turn(target: np.ndarray, current: np.ndarray, gain: float = 1.0) -> np.ndarray:
    """OSC_POSE rotation command (axis-angle in the base frame) turning orientation `current` into `target`."""
    from robosuite.utils.transform_utils import mat2quat, quat2axisangle

    error = quat2axisangle(mat2quat(target @ current.T))
    return np.clip(gain * error / ROT_SCALE, -1.0, 1.0)


class ScriptedExpert:
    """A phase machine over the env's state; `act(seen)` returns a 7-D OSC_POSE action for the state `seen`
    (the true one, `observe()`, unless a demonstrator sees it otherwise)."""

    OPEN, CLOSED = -1.0, 1.0

    def __init__(self, env: Any, rng: np.random.Generator, noise: float) -> None:
        self.env = env.env  # the robosuite env
        self.rng = rng
        self.noise = noise
        self.phase = 0
        self.phase_steps = 0
        self.grasp_pos = np.zeros(3)
        self.max_gain = np.inf  # a cap on the position gains (a delayed demonstrator's, or it oscillates)

    def observe(self) -> State:
        """What the expert acts on: the end effector's position and orientation, and `observe_task()`."""
        sim, robot = self.env.sim, self.env.robots[0]
        site = robot.eef_site_id["right"]
        eef = {
            "eef": np.array(sim.data.site_xpos[site]),
            "eef_rot": np.array(sim.data.site_xmat[site]).reshape(3, 3),
        }
        return eef | self.observe_task()

    def observe_task(self) -> State:
        raise NotImplementedError

    def act(self, seen: State | None = None) -> np.ndarray:
        return self.decide(self.observe() if seen is None else seen)

    def decide(self, seen: State) -> np.ndarray:
        raise NotImplementedError

    def advance(self, done: bool) -> None:
        if done:
            self.phase, self.phase_steps = self.phase + 1, 0
        else:
            self.phase_steps += 1

    def command(
        self,
        seen: State,
        target: np.ndarray,
        gripper: float,
        gain: float = 1.0,
        orientation: np.ndarray | None = None,
    ) -> np.ndarray:
        """Move toward `target` (and turn toward `orientation`, a rotation matrix), gripper open or closed."""
        action = np.zeros(7)
        action[:3] = _toward(target, seen["eef"], min(gain, self.max_gain))
        action[:3] += self.noise * self.rng.standard_normal(3)
        if orientation is not None:
            action[3:6] = _turn(orientation, seen["eef_rot"])
        action[6] = gripper
        return np.clip(action, -1.0, 1.0)


class LiftExpert(ScriptedExpert):
    """Above the cube, down to it, close, lift 20 cm."""

    def observe_task(self) -> State:
        return {"cube": np.array(self.env.sim.data.body_xpos[self.env.cube_body_id])}

    def decide(self, seen: State) -> np.ndarray:
        cube, eef = seen["cube"], seen["eef"]
        if self.phase == 0:  # above the cube
            target = cube + [0.0, 0.0, 0.08]
            self.advance(np.linalg.norm(target - eef) < 0.015)
            return self.command(seen, target, self.OPEN)
        if self.phase == 1:  # down to it
            target = cube + [0.0, 0.0, -0.005]
            self.advance(np.linalg.norm(target - eef) < 0.01 or self.phase_steps > 40)
            self.grasp_pos = cube.copy()
            return self.command(seen, target, self.OPEN)
        if self.phase == 2:  # close
            self.advance(self.phase_steps >= 10)
            return self.command(seen, self.grasp_pos + [0.0, 0.0, -0.005], self.CLOSED)
        return self.command(seen, self.grasp_pos + [0.0, 0.0, 0.2], self.CLOSED, gain=0.5)  # lift


class CanExpert(ScriptedExpert):
    """Above the can, down, close, across to the target bin rising over the walls between the bins, down
    into it, open, up.

    The arm moves at most about 1.2 cm a control step along one axis (OSC_POSE, kp 150, a saturated
    command), 1.7 cm along two, and the can travels 0.2 to 0.8 m in y: most of a demo is the carry, so
    the carry rises and descends while it moves. The obstacles are the bins' walls and bin2's dividers
    (robosuite's bins_arena.xml: all 10 cm tall, tops at z 0.9; bin1's far wall at y 0, bin2's near
    wall at y 0.03): while the held can's bottom (6 cm below its centre) is below their tops, the can's
    centre stays `WALL_CLEARANCE` short of bin1's far wall, and it descends only once it is over its
    target compartment (a quarter of bin2) with `COMPARTMENT_MARGIN` to spare. The target bin lies in
    +y of the can's (robosuite's bin1_pos and bin2_pos)."""

    CARRY_HEIGHT = 1.0  # world z of the end effector while carrying
    CLEAR_HEIGHT = 0.97  # end effector z from which the held can's bottom clears the walls' tops
    WALL_CLEARANCE = 0.07  # m in y between the can's centre and bin1's far wall while the can is low
    COMPARTMENT_MARGIN = 0.06  # m between the can's centre and its compartment's walls before descending

    def __init__(self, env: Any, rng: np.random.Generator, noise: float) -> None:
        super().__init__(env, rng, noise)
        base = self.env
        self.body = base.obj_body_id[base.obj_to_use]
        self.goal = np.array(base.target_bin_placements[base.object_id])
        self.stay_below = base.bin1_pos[1] + base.bin_size[1] / 2 - self.WALL_CLEARANCE  # can y while low
        self.over_compartment = np.asarray(base.bin_size[:2]) / 4 - self.COMPARTMENT_MARGIN  # |can - goal| xy

    def observe_task(self) -> State:
        return {"can": np.array(self.env.sim.data.body_xpos[self.body])}

    def decide(self, seen: State) -> np.ndarray:
        can, eef = seen["can"], seen["eef"]
        drop = np.array([self.goal[0], self.goal[1], self.goal[2] + 0.1])  # where it opens
        if self.phase == 0:  # above the can
            target = can + [0.0, 0.0, 0.1]  # the fingertips clear the can's top
            self.advance(np.linalg.norm(target - eef) < 0.015)
            return self.command(seen, target, self.OPEN, gain=2.0)
        if self.phase == 1:  # down to it
            target = can + [0.0, 0.0, 0.0]
            # the fingers may meet the bin's floor a few mm above the can's centre
            self.advance(np.linalg.norm(target - eef) < 0.015 or self.phase_steps > 40)
            self.grasp_pos = can.copy()
            return self.command(seen, target, self.OPEN)
        if self.phase == 2:  # close
            self.advance(self.phase_steps >= 10)
            return self.command(seen, self.grasp_pos, self.CLOSED)
        if self.phase == 3:  # across, over the walls
            target = np.array([self.goal[0], self.goal[1], self.CARRY_HEIGHT])
            over = bool(np.all(np.abs((can - self.goal)[:2]) < self.over_compartment))
            if eef[2] < self.CLEAR_HEIGHT and can[1] < self.stay_below + 0.01:  # low: short of the wall
                target[1] = min(target[1], eef[1] + self.stay_below - can[1])
            if over:  # over its compartment: down on the way
                target[2] = drop[2]
            self.advance(np.linalg.norm((drop - eef)[:2]) < 0.02)
            return self.command(seen, target, self.CLOSED, gain=2.0)
        if self.phase == 4:  # down into the target bin
            self.advance(np.linalg.norm(drop - eef) < 0.015 or self.phase_steps > 40)
            return self.command(seen, drop, self.CLOSED, gain=2.0)
        if self.phase == 5:  # open
            self.advance(self.phase_steps >= 6)
            return self.command(seen, eef, self.OPEN)
        return self.command(seen, drop + [0.0, 0.0, 0.1], self.OPEN)  # up, away from the can


class SquareExpert(ScriptedExpert):
    """Above the nut's handle with the fingers across it, down, close, up, the nut's centre over the square
    peg, down around the peg, open, up.

    Geometry (robosuite's square-nut.xml and pegs_arena.xml): the nut is a 2 cm thick square ring with a
    4.55 cm hole and a handle along its x axis from 2.9 to 7.9 cm off its centre (the ring ends at 4.4 cm);
    the square peg is 3.2 cm wide and 20 cm tall, its top at z 0.95. Success (`_check_success`): the nut's
    centre within 3 cm of the peg's axis in x and y, below z 0.87, and the end effector over 4.2 cm from it.
    A 3.2 cm peg in a 4.55 cm hole leaves 6.7 mm a side with the nut square to the peg, 2.2 mm at 20
    degrees off and none at 45: so the expert turns the nut square to the peg while carrying it, with
    its handle sideways or toward the robot (the arm cannot hold the nut over the peg from the far side).
    A grasp that misses the handle, or a nut that slips out while carried, is let go and grasped again;
    a nut caught on the peg's top goes up and is aligned again.
    """

    GRASP_ALONG = 0.06  # m from the nut's centre along its handle: the handle's free part
    CARRY_HEIGHT = 1.0  # world z of the nut while carrying: its bottom 4 cm above the peg's top
    ALIGNED = 0.004  # m between the nut's centre and the peg's axis before lowering
    RETRY = 99  # the phase that lets go of a missed or slipped grasp and starts again
    LOST = 0.08  # m the hand may rise above where it held the nut before the grasp counts as lost

    def __init__(self, env: Any, rng: np.random.Generator, noise: float) -> None:
        super().__init__(env, rng, noise)
        base = self.env
        self.body = base.obj_body_id[base.nuts[base.nut_id].name]
        self.peg = np.array(base.sim.data.body_xpos[base.peg1_body_id])
        self.grip: np.ndarray | None = None  # the gripper's orientation, chosen once over the handle
        self.carry_grip = np.eye(3)  # and the one that holds the nut square to the peg, once grasped
        self.hold = np.zeros(3)  # end effector minus nut centre once grasped

    def observe_task(self) -> State:
        w, _, _, z = self.env.sim.data.body_xquat[self.body]  # MuJoCo (w, x, y, z); the nut only yaws
        return {"nut": np.array(self.env.sim.data.body_xpos[self.body]), "nut_yaw": 2.0 * np.arctan2(z, w)}

    def decide(self, seen: State) -> np.ndarray:
        nut, eef, yaw = seen["nut"], seen["eef"], seen["nut_yaw"]
        handle = nut + self.GRASP_ALONG * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        if self.grip is None:
            # fingers across the handle: the nut's y axis, either way round, whichever is nearer the
            # fingers' present direction
            fingers = np.arctan2(seen["eef_rot"][1, 0], seen["eef_rot"][0, 0])
            across = yaw + np.pi / 2
            across += np.pi * np.round((fingers - across) / np.pi)
            self.grip = _fingers_down(across)
        if self.phase == 0:  # above the handle, turning the fingers across it
            target = handle + [0.0, 0.0, 0.06]
            turned = np.linalg.norm(_turn(self.grip, seen["eef_rot"])) * ROT_SCALE < 0.05
            self.advance(np.linalg.norm(target - eef) < 0.01 and turned)
            return self.command(seen, target, self.OPEN, gain=2.0, orientation=self.grip)
        if self.phase == 1:  # down to it
            target = handle.copy()
            self.advance(np.linalg.norm(target - eef) < 0.008 or self.phase_steps > 60)
            self.grasp_pos = handle.copy()
            return self.command(seen, target, self.OPEN, orientation=self.grip)
        if self.phase == 2:  # close
            self.advance(self.phase_steps >= 10)
            self.hold = eef - nut
            # the nearest square yaw with the handle sideways (+-90 degrees) or toward the robot (180)
            square = np.pi / 2 * np.clip(np.round(np.mod(yaw, 2 * np.pi) / (np.pi / 2)), 1, 3)
            turn = square - np.mod(yaw, 2 * np.pi)
            about_z = np.array(
                [[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0, 0, 1]]
            )
            self.carry_grip = about_z @ self.grip
            return self.command(seen, self.grasp_pos, self.CLOSED, orientation=self.grip)
        if self.phase == self.RETRY:  # open and up, then grasp it again from where it lies
            if self.phase_steps >= 8:
                self.phase, self.phase_steps, self.grip = 0, 0, None
            else:
                self.phase_steps += 1
            return self.command(seen, self.grasp_pos + [0.0, 0.0, 0.06], self.OPEN, orientation=self.grip)
        # the nut is not in the hand: the hand has gone up without it (by more than a late look at a
        # rising hand and nut can show)
        if self.phase in (3, 4) and (eef - nut)[2] > self.hold[2] + self.LOST:
            self.phase, self.phase_steps = self.RETRY, 0
            return self.command(seen, eef, self.OPEN, orientation=self.grip)
        carry = np.array([self.peg[0], self.peg[1], self.CARRY_HEIGHT]) + self.hold
        if self.phase == 3:  # up, the nut above the peg's top
            target = np.array([eef[0], eef[1], carry[2]])
            self.advance(nut[2] > self.CARRY_HEIGHT - 0.02)
            return self.command(seen, target, self.CLOSED, gain=2.0, orientation=self.carry_grip)
        # from here on the target follows the nut as it sits in the fingers
        over_peg = np.array([self.peg[0], self.peg[1], self.CARRY_HEIGHT]) + (eef - nut)
        if self.phase == 4:  # the nut's centre over the peg
            off = np.linalg.norm((nut - self.peg)[:2])
            self.advance(off < self.ALIGNED or self.phase_steps > 100)
            return self.command(seen, over_peg, self.CLOSED, gain=2.0 if off > 0.03 else 1.0,
                                orientation=self.carry_grip)  # fmt: skip
        if self.phase == 5:  # down around the peg
            target = over_peg - [0.0, 0.0, self.CARRY_HEIGHT - 0.83]  # the nut resting on the table
            if self.phase_steps > 40 and nut[2] > 0.87:  # caught on the peg's top: up and align again
                self.phase, self.phase_steps = 4, 0
            else:
                self.advance(nut[2] < 0.85 or self.phase_steps > 60)
            return self.command(seen, target, self.CLOSED, orientation=self.carry_grip)
        if self.phase == 6:  # open
            self.advance(self.phase_steps >= 6)
            return self.command(seen, eef, self.OPEN, orientation=self.carry_grip)
        return self.command(seen, eef + [0.0, 0.0, 0.1], self.OPEN, orientation=self.carry_grip)  # up


EXPERTS: dict[str, type[ScriptedExpert]] = {"Lift": LiftExpert, "Can": CanExpert, "Square": SquareExpert}


@dataclass
class HumanProxy:
    """A scripted expert seen through a teleoperating person's traits, as gym-grasp's `HumanDemonstrator`:

    - latency: it acts on the state of `latency_steps` control steps ago, moved on by an efference copy
      of its own position commands since (`efference_gain`: the share of a command's goal offset it
      believes the arm covers in a step);
    - temporally correlated noise (an Ornstein-Uhlenbeck process: drift) and independent noise (tremor)
      on the position and rotation commands, both signal-dependent (their std grows with the size of the
      position command, from `fine_noise` of it on a fine approach to all of it on a saturated one, as
      in Harris and Wolpert, "Signal-dependent noise determines motor planning", Nature 1998);
    - pauses and hesitations (the arm held still, the gripper as it was);
    - a per-demo speed (a cap on the position command drawn per demo), ramping up at the start;
    - overshoot and correction: now and then it believes the hand is behind where it is, drives past,
      and the error decays over the next steps.

    Its actions depend on more than the current state, as in robomimic's human (RoboTurk) data.
    """

    expert: ScriptedExpert
    rng: np.random.Generator
    latency_steps: int = 2
    max_gain: float = 1.0  # a cap on the expert's position gains: a delayed actor would oscillate otherwise
    efference_gain: float = 0.5
    noise_std: float = 0.1  # stationary std of the correlated noise (drift), in action units
    noise_correlation: float = 0.85  # its per-step autocorrelation
    tremor_std: float = 0.2  # std of the independent per-step noise (tremor), in action units
    rotation_noise_scale: float = 0.3  # noise on the rotation commands relative to the position ones
    fine_noise: float = 0.1  # the noise's share left on small (fine, near-target) position commands
    pause_prob: float = 0.015  # chance per step to start a pause
    pause_steps: tuple[int, int] = (3, 8)  # pause length range, inclusive
    holding_pause_scale: float = 1.0  # pause_prob's factor while the gripper is closed (carrying)
    speed_range: tuple[float, float] = (0.7, 1.0)  # per-demo cap on the position command
    ramp_steps: int = 8  # the speed ramps up linearly over the first steps of a demo
    overshoot_prob: float = 0.04  # chance per moving step to overshoot
    overshoot_dist: float = 0.03  # m past the current motion direction
    correction_decay: float = 0.7  # per-step decay of the overshoot error while correcting

    def __post_init__(self) -> None:
        check_human_proxy_settings(self.latency_steps, self.noise_correlation, self.speed_range)
        self.expert.max_gain = self.max_gain
        self._history: deque[State] = deque(maxlen=self.latency_steps + 1)
        self._own: deque[np.ndarray] = deque(maxlen=self.latency_steps)  # commands since that state
        self._noise = np.zeros(6)
        self._pause_left = 0
        self._speed = float(self.rng.uniform(*self.speed_range))
        self._bias = np.zeros(3)
        self._gripper = ScriptedExpert.OPEN
        self._t = 0

    @property
    def phase(self) -> int:
        return self.expert.phase

    def act(self) -> np.ndarray:
        self._history.append(self.expert.observe())
        seen = dict(self._history[0])  # the oldest kept state: latency_steps ago
        if self._own:  # where it believes the hand went since, from what it commanded
            seen["eef"] = seen["eef"] + self.efference_gain * POS_SCALE * np.sum(self._own, axis=0)[:3]
        self._t += 1
        action = self._decide(seen)
        self._own.append(action)
        return action

    def _decide(self, seen: State) -> np.ndarray:
        hold = np.r_[np.zeros(6), self._gripper]
        if self._pause_left > 0:
            self._pause_left -= 1
            return hold
        pause_prob = self.pause_prob * (self.holding_pause_scale if self._gripper > 0 else 1.0)
        if self._t > self.latency_steps and self.rng.random() < pause_prob:
            self._pause_left = int(self.rng.integers(self.pause_steps[0], self.pause_steps[1] + 1)) - 1
            return hold
        seen["eef"] = seen["eef"] - self._bias  # overshoot: it believes the hand is behind where it is
        action = self.expert.act(seen)
        self._bias = next_overshoot_bias(
            self._bias, action[:3], self.rng, self.overshoot_prob, self.overshoot_dist, self.correction_decay
        )
        # signal-dependent noise: the larger the command (before the speed cap), the noisier the hand
        loud = self.fine_noise + (1.0 - self.fine_noise) * min(1.0, float(np.max(np.abs(action[:3]))))
        speed = self._speed * min(1.0, self._t / max(self.ramp_steps, 1))
        action[:3] = np.clip(action[:3], -speed, speed)
        rho = self.noise_correlation
        self._noise = rho * self._noise + self.noise_std * np.sqrt(1 - rho**2) * self.rng.normal(size=6)
        tremor = self.tremor_std * self.rng.normal(size=6)
        scale = loud * np.r_[np.ones(3), np.full(3, self.rotation_noise_scale)]
        action[:6] += scale * (self._noise + tremor)
        self._gripper = action[6]
        return np.clip(action, -1.0, 1.0)


DEMONSTRATORS = ("machine", "human")

# The human proxy's settings per task (overrides of HumanProxy's defaults), calibrated so that its mean
# demo length is within 25% of the robomimic PH (proficient-human) datasets'. PH means (steps at 20 Hz):
# Lift 48, Can 116, Square 151 (robomimic v0.1, Mandlekar et al. 2021, "What Matters in Learning from
# Offline Human Demonstrations for Robot Manipulation", CoRL 2021, appendix table of dataset
# statistics). The measured lengths: benchmarks/results/robomimic_demo_lengths.md.
# - Lift and Square: the defaults.
# - Can: the carry is most of a demo, at the arm's top speed even for the scripted expert (112 steps);
#   a proficient human moves near that speed (PH: 116): the per-demo speed is drawn higher, and it
#   carries the can across without pausing.
PH_MEAN_LENGTH = {"Lift": 48, "Can": 116, "Square": 151}
HUMAN_DEFAULTS: dict[str, dict[str, Any]] = {
    "Lift": {},
    "Can": {"speed_range": (0.85, 1.0), "holding_pause_scale": 0.0},
    "Square": {},
}


def make_demonstrator(
    kind: str, task: str, env: Any, rng: np.random.Generator, noise: float
) -> ScriptedExpert | HumanProxy:
    """The task's scripted expert (`machine`: i.i.d. Gaussian noise of std `noise` on its position
    commands) or the human proxy around a noiseless one (`human`, with `HUMAN_DEFAULTS[task]`)."""
    if kind not in DEMONSTRATORS:
        raise ValueError(f"demonstrator must be one of {list(DEMONSTRATORS)}, got {kind!r}")
    if kind == "machine":
        return EXPERTS[task](env, rng, noise)
    return HumanProxy(EXPERTS[task](env, rng, 0.0), rng, **HUMAN_DEFAULTS[task])


def record_episode(
    env: Any,
    task: str,
    demonstrator: str,
    seed: int,
    noise: float,
    max_steps: int,
    steps_after_success: int,
) -> dict[str, Any] | None:
    """One episode of `demonstrator` from a fresh scene; None if it did not succeed within `max_steps`."""
    env.reset(seed=seed)
    initial = env.get_state()
    env.reset(options={"model_file": initial["model"], "state": initial["states"]})
    actor = make_demonstrator(demonstrator, task, env, np.random.default_rng(seed), noise)
    states, actions, successes = [], [], []
    since_success = -1
    for _ in range(max_steps):
        states.append(np.array(env.env.sim.get_state().flatten()))
        action = actor.act()
        _, _, _, _, info = env.step(action)
        actions.append(action)
        successes.append(info["is_success"])
        since_success = since_success + 1 if info["is_success"] else -1
        if since_success >= steps_after_success:
            break
    if not successes[-1]:
        return None
    return {
        "model": initial["model"],
        "states": np.array(states),
        "actions": np.array(actions),
        "success": successes,
    }


def observe_states(
    env: Any, episode: dict[str, Any], cameras: list[str] | tuple[str, ...] = (), camera_size: int = 84
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """robomimic's `dataset_states_to_obs`: obs from each recorded state, next_obs the following one
    (the last from stepping the last action); `cameras`' frames as `<camera>_image`."""

    def row() -> dict[str, np.ndarray]:
        frames = {f"{c}_image": env.render_camera(c, camera_size, camera_size) for c in cameras}
        return env.low_dim_observation() | frames

    rows = []
    for state in episode["states"]:
        env.reset(options={"state": state})
        rows.append(row())
    env.reset(options={"state": episode["states"][-1]})
    env.step(episode["actions"][-1])
    rows.append(row())
    keys = sorted(rows[0])
    stacked = {k: np.stack([r[k] for r in rows]) for k in keys}
    return {k: v[:-1] for k, v in stacked.items()}, {k: v[1:] for k, v in stacked.items()}


def write_file(path: Path, env_args: dict[str, Any], episodes: list[dict[str, Any]], split_seed: int) -> None:
    """robomimic's layout, written whole or not at all (`lerobot_histcql.atomic`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        names = []
        for i, ep in enumerate(episodes):
            name = f"demo_{i}"
            names.append(name)
            demo = data.create_group(name)
            demo.attrs["num_samples"] = len(ep["actions"])
            demo.attrs["model_file"] = ep["model"]
            demo.create_dataset("states", data=ep["states"])
            demo.create_dataset("actions", data=ep["actions"])
            success = np.asarray(ep["success"], dtype=bool)
            demo.create_dataset("rewards", data=success.astype(np.float64))
            dones = success.copy()
            dones[-1] = True  # done mode 2
            demo.create_dataset("dones", data=dones.astype(np.int64))
            for group in ("obs", "next_obs"):
                for key, values in ep[group].items():
                    demo.create_dataset(f"{group}/{key}", data=values)
        data.attrs["total"] = int(sum(len(ep["actions"]) for ep in episodes))
        data.attrs["env_args"] = json.dumps(env_args)
        order = np.random.default_rng(split_seed).permutation(len(names))
        n_valid = max(1, round(VALID_FRACTION * len(names))) if len(names) > 1 else 0
        valid = sorted(names[i] for i in order[:n_valid])
        train = [n for n in names if n not in valid]
        f.create_dataset("mask/train", data=np.array(train, dtype="S"))
        f.create_dataset("mask/valid", data=np.array(valid, dtype="S"))


def generate(
    task: str,
    output: Path,
    num_demos: int,
    seed: int = 0,
    noise: float = 0.1,
    steps_after_success: int = 5,
    max_attempts: int | None = None,
    cameras: list[str] | tuple[str, ...] = (),
    camera_size: int = 84,
    demonstrator: str = "machine",
) -> dict[str, Any]:
    """Record `num_demos` successful demos of `task` by `demonstrator` (`machine`: the scripted expert,
    `human`: the human proxy) into `output`, with the frames of `cameras` (`obs/<camera>_image`,
    camera_size pixels square, as robomimic's image datasets); returns a summary: demos, attempts,
    success rate, the demos' lengths, and wall seconds (recording and writing)."""
    from gym_robomimic import TASKS
    from gym_robomimic.env import RobomimicEnv

    if task not in EXPERTS:
        raise ValueError(f"no scripted expert for {task!r}; scripted tasks: {sorted(EXPERTS)}")
    if demonstrator not in DEMONSTRATORS:
        raise ValueError(f"demonstrator must be one of {list(DEMONSTRATORS)}, got {demonstrator!r}")
    if num_demos < 1:
        raise ValueError(f"num_demos must be >= 1, got {num_demos}")
    start = time.perf_counter()
    max_attempts = 3 * num_demos if max_attempts is None else max_attempts
    # the cameras render only the recorded states (observe_states), not every scripted step
    env = RobomimicEnv(task, render_mode="rgb_array" if cameras else None)
    try:
        env.check_cameras(cameras)
    except ValueError:
        env.close()
        raise
    if cameras:  # robomimic's image datasets record the camera settings in env_args
        env.env_args["env_kwargs"].update(use_camera_obs=True, has_offscreen_renderer=True,
                                          camera_names=list(cameras), camera_heights=camera_size,
                                          camera_widths=camera_size)  # fmt: skip
    episodes, attempts = [], 0
    try:
        with tqdm(total=num_demos, desc=f"{task} {demonstrator} demos", unit="demo") as bar:
            while len(episodes) < num_demos and attempts < max_attempts:
                ep = record_episode(
                    env, task, demonstrator, seed + attempts, noise, TASKS[task].horizon, steps_after_success
                )
                attempts += 1
                if ep is None:
                    continue
                ep["obs"], ep["next_obs"] = observe_states(env, ep, cameras, camera_size)
                episodes.append(ep)
                bar.update(1)
        if len(episodes) < num_demos:
            raise RuntimeError(
                f"only {len(episodes)} of {attempts} {demonstrator} {task} episodes succeeded; wanted {num_demos}"
            )
        write_file(output, env.env_args, episodes, split_seed=seed)
    finally:
        env.close()
    lengths = [len(ep["actions"]) for ep in episodes]
    return {
        "task": task,
        "demonstrator": demonstrator,
        "demos": len(episodes),
        "attempts": attempts,
        "success_rate": len(episodes) / attempts,
        "frames": sum(lengths),
        "lengths": lengths,
        "action_change": [action_change(ep["actions"]) for ep in episodes],
        "wall_s": time.perf_counter() - start,
    }


class DemoFileError(ValueError):
    """A robomimic file that cannot be replayed as asked: the message names the file, the demo and the key."""


def replay_file(path: Path, task: str) -> list[dict[str, Any]]:
    """Replay every demo of the robomimic file `path` in `task`'s env, as robomimic's
    `playback_dataset.py --use-actions` does: `reset_to(model_file, states[0])`, then the recorded
    actions open loop. Returns per demo its recorded length, the step of its first recorded reward and
    the step where the replay first reached success (None if it never did).

    A file that cannot be replayed raises `DemoFileError`, one line naming the file, the demo(s) and
    the key: the file's env (`data.attrs['env_args']`, which all its demos share) is not one robosuite
    knows or not `task`'s, or a demo lacks a dataset or holds a `states[0]` the scene rejects."""
    from robosuite.environments.base import REGISTERED_ENVS

    from gym_robomimic import TASK_BY_ENV_NAME, TASKS
    from gym_robomimic.env import RobomimicEnv

    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise DemoFileError(_one_line(f"{path}: not a readable HDF5 file ({exc})")) from exc
    with f:
        if "data" not in f:
            raise DemoFileError(f"{path}: no group 'data' (a robomimic file keeps its demos there)")
        names = _demo_names(f["data"])
        if not names:
            raise DemoFileError(f"{path}: data: no demos (groups data/demo_<i>)")
        demos = _demos_label(names)
        if "env_args" not in f["data"].attrs:
            raise DemoFileError(f"{path}: {demos}: key data.attrs['env_args'] is missing (a robomimic file "
                                "records its env there)")  # fmt: skip
        key = "data.attrs['env_args']['env_name']"
        try:
            env_args = json.loads(f["data"].attrs["env_args"])
        except (TypeError, ValueError) as exc:
            message = f"{path}: {demos}: key data.attrs['env_args'] is not JSON ({exc})"
            raise DemoFileError(_one_line(message)) from exc
        env_name = env_args.get("env_name") if isinstance(env_args, dict) else None
        if env_name not in REGISTERED_ENVS:
            raise DemoFileError(
                f"{path}: {demos}: key {key} is {env_name!r}, an env robosuite does not know "
                f"(robomimic's tasks are {', '.join(spec.env_name for spec in TASKS.values())})"
            )
        if env_name != TASKS[task].env_name:
            other = TASK_BY_ENV_NAME.get(env_name, env_name)
            asked = task if TASKS[task].env_name == task else f"{task} ({TASKS[task].env_name})"
            raise DemoFileError(
                f"{path}: {demos}: key {key} is {env_name!r}, a file of task {other}, "
                f"but {asked} was asked for"
            )
        try:
            env = RobomimicEnv(task, env_args=env_args)
        except Exception as exc:  # noqa: BLE001  (robosuite's make raises what its parts raise)
            message = (
                f"{path}: {demos}: key data.attrs['env_args']['env_kwargs'] does not build {env_name}: {exc}"
            )
            raise DemoFileError(_one_line(message)) from exc
        try:
            return [_replay_demo(env, path, name, f["data"][name]) for name in names]
        finally:
            env.close()


def _one_line(message: str) -> str:
    return " ".join(message.split())


def _demos_label(names: list[str]) -> str:
    """The demos a file-wide key concerns: `demo_0`, or `demo_0..demo_9 (all 10 demos)`."""
    return names[0] if len(names) == 1 else f"{names[0]}..{names[-1]} (all {len(names)} demos)"


def _demo_names(data: h5py.Group) -> list[str]:
    """demo_0, demo_1, ... in numeric order (robomimic's own sort)."""
    demos = [k for k in data if k.startswith("demo_") and k[5:].isdigit()]
    return sorted(demos, key=lambda k: int(k.split("_")[1]))


def _replay_demo(env: Any, path: Path, name: str, demo: h5py.Group) -> dict[str, Any]:
    for key in ("states", "actions", "rewards"):
        if key not in demo:
            raise DemoFileError(f"{path}: {name}: key data/{name}/{key} is missing")
    if "model_file" not in demo.attrs:
        raise DemoFileError(
            f"{path}: {name}: key data/{name}.attrs['model_file'] (the scene's MJCF) is missing"
        )
    states, actions, rewards = demo["states"][()], demo["actions"][()], demo["rewards"][()]
    try:
        env.reset(options={"model_file": demo.attrs["model_file"]})
    except Exception as exc:  # noqa: BLE001  (MuJoCo's XML errors have no common type)
        raise DemoFileError(
            _one_line(
                f"{path}: {name}: key data/{name}.attrs['model_file'] does not load in robosuite: {exc}"
            )
        ) from exc
    expected = env.env.sim.get_state().flatten().size
    if (
        states.ndim != 2
        or len(states) == 0
        or states.shape[1] != expected
        or not np.isfinite(states[0]).all()
    ):
        shape = "no states" if states.ndim != 2 or len(states) == 0 else f"{states.shape[1]} values"
        finite = (
            "" if states.ndim != 2 or len(states) == 0 or np.isfinite(states[0]).all() else ", not all finite"
        )
        raise DemoFileError(
            f"{path}: {name}: key data/{name}/states: states[0] is not a state of the {env.task} scene "
            f"({shape}{finite}; its flattened MuJoCo state has {expected})"
        )
    if actions.ndim != 2 or actions.shape[1] != env.action_space.shape[0]:
        raise DemoFileError(
            f"{path}: {name}: key data/{name}/actions: shape {actions.shape}, where the env takes "
            f"{env.action_space.shape[0]}-D actions"
        )
    env.reset(options={"state": states[0]})
    reached = None
    for t, action in enumerate(actions):
        if env.step(action)[4]["is_success"]:
            reached = t
            break
    first_reward = int(np.argmax(rewards > 0)) if (rewards > 0).any() else None
    return {"demo": name, "length": len(actions), "first_reward": first_reward, "replay_success": reached}


def action_change(actions: np.ndarray) -> float:
    """How noisy a demo's commands are: the mean over its steps of the squared step-to-step change of the
    six arm actions (OSC_POSE position and rotation, in action units; the gripper left out)."""
    arm = np.asarray(actions, dtype=np.float64)[:, :6]
    if len(arm) < 2:
        return 0.0
    return float(np.mean(np.sum(np.diff(arm, axis=0) ** 2, axis=1)))


def length_summary(lengths: list[int]) -> str:
    return f"{np.mean(lengths):.1f} ± {np.std(lengths):.1f} steps ({min(lengths)}-{max(lengths)})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Record scripted robosuite demos in robomimic's HDF5 layout, or replay a file's.",
    )
    parser.add_argument("task", choices=sorted(EXPERTS), help="robomimic task with a scripted expert")
    parser.add_argument("--output", type=Path, help="the HDF5 file to write")
    parser.add_argument(
        "--demonstrator",
        choices=DEMONSTRATORS,
        default="machine",
        help="machine: the scripted expert with i.i.d. noise (Markovian); human: the human proxy (latency, "
        "drift and tremor, pauses, per-demo speed, overshoot and correction; non-Markovian), calibrated to "
        "robomimic's PH demo lengths (default machine)",
    )
    parser.add_argument("--num-demos", type=int, default=200, help="successful demos to record (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument(
        "--noise",
        type=float,
        default=0.1,
        help="machine: std of Gaussian noise on the position command (default 0.1; the human proxy has its own)",
    )
    parser.add_argument(
        "--steps-after-success",
        type=int,
        default=5,
        help="steps recorded after the first success (default 5)",
    )
    parser.add_argument(
        "--cameras",
        type=lambda text: [c.strip() for c in text.split(",") if c.strip()],
        default=[],
        help="robosuite cameras to record as obs/<camera>_image, e.g. agentview,robot0_eye_in_hand (default none)",
    )
    parser.add_argument(
        "--camera-size", type=int, default=84, help="camera frames' side in pixels (default 84)"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    parser.add_argument(
        "--replay",
        type=Path,
        metavar="FILE",
        help="instead of recording: replay each demo of robomimic file FILE (a file of TASK) from its recorded "
        "initial state and report whether it reaches success; exit 1 if one does not",
    )
    args = parser.parse_args(argv)
    if args.replay is not None:
        return _main_replay(args.replay, args.task)
    if args.output is None:
        parser.error("--output is required (or --replay FILE)")
    if args.output.exists() and not args.overwrite:
        print(f"{PROG}: error: {args.output} exists (pass --overwrite to replace it)", file=sys.stderr)
        return 2
    try:
        summary = generate(
            args.task, args.output, args.num_demos, args.seed, args.noise, args.steps_after_success,
            cameras=args.cameras, camera_size=args.camera_size, demonstrator=args.demonstrator,
        )  # fmt: skip
    except (ValueError, RuntimeError, ModuleNotFoundError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {args.output}: {summary['demos']} {args.demonstrator} {args.task} demos, "
        f"{length_summary(summary['lengths'])}, {summary['frames']} frames; "
        f"success {summary['demos']}/{summary['attempts']} ({summary['success_rate']:.0%}); "
        f"action change {np.mean(summary['action_change']):.3f}; "
        f"{summary['wall_s']:.0f} s, {60 * summary['demos'] / summary['wall_s']:.1f} demos/min"
    )
    return 0


def _main_replay(path: Path, task: str) -> int:
    try:
        results = replay_file(path, task)
    except (DemoFileError, ModuleNotFoundError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    failed = [r for r in results if r["replay_success"] is None]
    for r in results:
        reached = (
            "never reached success"
            if r["replay_success"] is None
            else f"success at step {r['replay_success']}"
        )
        print(
            f"{r['demo']}: {r['length']} steps, first reward at step {r['first_reward']}, replay: {reached}"
        )
    print(f"replayed {len(results)} demos of {path}: {len(results) - len(failed)} reached success")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
