"""Demonstrators: a Markovian machine expert and a human proxy, both around `gym_grasp.experts`.

- `MachineDemonstrator`: the expert's action for the current state plus small independent
  Gaussian noise; stands in for the thesis' PPO-generated data (Markovian and consistent).
- `HumanDemonstrator`: the same expert seen through human-like traits, each a parameter:
  reaction latency (acts on the state of `latency_steps` ago, corrected by an efference copy of
  its own commands since), temporally correlated noise (an Ornstein-Uhlenbeck process), pauses
  and hesitations, a per-demo speed profile (overall speed drawn per demo, ramping up at the
  start) and overshoot with correction (the hand is aimed past where it is, then the error is
  corrected over a few steps). Optionally (`holding_curl`, used on LiftObject) pauses and the
  slow speed profile end once the fingers have closed on the object. Its actions depend on more
  than the current state, as in the thesis' VR teleoperation data.

`TASK_DEFAULTS` holds each task's settings, calibrated to the demo lengths of thesis Table 6.4.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gym_grasp.base import FINGER_STEP, POS_STEP, GraspEnv
from gym_grasp.experts import State, expert_action, task_state


def check_human_proxy_settings(
    latency_steps: int, noise_correlation: float, speed_range: tuple[float, float]
) -> None:
    """`ValueError` for a human proxy's latency, noise correlation or speed range out of range (gym-grasp's
    proxy and robosuite's share them)."""
    if latency_steps < 0:
        raise ValueError(f"latency_steps must be >= 0, got {latency_steps}")
    if not 0.0 <= noise_correlation < 1.0:
        raise ValueError(f"noise_correlation must be in [0, 1), got {noise_correlation}")
    lo, hi = speed_range
    if not 0.0 < lo <= hi <= 1.0:
        raise ValueError(f"speed_range must satisfy 0 < low <= high <= 1, got {speed_range}")


def next_overshoot_bias(
    bias: np.ndarray,
    translation: np.ndarray,
    rng: np.random.Generator,
    overshoot_prob: float,
    overshoot_dist: float,
    correction_decay: float,
) -> np.ndarray:
    """A human proxy's overshoot after a command with this `translation` (its first three actions): while
    it moves with no overshoot under way, it starts one with probability `overshoot_prob` (a bias of
    `overshoot_dist` along the motion); otherwise the bias it has decays by `correction_decay` and ends
    below 1 mm. The random draw is made only when an overshoot can start (gym-grasp's and robosuite's
    proxies share this, and their recorded demos depend on that order)."""
    moving = np.linalg.norm(translation) > 0.5
    if moving and not bias.any() and rng.random() < overshoot_prob:
        return overshoot_dist * translation / np.linalg.norm(translation)
    bias = bias * correction_decay
    return np.zeros(3) if np.linalg.norm(bias) < 1e-3 else bias


@dataclass
class MachineDemonstrator:
    """Markovian scripted expert with i.i.d. Gaussian action noise (std `noise_std`)."""

    task: str
    noise_std: float = 0.05
    gains: tuple[float, float, float] | None = None  # expert gains; None: the experts' defaults
    max_arm_action: float = 1.0  # cap on the 6 arm actions (a steadier, slower hand where needed)
    rng: np.random.Generator = field(default_factory=np.random.default_rng, repr=False)

    kind = "machine"

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def act(self, env: GraspEnv) -> np.ndarray:
        state = task_state(env)
        if self.gains is not None:
            state["gains"] = self.gains
        a = expert_action(self.task, state)
        a[:6] = np.clip(a[:6], -self.max_arm_action, self.max_arm_action)
        a = a + self.rng.normal(0.0, self.noise_std, size=a.shape)
        return np.clip(a, -1.0, 1.0)

    def settings(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "noise_std": self.noise_std,
            "gains": self.gains,
            "max_arm_action": self.max_arm_action,
        }


