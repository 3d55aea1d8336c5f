"""CuedDrawer-v0 must be unsolvable without memory: nothing but `cue` tells the two cues apart.

Checks, each of which fails if the cue leaks:
- same seed, same (cue-independent) actions, the two cue values: every observation type, the
  applied action and the rendered frame are identical once the cue is gone (and all but `cue`
  while it is shown);
- across seeds the cue is balanced and independent of the initial hand position;
- the best memoryless decision from the first post-cue observation (nearest neighbours on a
  labelled reference set) is at chance on evaluation seeds, while the same rule is perfect on the
  reference seeds themselves (the failure mode of evaluating on the demos' seeds);
- demo episode seeds never collide with the seeds `lerobot-eval` evaluates on.
"""

from __future__ import annotations

import gym_grasp
import numpy as np
import pytest
from gym_grasp.demos import DEMO_SEED_BASE, demo_episode_seed, record_demos
from gym_grasp.tasks.cued_drawer import CUE_STEPS

TASK = "CuedDrawer-v0"
ALL_TYPES = list(gym_grasp.TASKS[TASK].available_obs_types)


def _force_target(env, target: int) -> None:
    env.unwrapped.target = target
    env.unwrapped._update_lamps()


def _rollout(env, seed: int, target: int, actions: np.ndarray, render: bool = False) -> list[dict]:
    _, info = env.reset(seed=seed)
    _force_target(env, target)
    out = []
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        rec = {t: info["obs"][t].copy() for t in ALL_TYPES}
        rec["_steps"] = env._steps
        rec["_applied"] = env.applied_action
        if render:
            rec["_frame"] = env.render()
        out.append(rec)
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("seed", range(8))
def test_observations_identical_for_both_cues(seed: int) -> None:
    env = gym_grasp.make_raw(TASK, obs_types=ALL_TYPES, render_mode="rgb_array" if seed == 0 else None)
    rng = np.random.default_rng(seed)
    # random actions, and a stretch that drives the hand toward the left then the right handle
    actions = np.concatenate(
        [rng.uniform(-1, 1, (12, 11)), np.tile(np.eye(11)[1], (6, 1)), -np.eye(11)[[1] * 6]]
    )
    a, b = (_rollout(env, seed, t, actions, render=seed == 0) for t in (0, 1))
    assert min(len(a), len(b)) > CUE_STEPS + 3
    # the common prefix: an episode may end earlier for one cue when the actions open a drawer
    # (success for one cue is the wrong drawer for the other), the only way the cue acts
    for ra, rb in zip(a, b, strict=False):
        shown = ra["_steps"] < CUE_STEPS
        for key in ra:
            if key == "cue" and shown:
                assert not np.array_equal(ra[key], rb[key])
                continue
            if key == "_frame" and shown:
                continue  # the cue lamps are lit in the rendered frame while the cue is shown
            assert np.array_equal(ra[key], rb[key]), f"{key} differs by cue at step {ra['_steps']}"
    env.close()


def _first_post_cue_obs(env, seed: int) -> tuple[np.ndarray, int, np.ndarray]:
    """The default observation right after the cue phase (what a memoryless policy first acts on)."""
    obs, info = env.reset(seed=seed)
    hand0 = info["obs"]["handPose"][:3].copy()
    for _ in range(CUE_STEPS):
        obs, _, _, _, info = env.step(np.zeros(11))
    assert np.all(info["obs"]["cue"] == 0.0)
    return np.concatenate([obs["agent_pos"], obs["environment_state"]]), info["target_drawer"], hand0


def _collect(seeds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    env = gym_grasp.make_raw(TASK)
    rows = [_first_post_cue_obs(env, s) for s in seeds]
    return np.stack([r[0] for r in rows]), np.array([r[1] for r in rows]), np.stack([r[2] for r in rows])


def test_cue_balanced_and_independent_of_initial_hand_position() -> None:
    env = gym_grasp.make_raw(TASK)
    n = 1500
    targets, hands = [], []
    for s in range(n):
        _, info = env.reset(seed=s)
        targets.append(info["target_drawer"])
        hands.append(info["obs"]["handPose"][:3])
    t, h = np.array(targets), np.array(hands)
    z = (t.mean() - 0.5) / np.sqrt(0.25 / n)
    assert abs(z) < 4.0, f"cue unbalanced: P(right) = {t.mean():.3f}"
    for axis in range(3):  # Welch's t of the initial hand position between the two cue groups
        g0, g1 = h[t == 0, axis], h[t == 1, axis]
        tstat = (g0.mean() - g1.mean()) / np.sqrt(g0.var() / len(g0) + g1.var() / len(g1))
        assert abs(tstat) < 4.0, f"hand axis {axis} depends on the cue (t = {tstat:.2f})"
    # same seed, same episode, and the same cue sequence from an unseeded continuation
    env2 = gym_grasp.make_raw(TASK)
    for s in (3, 7):
        _, i1 = env.reset(seed=s)
        _, i2 = env2.reset(seed=s)
        assert i1["target_drawer"] == i2["target_drawer"]
        assert [env.reset()[1]["target_drawer"] for _ in range(5)] == [
            env2.reset()[1]["target_drawer"] for _ in range(5)
        ]


def _knn_predict(ref_x, ref_y, x, k):
    scale = ref_x.std(axis=0) + 1e-9
    d = (((x[:, None, :] - ref_x[None, :, :]) / scale) ** 2).sum(-1)
    nearest = np.argsort(d, axis=1)[:, :k]
    return (ref_y[nearest].mean(axis=1) > 0.5).astype(int)


def test_best_memoryless_decision_is_at_chance() -> None:
    # reference: the initial states a 200-demo `--seed 0` recording would visit
    ref_seeds = [demo_episode_seed(0, i) for i in range(200)]
    ref_x, ref_y, _ = _collect(ref_seeds)
    eval_x, eval_y, _ = _collect(range(600))  # lerobot-eval --seed 0 (and the 1000 default nearby)
    for k in (1, 15):
        acc = (_knn_predict(ref_x, ref_y, eval_x, k) == eval_y).mean()
        z = (acc - 0.5) / np.sqrt(0.25 / len(eval_y))
        assert z < 4.0, f"{k}-NN memoryless decision beats chance: {acc:.3f} on new seeds"
    # a lookup of the first post-cue observation is perfect on the reference seeds themselves:
    # evaluating on the seeds the demos were recorded with would let a memoryless policy succeed
    assert (_knn_predict(ref_x, ref_y, ref_x, 1) == ref_y).mean() == 1.0


def test_demo_seeds_clear_of_evaluation_seeds(tmp_path) -> None:
    assert demo_episode_seed(0, 0) == DEMO_SEED_BASE >= 2**40
    assert demo_episode_seed(1, 0) == demo_episode_seed(0, 1_000_003)
    with pytest.raises(ValueError):
        demo_episode_seed(-1, 0)
    import h5py

    record_demos(TASK, "machine", 2, seed=0, out=tmp_path / "d.hdf5", progress=False)
    with h5py.File(tmp_path / "d.hdf5", "r") as f:
        seeds = [int(f["data"][k].attrs["seed"]) for k in f["data"]]
    assert all(s >= DEMO_SEED_BASE for s in seeds), seeds  # lerobot-eval uses start_seed + i
