"""Behaviour of the MuJoCo gym-grasp tasks: API, control law, success conditions, determinism."""

from __future__ import annotations

import os
import subprocess
import sys

import gym_grasp
import gymnasium as gym
import numpy as np
import pytest
from gym_grasp import ACTION_DIM
from gym_grasp.base import FINGER_STEP, POS_STEP, GraspEnv
from gym_grasp.experts import expert_action, task_state
from gym_grasp.obs_spec import OBS_SIZES, split_robot_object
from gymnasium.utils.env_checker import check_env

TASKS = sorted(gym_grasp.TASKS)


def run_expert(env, task: str, stop=None, max_steps: int | None = None):
    """Roll the scripted expert; `stop(env)` switches to zero actions (a deliberate near miss)."""
    info: dict = {}
    steps = max_steps or env.horizon
    stopped = False
    for t in range(steps):
        stopped = stopped or (stop is not None and stop(env))
        a = np.zeros(11) if stopped else expert_action(task, task_state(env))
        _, reward, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            return t + 1, reward, terminated, truncated, info
    return steps, reward, terminated, truncated, info


@pytest.mark.parametrize("task", TASKS)
def test_check_env(task: str) -> None:
    env = gym_grasp.make_raw(task)
    check_env(env, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("task", TASKS)
def test_registered_and_observation_layout(task: str) -> None:
    env = gym.make(f"gym_grasp/{task}")
    assert env.spec.max_episode_steps == gym_grasp.TASKS[task].horizon == env.unwrapped.horizon
    raw = env.unwrapped
    obs, info = env.reset(seed=3)
    robot, objects = split_robot_object(raw.obs_types)
    # agent_pos / environment_state are the per-type values concatenated in selection order
    assert np.allclose(obs["agent_pos"], np.concatenate([info["obs"][t] for t in robot]), atol=1e-6)
    assert np.allclose(obs["environment_state"], np.concatenate([info["obs"][t] for t in objects]), atol=1e-6)
    for t, v in info["obs"].items():
        assert v.shape == (OBS_SIZES[t],)
    assert info["is_success"] is False and "dense_reward" in info
    env.close()


@pytest.mark.parametrize("task", TASKS)
def test_every_available_type_observes(task: str) -> None:
    available = gym_grasp.TASKS[task].available_obs_types
    env = gym_grasp.make_raw(task, obs_types=list(available))
    obs, info = env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert set(info["obs"]) == set(available)
    n_robot = sum(OBS_SIZES[t] for t in env.robot_types)
    assert obs["agent_pos"].shape == (n_robot,)
    quat = info["obs"]["handPose"][3:]
    assert np.isclose(np.linalg.norm(quat), 1.0)


def test_import_is_light_and_registers() -> None:
    """`import gym_grasp` (what LeRobot does for `--env.type=grasp`) registers every id but loads
    no MuJoCo and leaves MUJOCO_GL alone; the env module chooses EGL on a headless machine."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    code = (
        "import os, sys, gymnasium as gym, gym_grasp, gym_grasp.obs_spec\n"
        "assert 'mujoco' not in sys.modules and 'MUJOCO_GL' not in os.environ\n"
        "assert all(spec.gym_id in gym.registry for spec in gym_grasp.TASKS.values())\n"
        "import gym_grasp.base\n"
        "print(os.environ['MUJOCO_GL'])\n"
    )
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "egl"
    env["MUJOCO_GL"] = "glfw"  # a user's choice wins
    code = "import os, gym_grasp.base; print(os.environ['MUJOCO_GL'])"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == "glfw", out.stderr


@pytest.mark.parametrize("task", TASKS)
def test_env_reads_its_task_spec(task: str) -> None:
    spec = gym_grasp.TASKS[task]
    env = gym_grasp.make_raw(task)
    assert env.task_spec is spec
    assert (env.task, env.task_description, env.horizon) == (spec.name, spec.description, spec.horizon)
    assert env.obs_types == list(spec.default_obs_types)
    assert env.action_space.shape == (ACTION_DIM,)


def test_task_class_must_match_its_spec() -> None:
    with pytest.raises(TypeError, match="entry point"):

        class Elsewhere(GraspEnv):  # not the class the table names for OpenDrawer-v0
            task_spec = gym_grasp.TASKS["OpenDrawer-v0"]


def test_bad_input_raises() -> None:
    env = gym_grasp.make_raw("OpenDrawer-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.full(11, np.nan))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(7))
    with pytest.raises(ValueError, match="no observation type"):
        gym_grasp.make_raw("OpenDrawer-v0", obs_types=["handPose", "fullCupPose"])
    with pytest.raises(ValueError, match="unknown gym-grasp task"):
        gym_grasp.make_raw("OpenFridge-v0")


def test_relative_control_and_clipping() -> None:
    """One unit +x action moves the wrist target by 2.5/90 m; an action of 5 is clipped to 1."""
    env = gym_grasp.make_raw("OpenDrawer-v0")
    env.reset(seed=0)
    start = env._target_pos.copy()
    fingers = env._finger_target.copy()
    a = np.zeros(11)
    a[0] = 5.0
    a[8] = -1.0
    env.step(a)
    assert np.isclose(env._target_pos[0] - start[0], POS_STEP)
    assert np.isclose(fingers[2] - env._finger_target[2], FINGER_STEP)
    assert np.allclose(env._prev_action[0], 1.0)
    # the arm follows: after holding still, the palm is at the target
    for _ in range(5):
        env.step(np.zeros(11))
    assert np.linalg.norm(env.palm_pose()[0] - env._target_pos) < 0.005
    # position targets never run more than 0.1 m ahead of the hand, and stay in the workspace
    for _ in range(30):
        before = env.palm_pose()[0]
        env.step(np.r_[-1.0, 0, 1.0, np.zeros(8)])
        assert np.all(np.abs(env._target_pos - before) <= 0.1 + 1e-9)
    assert np.all(np.abs(env._target_pos - env._default_pos) <= 0.3 + 1e-9)


@pytest.mark.parametrize("task", TASKS)
def test_determinism(task: str) -> None:
    def rollout(seed: int) -> np.ndarray:
        env = gym_grasp.make_raw(task)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs["agent_pos"]]
        for _ in range(15):
            obs, *_ = env.step(env.action_space.sample())
            out.append(obs["agent_pos"])
        return np.array(out)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert np.array_equal(a, b)
    assert not np.allclose(a[0], c[0])  # the initial hand position is randomized per seed


def test_open_drawer_success_and_near_miss() -> None:
    env = gym_grasp.make_raw("OpenDrawer-v0")
    env.reset(seed=0)
    steps, reward, terminated, truncated, info = run_expert(env, "OpenDrawer-v0")
    assert terminated and info["is_success"] and reward == 0.0
    assert info["drawer_opening"] >= 0.20

    env.reset(seed=0)
    # stop pulling past 16 cm (about 17 cm after the step): the drawer stays short of 20 cm
    _, reward, terminated, truncated, info = run_expert(
        env, "OpenDrawer-v0", stop=lambda e: e.opening() > 0.15
    )
    assert truncated and not terminated and not info["is_success"] and reward == -1.0
    assert 0.15 < info["drawer_opening"] < 0.20


def test_cued_drawer_memory_task() -> None:
    env = gym_grasp.make_raw("CuedDrawer-v0")
    targets = set()
    for seed in range(6):
        obs, info = env.reset(seed=seed)
        target = info["target_drawer"]
        targets.add(target)
        assert info["obs"]["cue"][target] == 1.0 and info["obs"]["cue"].sum() == 1.0
        pose0 = info["obs"]["handPose"].copy()
        for _ in range(5):  # actions are ignored while the cue is shown
            _, _, _, _, info = env.step(np.ones(11))
        assert np.allclose(info["obs"]["handPose"][:3], pose0[:3], atol=2e-3)
        assert np.all(info["obs"]["cue"] == 0.0)
        assert np.all(env._prev_action == 0.0)  # previousAction cannot store the cue either
    assert targets == {0, 1}

    # the expert (which knows the target) opens the cued drawer within the horizon
    env.reset(seed=0)
    steps, reward, terminated, _, info = run_expert(env, "CuedDrawer-v0")
    assert terminated and info["is_success"] and not info["wrong_drawer_opened"]

    # the expert aimed at the other drawer fails, and the episode ends early
    env.reset(seed=0)
    env.target = 1 - env.target
    wrong = 1 - env.target
    info = {}
    for _ in range(env.horizon):
        s = task_state(env)
        s["target_drawer"] = wrong
        a = expert_action("CuedDrawer-v0", s) if env._steps >= 5 else np.zeros(11)
        _, reward, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    assert terminated and not info["is_success"] and info["wrong_drawer_opened"] and reward == -1.0


@pytest.mark.parametrize("task", TASKS)
def test_render_rgb_array(task: str) -> None:
    env = gym.make(f"gym_grasp/{task}", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    assert img.std() > 10  # not blank: table, robot and furniture are visible
    env.close()


def test_open_door_success_near_miss_and_latch() -> None:
    env = gym_grasp.make_raw("OpenDoor-v0")
    env.reset(seed=0)
    _, reward, terminated, _, info = run_expert(env, "OpenDoor-v0")
    assert terminated and info["is_success"] and reward == 0.0
    assert info["door_angle"] >= np.pi / 4 and env.handle_turned

    env.reset(seed=0)
    # stop pulling at 30 degrees: the door must not swing on to 45
    _, _, terminated, truncated, info = run_expert(env, "OpenDoor-v0", stop=lambda e: e.door_angle() > 0.52)
    assert truncated and not info["is_success"] and 0.45 < info["door_angle"] < np.pi / 4


def test_door_stays_shut_without_turning_the_handle() -> None:
    env = gym_grasp.make_raw("OpenDoor-v0")
    door = env.model.body("door").id
    # a hard pull on the door (50 N toward the robot) with the handle untouched: it stays shut
    env.reset(seed=1)
    env.data.xfrc_applied[door, :3] = [-50.0, 0.0, 0.0]
    for _ in range(30):
        env.step(np.zeros(11))
    assert env.door_angle() < 0.02 and not env.handle_turned and env._info({}, False)["latched"]
    # the same pull with the lever held turned down opens it
    env.reset(seed=1)
    env.data.xfrc_applied[door, :3] = [-50.0, 0.0, 0.0]
    lever = env.model.joint("lever_hinge")
    for _ in range(30):
        env.data.qpos[lever.qposadr[0]] = 0.6
        env.data.qvel[lever.dofadr[0]] = 0.0
        env.step(np.zeros(11))
    assert env.handle_turned and env.door_angle() > 0.3


def test_lift_object_success_near_miss_and_drop() -> None:
    env = gym_grasp.make_raw("LiftObject-v0")
    starts = []
    for seed in range(3):
        env.reset(seed=seed)
        starts.append(env.data.xpos[env._obj].copy())
        assert abs(env.rest_height - 0.024) < 0.003  # it came to rest lying on the table
    assert np.linalg.norm(starts[0][:2] - starts[1][:2]) > 0.01  # dropped at random positions

    env.reset(seed=0)
    _, reward, terminated, _, info = run_expert(env, "LiftObject-v0")
    assert terminated and info["is_success"] and reward == 0.0 and info["height_gain"] >= 0.10

    # the same grasp, but the hand stops rising past 6 cm: the lemon never reaches 10 cm
    env.reset(seed=0)
    best, success = 0.0, False
    for _ in range(60):
        a = expert_action("LiftObject-v0", task_state(env))
        if env.height_gain() > 0.06:
            a[:6] = 0.0
        _, reward, terminated, _, info = env.step(a)
        best, success = max(best, info["height_gain"]), success or info["is_success"]
        assert not terminated and reward == -1.0
    assert not success and 0.06 < best < 0.10


def _place_particles_in_bowl(env, count: int) -> None:
    """Move `count` particles just above the bowl floor (state surgery: tests the success rule)."""
    bowl = env.data.site_xpos[env._bowl_site]
    rng = np.random.default_rng(0)
    for i in range(count):
        joint = env.model.body_jntadr[env._particles[i]]
        adr, dadr = env.model.jnt_qposadr[joint], env.model.jnt_dofadr[joint]
        xy = rng.uniform(-0.025, 0.025, size=2)
        env.data.qpos[adr : adr + 7] = [bowl[0] + xy[0], bowl[1] + xy[1], bowl[2] + 0.008, 1, 0, 0, 0]
        env.data.qvel[dadr : dadr + 6] = 0.0


def test_pour_cup_success_rule() -> None:
    env = gym_grasp.make_raw("PourCup-v0")
    _, info = env.reset(seed=0)
    assert env.n_particles >= 30
    assert info["particles_in_cup"] == 1.0 and info["particles_in_bowl"] == 0.0
    assert not env.expert_state()["in_bowl"]
    # 27 of 30 particles (90%) in the bowl, the cup on the table: success
    _place_particles_in_bowl(env, 27)
    _, reward, terminated, _, info = env.step(np.zeros(11))
    assert info["particles_in_bowl"] >= 0.9 and info["is_success"] and terminated and reward == 0.0
    # 26 of 30 (87%): a near miss
    env.reset(seed=0)
    _place_particles_in_bowl(env, 26)
    _, reward, terminated, _, info = env.step(np.zeros(11))
    assert not info["is_success"] and not terminated and reward == -1.0


def test_pour_cup_scripted_pour_and_an_early_stop() -> None:
    env = gym_grasp.make_raw("PourCup-v0")
    env.reset(seed=3)
    _, reward, terminated, _, info = run_expert(env, "PourCup-v0")
    assert terminated and info["is_success"] and reward == 0.0
    assert info["particles_in_bowl"] >= 0.9 and not info["cup_in_bowl"]
    # the same motion, stopped as soon as the cup starts to lean: nothing is poured
    env.reset(seed=3)
    _, _, terminated, truncated, info = run_expert(
        env, "PourCup-v0", stop=lambda e: e.data.xmat[e._obj].reshape(3, 3)[2, 2] < 0.995
    )
    assert truncated and not info["is_success"] and info["particles_in_cup"] == 1.0


def test_pour_cup_no_success_with_the_full_cup_in_the_bowl() -> None:
    env = gym_grasp.make_raw("PourCup-v0")
    env.reset(seed=0)
    # drop the full cup, particles and all, into the bowl
    shift = env.data.site_xpos[env._bowl_site] - env.data.xpos[env._obj]
    shift[2] = 0.01
    for body in [env._obj, *env._particles]:
        adr = env.model.jnt_qposadr[env.model.body_jntadr[body]]
        env.data.qpos[adr : adr + 3] += shift
    info = {}
    for _ in range(10):
        _, _, _, _, info = env.step(np.zeros(11))
    assert info["cup_in_bowl"] and info["particles_in_bowl"] >= 0.9
    assert not info["is_success"]