@dataclass
class HumanDemonstrator:
    """Human proxy: the expert acting through latency, correlated noise, pauses, speed, overshoot."""

    task: str
    latency_steps: int = 2  # acts on the state observed this many control steps ago
    # position/rotation/finger gains; below the machine's, a delayed actor would oscillate otherwise
    gains: tuple[float, float, float] = (0.6, 0.6, 0.6)
    noise_std: float = 0.12  # stationary std of the correlated (Ornstein-Uhlenbeck) action noise
    noise_correlation: float = 0.85  # per-step autocorrelation of that noise
    finger_noise_scale: float = 1.0  # noise on the 5 finger actions relative to the 6 arm actions
    pause_prob: float = 0.04  # chance per step to start a pause (hesitation, zero action)
    pause_steps: tuple[int, int] = (2, 6)  # pause length range, inclusive
    speed_range: tuple[float, float] = (0.45, 0.8)  # per-demo cap on the arm action magnitude
    ramp_steps: int = 6  # the speed ramps up linearly over the first steps of a demo
    # rad of mean finger bend above which the hand counts as holding (then no pauses, full speed);
    # the default, beyond the finger range, never triggers
    holding_curl: float = 10.0
    overshoot_prob: float = 0.05  # chance per moving step to overshoot
    overshoot_dist: float = 0.03  # m past the current motion direction
    correction_decay: float = 0.6  # per-step decay of the overshoot error while correcting
    rng: np.random.Generator = field(default_factory=np.random.default_rng, repr=False)

    kind = "human"

    def __post_init__(self) -> None:
        check_human_proxy_settings(self.latency_steps, self.noise_correlation, self.speed_range)
        self.reset(self.rng)

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._history: deque[State] = deque(maxlen=self.latency_steps + 1)
        self._own: deque[np.ndarray] = deque(maxlen=self.latency_steps)  # actions since that state
        self._noise = np.zeros(11)
        self._pause_left = 0
        self._speed = float(rng.uniform(*self.speed_range))
        self._bias = np.zeros(3)
        self._t = 0

    def act(self, env: GraspEnv) -> np.ndarray:
        if self._own:
            self._own[-1] = env.applied_action  # what the env executed (clipped; zero while held)
        self._history.append(task_state(env))
        seen = dict(self._history[0])  # the oldest kept state: latency_steps ago
        # like a person, it knows what it has commanded since (an efference copy) and adds that
        # to the stale view, which keeps its loop stable despite the latency
        if self._own:
            moved = np.sum(self._own, axis=0)
            seen["palm_pos"] = seen["palm_pos"] + POS_STEP * moved[:3]
            seen["fingers"] = seen["fingers"] + FINGER_STEP * moved[6:]
        self._t += 1
        a = self._decide(seen)
        self._own.append(a)
        return a

    def _decide(self, seen: State) -> np.ndarray:
        # pauses and the slow speed profile belong to reaching with a free hand; once the fingers
        # have closed on something (mean bend above `holding_curl`) the proxy moves on briskly
        holding = float(np.mean(seen["fingers"][2:])) > self.holding_curl
        if self._pause_left > 0 and not holding:
            self._pause_left -= 1
            return np.zeros(11)
        self._pause_left = 0
        if not holding and self._t > self.latency_steps and self.rng.random() < self.pause_prob:
            self._pause_left = int(self.rng.integers(self.pause_steps[0], self.pause_steps[1] + 1)) - 1
            return np.zeros(11)
        # overshoot: the expert believes the hand is behind where it is, drives past, then corrects
        seen["palm_pos"] = seen["palm_pos"] - self._bias
        seen["gains"] = self.gains
        a = expert_action(self.task, seen)
        self._bias = next_overshoot_bias(
            self._bias, a[:3], self.rng, self.overshoot_prob, self.overshoot_dist, self.correction_decay
        )
        speed = 1.0 if holding else self._speed * min(1.0, self._t / max(self.ramp_steps, 1))
        a[:6] = np.clip(a[:6], -speed, speed)  # the demo's speed caps how fast the hand moves
        rho = self.noise_correlation
        self._noise = rho * self._noise + self.noise_std * np.sqrt(1 - rho**2) * self.rng.normal(size=11)
        scale = np.r_[np.ones(6), np.full(5, self.finger_noise_scale)]
        return np.clip(a + scale * self._noise, -1.0, 1.0)

    def settings(self) -> dict[str, Any]:
        out = {k: v for k, v in asdict(self).items() if k not in ("task", "rng")}
        out["kind"] = self.kind
        return out


DEMONSTRATORS = {"machine": MachineDemonstrator, "human": HumanDemonstrator}

# Per-task settings that differ from the dataclass defaults, one entry per task. They calibrate the
# demo lengths toward thesis Table 6.4 (mean +- std steps, human / machine: OpenDrawer 47 +- 17 /
# 11 +- 1, OpenDoor 73 +- 15 / 73 +- 62, PourCup 102 +- 22 / 35 +- 50, LiftObject 91 +- 32 /
# 19 +- 0) and keep the success rates high; the measured lengths are in benchmarks/results/study/report/table_6_4.md.
# - OpenDrawer: the defaults. The machine cannot be as short as the thesis' 11 steps here: curling
#   the fingers from 0.6 to the 1.4 rad hook takes >= 8 steps at FINGER_STEP, and pulling 20 cm
#   >= 8 more at POS_STEP.
# - OpenDoor: the machine's arm is capped at a fifth of the action range (the thesis' PPO door
#   demos are as long as the human ones). The human proxy acting on its stale view loses the lever
#   now and then while the door turns, and must grasp it again (the long tail of its lengths);
#   finger noise and most of its arm noise make that more frequent, so they are low here, and it
#   moves a little faster with fewer pauses.
# - PourCup: the machine's cup tipping is sensitive to action noise. The human proxy pours slowly
#   (a low per-demo speed, which also caps the tipping) with hesitations throughout, but without
#   finger noise (it unhooks the handle) and with fewer overshoots.
# - LiftObject: this hand's cage grasp of the lemon only holds while the fingers keep closing and
#   the hand keeps rising; latency or noise on the fingers spoils it, so the human proxy acts
#   without latency, with weak arm-only noise, reaches slowly, and moves on briskly once the
#   fingers have closed (`holding_curl`). The machine cannot be as short as the thesis' 19 steps:
#   its first grasps lift in 22-32 steps, and about half the lemons, nudged by the descending
#   hand, need a second grasp.
# - CuedDrawer is a timed 40-step diagnostic: a practised operator (shorter latency, faster, fewer
#   pauses).
TASK_DEFAULTS: dict[str, dict[str, dict[str, Any]]] = {
    "OpenDrawer-v0": {"machine": {}, "human": {}},
    "OpenDoor-v0": {
        "machine": {"max_arm_action": 0.2},
        "human": {
            "noise_std": 0.03,
            "finger_noise_scale": 0.0,
            "pause_prob": 0.02,
            "speed_range": (0.6, 0.9),
        },
    },
    "PourCup-v0": {
        "machine": {"noise_std": 0.01},
        "human": {
            "noise_std": 0.03,
            "finger_noise_scale": 0.0,
            "overshoot_prob": 0.02,
            "speed_range": (0.1, 0.25),
            "pause_prob": 0.08,
        },
    },
    "LiftObject-v0": {
        "machine": {"noise_std": 0.01, "gains": (0.6, 0.6, 0.6)},
        "human": {
            "latency_steps": 0,
            "noise_std": 0.02,
            "finger_noise_scale": 0.0,
            "holding_curl": 0.8,
            "speed_range": (0.3, 0.6),
        },
    },
    "CuedDrawer-v0": {
        "machine": {},
        "human": {"latency_steps": 1, "speed_range": (0.7, 1.0), "pause_prob": 0.02},
    },
}


def make_demonstrator(kind: str, task: str, **params: Any) -> MachineDemonstrator | HumanDemonstrator:
    """A demonstrator with the task's defaults, overridden by `params`."""
    if kind not in DEMONSTRATORS:
        raise ValueError(f"demonstrator must be one of {sorted(DEMONSTRATORS)}, got {kind!r}")
    merged = dict(TASK_DEFAULTS.get(task, {}).get(kind, {}))
    merged.update(params)
    return DEMONSTRATORS[kind](task=task, **merged)
